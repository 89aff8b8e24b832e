//! Reported accuracy against real errors (docs/accuracy-and-bounds.md): the
//! sigmas come from the accuracy model through the estimator, scaled by the
//! residuals' variance factor, so that about 95% of the errors fall inside 1.96
//! sigma; the protection levels come from the integrity model and bound every
//! epoch. Before the two were kept apart the reported sigmas were the integrity
//! model's: 100% of epochs inside, median sigma_up 7.9x the vertical RMS on ZIMM.

mod common;

use std::path::Path;

use coastnav_core::gnss::geodesy::EnuFrame;
use coastnav_core::integrity::raim::Integrity;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::replay::{Replay, ReplayOptions};
use nalgebra::Vector3;

/// Per ENU axis, the share of fixes inside 1.96 reported sigma; the median
/// reported sigma_up over the vertical RMS; epochs beyond a protection level.
struct Honesty {
    inside: [f64; 3],
    sigma_over_rms_up: f64,
    misleading: usize,
    fixes: usize,
}

fn honesty(obs: &Path, nav: &[std::path::PathBuf], oscillator: &str, reference: Vector3<f64>) -> Honesty {
    let opts = ReplayOptions {
        filter: FilterConfig {
            oscillator: oscillator.into(),
            ..Default::default()
        },
        ..Default::default()
    };
    let frame = EnuFrame::at(reference);
    let (mut inside, mut up2, mut sigma_up, mut misleading) = ([0usize; 3], 0.0, Vec::new(), 0);
    Replay::open(obs, nav, &opts)
        .unwrap()
        .run(|s| {
            let Ok(f) = &s.outcome.fix else { return Ok(()) };
            let e = frame.enu_of_point(&f.ecef_m);
            for (k, n) in inside.iter_mut().enumerate() {
                *n += usize::from(e[k].abs() <= 1.96 * f.cov_enu[(k, k)].sqrt());
            }
            up2 += e.z * e.z;
            sigma_up.push(f.cov_enu[(2, 2)].sqrt());
            if let Integrity::Available(r) = &s.outcome.integrity {
                misleading += usize::from(e.x.hypot(e.y) > r.hpl_m || e.z.abs() > r.vpl_m);
            }
            Ok(())
        })
        .unwrap();
    let n = sigma_up.len();
    let rms_up = (up2 / n as f64).sqrt();
    Honesty {
        inside: inside.map(|c| c as f64 / n as f64),
        sigma_over_rms_up: common::quantile(&sigma_up, 0.5) / rms_up,
        misleading,
        fixes: n,
    }
}

fn check(name: &str, h: &Honesty) {
    eprintln!(
        "{name}: {} fixes, inside 1.96 sigma E/N/U {:.1}/{:.1}/{:.1}%, median sigma_up / V RMS {:.2}, misleading {}",
        h.fixes,
        100.0 * h.inside[0],
        100.0 * h.inside[1],
        100.0 * h.inside[2],
        h.sigma_over_rms_up,
        h.misleading
    );
    assert_eq!(h.misleading, 0, "{name}: errors beyond a protection level");
    // measured: ZIMM 100/97.9/96.6%, static-tcxo 99.1/92.1/94.1%, static-csac
    // 99.2/92.1/95.4% (before: 100% everywhere)
    for (k, c) in h.inside.iter().enumerate() {
        assert!(*c >= 0.90, "{name}: axis {k}: {:.1}% inside 1.96 sigma", 100.0 * c);
    }
    assert!(
        h.inside[2] <= 0.99,
        "{name}: up {:.1}% inside: sigmas too large",
        100.0 * h.inside[2]
    );
    // measured 0.90-1.05 (before: 7.9 on ZIMM)
    assert!(
        (0.6..=1.5).contains(&h.sigma_over_rms_up),
        "{name}: median sigma_up {:.2} x the vertical RMS",
        h.sigma_over_rms_up
    );
}

#[test]
fn zimm_sigmas_are_honest() {
    let h = honesty(
        &common::data("goGPS_MATLAB/zimm0010.21o.gz"),
        &[common::data("nav-solutions_data/cbw10010.21n")],
        "tcxo-unknown",
        Vector3::new(4_331_296.838, 567_556.163, 4_633_134.116),
    );
    check("ZIMM", &h);
}

#[test]
fn shipped_static_sessions_sigmas_are_honest() {
    let replay = Path::new(env!("CARGO_MANIFEST_DIR")).join("replay");
    for (name, oscillator) in [("static-tcxo", "tcxo-low"), ("static-csac", "csac")] {
        let truth: serde_json::Value = serde_json::from_reader(flate2::read::GzDecoder::new(
            std::fs::File::open(replay.join(format!("{name}.truth.json.gz"))).unwrap(),
        ))
        .unwrap();
        let xyz: Vec<f64> = serde_json::from_value(truth["static_ecef_m"].clone()).unwrap();
        let h = honesty(
            &replay.join(format!("{name}.ubx.gz")),
            &[],
            oscillator,
            Vector3::new(xyz[0], xyz[1], xyz[2]),
        );
        check(name, &h);
    }
}
