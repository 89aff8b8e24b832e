//! `coastnav calibrate`: the oscillator's h values fitted from a recording.
//!
//! On the shipped simulated sessions the truth is known twice over: the
//! preset they were simulated with, and the true clock per epoch (so the
//! snapshot solution's clock error, the "measurement noise" that hides the
//! oscillator, can be measured exactly rather than guessed). On real data
//! (ZIMM, a u-blox cold start) there is no truth: the command must run and
//! give a usable preset.

mod common;

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

use coastnav::calibrate::{solver_config, CalibrateOptions, Calibration, ClockSample, Coefficient};
use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::nav::allan::adev_at_taus;
use coastnav_core::nav::oscillator::Oscillator;
use coastnav_core::replay::{Replay, ReplayOptions};
use serde_json::Value;

use common::data;

const ZIMM_OBS: &str = "goGPS_MATLAB/zimm0010.21o.gz";
const CBW_NAV: &str = "nav-solutions_data/cbw10010.21n";
const COLDSTART: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";
const TAUS: [f64; 3] = [10.0, 100.0, 300.0];

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("replay").join(name)
}

/// Replays `file` as `coastnav calibrate` does: (time of week, clock bias s)
/// of every fixed epoch.
fn clock_of(file: &Path, navs: &[PathBuf]) -> Vec<(f64, f64)> {
    let opts = ReplayOptions {
        solver: solver_config(),
        filter: coastnav_core::nav::filter::FilterConfig {
            oscillator: "none".into(),
            ..Default::default()
        },
    };
    let mut replay = Replay::open(file, navs, &opts).unwrap();
    let mut out = Vec::new();
    replay
        .run(|sol| {
            if let Ok(fix) = &sol.outcome.fix {
                let t = sol.outcome.time;
                out.push((t.week as f64 * 604_800.0 + t.tow_s, fix.clock_bias_m / C_MPS));
            }
            Ok(())
        })
        .unwrap();
    out
}

fn samples(clock: &[(f64, f64)]) -> Vec<ClockSample> {
    let t0 = clock.first().map_or(0.0, |c| c.0);
    clock
        .iter()
        .map(|&(t, b)| ClockSample {
            time_s: t - t0,
            bias_s: b,
        })
        .collect()
}

/// The true clock bias per whole second of the week, from the truth file.
fn true_clock(name: &str) -> (HashMap<i64, f64>, Value) {
    let mut text = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(shipped(&format!("{name}.truth.json.gz"))).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    let week = v["start_week"].as_f64().unwrap();
    let map = v["epochs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let t = week * 604_800.0 + e["tow_s"].as_f64().unwrap();
            (t.round() as i64, e["clock_bias_s"].as_f64().unwrap())
        })
        .collect();
    (map, v)
}

fn print_calibration(label: &str, cal: &Calibration) {
    let f = &cal.fit;
    eprintln!("== {label}");
    eprintln!(
        "tau0 {} s, {} segments, longest {:.0} s, {} resets, mean frequency {:.3e}",
        cal.series.tau0_s,
        cal.series.segments.len(),
        cal.series.longest_s(),
        cal.series.resets.len(),
        cal.series.mean_frequency()
    );
    eprintln!(
        "{:>8} {:>10} {:>9} {:>10} {:>10}",
        "tau", "adev", "sigma", "model", "oscillator"
    );
    for p in &cal.adev {
        eprintln!(
            "{:>8} {:>10.3e} {:>9.2e} {:>10.3e} {:>10.3e}",
            p.tau_s,
            p.adev,
            p.sigma,
            f.allan_deviation(p.tau_s),
            f.oscillator_deviation(p.tau_s)
        );
    }
    let c = |c: &Coefficient| {
        format!(
            "{:.3e} +- {:.2e}{}",
            c.value,
            c.std_err,
            if c.resolved() { "" } else { " (bound)" }
        )
    };
    let noise = f.measurement_noise_m();
    eprintln!(
        "measurement noise {:.3} +- {:.3} m; h0 {}; h_-1 {}; h_-2 {}; chi2 {:.2} dof {}",
        noise.value,
        noise.std_err,
        c(&f.h0),
        c(&f.h_minus_1),
        c(&f.h_minus_2),
        f.chi2,
        f.dof
    );
}

/// Calibrates a shipped session against its preset at 10, 100 and 300 s.
///
/// The snapshot clock's error (solution minus truth) is measured from the
/// truth file: its Allan deviation at each tau is the "measurement noise"
/// there. It has two parts: white phase noise (~0.28 m, sigma_y = sqrt(3)
/// sigma_x / tau: 1.7e-9 at 1 s, 1.7e-10 at 10 s) and the common-mode part of
/// the simulated satellite, ionosphere and troposphere errors, first-order
/// Gauss-Markov processes of 300-600 s: over taus shorter than that a
/// Gauss-Markov phase is a random walk, i.e. it looks exactly like white FM
/// (about h0 = 4e-19, sigma_y ~ 1.5e-10 at 10 s, 4.6e-11 at 100 s, 2.7e-11 at
/// 300 s). Where the preset is above that floor the fit must be within a
/// factor 2 of the preset; where the floor hides the oscillator the fit can
/// only see oscillator plus floor, and must lie between half the preset and
/// twice their root-sum-square (it is an upper bound there, never an
/// under-estimate).
///
/// What that means per session (printed below): the TCXO (random-walk FM,
/// 1.2e-9 at 10 s rising to 6e-9 at 300 s) is above the floor everywhere; the
/// CSAC (9.5e-11, 3.2e-11, 2.1e-11) is below it at all three taus, by a
/// factor 1.3-2; the rubidium (4.5e-12, 1.4e-12, 8e-13) is 30 times below
/// it: a one-hour snapshot session cannot see a rubidium, and its fitted h0
/// is the environment's.
fn check_against_preset(name: &str, preset: &str) -> Calibration {
    let clock = clock_of(&shipped(&format!("{name}.ubx.gz")), &[]);
    let cal = Calibration::from_samples(&samples(&clock), &CalibrateOptions::default()).unwrap();
    print_calibration(name, &cal);
    let osc = Oscillator::preset(preset).unwrap();

    let (truth, _) = true_clock(name);
    let err: Vec<f64> = clock.iter().map(|(t, b)| b - truth[&(t.round() as i64)]).collect();
    assert_eq!(err.len(), truth.len(), "{name}: every epoch fixed");
    let floor = adev_at_taus(&err, cal.series.tau0_s, &TAUS);
    let mut checked = 0;
    for (tau, fl) in TAUS.iter().zip(&floor) {
        assert_eq!(fl.tau_s, *tau);
        let (want, got) = (osc.allan_deviation(*tau), cal.fit.oscillator_deviation(*tau));
        let visible = want > fl.adev;
        eprintln!(
            "{name} tau {tau:>4}: preset {want:.3e}, fitted oscillator {got:.3e}, measurement floor {:.3e}: {}",
            fl.adev,
            if visible {
                "oscillator visible"
            } else {
                "hidden by the measurement noise"
            }
        );
        if visible {
            assert!(
                got / want < 2.0 && want / got < 2.0,
                "{name} at {tau} s: {got:e} vs {want:e}"
            );
            checked += 1;
        } else {
            let rss = want.hypot(fl.adev);
            assert!(
                got > want / 2.0 && got < 2.0 * rss,
                "{name} at {tau} s: {got:e} vs {want:e} (floor {:e})",
                fl.adev
            );
        }
    }
    // The clock error's own white phase noise is what the fit's `a` took.
    let noise = cal.fit.measurement_noise_m();
    let err_cal = Calibration::from_samples(
        &samples(&clock.iter().zip(&err).map(|(c, e)| (c.0, *e)).collect::<Vec<_>>()),
        &CalibrateOptions::default(),
    )
    .unwrap();
    print_calibration(
        &format!("{name}: the solution's clock error (solution - truth)"),
        &err_cal,
    );
    let err_noise = err_cal.fit.measurement_noise_m();
    assert!(
        (noise.value / err_noise.value - 1.0).abs() < 0.2,
        "{name}: measurement noise {noise:?} vs the error's own {err_noise:?}"
    );
    eprintln!("{name}: {checked} of 3 taus checked against the preset within a factor 2");
    cal
}

#[test]
fn tcxo_session_recovers_the_tcxo_preset() {
    let cal = check_against_preset("static-tcxo", "tcxo-low");
    // Random-walk FM dominates from 8 s on: its coefficient is resolved and
    // within a factor 2 of the preset's 2e-20.
    let h = cal.fit.h_minus_2;
    assert!(h.resolved() && h.value > 1e-20 && h.value < 4e-20, "{h:?}");
    assert!(cal.series.resets.is_empty());
    // tcxo-low's initial drift in the scenario is 1.5e-7 and it wanders.
    assert!(cal.frequency_accuracy > 1e-7 && cal.frequency_accuracy < 3e-7);
}

#[test]
fn csac_session_is_an_upper_bound_where_the_environment_hides_it() {
    let cal = check_against_preset("static-csac", "csac");
    // The CSAC's random-walk FM (1.5e-26) is far below what one hour can see:
    // the fit leaves it at an upper bound.
    assert!(!cal.fit.h_minus_2.resolved());
    assert!(cal.fit.h_minus_2.upper_bound() >= 1.5e-26);
}

#[test]
fn rubidium_session_is_hidden_by_the_measurement_noise() {
    let cal = check_against_preset("static-rubidium", "rubidium");
    // The fitted h0 is the environment's (~4e-19), three orders above the
    // rubidium's 2e-22: never below it.
    assert!(cal.fit.h0.value > 2e-22);
}

#[test]
fn clock_jumps_are_found_and_removed() {
    let clock = clock_of(&shipped("clock-jump.ubx.gz"), &[]);
    let cal = Calibration::from_samples(&samples(&clock), &CalibrateOptions::default()).unwrap();
    print_calibration("clock-jump", &cal);
    let (_, truth) = true_clock("clock-jump");
    let want: Vec<(f64, i64)> = truth["clock_jumps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| (j["at_s"].as_f64().unwrap(), j["ms"].as_i64().unwrap()))
        .collect();
    assert_eq!(want, [(200.0, -1), (1200.0, -1)]);
    let got: Vec<(f64, i64)> = cal.series.resets.iter().map(|r| (r.time_s, r.ms)).collect();
    assert_eq!(got, want);
    assert_eq!(cal.series.segments.len(), 1);
    // With the jumps removed the TCXO is what it was simulated with (30 min:
    // taus up to 128 s).
    let osc = Oscillator::preset("tcxo-low").unwrap();
    for tau in [10.0, 100.0] {
        let (want, got) = (osc.allan_deviation(tau), cal.fit.oscillator_deviation(tau));
        eprintln!("clock-jump tau {tau}: preset {want:.3e}, fitted {got:.3e}");
        assert!(got / want < 2.0 && want / got < 2.0, "at {tau} s: {got:e} vs {want:e}");
    }
    // Not removing them would wreck the Allan deviation: a 1 ms step in 1800 s.
    let unfixed = CalibrateOptions {
        reset_tolerance_s: 0.0,
        ..CalibrateOptions::default()
    };
    let raw = Calibration::from_samples(&samples(&clock), &unfixed).unwrap();
    assert!(raw.series.resets.is_empty());
    assert!(raw.adev[0].adev > 100.0 * cal.adev[0].adev);
}

fn check_real(label: &str, file: &Path, navs: &[PathBuf], tau0: f64) -> Calibration {
    let clock = clock_of(file, navs);
    let cal = Calibration::from_samples(&samples(&clock), &CalibrateOptions::default()).unwrap();
    print_calibration(label, &cal);
    assert_eq!(cal.series.tau0_s, tau0);
    let f = &cal.fit;
    for c in [f.a, f.h0, f.h_minus_1, f.h_minus_2] {
        assert!(c.value.is_finite() && c.value >= 0.0, "{label}: {c:?}");
        assert!(c.std_err.is_finite() && c.std_err >= 0.0, "{label}: {c:?}");
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.toml");
    std::fs::write(&path, cal.preset_toml("mine", &file.display().to_string())).unwrap();
    let osc = Oscillator::load(&path).unwrap();
    assert_eq!(osc.name, "mine");
    assert_eq!(osc.source, "coastnav calibrate");
    assert!(osc.description.contains(&file.display().to_string()));
    assert_eq!(
        [osc.h0, osc.h_minus_1, osc.h_minus_2],
        [
            f.h0.conservative(),
            f.h_minus_1.conservative(),
            f.h_minus_2.conservative()
        ]
    );
    assert!(osc.frequency_accuracy >= 1e-11);
    cal
}

#[test]
fn zimm_rinex_at_30_s_calibrates() {
    // 30-s RINEX; its first epochs have no fix (no ephemeris yet), the rest is
    // one segment of about 20 h: taus 30 s .. 3840 s.
    let cal = check_real("ZIMM", &data(ZIMM_OBS), &[data(CBW_NAV)], 30.0);
    assert!(cal.adev.len() >= 7 && cal.adev.last().unwrap().tau_s <= 0.1 * cal.series.longest_s());
    // ZIMM's receiver runs from the station's atomic standard: frequency
    // offset ~1e-14, well below the floor.
    assert!(cal.series.mean_frequency().abs() < 1e-12);
    assert_eq!(cal.frequency_accuracy, 1e-11);
}

#[test]
fn ublox_cold_start_calibrates() {
    let cal = check_real("u-blox cold start", &data(COLDSTART), &[], 1.0);
    assert!(cal.adev.len() >= 5);
    // a TCXO: frequency offset ~1e-7
    assert!(cal.frequency_accuracy > 1e-8 && cal.frequency_accuracy < 1e-5);
}

/// The h value of a report line `h0   3.537e-21 +- 1.41e-21` or `h0   < 8.999e-19  (...)`.
fn reported(stdout: &str, key: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(key))
        .unwrap_or_else(|| panic!("no {key} line in\n{stdout}"));
    let mut words = line.split_whitespace().skip(1);
    let mut w = words.next().unwrap();
    if w == "<" {
        w = words.next().unwrap();
    }
    w.parse().unwrap_or_else(|_| panic!("{line}"))
}

#[test]
fn the_command_writes_a_table_a_preset_and_a_plot() {
    let dir = tempfile::tempdir().unwrap();
    for (label, file, navs) in [
        ("zimm", data(ZIMM_OBS), vec![data(CBW_NAV)]),
        ("coldstart", data(COLDSTART), vec![]),
    ] {
        let preset = dir.path().join(format!("{label}.toml"));
        let svg = dir.path().join(format!("{label}.svg"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_coastnav"));
        cmd.arg("calibrate").arg(&file);
        for n in &navs {
            cmd.arg("--nav").arg(n);
        }
        cmd.arg("--out-preset").arg(&preset).arg("--plot").arg(&svg);
        if label == "zimm" {
            cmd.args(["--name", "zimm-maser"]);
        } else {
            cmd.args(["--compare", "tcxo-low"]);
        }
        let out = cmd.env_remove("RUST_LOG").output().unwrap();
        let stdout = String::from_utf8(out.stdout).unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        eprintln!("== coastnav calibrate {}\n{stdout}{stderr}", file.display());
        assert!(out.status.success(), "{stderr}");
        assert!(stdout.contains("tau_s") && stdout.contains("measurement noise, m"));
        for key in ["h0", "h_minus_1", "h_minus_2"] {
            let h = reported(&stdout, key);
            assert!(h.is_finite() && h >= 0.0, "{key} {h}");
        }
        let osc = Oscillator::load(&preset).unwrap();
        assert_eq!(osc.name, if label == "zimm" { "zimm-maser" } else { "coldstart" });
        assert!(osc.description.contains(&file.display().to_string()));
        let plot = std::fs::read_to_string(&svg).unwrap();
        assert!(
            plot.starts_with("<svg") || plot.starts_with("<?xml"),
            "{}",
            &plot[..80.min(plot.len())]
        );
        assert!(plot.trim_end().ends_with("</svg>"));
        // the fitted terms by name, and the compared preset's line only where asked
        for term in [
            "white PM (measurement), a: ",
            "white FM, h0: ",
            "flicker FM, h-1: ",
            "random-walk FM, h-2: ",
        ] {
            assert!(plot.contains(term), "{term}");
        }
        assert_eq!(plot.contains("preset tcxo-low (h0 2.0e-19"), label == "coldstart");
    }
    // an unknown preset to compare with: one clear line naming it, before any replay
    let out = Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .arg("calibrate")
        .arg(data(COLDSTART))
        .args(["--compare", "tcxo-nonesuch"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("tcxo-nonesuch") && stderr.lines().count() == 1,
        "{stderr}"
    );
    // A navigation file as the session: one clear line, exit 1.
    let out = Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .arg("calibrate")
        .arg(data(CBW_NAV))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.starts_with("coastnav: error: ") && stderr.lines().count() == 1,
        "{stderr}"
    );
}
