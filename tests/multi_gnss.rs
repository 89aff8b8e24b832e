//! GPS and Galileo in one solution, from a u-blox stream: the Galileo ephemerides
//! its I/NAV pages carry reach the engine, the satellites are used beside GPS with
//! one inter-system bias, and the outputs name them (JSON, gpsd, NMEA).

mod common;

use coastnav_core::gnss::geodesy::Lla;
use coastnav_core::gnss::sat_id::{Gnss, GnssSet};
use coastnav_core::replay::{Replay, ReplayOptions};
use coastnav_core::session::Solution;

use common::data;

const COLDSTART_UBX: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";

const X20P_UBX: &str = "rtklibexplorer_GNSS_IMU/gnss_1730.ubx.gz";

fn solutions(systems: GnssSet) -> Vec<Solution> {
    solutions_of(COLDSTART_UBX, systems)
}

fn solutions_of(log: &str, systems: GnssSet) -> Vec<Solution> {
    let mut opts = ReplayOptions::default();
    opts.solver.constellations = systems;
    let mut r = Replay::open(&data(log), &[], &opts).unwrap();
    let mut out = Vec::new();
    r.run(|s| {
        out.push(s.clone());
        Ok(())
    })
    .unwrap();
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The cold-start log: the receiver tracks 9 GPS and 11-12 Galileo satellites.
/// With Galileo the fix uses about 19 (9 alone), its inter-system bias holds still
/// from epoch to epoch, and its height comes 3 m nearer the receiver's own
/// multi-GNSS solution (ours minus NAV-PVT, median: +8.3 m with GPS alone, +5.0 m
/// with both; the receiver's geoid and models are not ours, so not to zero).
#[test]
fn coldstart_uses_galileo_beside_gps() {
    let both = solutions(ReplayOptions::default().solver.constellations);
    let gps = solutions(GnssSet::of(&[Gnss::Gps]));
    assert_eq!(both.len(), gps.len());
    let used = |s: &Solution, g: Gnss| {
        s.outcome
            .fix
            .as_ref()
            .map_or(0, |f| f.rows.iter().filter(|r| r.sat.gnss() == g).count())
    };
    let late = &both[both.len() - 100..];
    let galileo_used = median(late.iter().map(|s| used(s, Gnss::Galileo) as f64).collect());
    let gps_used = median(late.iter().map(|s| used(s, Gnss::Gps) as f64).collect());
    assert!(
        galileo_used >= 9.0 && gps_used >= 8.0,
        "{gps_used} GPS + {galileo_used} Galileo"
    );
    assert!(gps.iter().all(|s| used(s, Gnss::Galileo) == 0));
    // disabled, Galileo is still reported, with the reason
    let last = &gps.last().unwrap().outcome;
    let off = last.sats.iter().filter(|s| s.sat.gnss() == Gnss::Galileo);
    assert!(off.clone().count() >= 9);
    assert!(off
        .clone()
        .all(|s| s.unused.is_some_and(|u| u.as_str() == "constellation not enabled")));

    // the bias moves by decimetres between epochs, not metres
    let isb: Vec<f64> = late
        .iter()
        .filter_map(|s| s.outcome.fix.as_ref().ok())
        .map(|f| f.isb_of_m(Gnss::Galileo))
        .collect();
    let steps = median(isb.windows(2).map(|w| (w[1] - w[0]).abs()).collect());
    assert!(steps < 0.3, "median epoch-to-epoch ISB change {steps} m");

    let dh = |sols: &[Solution]| {
        median(
            sols.iter()
                .filter_map(|s| Some((s.outcome.fix.as_ref().ok()?, s.receiver_fix?)))
                .map(|(f, r)| Lla::from_ecef(&f.ecef_m).height_m - r.height_m)
                .collect(),
        )
    };
    let (dh_both, dh_gps) = (dh(&both), dh(&gps));
    eprintln!(
        "cold start: {gps_used} GPS + {galileo_used} Galileo used; height minus NAV-PVT median \
         {dh_both:.2} m (GPS alone {dh_gps:.2} m); ISB median step {steps:.3} m"
    );
    assert!(dh_both.abs() + 2.0 < dh_gps.abs(), "{dh_both} vs {dh_gps}");
}

/// The X20P walk: the receiver tracks BeiDou on B3I and B1C, not B1I, so BeiDou is
/// solved with B3I (its D1 sets from the SFRBX on B3I, no group delay: the clock is
/// B3I's), named `"B3I"` in `sats[].signal`. About 7 BeiDou satellites join the
/// ~8 GPS + Galileo ones, their post-fit residuals as small as the others' (the
/// 2-min log has no GPS page 18: every satellite's ionosphere is BeiDou's D1 model,
/// from the first frame on).
#[test]
fn x20p_walk_solves_with_beidou_b3i() {
    let gec = solutions_of(X20P_UBX, GnssSet::of(&[Gnss::Gps, Gnss::Galileo, Gnss::Beidou]));
    let ge = solutions_of(X20P_UBX, GnssSet::of(&[Gnss::Gps, Gnss::Galileo]));
    let fixes = |v: &[Solution]| v.iter().filter(|s| s.outcome.fix.is_ok()).count();
    let beidou_used: Vec<f64> = gec
        .iter()
        .filter_map(|s| s.outcome.fix.as_ref().ok())
        .map(|f| f.rows.iter().filter(|r| r.sat.gnss() == Gnss::Beidou).count() as f64)
        .collect();
    let resid = |g: Gnss| -> Vec<f64> {
        gec.iter()
            .filter_map(|s| s.outcome.fix.as_ref().ok())
            .flat_map(|f| {
                f.rows
                    .iter()
                    .zip(&f.residuals_m)
                    .filter(move |(r, _)| r.sat.gnss() == g)
            })
            .map(|(_, v)| v.abs())
            .collect()
    };
    let (bds, gal) = (median(resid(Gnss::Beidou)), median(resid(Gnss::Galileo)));
    let signals: Vec<&str> = gec
        .iter()
        .flat_map(|s| s.outcome.sats.iter())
        .filter(|s| s.sat.gnss() == Gnss::Beidou)
        .filter_map(|s| s.signal)
        .collect();
    println!(
        "X20P: {} fixes with BeiDou ({} without), median {} BeiDou used, median |residual| BeiDou {bds:.2} m, Galileo {gal:.2} m",
        fixes(&gec),
        fixes(&ge),
        median(beidou_used.clone())
    );
    assert!(fixes(&gec) >= fixes(&ge) && fixes(&gec) > 400, "{} fixes", fixes(&gec));
    assert!(median(beidou_used) >= 5.0);
    assert!(!signals.is_empty() && signals.iter().all(|s| *s == "B3I"));
    // measured: BeiDou 0.49 m, Galileo 0.20 m (0.86 / 0.38 m before BeiDou's ionosphere)
    assert!(bds < 2.0, "BeiDou median |residual| {bds} m");
}

/// A constellation fault is monitored only while another system is solved beside
/// it: its prior may then exceed the integrity budget (the ADD's 1e-4 for
/// Galileo, or a GPS prior above 1e-7 as in the ADD's reference cases), and must
/// not when the system is solved alone.
#[test]
fn a_constellation_prior_above_the_budget_needs_another_system() {
    use coastnav::config::Config;
    assert!(Config::parse("[solver.araim]\np_const = 1e-6\n").is_ok());
    let alone = |systems: &str, araim: &str| {
        Config::parse(&format!(
            "[solver]\nconstellations = {systems}\n[solver.araim]\n{araim}"
        ))
        .map(|_| ())
        .map_err(|e| e.to_string())
    };
    let e = alone(r#"["gps"]"#, "p_const = 1e-6\n").unwrap_err();
    assert!(e.contains("solver.araim.p_const") && e.contains("only one"), "{e}");
    assert!(alone(r#"["gps"]"#, "").is_ok());
    // Galileo alone with the ADD's prior: refused, with the key to change
    let e = alone(r#"["galileo"]"#, "").unwrap_err();
    assert!(e.contains("solver.araim.p_const_galileo"), "{e}");
    assert!(alone(r#"["galileo"]"#, "p_const_galileo = 1e-8\n").is_ok());
    assert!(alone(r#"["gps", "galileo"]"#, "p_const = 1e-6\n").is_ok());
}

/// The residuals of the QZSS rows used, of one signal (or pair) when named.
fn qzss_residuals(sols: &[Solution], signal: Option<&str>) -> Vec<f64> {
    sols.iter()
        .flat_map(|s| s.outcome.sats.iter())
        .filter(|r| r.sat.gnss() == Gnss::Qzss && r.unused.is_none() && (signal.is_none() || r.signal == signal))
        .filter_map(|r| r.residual_m)
        .collect()
}

/// QZSS on GPS's clock: ESBC (55 deg N) sees J01-J03 low in the east for part of
/// the day. Their L1 C/A sat 0.9 m from GPS's (the mean residual with GPS's clock
/// alone); learnt as a signal group, the mean is near zero and the day's fix as
/// good as without them (measured H95/V95 1.132/1.514 m, without 1.132/1.515).
#[test]
fn esbc_solves_qzss_on_the_gps_clock() {
    let (_, obs, nav, arp) = common::real_stations()[1];
    let day = |systems: GnssSet| {
        let mut opts = ReplayOptions::default();
        opts.solver.constellations = systems;
        common::replay_all(&data(obs), &[data(nav)], &opts)
    };
    let with = day(GnssSet::of(&[Gnss::Gps, Gnss::Galileo, Gnss::Beidou, Gnss::Qzss]));
    let without = day(GnssSet::of(&[Gnss::Gps, Gnss::Galileo, Gnss::Beidou]));
    let residuals = qzss_residuals(&with, None);
    let mean = residuals.iter().sum::<f64>() / residuals.len() as f64;
    assert!(
        residuals.len() > 1000 && mean.abs() < 0.3,
        "{} QZSS rows, mean {mean}",
        residuals.len()
    );
    let h95_v95 = |sols: &[Solution]| {
        let fixes: Vec<_> = sols
            .iter()
            .filter_map(|s| s.outcome.fix.as_ref().ok())
            .map(|f| f.ecef_m)
            .collect();
        let (h, v) = common::hv_errors(&fixes, arp);
        (common::quantile(&h, 0.95), common::quantile(&v, 0.95))
    };
    let ((h, v), (h0, v0)) = (h95_v95(&with), h95_v95(&without));
    eprintln!("ESBC with QZSS H95 {h:.3} V95 {v:.3}, without {h0:.3} {v0:.3}");
    assert!(h <= 1.01 * h0 && v <= 1.01 * v0, "with QZSS {h} {v}, without {h0} {v0}");
    // on two frequencies QZSS pairs L1 C/A with L2C (its `C2L`), with GPS's TGD
    // and its own learnt group (measured: 1096 rows, mean -0.10 m)
    let mut opts = ReplayOptions::default();
    opts.solver.frequencies = coastnav_core::nav::iono_free::Frequencies::Dual;
    let dual = common::replay_all(&data(obs), &[data(nav)], &opts);
    let pairs = qzss_residuals(&dual, Some("L1CA+L2C"));
    let mean = pairs.iter().sum::<f64>() / pairs.len() as f64;
    assert!(
        pairs.len() > 1000 && mean.abs() < 0.3,
        "{} QZSS pairs, mean {mean}",
        pairs.len()
    );
}
