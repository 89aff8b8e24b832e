//! `coastnav calibrate`'s text report.

use std::path::Path;

use super::{Calibration, Coefficient};

/// A coefficient as `value +- error`, or `< bound` when the data cannot see it.
fn coef_text(c: &Coefficient) -> String {
    if c.resolved() {
        format!("{:.3e} +- {:.2e}", c.value, c.std_err)
    } else {
        format!(
            "< {:.3e}  (2-sigma upper bound; fitted {:.2e} +- {:.2e})",
            c.upper_bound(),
            c.value,
            c.std_err
        )
    }
}

/// The text report: data summary, Allan deviation table, fitted values.
pub fn report(session: &Path, epochs: u64, fixes: usize, median_sigma_m: f64, cal: &Calibration) -> String {
    let s = &cal.series;
    let f = &cal.fit;
    let mut t = format!(
        "session {}: {} epochs, {} fixed\n\
         tau0 {} s; {} segments, longest {:.0} s, total {:.0} s; {} samples in runs too short to use\n",
        session.display(),
        epochs,
        fixes,
        s.tau0_s,
        s.segments.len(),
        s.longest_s(),
        s.total_s(),
        s.unused_samples
    );
    t.push_str(&format!("clock resets removed: {}", s.resets.len()));
    for r in &s.resets {
        t.push_str(&format!(" [{:+} ms at +{:.0} s]", r.ms, r.time_s));
    }
    t.push('\n');
    t.push_str(&format!(
        "mean frequency offset {:.3e} (RMS over segments {:.3e}); solver's clock sigma (median) {:.2} m\n\n",
        s.mean_frequency(),
        s.rms_frequency(),
        median_sigma_m
    ));
    t.push_str("overlapping Allan deviation, pooled over segments (uncertainty adev / sqrt(2 edf))\n");
    t.push_str(&format!(
        "{:>9} {:>11} {:>10} {:>9} {:>10} {:>11} {:>11}\n",
        "tau_s", "adev", "1-sigma", "terms", "edf", "model", "oscillator"
    ));
    for p in &cal.adev {
        t.push_str(&format!(
            "{:>9} {:>11.3e} {:>10.2e} {:>9} {:>10.1} {:>11.3e} {:>11.3e}\n",
            p.tau_s,
            p.adev,
            p.sigma,
            p.n_terms,
            p.edf,
            f.allan_deviation(p.tau_s),
            f.oscillator_deviation(p.tau_s)
        ));
    }
    t.push_str(&format!(
        "\nfit sigma_y^2 = a/tau^2 + h0/(2 tau) + 2 ln2 h_-1 + (2 pi^2/3) h_-2 tau: chi2 {:.2}, dof {}{}\n",
        f.chi2,
        f.dof,
        if f.error_scale > 1.0 {
            format!(", errors scaled by {:.2}", f.error_scale)
        } else {
            String::new()
        }
    ));
    t.push_str(&format!("measurement noise, m  {}\n", f.measurement_noise_text()));
    t.push_str(&format!("h0         {}\n", coef_text(&f.h0)));
    t.push_str(&format!("h_minus_1  {}\n", coef_text(&f.h_minus_1)));
    t.push_str(&format!("h_minus_2  {}\n", coef_text(&f.h_minus_2)));
    t.push_str(&format!("frequency_accuracy {:.3e}\n", cal.frequency_accuracy));
    t
}
