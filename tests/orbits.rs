//! Broadcast orbits and clocks against a precise SP3 product of the same day: the
//! independent check of satellite position and clock computation the measurement-model
//! notes ask for. GRG0MGXFIN (CNES/CLS MGEX final, IGb14, 15 min) vs the ESBC00DNK mixed
//! broadcast nav file of 2020-06-25, read with the crate's RINEX reader.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::rinex::nav::read_nav;
use common::sp3::{read_sp3, relativistic_s};

const SP3: &str = "nav-solutions_data/GRG0MGXFIN_20201770000_01D_15M_ORB.SP3";
const NAV: &str = "nav-solutions_data/ESBC00DNK_R_20201770000_01D_MN.rnx.gz";

#[test]
fn broadcast_orbits_and_clocks_match_precise_sp3() {
    let text = std::fs::read_to_string(common::data(SP3)).expect("read SP3");
    let sp3 = read_sp3(&text, 'G');
    let nav = read_nav(&common::data(NAV)).expect("read nav");
    let mut store = NavStore::new();
    for e in &nav.ephemerides {
        assert!(store.insert(*e));
    }

    let mut pos_err_m = Vec::new();
    let mut radial_m = Vec::new();
    let mut clock_resid_m = Vec::new();
    let mut clock_resid_no_rel_m = Vec::new();
    let mut compared: BTreeMap<u8, usize> = BTreeMap::new();
    let mut worst: (f64, u8, f64) = (0.0, 0, 0.0);
    for (i, epoch) in sp3.iter().enumerate() {
        // Broadcast minus precise clock (s), TGD added back: SP3 clocks are for the
        // ionosphere-free P1/P2 combination, clock_s is the L1 C/A user clock. IGS clocks
        // leave out the periodic relativistic term, which clock_s includes: add it to the
        // SP3 clock from the precise orbit, dt_rel = -2 r.v / c^2 (r.v is the same in ECEF
        // and inertial axes), v by central differences over +-15 min (0.3 % error in v,
        // centimetres here).
        let mut clock_diff_s = Vec::new();
        let mut clock_diff_no_rel_s = Vec::new();
        for sat in &epoch.sats {
            let Ok(eph) = store.select(sat.prn, &epoch.t) else {
                continue;
            };
            let diff = eph.position_ecef_m(&epoch.t) - sat.pos_m;
            let d = diff.norm();
            radial_m.push(diff.dot(&sat.pos_m.normalize()));
            if d > worst.0 {
                worst = (d, sat.prn, epoch.t.tow_s);
            }
            pos_err_m.push(d);
            *compared.entry(sat.prn).or_default() += 1;
            if let (Some(clk), Some(rel_s)) = (sat.clock_s, relativistic_s(&sp3, i, sat.prn)) {
                let broadcast_s = eph.clock_s(&epoch.t) + eph.tgd_s;
                clock_diff_s.push(broadcast_s - (clk + rel_s));
                clock_diff_no_rel_s.push(broadcast_s - clk);
            }
        }
        // The common offset of the epoch (IGS time scale vs GPS time, and the mean of the
        // broadcast clock errors) goes with the receiver clock in a solution.
        for (diffs, out) in [
            (&clock_diff_s, &mut clock_resid_m),
            (&clock_diff_no_rel_s, &mut clock_resid_no_rel_m),
        ] {
            if diffs.len() >= 4 {
                let median = common::quantile(diffs, 0.5);
                out.extend(diffs.iter().map(|d| ((d - median) * C_MPS).abs()));
            }
        }
    }

    let median = common::quantile(&pos_err_m, 0.5);
    let p99 = common::quantile(&pos_err_m, 0.99);
    println!(
        "orbit: {} comparisons, 3D error median {median:.3} m, p95 {:.3} m, p99 {p99:.3} m, max {:.3} m (G{:02} tow {})",
        pos_err_m.len(),
        common::quantile(&pos_err_m, 0.95),
        worst.0,
        worst.1,
        worst.2
    );
    println!(
        "orbit: radial (broadcast - precise) median {:.3} m, p5 {:.3} m, p95 {:.3} m",
        common::quantile(&radial_m, 0.5),
        common::quantile(&radial_m, 0.05),
        common::quantile(&radial_m, 0.95)
    );
    let abs_resid = &clock_resid_m[..];
    let clk_p50 = common::quantile(abs_resid, 0.5);
    let clk_p95 = common::quantile(abs_resid, 0.95);
    println!(
        "clock: {} comparisons, |broadcast - precise - epoch median| median {clk_p50:.3} m, p95 {clk_p95:.3} m, max {:.3} m",
        abs_resid.len(),
        common::quantile(abs_resid, 1.0)
    );
    println!(
        "clock without the relativistic term on the SP3 side: p95 {:.3} m",
        common::quantile(&clock_resid_no_rel_m, 0.95)
    );
    println!("comparisons per PRN: {compared:?}");

    assert!(median < 3.0, "orbit median {median} m");
    assert!(p99 < 6.0, "orbit p99 {p99} m");
    assert!(clk_p95 < 3.0, "clock p95 {clk_p95} m");

    // Every SP3 GPS satellite is broadcast healthy and compared at each SP3 epoch inside the
    // fit interval of one of its healthy ephemerides. ESBC00DNK is one station's nav file:
    // a satellite's ephemerides stop while it is below the Danish horizon (gaps of ~8 h),
    // so 60-81 of the 96 epochs are covered, not the whole day.
    let sp3_prns: BTreeSet<u8> = sp3.iter().flat_map(|e| e.sats.iter().map(|s| s.prn)).collect();
    assert_eq!(sp3_prns.len(), 30, "GPS satellites in the SP3 file");
    for prn in sp3_prns {
        let healthy: Vec<_> = nav
            .ephemerides
            .iter()
            .filter(|e| e.prn == prn && e.health == 0)
            .collect();
        let covered = sp3
            .iter()
            .filter(|ep| ep.sats.iter().any(|s| s.prn == prn))
            .filter(|ep| healthy.iter().any(|e| ep.t.diff_s(&e.toe()).abs() <= e.half_fit_s()))
            .count();
        let n = compared.get(&prn).copied().unwrap_or(0);
        assert!(!healthy.is_empty(), "G{prn:02} never broadcast healthy");
        assert_eq!(n, covered, "G{prn:02}: select missed a usable ephemeris");
        assert!(n >= 60, "G{prn:02} compared only {n} times");
    }
}

/// GLONASS: the broadcast state at t_b integrated to each SP3 epoch (the ICD's
/// equations of motion, RK4) against the precise orbit; PZ-90.11 and IGb14 agree to
/// centimetres. The clocks are compared after taking out, per epoch, the mean over
/// the satellites: GLONASS time's offset from GPS time (and the SP3's own clock
/// datum) is common to them all.
#[test]
fn glonass_broadcast_orbits_match_precise_sp3() {
    let text = std::fs::read_to_string(common::data(SP3)).expect("read SP3");
    let sp3 = read_sp3(&text, 'R');
    let nav = read_nav(&common::data(NAV)).expect("read nav");
    assert_eq!(nav.glonass_skipped, 0);
    let sets = nav.glonass.len();
    let mut store = NavStore::new();
    nav.load_into(&mut store);
    assert_eq!(store.glonass.len(), sets);
    let (mut err_m, mut clock_m) = (Vec::new(), Vec::new());
    let mut slots = BTreeSet::new();
    for epoch in &sp3 {
        let mut diffs = Vec::new();
        for sat in &epoch.sats {
            // a station's file has the sets its receiver heard: none while a
            // satellite is below its horizon (half of the SP3's epochs)
            let Ok(eph) = store.glonass.select_where(sat.prn, &epoch.t, |_| true) else {
                continue;
            };
            let (pos, _) = eph.state_at(&epoch.t);
            err_m.push((pos - sat.pos_m).norm());
            slots.insert(sat.prn);
            if let Some(clk) = sat.clock_s {
                diffs.push(eph.clock_s(&epoch.t) - clk);
            }
        }
        if diffs.len() >= 4 {
            let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
            clock_m.extend(diffs.iter().map(|d| (d - mean) * C_MPS));
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let max = err_m.iter().copied().fold(0.0, f64::max);
    println!(
        "GLONASS: {sets} sets, {} slots, {} comparisons: 3D RMS {:.2} m, max {max:.2} m; clock RMS {:.2} m",
        slots.len(),
        err_m.len(),
        rms(&err_m),
        rms(&clock_m)
    );
    // measured: 510 sets, 21 slots, 968 comparisons, 3D RMS 3.44 m, max 7.88 m, clock
    // 2.29 m; GLONASS's broadcast orbits are metres (not GPS's 1-2 m), a wrong
    // frame, time scale (UTC t_b) or force term is hundreds of metres to kilometres
    assert_eq!((sets, slots.len()), (510, 21));
    assert!(err_m.len() >= 900, "{} comparisons", err_m.len());
    assert!(rms(&err_m) < 5.0 && max < 12.0, "3D RMS {} max {max}", rms(&err_m));
    assert!(rms(&clock_m) < 4.0, "clock RMS {} m", rms(&clock_m));
}
