//! UBX logs with ephemerides decoded from the stream itself, against the
//! receiver's own NAV-PVT fix (issue 2).

mod common;

use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::recording::UbxFile;
use coastnav_core::nav::measurement::Unused;
use coastnav_core::obs::IngestEvent;
use coastnav_core::session::{Session, Solution};

use common::{data, ecef_of, quantile};

struct Run {
    solutions: Vec<Solution>,
    first_complete: Option<usize>,
}

/// Replay a UBX log; note the first epoch at which at least four tracked
/// satellites had an ephemeris (decoded from the stream: enough to fix).
fn run(rel: &str) -> Run {
    let mut src = UbxFile::open(&data(rel)).unwrap();
    let mut session = Session::new(coastnav_core::engine::Engine::default(), NavStore::new());
    let mut solutions = Vec::new();
    for ev in src.by_ref() {
        if let Some(s) = session.push(ev.unwrap()) {
            solutions.push(s);
        }
    }
    solutions.extend(session.finish());
    let first_complete = solutions.iter().position(|s| {
        s.outcome
            .sats
            .iter()
            // a satellite of a system not solved with (BeiDou by default) waits for nothing
            .filter(|r| !matches!(r.unused, Some(Unused::Ephemeris(_) | Unused::NotEnabled)))
            .count()
            >= 4
    });
    eprintln!("{rel}: {:?}", src.counts());
    Run {
        solutions,
        first_complete,
    }
}

fn check_against_nav_pvt(rel: &str, max_median_m: f64) {
    let r = run(rel);
    let start = r.first_complete.expect("ephemerides never complete");
    let tail = &r.solutions[start..];
    let fixed = tail.iter().filter(|s| s.outcome.fix.is_ok()).count();
    let rate = fixed as f64 / tail.len() as f64;
    let mut dists = Vec::new();
    for s in tail {
        if let (Ok(f), Some(rf)) = (&s.outcome.fix, &s.receiver_fix) {
            let frame = coastnav_core::gnss::geodesy::EnuFrame::at(ecef_of(rf.lat_deg, rf.lon_deg, rf.height_m));
            let enu = frame.enu_of_point(&f.ecef_m);
            dists.push(enu.x.hypot(enu.y));
        }
    }
    let median = quantile(&dists, 0.5);
    eprintln!(
        "{rel}: {} epochs, complete from {start}, fix rate {rate:.3}, {} paired, median horizontal to NAV-PVT {median:.2} m, p95 {:.2} m",
        r.solutions.len(),
        dists.len(),
        quantile(&dists, 0.95)
    );
    assert!(rate >= 0.95, "fix rate {rate}");
    assert!(
        dists.len() as f64 >= 0.9 * fixed as f64,
        "NAV-PVT pairing failed: {} of {fixed}",
        dists.len()
    );
    assert!(median <= max_median_m, "median {median} m");
}

#[test]
fn coldstart_log_matches_receiver_fix() {
    check_against_nav_pvt("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz", 3.0);
}

/// Only four GPS ephemerides can be decoded from this 134-s log and it holds no
/// Klobuchar page, so the fix has no redundancy and carries the uncorrected midday
/// ionosphere of 2025's solar maximum: at the receiver's RTK position the four
/// residuals are about -3, -7, +7, +2 m, which HDOP turns into ~8.5 m. The bound
/// guards that figure; the 3 m is not reachable from GPS L1 alone here.
#[test]
fn x20p_walk_log_matches_receiver_fix() {
    check_against_nav_pvt("rtklibexplorer_GNSS_IMU/gnss_1730.ubx.gz", 9.0);
}

#[test]
fn stream_ephemerides_are_decoded() {
    let mut src = UbxFile::open(&data("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz")).unwrap();
    let ephs = src
        .by_ref()
        .filter(|e| matches!(e, Ok(IngestEvent::Ephemeris(_))))
        .count();
    let c = *src.counts();
    assert_eq!(c.rawx, 582);
    assert_eq!(c.rawx_no_time, 20, "the first 20 RAWX have week 0");
    assert_eq!(c.bad_checksum, 0);
    // the 12 subframes heard before the first dated RAWX are kept, not lost
    assert_eq!(c.lnav_no_week, 0);
    assert_eq!(c.lnav_rejected, 0);
    // the 3,000,000-byte cut leaves the 6-byte header of one NAV frame at the end
    assert_eq!(c.truncated_bytes, 6);
    assert!(ephs >= 8, "{ephs} ephemerides");
}
