//! The simulated receiver clock has the Allan deviation of its oscillator
//! model, and is deterministic.

use coastnav_core::nav::allan::overlapping_adev_point;
use coastnav_core::nav::oscillator::Oscillator;
use coastnav_sim::clock::ClockSim;

const TAU0: f64 = 1.0;
/// Samples per run and independent runs pooled per oscillator: the flicker
/// filter costs O(N^2), so many short runs buy more degrees of freedom per
/// second than one long one (each run still spans 20 times the longest tau).
const N: usize = 20_000;
const RUNS: u64 = 32;
const MS: [usize; 4] = [1, 10, 100, 1000];

/// Equivalent degrees of freedom of one overlapping Allan variance estimate
/// from `n` phase points at factor `m` (NIST SP 1065 Table 12, after
/// Howe, Allan & Barnes), the smallest over the three FM noise types.
fn edf(n: usize, m: usize) -> f64 {
    let (n, m) = (n as f64, m as f64);
    let white = (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0);
    let flicker = if m == 1.0 {
        2.0 * (n - 2.0).powi(2) / (2.3 * n - 4.9)
    } else {
        5.0 * n * n / (4.0 * m * (n + 3.0 * m))
    };
    let random_walk = (n - 2.0) / m * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m) / (n - 3.0).powi(2);
    white.min(flicker).min(random_walk)
}

struct Row {
    tau_s: f64,
    model: f64,
    measured: f64,
    terms: usize,
    edf: f64,
    tol: f64,
}

/// Overlapping Allan deviation pooled over `RUNS` independent runs, seeds
/// `first_seed ..` (mean of the variances weighted by their terms), against
/// the model.
fn measure(osc: &Oscillator, first_seed: u64) -> Vec<Row> {
    let mut sums = [0.0; MS.len()];
    let mut terms = [0usize; MS.len()];
    for seed in first_seed..first_seed + RUNS {
        let sim = ClockSim::new(osc, seed, TAU0, N, 0.0, 0.0);
        for (i, &m) in MS.iter().enumerate() {
            let p = overlapping_adev_point(sim.bias_s(), TAU0, m).unwrap();
            sums[i] += p.adev * p.adev * p.n_terms as f64;
            terms[i] += p.n_terms;
        }
    }
    MS.iter()
        .enumerate()
        .map(|(i, &m)| {
            let tau_s = m as f64 * TAU0;
            let edf = RUNS as f64 * edf(N, m);
            // 10% where that is 3 sigma of the estimate (sigma ~ 1/sqrt(2 edf)
            // in deviation), else 20%.
            let tol = if 3.0 / (2.0 * edf).sqrt() <= 0.10 { 0.10 } else { 0.20 };
            Row {
                tau_s,
                model: osc.allan_deviation(tau_s),
                measured: (sums[i] / terms[i] as f64).sqrt(),
                terms: terms[i],
                edf,
                tol,
            }
        })
        .collect()
}

#[test]
fn every_preset_has_its_model_allan_deviation() {
    let presets: Vec<Oscillator> = Oscillator::presets().map(|n| Oscillator::preset(n).unwrap()).collect();
    // Different seeds for each preset, so that their errors are independent.
    let jobs: Vec<(u64, &Oscillator)> = presets
        .iter()
        .enumerate()
        .map(|(i, o)| (1000 * (i as u64 + 1), o))
        .collect();
    // Two threads (the machines have two cores).
    let tables: Vec<Vec<Row>> = std::thread::scope(|s| {
        let (a, b) = jobs.split_at(jobs.len() / 2);
        let ha = s.spawn(|| a.iter().map(|&(seed, o)| measure(o, seed)).collect::<Vec<_>>());
        let hb = s.spawn(|| b.iter().map(|&(seed, o)| measure(o, seed)).collect::<Vec<_>>());
        let mut t = ha.join().unwrap();
        t.extend(hb.join().unwrap());
        t
    });
    println!("preset      tau_s   model ADEV  measured    ratio   terms     edf   tol");
    let mut failures = Vec::new();
    for (osc, rows) in presets.iter().zip(&tables) {
        for r in rows {
            let ratio = r.measured / r.model;
            println!(
                "{:<10} {:>6} {:>11.3e} {:>11.3e} {:>7.3} {:>8} {:>7.0} {:>4.0}%",
                osc.name,
                r.tau_s,
                r.model,
                r.measured,
                ratio,
                r.terms,
                r.edf,
                r.tol * 100.0
            );
            if (ratio - 1.0).abs() > r.tol {
                failures.push(format!("{} tau {}: ratio {ratio:.3}", osc.name, r.tau_s));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Each noise term alone. White and random-walk FM are exact at every tau;
/// flicker FM follows the Kasdin-Walter generator's own Allan variance, which
/// is 2 ln2 h_-1 times 1/ln2 at tau0, 1.0105 at 10 tau0 and ~1 beyond.
#[test]
fn each_noise_term_alone() {
    let base = Oscillator::preset("ocxo").unwrap();
    let only = |h0, h1, h2| Oscillator {
        name: "term".into(),
        h0,
        h_minus_1: h1,
        h_minus_2: h2,
        ..base.clone()
    };
    let cases = [
        ("white FM", only(2e-20, 0.0, 0.0), [1.0, 1.0, 1.0, 1.0]),
        (
            "flicker FM",
            only(0.0, 1e-22, 0.0),
            [1.0 / std::f64::consts::LN_2, 1.0105, 1.0002, 1.0],
        ),
        ("random-walk FM", only(0.0, 0.0, 1e-26), [1.0, 1.0, 1.0, 1.0]),
    ];
    for (what, osc, variance_factor) in cases {
        for (r, factor) in measure(&osc, 1).iter().zip(variance_factor) {
            let want = r.model * f64::sqrt(factor);
            let ratio = r.measured / want;
            println!("{what:<15} tau {:>6}: measured/expected {ratio:.4}", r.tau_s);
            assert!((ratio - 1.0).abs() < r.tol, "{what} tau {}: ratio {ratio}", r.tau_s);
        }
    }
}

#[test]
fn same_seed_same_series_different_seed_different() {
    let osc = Oscillator::preset("tcxo-low").unwrap();
    let a = ClockSim::new(&osc, 42, TAU0, 2000, 1e-4, 2e-7);
    let b = ClockSim::new(&osc, 42, TAU0, 2000, 1e-4, 2e-7);
    assert_eq!(a, b);
    let c = ClockSim::new(&osc, 43, TAU0, 2000, 1e-4, 2e-7);
    assert!(a.bias_s()[1..].iter().zip(&c.bias_s()[1..]).all(|(x, y)| x != y));
    assert!(a.drift_s_per_s()[1..]
        .iter()
        .zip(&c.drift_s_per_s()[1..])
        .all(|(x, y)| x != y));
    // A shorter run is the start of a longer one, bit for bit.
    let short = ClockSim::new(&osc, 42, TAU0, 700, 1e-4, 2e-7);
    assert_eq!(short.bias_s(), &a.bias_s()[..700]);
    assert_eq!(short.drift_s_per_s(), &a.drift_s_per_s()[..700]);
}

#[test]
fn initial_bias_and_drift_appear_exactly() {
    let osc = Oscillator::preset("csac").unwrap();
    let (b0, d0, tau0) = (3.5e-4, -1.25e-9, 0.5);
    let zero = ClockSim::new(&osc, 9, tau0, 1000, 0.0, 0.0);
    let sim = ClockSim::new(&osc, 9, tau0, 1000, b0, d0);
    assert_eq!(sim.len(), 1000);
    assert_eq!(sim.tau0_s(), tau0);
    assert_eq!(sim.bias_s()[0], b0);
    assert_eq!(sim.drift_s_per_s()[0], d0);
    for k in 0..sim.len() {
        let bias = sim.bias_s()[k] - zero.bias_s()[k];
        let want = b0 + d0 * k as f64 * tau0;
        assert!((bias - want).abs() < 1e-18, "k {k}: {bias} vs {want}");
        assert!((sim.drift_s_per_s()[k] - zero.drift_s_per_s()[k] - d0).abs() < 1e-24);
    }
}

#[test]
fn steps_appear_exactly_at_their_index() {
    let osc = Oscillator::preset("tcxo-high").unwrap();
    let plain = ClockSim::new(&osc, 5, TAU0, 600, 2e-4, 1e-7);
    let mut jumped = plain.clone();
    jumped.add_phase_step_s(200, -1e-3);
    for k in 0..600 {
        let d = jumped.bias_s()[k] - plain.bias_s()[k];
        if k < 200 {
            assert_eq!(d, 0.0, "k {k}");
        } else {
            assert!((d + 1e-3).abs() < 1e-18, "k {k}: {d}");
        }
    }
    assert_eq!(jumped.drift_s_per_s(), plain.drift_s_per_s());

    let mut fault = plain.clone();
    fault.add_frequency_step(300, 5e-8);
    for k in 0..600 {
        let db = fault.bias_s()[k] - plain.bias_s()[k];
        let dd = fault.drift_s_per_s()[k] - plain.drift_s_per_s()[k];
        if k < 300 {
            assert_eq!((db, dd), (0.0, 0.0), "k {k}");
        } else {
            assert!((db - 5e-8 * (k - 300) as f64).abs() < 1e-18, "k {k}: {db}");
            assert!((dd - 5e-8).abs() < 1e-20, "k {k}: {dd}");
        }
    }
    // Steps draw no random numbers: the noise is that of the plain run.
    let mut both = plain.clone();
    both.add_phase_step_s(200, -1e-3).add_frequency_step(300, 5e-8);
    both.add_phase_step_s(200, 1e-3).add_frequency_step(300, -5e-8);
    for (x, y) in both.bias_s().iter().zip(plain.bias_s()) {
        assert!((x - y).abs() < 1e-17);
    }
}
