//! Reported accuracy against real errors (docs/accuracy-and-bounds.md): the
//! sigmas come from the accuracy model through the estimator, scaled by the
//! residuals' variance factor, so that about 95% of the errors fall inside 1.96
//! sigma; the protection levels come from the integrity model and bound every
//! epoch. Before the two were kept apart the reported sigmas were the integrity
//! model's: 100% of epochs inside, median sigma_up 7.9x the vertical RMS on ZIMM.

mod common;

use std::path::Path;

use coastnav_core::config::SolverConfig;
use coastnav_core::gnss::geodesy::EnuFrame;
use coastnav_core::integrity::raim::Integrity;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::nav::iono_free::Frequencies;
use coastnav_core::nav::measurement::{ErrorModel, ModelConfig};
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
    honesty_with(obs, nav, &options(oscillator, ModelConfig::default()), reference)
}

fn options(oscillator: &str, model: ModelConfig) -> ReplayOptions {
    ReplayOptions {
        solver: SolverConfig {
            model,
            ..Default::default()
        },
        filter: FilterConfig {
            oscillator: oscillator.into(),
            ..Default::default()
        },
    }
}

fn honesty_with(obs: &Path, nav: &[std::path::PathBuf], opts: &ReplayOptions, reference: Vector3<f64>) -> Honesty {
    let frame = EnuFrame::at(reference);
    let (mut inside, mut up2, mut sigma_up, mut misleading) = ([0usize; 3], 0.0, Vec::new(), 0);
    Replay::open(obs, nav, opts)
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

/// ESBC on two frequencies (GPS L1P+L2P, Galileo E1+E5b, BeiDou B1I+B3I or
/// B1I+B2I, B1I alone where it has no second signal), against its ITRF antenna
/// reference point: the ionosphere, which no residual sees, is gone from most rows,
/// and what remains the learnt scale can size. Measured E/N/U inside 1.96 sigma
/// 97.6/94.3/97.4%, median sigma_up 1.02 x the V RMS (GPS + Galileo: 97.3/98.5/98.6%;
/// single frequency: 75.1/74.2/93.2%, east and north short by the ionosphere's
/// biases).
#[test]
fn esbc_dual_frequency_sigmas_are_honest() {
    let (name, obs, nav, reference) = common::real_stations()[1];
    let mut opts = options("tcxo-unknown", ModelConfig::default());
    opts.solver.frequencies = Frequencies::Dual;
    let h = honesty_with(&common::data(obs), &[common::data(nav)], &opts, reference);
    check(&format!("{name} dual"), &h);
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

/// The accuracy sigmas against the simulator's own errors, as an ensemble. One
/// hour of 5-10-min correlated errors holds only 6-12 independent samples, so a
/// single session's share inside 1.96 sigma scatters widely per axis (measured,
/// static-tcxo with 16 other seeds: 84-100%); over many sessions it must come
/// out at 95%. Measured on these seeds: see the printed table.
#[test]
fn simulated_ensemble_sigmas_are_calibrated() {
    let replay = Path::new(env!("CARGO_MANIFEST_DIR")).join("replay");
    let base = std::fs::read_to_string(replay.join("static-tcxo.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (mut pooled, mut sessions) = ([0.0; 3], 0.0);
    for seed in 3001..=3016 {
        let text = base.replace("seed = 1\n", &format!("seed = {seed}\n"));
        assert_ne!(text, base, "the scenario's seed line moved");
        let s: coastnav_sim::scenario::Scenario = toml::from_str(&text).unwrap();
        let sim = coastnav_sim::generate::simulate(&s, &replay).unwrap();
        let path = dir.path().join("s.ubx");
        std::fs::write(&path, &sim.ubx).unwrap();
        let h = honesty(&path, &[], "tcxo-low", Vector3::from(sim.truth.static_ecef_m.unwrap()));
        eprintln!(
            "seed {seed}: inside 1.96 sigma E/N/U {:.1}/{:.1}/{:.1}%",
            100.0 * h.inside[0],
            100.0 * h.inside[1],
            100.0 * h.inside[2]
        );
        assert_eq!(h.misleading, 0, "seed {seed}: errors beyond a protection level");
        for (p, c) in pooled.iter_mut().zip(h.inside) {
            *p += c;
        }
        sessions += 1.0;
    }
    let pooled = pooled.map(|p| p / sessions);
    eprintln!(
        "pooled over {sessions} sessions: E/N/U {:.1}/{:.1}/{:.1}%",
        100.0 * pooled[0],
        100.0 * pooled[1],
        100.0 * pooled[2]
    );
    // ~150 independent samples per axis: the pooled share's sampling sigma ~1.8%
    for (k, c) in pooled.iter().enumerate() {
        assert!(
            (0.92..=0.99).contains(c),
            "axis {k}: {:.1}% of the ensemble inside 1.96 sigma",
            100.0 * c
        );
    }
}

/// The simulator's ionospheric field (a zenith part and gradients shared by all
/// satellites, `errors.iono_field`) against the solver's two accuracy models of
/// the same residual, the solver told its size (`sigma_iono_vert_m`, the
/// simulation's 1 m). Measured on these seeds, pooled share inside 1.96 sigma
/// E/N/U: field 95.1/90.0/92.8%, independent 92.6/84.6/61.7%: taken as
/// independent the same errors get a sigma_up far too small (the shared part
/// moves the height, and averaging over satellites does not remove it). The
/// field's north and up stay a little short of 95%: the learnt scale is
/// measured against sigmas that include the field the residuals cannot see
/// (docs/accuracy-and-bounds.md).
#[test]
fn simulated_iono_field_needs_the_field_model() {
    let replay = Path::new(env!("CARGO_MANIFEST_DIR")).join("replay");
    let base = std::fs::read_to_string(replay.join("static-tcxo.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let model = |iono_field: bool| ModelConfig {
        sigma_iono_vert_m: Some(1.0),
        error: ErrorModel {
            iono_field,
            ..Default::default()
        },
        ..Default::default()
    };
    let (field, independent) = (options("tcxo-low", model(true)), options("tcxo-low", model(false)));
    let (mut pooled, mut sessions) = ([[0.0; 3]; 2], 0.0);
    for seed in 3101..=3108 {
        let text = base
            .replace("seed = 1\n", &format!("seed = {seed}\n"))
            .replace("[errors]\n", "[errors]\niono_field = true\n");
        assert_eq!(
            text.matches("iono_field = true").count(),
            1,
            "the scenario's [errors] moved"
        );
        let s: coastnav_sim::scenario::Scenario = toml::from_str(&text).unwrap();
        let sim = coastnav_sim::generate::simulate(&s, &replay).unwrap();
        let path = dir.path().join("s.ubx");
        std::fs::write(&path, &sim.ubx).unwrap();
        let truth = Vector3::from(sim.truth.static_ecef_m.unwrap());
        for (k, opts) in [&field, &independent].into_iter().enumerate() {
            let h = honesty_with(&path, &[], opts, truth);
            eprintln!(
                "seed {seed} {}: inside 1.96 sigma E/N/U {:.1}/{:.1}/{:.1}%",
                ["field", "independent"][k],
                100.0 * h.inside[0],
                100.0 * h.inside[1],
                100.0 * h.inside[2]
            );
            assert_eq!(h.misleading, 0, "seed {seed}: errors beyond a protection level");
            for (p, c) in pooled[k].iter_mut().zip(h.inside) {
                *p += c;
            }
        }
        sessions += 1.0;
    }
    let [field, independent] = pooled.map(|p| p.map(|c| c / sessions));
    eprintln!(
        "pooled over {sessions} sessions: field E/N/U {:.1}/{:.1}/{:.1}%, independent {:.1}/{:.1}/{:.1}%",
        100.0 * field[0],
        100.0 * field[1],
        100.0 * field[2],
        100.0 * independent[0],
        100.0 * independent[1],
        100.0 * independent[2]
    );
    // ~100 independent samples per axis: the pooled share's sampling sigma ~2.2%
    for (k, c) in field.iter().enumerate() {
        assert!(
            (0.85..=0.99).contains(c),
            "field model, axis {k}: {:.1}% inside 1.96 sigma",
            100.0 * c
        );
    }
    assert!(independent[1] < field[1], "north: independent not worse");
    assert!(independent[2] < field[2] - 0.2, "up: independent not far worse");
}

/// The Klobuchar residual as a field on the two real stations, against the
/// default independent model on the same bytes (docs/accuracy-and-bounds.md).
/// Measured, E/N/U inside 1.96 sigma, GPS + Galileo: ESBC 84.3/94.8/92.5% ->
/// 86.1/97.4/100%, ZIMM 100/97.9/96.6% -> 100/98.0/100%. Sized from the
/// literature (50% of the Klobuchar delay), its zenith part makes sigma_up too
/// large on both: why the default stays independent. (Against ESBC's header
/// coordinate, ETRS89 and 0.75 m from ITRF on the day, north looked 35% covered
/// and the field seemed its cure.) Zero misleading epochs either way.
#[test]
fn real_stations_with_the_iono_field() {
    let stations = common::real_stations();
    let model = |iono_field: bool| ModelConfig {
        error: ErrorModel {
            iono_field,
            ..Default::default()
        },
        ..Default::default()
    };
    for (name, obs, nav, reference) in stations {
        let [independent, field] = [false, true].map(|f| {
            let h = honesty_with(
                &common::data(obs),
                &[common::data(nav)],
                &options("tcxo-unknown", model(f)),
                reference,
            );
            eprintln!(
                "{name} iono_field {f}: inside 1.96 sigma E/N/U {:.1}/{:.1}/{:.1}%, median sigma_up / V RMS {:.2}",
                100.0 * h.inside[0],
                100.0 * h.inside[1],
                100.0 * h.inside[2],
                h.sigma_over_rms_up
            );
            assert_eq!(h.misleading, 0, "{name}: errors beyond a protection level");
            h
        });
        // the estimate is the same: only the reported covariance differs, and
        // the field only adds to it
        assert_eq!(independent.fixes, field.fixes);
        for k in 0..3 {
            assert!(field.inside[k] >= independent.inside[k], "{name}: axis {k} smaller");
        }
        assert!(field.inside[2] >= 0.99, "{name}: up {}", field.inside[2]);
    }
}

/// The velocity's reported sigmas, scaled by the Dopplers' own learnt variance
/// factor, on a station that stands still (every velocity is an error): about
/// 95% inside 1.96 sigma per axis. Measured on ESBC: 97.9/97.6/97.8%; with the
/// Doppler model's fixed 0.03 m/s, 100/100/100% (sigmas 3.2x too large).
#[test]
fn standing_station_velocity_sigmas_are_honest() {
    let (name, obs, nav, _) = common::real_stations()[1];
    let (mut inside, mut n) = ([0usize; 3], 0usize);
    Replay::open(
        &common::data(obs),
        &[common::data(nav)],
        &options("tcxo-unknown", ModelConfig::default()),
    )
    .unwrap()
    .run(|s| {
        let Ok(v) = &s.outcome.velocity else { return Ok(()) };
        let sigma = v.sigma_enu_mps();
        for (k, c) in inside.iter_mut().enumerate() {
            *c += usize::from(v.enu_mps[k].abs() <= 1.96 * sigma[k]);
        }
        n += 1;
        Ok(())
    })
    .unwrap();
    let share = inside.map(|c| c as f64 / n as f64);
    eprintln!(
        "{name} velocity: {n} epochs, inside 1.96 sigma E/N/U {:.1}/{:.1}/{:.1}%",
        100.0 * share[0],
        100.0 * share[1],
        100.0 * share[2]
    );
    assert!(n > 2800, "{name}: {n} velocities");
    for (k, s) in share.iter().enumerate() {
        assert!((0.90..=0.99).contains(s), "{name}: axis {k}: {:.1}% inside", 100.0 * s);
    }
}
