//! Broadcast orbits and clocks against a precise SP3 product of the same day: the
//! independent check of satellite position and clock computation the measurement-model
//! notes ask for. GRG0MGXFIN (CNES/CLS MGEX final, IGb14, 15 min) vs the ESBC00DNK mixed
//! broadcast nav file of 2020-06-25, read with the crate's RINEX reader.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use coastnav_core::gnss::constants::C_MPS;
use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::gnss::time::GpsTime;
use coastnav_core::ingest::rinex::nav::read_nav;
use nalgebra::Vector3;

const SP3: &str = "nav-solutions_data/GRG0MGXFIN_20201770000_01D_15M_ORB.SP3";
const NAV: &str = "nav-solutions_data/ESBC00DNK_R_20201770000_01D_MN.rnx.gz";

/// SP3 "bad or absent" clock value, microseconds.
const SP3_BAD_CLOCK_US: f64 = 999_999.0;

/// One GPS satellite at one SP3 epoch: position (m, centre of mass, ECEF) and clock (s),
/// `None` when the file flags it bad.
struct Sp3Sat {
    prn: u8,
    pos_m: Vector3<f64>,
    clock_s: Option<f64>,
}

struct Sp3Epoch {
    t: GpsTime,
    sats: Vec<Sp3Sat>,
}

/// A small SP3-c/d reader for GPS position records. Only GPST files are accepted, so the
/// epoch lines convert straight to GPS time.
fn read_sp3(text: &str) -> Vec<Sp3Epoch> {
    let mut lines = text.lines();
    let first = lines.next().expect("SP3 header");
    assert!(first.starts_with("#c") || first.starts_with("#d"), "SP3-c/d: {first:?}");
    assert_eq!(&first[2..3], "P", "position file");
    let n_epochs: usize = first[32..39].trim().parse().expect("epoch count");
    let mut epochs: Vec<Sp3Epoch> = Vec::with_capacity(n_epochs);
    let mut time_system_seen = false;
    for line in lines {
        if line.starts_with("%c") && !time_system_seen {
            // First %c line: file type (cols 4-5) and time system (cols 10-12).
            assert_eq!(line[9..12].trim(), "GPS", "time system");
            time_system_seen = true;
        } else if let Some(rest) = line.strip_prefix("* ") {
            let f: Vec<&str> = rest.split_whitespace().collect();
            assert_eq!(f.len(), 6, "epoch line {line:?}");
            let n = |k: usize| f[k].parse::<u32>().expect("epoch field");
            let sec: f64 = f[5].parse().expect("epoch seconds");
            let t = GpsTime::from_calendar(n(0) as i32, n(1), n(2), n(3), n(4), sec).expect("valid epoch");
            epochs.push(Sp3Epoch { t, sats: Vec::new() });
        } else if let Some(rest) = line.strip_prefix("PG") {
            let epoch = epochs.last_mut().expect("position record before the first epoch");
            let prn: u8 = rest[..2].trim().parse().expect("PRN");
            // x, y, z (km) and clock (us): 4 x F14.6 from column 5.
            let v: Vec<f64> = (0..4)
                .map(|k| {
                    let s = rest.get(2 + 14 * k..16 + 14 * k).unwrap_or("").trim();
                    if s.is_empty() {
                        SP3_BAD_CLOCK_US
                    } else {
                        s.parse().expect("SP3 number")
                    }
                })
                .collect();
            let pos_m = Vector3::new(v[0], v[1], v[2]) * 1e3;
            if pos_m.norm() == 0.0 {
                continue;
            }
            let clock_s = (v[3].abs() < SP3_BAD_CLOCK_US).then_some(v[3] * 1e-6);
            epoch.sats.push(Sp3Sat { prn, pos_m, clock_s });
        } else if line.starts_with("EOF") {
            break;
        }
    }
    assert!(time_system_seen, "no %c line");
    assert_eq!(epochs.len(), n_epochs, "epoch count in header");
    epochs
}

#[test]
fn broadcast_orbits_and_clocks_match_precise_sp3() {
    let text = std::fs::read_to_string(common::data(SP3)).expect("read SP3");
    let sp3 = read_sp3(&text);
    let nav = read_nav(&common::data(NAV)).expect("read nav");
    let mut store = NavStore::new();
    for e in &nav.ephemerides {
        assert!(store.insert(*e));
    }

    // Centre-of-mass positions by epoch, for the velocities of the relativistic term.
    let pos_at =
        |i: usize, prn: u8| -> Option<Vector3<f64>> { sp3.get(i)?.sats.iter().find(|s| s.prn == prn).map(|s| s.pos_m) };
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
            let neighbours = i
                .checked_sub(1)
                .and_then(|j| Some((j, pos_at(j, sat.prn)?, pos_at(i + 1, sat.prn)?)));
            if let (Some(clk), Some((j, before, after))) = (sat.clock_s, neighbours) {
                let v = (after - before) / sp3[i + 1].t.diff_s(&sp3[j].t);
                let rel_s = -2.0 * sat.pos_m.dot(&v) / (C_MPS * C_MPS);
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
