//! Integrity on the shipped sessions and on real data (issue 5): false alarms at a
//! measurable P_FA, detection and exclusion of the step, the ramp caught before its
//! error passes the protection level, a real-sized fault on a real log, the clock
//! row's extra degree of freedom, and no hazardously misleading epoch anywhere.

mod common;

use std::path::{Path, PathBuf};

use coastnav_core::config::SolverConfig;
use coastnav_core::engine::EpochOutcome;
use coastnav_core::gnss::geodesy::EnuFrame;
use coastnav_core::gnss::sat_id::SatId;
use coastnav_core::ingest::gzip::gunzip;
use coastnav_core::integrity::profile::Profile;
use coastnav_core::integrity::raim::{Integrity, Protection, Suspect};
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::replay::{Replay, ReplayOptions};
use coastnav_core::session::Solution;
use coastnav_sim::generate::simulate;
use coastnav_sim::truth::Truth;
use nalgebra::Vector3;

fn replay_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("replay")
}

/// The solver tuned to the simulator's budget (raw code), with a P_FA.
fn solver(p_fa: f64) -> SolverConfig {
    let mut s = common::sim_budget_solver();
    s.raim.p_fa = p_fa;
    s
}

/// The detector alone (an exclusion holds a satellite out and changes what follows),
/// with the chi-square test's own protection levels.
/// Detection only, WRAIM, and the accuracy sigmas as configured (not scaled for
/// the report), so that a test can rebuild the statistic from the reported ones.
fn detector(p_fa: f64) -> SolverConfig {
    let mut s = solver(p_fa);
    s.raim.max_exclusions = 0;
    s.raim.protection = Protection::Wraim;
    s.model.learning.window_s = 0.0;
    s
}

fn filter(oscillator: &str, error_correlation_s: f64) -> FilterConfig {
    FilterConfig {
        oscillator: oscillator.into(),
        error_correlation_s,
        ..Default::default()
    }
}

fn run_ubx(ubx: &[u8], solver: SolverConfig, filter: &FilterConfig) -> Vec<Solution> {
    common::run_ubx(ubx, solver, filter)
}

fn shipped(name: &str) -> Vec<u8> {
    gunzip(&std::fs::read(replay_dir().join(format!("{name}.ubx.gz"))).unwrap()).unwrap()
}

fn truth(name: &str) -> Vector3<f64> {
    let bytes = gunzip(&std::fs::read(replay_dir().join(format!("{name}.truth.json.gz"))).unwrap()).unwrap();
    let t: Truth = serde_json::from_slice(&bytes).unwrap();
    Vector3::from(t.static_ecef_m.expect("a static session"))
}

/// Alarms and tests (epochs whose integrity could be computed).
fn alarms(sols: &[Solution]) -> (usize, usize) {
    let tested: Vec<bool> = sols
        .iter()
        .filter(|s| matches!(s.outcome.integrity, Integrity::Available(_)) || s.outcome.fault_detected())
        .map(|s| s.outcome.fault_detected())
        .collect();
    (tested.iter().filter(|a| **a).count(), tested.len())
}

/// Epochs with the position error above a protection level while integrity is
/// declared available: hazardously misleading (must never happen).
fn misleading(sols: &[Solution], truth_m: Vector3<f64>) -> usize {
    let frame = EnuFrame::at(truth_m);
    sols.iter()
        .filter(|s| {
            let (Ok(f), Integrity::Available(r)) = (&s.outcome.fix, &s.outcome.integrity) else {
                return false;
            };
            let e = frame.enu_of_point(&f.ecef_m);
            r.available() && (e.x.hypot(e.y) > r.hpl_m || e.z.abs() > r.vpl_m)
        })
        .count()
}

fn satellite_out(o: &EpochOutcome, prn: u8) -> bool {
    let sat = SatId::gps(prn);
    o.excluded.contains(&Suspect::Satellite(sat)) || o.held_out.contains(&sat)
}

/// P_FA = 1e-2 on a fault-free hour whose errors are white (the test's premise: each
/// epoch an independent sample, and the filter told so): the alarm counts of snapshot
/// and clock-aided RAIM within the binomial 99% interval of 3600 tests at 1e-2
/// (36 expected: [22, 52]).
#[test]
fn false_alarm_rate_matches_p_fa() {
    let text = common::whiten(&std::fs::read_to_string(replay_dir().join("static-tcxo.toml")).unwrap());
    let sim = simulate(&toml::from_str(&text).unwrap(), &replay_dir()).unwrap();
    // the session's clock is a TCXO: a filter told otherwise alarms on its prior
    for osc in ["none", "tcxo-low"] {
        let sols = run_ubx(&sim.ubx, detector(1e-2), &filter(osc, 0.0));
        let (n, of) = alarms(&sols);
        eprintln!("white errors, oscillator {osc}: {n} alarms in {of} tests at P_FA 1e-2");
        assert!(of >= 3500, "{osc}: {of} tests");
        assert!((22..=52).contains(&n), "{osc}: {n} alarms");
    }
    // the shipped session's errors are correlated over minutes: alarms come in runs,
    // so only the count at the default P_FA is asserted (next test)
    for osc in ["none", "tcxo-low"] {
        let sols = run_ubx(&shipped("static-tcxo"), detector(1e-2), &filter(osc, 300.0));
        eprintln!(
            "static-tcxo (correlated errors), {osc}: {:?} alarms/tests at 1e-2",
            alarms(&sols)
        );
    }
}

/// At the default P_FA no alarm on the fault-free shipped sessions, snapshot and
/// clock-aided, with the simulator's error budget and with the default model.
#[test]
fn no_alarms_on_fault_free_sessions() {
    // each session with its own oscillator class, snapshot, and the default preset
    // (a filter told "CSAC" on a TCXO's clock alarms, rightly: its prior is wrong)
    for (name, own) in [
        ("static-tcxo", "tcxo-low"),
        ("static-csac", "csac"),
        ("static-rubidium", "rubidium"),
        ("weak-geometry-4sat", "csac"),
        ("clock-jump", "tcxo-low"),
    ] {
        let ubx = shipped(name);
        for (label, solver) in [("sim budget", solver(1e-5)), ("default", SolverConfig::default())] {
            for osc in ["none", "tcxo-unknown", own] {
                let sols = run_ubx(&ubx, solver, &filter(osc, 300.0));
                let (n, of) = alarms(&sols);
                assert_eq!(n, 0, "{name} ({label}, {osc}): {n} alarms in {of}");
                assert_eq!(exclusions(&sols), 0, "{name} ({label}, {osc})");
                assert_eq!(misleading(&sols, truth(name)), 0, "{name} ({label}, {osc})");
            }
        }
    }
}

/// fault-step: the 30 m step on PRN 23 (600 s to 1200 s) is detected on its first
/// epoch and PRN 23 is out of the solution on every faulted epoch; the exclusion
/// keeps the errors inside the protection levels; nothing before the step. As
/// shipped the step is in the signal (code and carrier, a satellite clock's):
/// smoothing passes it through. On the code alone, the code-minus-carrier
/// monitor restarts PRN 23's average so RAIM sees it whole (without the monitor,
/// measured: first detection 182 s late, PRN 23 out on 418 of the 600 epochs).
#[test]
fn step_detected_and_excluded() {
    let code_only = {
        let text = std::fs::read_to_string(replay_dir().join("fault-step.toml"))
            .unwrap()
            .replace("size_m = 30.0", "size_m = 30.0\non_carrier = false");
        simulate(&toml::from_str(&text).unwrap(), &replay_dir()).unwrap().ubx
    };
    for (label, ubx) in [("code and carrier", shipped("fault-step")), ("code only", code_only)] {
        for (config, solver) in [("sim budget", solver(1e-5)), ("default", SolverConfig::default())] {
            for osc in ["none", "tcxo-low"] {
                step_detected_and_excluded_in(&ubx, solver, osc, &format!("{label}, {config}, {osc}"));
            }
        }
    }
}

fn step_detected_and_excluded_in(ubx: &[u8], solver: SolverConfig, osc: &str, case: &str) {
    let sols = run_ubx(ubx, solver, &filter(osc, 300.0));
    let first = sols
        .iter()
        .position(|s| s.outcome.fault_detected())
        .expect("never detected");
    eprintln!("fault-step ({case}): first detection at epoch {first} (step at 600)");
    assert_eq!(first, 600, "{case}");
    assert_eq!(
        sols[600].outcome.excluded.first(),
        Some(&Suspect::Satellite(SatId::gps(23))),
        "{case}"
    );
    let missed: Vec<usize> = (600..1200).filter(|k| !satellite_out(&sols[*k].outcome, 23)).collect();
    assert!(missed.is_empty(), "{case}: PRN 23 used at epochs {missed:?}");
    assert_eq!(misleading(&sols, truth("fault-step")), 0, "{case}");
    // re-admitted once clean for the hold time
    assert!(
        !satellite_out(&sols[1200 + 200].outcome, 23),
        "{case}: PRN 23 never re-admitted"
    );
}

/// fault-ramp: 0.5 m/s on PRN 10 from 600 s. It is detected before the position error
/// it causes exceeds the protection level, and no epoch is hazardously misleading.
/// Detection times, snapshot vs clock-aided, are printed for the issue note.
#[test]
fn ramp_detected_before_its_error_exceeds_the_pl() {
    let ubx = shipped("fault-ramp");
    let frame = EnuFrame::at(truth("fault-ramp"));
    for osc in ["none", "tcxo-unknown", "tcxo-low"] {
        let sols = run_ubx(&ubx, solver(1e-5), &filter(osc, 300.0));
        let first = sols
            .iter()
            .position(|s| s.outcome.fault_detected())
            .expect("never detected");
        let exceeded = sols[600..first]
            .iter()
            .any(|s| match (&s.outcome.fix, &s.outcome.integrity) {
                (Ok(f), Integrity::Available(r)) => frame.enu_of_point(&f.ecef_m).z.abs() > r.vpl_m,
                _ => false,
            });
        eprintln!(
            "fault-ramp ({osc}): detected {} s after onset (ramp {:.1} m), suspect {:?}",
            first as f64 - 600.0,
            0.5 * (first as f64 - 600.0),
            sols[first].outcome.excluded.first()
        );
        assert!(first > 600, "{osc}: alarm before the ramp");
        assert!(!exceeded, "{osc}: error above the VPL before detection");
        assert_eq!(misleading(&sols, truth("fault-ramp")), 0, "{osc}");
    }
}

/// RTKLIB's GEONET 0759 with +30 m on G20 for 20 epochs (00:20:00-00:29:30 GPST,
/// found by diffing the file against the original), the default configuration
/// but RTKLIB's 15-degree mask: detected and G20 out on every faulted epoch, H95
/// <= 1.6 m (RTKLIB 2.5.1 with RAIM: 20.2 m, the fault passes; 2.4.3: 1.57 m).
/// The fault is on the code alone: the code-minus-carrier monitor restarts G20's
/// smoothing at the step (and at its end), so RAIM sees it whole. The fault-free
/// file, with the same monitor on, gives the same H95.
#[test]
fn real_fault_on_geonet_0759() {
    let mut opts = ReplayOptions::default();
    opts.solver.model.elevation_mask_deg = 15.0;
    let nav = common::data("rtklib/rinex/07590920.05n");
    let run = |obs: &str| {
        let mut r = Replay::open(&common::data(obs), std::slice::from_ref(&nav), &opts).unwrap();
        let mut sols = Vec::new();
        r.run(|s| {
            sols.push(s.outcome.clone());
            Ok(())
        })
        .unwrap();
        sols
    };
    let reference = Vector3::new(-3_976_219.187, 3_382_371.605, 3_652_511.142);
    let h95 = |sols: &[EpochOutcome]| {
        let fixes: Vec<Vector3<f64>> = sols
            .iter()
            .filter_map(|o| o.fix.as_ref().ok().map(|f| f.ecef_m))
            .collect();
        common::quantile(&common::hv_errors(&fixes, reference).0, 0.95)
    };
    let sols = run("rtklib/derived/0759_fault_G20_30m.05o");
    let clean = run("rtklib/rinex/07590920.05o");
    let faulted: Vec<&EpochOutcome> = sols
        .iter()
        .filter(|o| (519_000.0..519_571.0).contains(&o.time.tow_s))
        .collect();
    assert_eq!(faulted.len(), 20);
    assert!(faulted[0].fault_detected(), "not detected on the first faulted epoch");
    for o in &faulted {
        assert!(satellite_out(o, 20), "G20 used at {}", o.time.tow_s);
    }
    let alarms = sols.iter().filter(|o| o.fault_detected()).count();
    let clean_alarms = clean.iter().filter(|o| o.fault_detected()).count();
    let (h_fault, h_clean) = (h95(&sols), h95(&clean));
    eprintln!(
        "GEONET 0759 with the G20 fault: H95 {h_fault:.2} m, {alarms} detection(s), G20 out on all 20 faulted epochs; \
         fault-free file: H95 {h_clean:.2} m, {clean_alarms} detection(s)"
    );
    assert_eq!(clean_alarms, 0);
    assert!(h_fault <= 1.6, "H95 {h_fault}");
    assert!(h_fault <= h_clean * 1.05, "H95 {h_fault} vs {h_clean} fault-free");
}

/// Zero alarms on the real fault-free days at the default configuration, and no
/// epoch whose error exceeds its protection level (the references of
/// `common::real_stations`).
#[test]
fn no_alarms_on_zimm_and_esbc() {
    for (_, obs, nav, reference) in common::real_stations() {
        let sols = common::replay_all(&common::data(obs), &[common::data(nav)], &ReplayOptions::default());
        let (n, tested) = alarms(&sols);
        eprintln!("{obs}: {n} alarms in {tested} tested epochs");
        assert!(tested > 2000, "{obs}: {tested}");
        assert_eq!(n, 0, "{obs}");
        assert_eq!(exclusions(&sols), 0, "{obs}");
        assert_eq!(misleading(&sols, reference), 0, "{obs}");
    }
}

/// Epochs with a row excluded or a satellite held out.
fn exclusions(sols: &[Solution]) -> usize {
    sols.iter()
        .filter(|s| !s.outcome.excluded.is_empty() || !s.outcome.held_out.is_empty())
        .count()
}

/// The real u-blox logs at the default configuration (the code-minus-carrier
/// monitor on): zero alarms, zero exclusions. The cold-start log's receiver steps
/// each channel's code by ~21 m in turn every ~28 s (`nav::smoothing`): the
/// monitor takes the first two for faults (their smoothing restarts, RAIM sees
/// 21 m on one satellite and does not alarm) and the rest for the receiver's.
#[test]
fn no_alarms_on_ublox_logs() {
    for (log, min_tested) in [
        ("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz", 500),
        ("rtklibexplorer_GNSS_IMU/gnss_1730.ubx.gz", 60),
    ] {
        let sols = common::replay_all(&common::data(log), &[], &ReplayOptions::default());
        let (n, tested) = alarms(&sols);
        eprintln!(
            "{log}: {n} alarms in {tested} tested epochs, {} with exclusions",
            exclusions(&sols)
        );
        assert!(tested >= min_tested, "{log}: {tested}");
        assert_eq!(n, 0, "{log}");
        assert_eq!(exclusions(&sols), 0, "{log}");
    }
}

/// The clock row's degree of freedom: with four satellites snapshot RAIM has
/// nothing to test, clock-aided RAIM has one degree of freedom.
#[test]
fn clock_aided_raim_tests_four_satellites() {
    let ubx = shipped("weak-geometry-4sat");
    let four = |sols: &[Solution]| -> Vec<Integrity> {
        sols.iter()
            .filter(|s| s.outcome.fix.as_ref().is_ok_and(|f| f.rows.len() == 4))
            .map(|s| s.outcome.integrity)
            .collect()
    };
    let snap = four(&run_ubx(&ubx, solver(1e-5), &filter("none", 300.0)));
    let aided = four(&run_ubx(&ubx, solver(1e-5), &filter("csac", 300.0)));
    eprintln!(
        "four-satellite epochs: snapshot {}, clock-aided {}",
        snap.len(),
        aided.len()
    );
    assert!(snap.len() > 500 && aided.len() > 500);
    assert!(snap.iter().all(|i| matches!(i, Integrity::Unavailable(_))));
    assert!(aided
        .iter()
        .all(|i| matches!(i, Integrity::Available(r) if r.dof == 1 && r.clock_aided)));
}

/// The clock row lets RAIM test four satellites. On `weak-geometry-4sat` (white
/// errors, CSAC, the filter told so), one-epoch steps every 10 s on the satellite
/// whose bias the 4-satellite + clock geometry sees best: with snapshot RAIM there
/// is nothing to test (dof 0); clock-aided RAIM detects them at the rate the
/// non-centrality predicts, lambda = b^2 [W (I - G S)]_ii, P_D = P(chi2_1(lambda) > T).
#[test]
fn clock_aided_detects_a_fault_with_four_satellites() {
    use coastnav_core::integrity::stats::{chi2_inv_upper, normal_q};
    let base = common::whiten(&std::fs::read_to_string(replay_dir().join("weak-geometry-4sat.toml")).unwrap());
    let sim = |text: &str| simulate(&toml::from_str(text).unwrap(), &replay_dir()).unwrap();
    let run = |text: &str, osc: &str| run_ubx(&sim(text).ubx, detector(1e-5), &filter(osc, 0.0));
    let clean = run(&base, "csac");
    // [W (I - G S)]_ii per PRN at every clock-aided four-satellite epoch of 300-900 s
    let mut seen: std::collections::BTreeMap<u8, Vec<(usize, f64)>> = Default::default();
    // the first epoch with the broadcast ionosphere (subframe 4 page 18): before it
    // the rows carry DO-229's no-model ionosphere (sigmas ~10 m)
    let iono_known = |k: usize| {
        clean[k]
            .outcome
            .fix
            .as_ref()
            .is_ok_and(|f| f.rows.iter().all(|r| r.sigma_acc_m < 5.0))
    };
    for (k, s) in clean.iter().enumerate().take(900).skip(300) {
        let (Ok(f), Some(c)) = (&s.outcome.fix, &s.outcome.clock) else {
            continue;
        };
        if f.rows.len() != 4 || s.outcome.mode != coastnav_core::engine::Mode::ClockAided {
            continue;
        }
        let design =
            |r: &coastnav_core::nav::measurement::Row| nalgebra::Vector4::new(-r.los.x, -r.los.y, -r.los.z, 1.0);
        let clock_var = c.state.predicted_sigma_m.powi(2);
        let mut n = nalgebra::Matrix4::zeros();
        n[(3, 3)] = 1.0 / clock_var;
        for r in &f.rows {
            n += design(r) * design(r).transpose() / r.sigma_acc_m.powi(2);
        }
        let cov = n.try_inverse().unwrap();
        for r in &f.rows {
            let w = 1.0 / r.sigma_acc_m.powi(2);
            let g = design(r);
            seen.entry(r.sat.prn())
                .or_default()
                .push((k, w * (1.0 - w * g.dot(&(cov * g)))));
        }
    }
    let (prn, cs) = seen
        .iter()
        .max_by(|a, b| mean_of(a.1).total_cmp(&mean_of(b.1)))
        .expect("no four-satellite epochs");
    let c_of = |k: usize| cs.iter().find(|(e, _)| *e == k).map(|(_, c)| *c);
    let threshold = chi2_inv_upper(1e-5, 1);
    let epochs: Vec<usize> = (310..900).step_by(10).filter(|k| c_of(*k).is_some()).collect();
    let c_mean = mean_of(cs);
    // 30 m (the fault), and the size the mean geometry detects half the time
    for size_m in [30.0, (threshold / c_mean).sqrt()] {
        let mut text = base.clone();
        for k in &epochs {
            text.push_str(&format!(
                "\n[[faults]]\nprn = {prn}\nkind = \"step\"\nstart_s = {k}.0\nend_s = {}.0\nsize_m = {size_m}\n",
                k + 1
            ));
        }
        let pd = |k: &usize| {
            let root = (size_m * size_m * c_of(*k).unwrap()).sqrt();
            normal_q(threshold.sqrt() - root) + normal_q(threshold.sqrt() + root)
        };
        let aided = run(&text, "csac");
        let rates = |set: &[usize]| {
            let predicted = set.iter().map(pd).sum::<f64>() / set.len() as f64;
            let observed = set.iter().filter(|k| aided[**k].outcome.fault_detected()).count() as f64 / set.len() as f64;
            (predicted, observed)
        };
        let (predicted, observed) = rates(&epochs);
        let with_iono: Vec<usize> = epochs.iter().copied().filter(|k| iono_known(*k)).collect();
        let (predicted_iono, observed_iono) = rates(&with_iono);
        let snap = run(&text, "none");
        let snapshot_tested = epochs
            .iter()
            .filter(|k| matches!(snap[**k].outcome.integrity, Integrity::Available(_)))
            .count();
        eprintln!(
            "four satellites, PRN {prn} {size_m:.1} m: mean lambda {:.1}, predicted P_D {predicted:.3}, observed {observed:.3} over {} epochs \
             ({} with the broadcast ionosphere: predicted {predicted_iono:.3}, observed {observed_iono:.3}); snapshot tested {snapshot_tested}",
            size_m * size_m * c_mean,
            epochs.len(),
            with_iono.len()
        );
        assert!(epochs.len() >= 40, "{} faulted four-satellite epochs", epochs.len());
        assert_eq!(snapshot_tested, 0, "snapshot RAIM cannot test four satellites");
        // binomial spread of the observed rate, plus the prior's own epoch-to-epoch correlation
        let tolerance = (3.0 * (predicted * (1.0 - predicted) / epochs.len() as f64).sqrt()).max(0.05);
        assert!(
            (observed - predicted).abs() <= tolerance,
            "{size_m} m: observed {observed}, predicted {predicted}"
        );
        if size_m == 30.0 {
            // the fault, with the nominal error model: essentially always seen
            assert!(with_iono.len() >= 30, "{} epochs with the ionosphere", with_iono.len());
            assert!(
                observed_iono >= 0.95,
                "30 m with the ionosphere: observed {observed_iono}"
            );
            assert!(
                predicted_iono >= 0.95,
                "30 m with the ionosphere: predicted {predicted_iono}"
            );
        }
    }
}

fn mean_of(v: &[(usize, f64)]) -> f64 {
    v.iter().map(|(_, c)| c).sum::<f64>() / v.len().max(1) as f64
}

/// The benefit table of the README: median HPL/VPL and availability (LPV-200),
/// snapshot (`integrity_snapshot`) vs clock-aided (`integrity`) on the same epochs,
/// per oscillator class on the shipped static sessions (simulator-budget sigmas).
#[test]
fn integrity_benefit_by_oscillator() {
    let mut lines = Vec::new();
    for (name, osc) in [
        ("static-tcxo", "tcxo-low"),
        ("static-csac", "csac"),
        ("static-rubidium", "rubidium"),
        ("weak-geometry-4sat", "csac"),
    ] {
        // availability for LPV-200: the table in the README
        let mut lpv = solver(1e-5);
        lpv.raim.profile = Profile::Lpv200;
        lpv.raim.snapshot_beside = true;
        let sols = run_ubx(&shipped(name), lpv, &filter(osc, 300.0));
        let pick = |aided: bool| {
            let (mut h, mut v, mut avail, mut n) = (Vec::new(), Vec::new(), 0, 0);
            for s in &sols {
                let i = if aided {
                    Some(s.outcome.integrity)
                } else {
                    s.outcome.integrity_snapshot.as_ref().map(|side| side.integrity)
                };
                n += 1;
                if let Some(Integrity::Available(r)) = i {
                    h.push(r.hpl_m);
                    v.push(r.vpl_m);
                    avail += usize::from(r.available());
                }
            }
            let median = |x: &[f64]| {
                if x.is_empty() {
                    f64::NAN
                } else {
                    common::quantile(x, 0.5)
                }
            };
            (median(&h), median(&v), 100.0 * avail as f64 / n as f64)
        };
        let (snap, aided) = (pick(false), pick(true));
        lines.push(format!(
            "| {name} | {osc} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1}% | {:.1}% |",
            snap.0, snap.1, aided.0, aided.1, snap.2, aided.2
        ));
        if osc != "tcxo-low" && name.starts_with("static") {
            assert!(
                aided.1 < snap.1,
                "{name}: clock-aided median VPL {} vs snapshot {}",
                aided.1,
                snap.1
            );
        }
        assert!(aided.2 >= snap.2, "{name}: availability {} vs {}", aided.2, snap.2);
    }
    eprintln!("| session | oscillator | snapshot median HPL / VPL (m) | clock-aided median HPL / VPL (m) | snapshot availability | clock-aided availability |");
    eprintln!("|---|---|---|---|---|---|");
    for l in &lines {
        eprintln!("{l}");
    }
}

/// The ramp's detection time, snapshot vs clock-aided, with clocks that can help:
/// the `fault-ramp` scenario re-simulated with a CSAC and a rubidium oscillator
/// (same seed, same geometry, same ramp). Measured: 16 s both with the CSAC; 16 s
/// snapshot and 18 s clock-aided with rubidium (one more degree of freedom raises
/// the threshold, and this ramp is seen through the geometry, not the clock):
/// clock aiding does not speed up this detection; both stay within 20 s (10 m).
#[test]
fn ramp_detection_time_by_oscillator() {
    let base = std::fs::read_to_string(replay_dir().join("fault-ramp.toml")).unwrap();
    for preset in ["csac", "rubidium"] {
        let text = base
            .replace("preset = \"tcxo-low\"", &format!("preset = \"{preset}\""))
            .replace("initial_drift_s_per_s = 1.5e-7", "initial_drift_s_per_s = 1.0e-10");
        let sim = simulate(&toml::from_str(&text).unwrap(), &replay_dir()).unwrap();
        let first = |osc: &str| {
            let sols = run_ubx(&sim.ubx, solver(1e-5), &filter(osc, 300.0));
            let k = sols
                .iter()
                .position(|s| s.outcome.fault_detected())
                .expect("never detected");
            assert_eq!(
                misleading(&sols, Vector3::from(sim.truth.static_ecef_m.unwrap())),
                0,
                "{osc}"
            );
            k as f64 - 600.0
        };
        let (snap, aided) = (first("none"), first(preset));
        eprintln!("fault-ramp with a {preset}: detected {snap} s after onset snapshot, {aided} s clock-aided");
        assert!(snap > 0.0 && aided > 0.0, "alarm before the ramp");
        assert!(
            snap <= 20.0 && aided <= 20.0,
            "{preset}: clock-aided {aided} s, snapshot {snap} s"
        );
    }
}
