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

fn solutions(systems: GnssSet) -> Vec<Solution> {
    let mut opts = ReplayOptions::default();
    opts.solver.constellations = systems;
    let mut r = Replay::open(&data(COLDSTART_UBX), &[], &opts).unwrap();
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
