//! "Q from h" at the clock level, the paper's Figures 3-4 in simulation: for
//! every oscillator preset, clocks simulated with the preset's h values are
//! predicted across coasting gaps of 1, 10, 60 and 300 s, and 95% +- 3% of the
//! prediction errors fall inside +-1.96 sigma of the model's coasting variance.
//!
//! The predictor is the filter's: at t0 it knows the bias exactly and the
//! drift as the simulator defines it (random-walk FM frequency at t0 plus the
//! flicker FM mean frequency over the last 1-s interval, no white FM), and
//! predicts `b(t0 + dt) = b(t0) + d(t0) dt`, `d(t0 + dt) = d(t0)`.
//!
//! Run with `-- --nocapture` for the table. Columns: coverage of +-1.96 sigma
//! with `ClockModel::coasting_bias_variance_m2`, the same with the design
//! note's formula `c^2 [h0/2 dt + 2 h_-1 dt^2 + (2 pi^2/3) h_-2 dt^3]`, the
//! model sigma, the RMS error, and the measured over predicted variance of
//! the drift error (`coasting_covariance[(1, 1)]`).
//!
//! Known departures, from the simulator rather than the model: the Kasdin &
//! Walter flicker generator has 1/ln2 = 1.44 times the flicker Allan
//! variance of continuous flicker FM at tau0 (its spectrum lacks the
//! averaging roll-off near Nyquist; 1.14 at 10 tau0, 1.07 at 300 tau0), so
//! where flicker dominates at short gaps the errors are larger than
//! predicted: the OCXO at 1 s (flicker 41% of the variance) covers about 93%,
//! and the drift error of the atomic clocks at 1 s has 1.44 times its
//! predicted variance.

use std::f64::consts::PI;

use coastnav_core::nav::clock::ClockModel;
use coastnav_core::nav::oscillator::Oscillator;
use coastnav_sim::clock::ClockSim;

const C: f64 = 299_792_458.0;
const TAU0: f64 = 1.0;
/// Samples per simulated series and series per preset: the flicker generator
/// is O(N^2), so many moderate series (about 40 ms each at opt-level 2).
const N: usize = 20_001;
const SERIES: u64 = 32;
/// Start points begin after this many samples, so that the flicker history
/// behind the drift at t0 is long (the generator starts from zero flicker,
/// where the error is smaller: the design note's 2 h_-1 dt^2 exactly).
const BURN_IN: usize = 1000;
/// Coasting times (samples of TAU0); start points are spaced by dt.
const DTS: [usize; 4] = [1, 10, 60, 300];
const PRESETS: [&str; 7] = [
    "tcxo-low",
    "tcxo-high",
    "ocxo",
    "csac",
    "rubidium",
    "rb1-paper",
    "cesium",
];
const K95: f64 = 1.959_963_984_540_054;

#[derive(Default, Clone, Copy)]
struct Cell {
    n: usize,
    inside: usize,
    inside_note: usize,
    sum_sq_m2: f64,
    sum_sq_drift: f64,
}

struct Row {
    preset: &'static str,
    dt_s: f64,
    cell: Cell,
    sigma_m: f64,
    sigma_note_m: f64,
    drift_var_m2: f64,
}

impl Row {
    fn coverage(&self) -> f64 {
        self.cell.inside as f64 / self.cell.n as f64
    }
    fn coverage_note(&self) -> f64 {
        self.cell.inside_note as f64 / self.cell.n as f64
    }
    fn rms_m(&self) -> f64 {
        (self.cell.sum_sq_m2 / self.cell.n as f64).sqrt()
    }
    fn drift_ratio(&self) -> f64 {
        self.cell.sum_sq_drift / self.cell.n as f64 / self.drift_var_m2
    }
}

/// The design note's (the paper's averaged) coasting variance, m^2.
fn note_variance_m2(osc: &Oscillator, dt: f64) -> f64 {
    C * C * (osc.h0 / 2.0 * dt + 2.0 * osc.h_minus_1 * dt * dt + (2.0 * PI * PI / 3.0) * osc.h_minus_2 * dt.powi(3))
}

fn run(preset: &'static str, first_seed: u64) -> Vec<Row> {
    let osc = Oscillator::preset(preset).unwrap();
    let model = ClockModel::from_oscillator(&osc);
    let dts = DTS.map(|m| m as f64 * TAU0);
    let sigma = dts.map(|dt| model.coasting_bias_variance_m2(dt).sqrt());
    let sigma_note = dts.map(|dt| note_variance_m2(&osc, dt).sqrt());
    let mut cells = [Cell::default(); DTS.len()];
    for seed in first_seed..first_seed + SERIES {
        // A deterministic bias and drift too: the predictor must cancel them.
        let sim = ClockSim::new(&osc, seed, TAU0, N, 1e-4, 3.0 * osc.frequency_accuracy);
        let (b, d) = (sim.bias_s(), sim.drift_s_per_s());
        for (i, &m) in DTS.iter().enumerate() {
            let cell = &mut cells[i];
            for t0 in (BURN_IN..N - m).step_by(m) {
                let err_m = C * (b[t0 + m] - b[t0] - d[t0] * dts[i]);
                let drift_err = C * (d[t0 + m] - d[t0]);
                cell.n += 1;
                cell.inside += usize::from(err_m.abs() <= K95 * sigma[i]);
                cell.inside_note += usize::from(err_m.abs() <= K95 * sigma_note[i]);
                cell.sum_sq_m2 += err_m * err_m;
                cell.sum_sq_drift += drift_err * drift_err;
            }
        }
    }
    (0..DTS.len())
        .map(|i| Row {
            preset,
            dt_s: dts[i],
            cell: cells[i],
            sigma_m: sigma[i],
            sigma_note_m: sigma_note[i],
            drift_var_m2: model.coasting_covariance(dts[i])[(1, 1)],
        })
        .collect()
}

#[test]
fn coasting_variance_covers_95_percent_of_simulated_prediction_errors() {
    let rows: Vec<Row> = std::thread::scope(|s| {
        let handles: Vec<_> = PRESETS
            .iter()
            .enumerate()
            .map(|(i, &p)| s.spawn(move || run(p, 1000 * (i as u64 + 1))))
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    println!(
        "{:<10} {:>6} {:>7} {:>8} {:>11} {:>11} {:>11} {:>9} {:>6}",
        "preset", "dt (s)", "cover", "cov-note", "sigma (m)", "note sig", "RMS (m)", "drift v/P", "n"
    );
    for r in &rows {
        println!(
            "{:<10} {:>6} {:>6.1}% {:>7.1}% {:>11.4e} {:>11.4e} {:>11.4e} {:>9.3} {:>6}",
            r.preset,
            r.dt_s,
            100.0 * r.coverage(),
            100.0 * r.coverage_note(),
            r.sigma_m,
            r.sigma_note_m,
            r.rms_m(),
            r.drift_ratio(),
            r.cell.n
        );
    }
    for r in &rows {
        let what = format!("{} at {} s", r.preset, r.dt_s);
        assert!(r.cell.n >= 1500, "{what}: only {} samples", r.cell.n);
        assert!((r.coverage() - 0.95).abs() <= 0.03, "{what}: coverage {}", r.coverage());
        // The drift error's variance, within the generator's known excess at 1 s.
        let ratio = r.drift_ratio();
        assert!((0.85..1.6).contains(&ratio), "{what}: drift variance ratio {ratio}");
    }
    // The design note's flicker term (the full-history predictor's) does not
    // hold for a predictor that uses the drift state: flicker-dominated
    // clocks under-cover after 300 s.
    for preset in ["csac", "rb1-paper"] {
        let r = rows.iter().find(|r| r.preset == preset && r.dt_s == 300.0).unwrap();
        assert!(
            r.coverage_note() < 0.90,
            "{preset}: note formula covers {}",
            r.coverage_note()
        );
    }
}
