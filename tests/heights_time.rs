//! Heights above the sea and the time of the solution against the receiver's
//! own NAV-PVT (what gpsd reports for a u-blox: its `altMSL` is NAV-PVT's hMSL,
//! its `geoidSep` height - hMSL, its TPV time NAV-PVT's UTC), epoch by epoch on
//! the two shipped u-blox logs that have NAV-PVT. The rendered TPV and GGA are
//! read back, so the test checks what a client gets.
//!
//! Measured (`cargo test --test heights_time -- --nocapture`) and asserted below:
//! - time: the solution time (the tag less the solved clock bias) is within
//!   0.3 us of NAV-PVT's UTC at every fixed epoch (cold start, 532 epochs; the
//!   walk, 70), and the TPV's millisecond text is NAV-PVT's at every one; the
//!   bare tag is 3.94..4.04 ms early on the cold start, 1.57 ms on the walk.
//! - geoid separation: ours is EGM96 (15' grid); the receiver's differs from it
//!   by a constant at each site (its own coarser model), +1.806 m at Besancon
//!   and +5.28 m at Boulder, the same at every epoch to 1 mm. gpsd passes the
//!   receiver's figure on, so ours cannot be "within 1 m of gpsd's" at Boulder:
//!   EGM96 there is -16.18 m (the `egm96` package's 5' grid), the receiver
//!   says -21.39 m, gpsd's own 3.22 model -17.50 m.
//! - MSL height: ours minus the receiver's hMSL is our ellipsoidal height's
//!   difference (a GPS-L1-only snapshot against the receiver's multi-GNSS fix:
//!   median +8.37 m on the cold start, +3.46 m on the walk) less that
//!   separation difference: median +6.56 m and -1.81 m.

mod common;

use std::collections::HashMap;

use coastnav_core::gnss::time::GpsTime;
use coastnav_core::replay::ReplayOptions;
use coastnav_core::schema::solution_time;
use coastnav_core::session::Solution;
use coastnav_daemon::render::{gpsd, nmea};
use serde_json::Value;

const COLD_START: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";
const WALK: &str = "rtklibexplorer_GNSS_IMU/gnss_1730.ubx.gz";
/// NAV-PVT `valid`: validDate, validTime, fullyResolved (u-blox M8 interface
/// description, UBX-NAV-PVT).
const PVT_TIME_VALID: u8 = 0b111;
/// NAV-PVT `flags` bit 0: gnssFixOK.
const PVT_FIX_OK: u8 = 1;

/// What the receiver said at one epoch.
#[derive(Debug, Clone, Copy)]
struct Pvt {
    /// UTC of the solution as GPS time (UTC + leap seconds).
    time: GpsTime,
    height_m: f64,
    height_msl_m: f64,
}

/// Every NAV-PVT with a valid time and fix, by iTOW (ms), read with the `ublox` crate.
fn nav_pvt(rel: &str, leap_s: i32) -> HashMap<u32, Pvt> {
    let bytes = common::data_bytes(rel);
    let mut parser = ublox::ParserBuilder::new().with_vec_buffer();
    let mut it = parser.consume_ubx(&bytes);
    let mut out = HashMap::new();
    while let Some(packet) = it.next() {
        let Ok(ublox::UbxPacket::Proto23(ublox::proto23::PacketRef::NavPvt(n))) = packet else {
            continue;
        };
        if n.valid_raw() & PVT_TIME_VALID != PVT_TIME_VALID || n.flags_raw() & PVT_FIX_OK == 0 {
            continue;
        }
        let s = f64::from(n.sec()) + f64::from(n.nanosec()) * 1e-9 + f64::from(leap_s);
        let time = GpsTime::from_calendar(
            i32::from(n.year()),
            n.month().into(),
            n.day().into(),
            n.hour().into(),
            n.min().into(),
            s,
        )
        .expect("NAV-PVT date");
        out.insert(
            n.itow(),
            Pvt {
                time,
                height_m: n.height_above_ellipsoid(),
                height_msl_m: n.height_msl(),
            },
        );
    }
    out
}

/// Seconds of the day of an ISO 8601 UTC time (`...T12:34:56.789Z`).
fn second_of_day(iso: &str) -> f64 {
    let h: f64 = iso[11..13].parse().unwrap();
    let m: f64 = iso[14..16].parse().unwrap();
    let s: f64 = iso[17..23].parse().unwrap();
    h * 3600.0 + m * 60.0 + s
}

/// One fixed epoch, ours against the receiver's.
#[derive(Debug)]
struct Compared {
    /// TPV time - NAV-PVT UTC (the TPV's millisecond text), s.
    tpv_time_s: f64,
    /// The solution time (unrounded) and the uncorrected time tag - NAV-PVT UTC, s.
    solution_time_s: f64,
    tag_time_s: f64,
    /// The TPV's time text is NAV-PVT's UTC to the millisecond (as gpsd prints it).
    same_text: bool,
    /// GGA separation - the receiver's (height - hMSL), m.
    separation_m: f64,
    /// TPV altMSL - NAV-PVT hMSL, and altHAE - NAV-PVT height, m.
    msl_m: f64,
    hae_m: f64,
}

fn compare(rel: &str) -> Vec<Compared> {
    let sols: Vec<Solution> = common::replay_all(&common::data(rel), &[], &ReplayOptions::default());
    let leap_s = sols.last().expect("solutions").leap_s;
    let pvt = nav_pvt(rel, leap_s);
    let mut out = Vec::new();
    for s in sols.iter().filter(|s| s.outcome.fix.is_ok()) {
        let Some(rx) = s
            .receiver_fix
            .and_then(|r| pvt.get(&((r.tow_s * 1000.0).round() as u32)))
        else {
            continue;
        };
        let tpv: Value = serde_json::from_str(&gpsd::to_line(&gpsd::tpv(&s.outcome, s.leap_s, "test"))).unwrap();
        let gga = nmea::gga(&s.outcome, s.leap_s);
        let fields: Vec<&str> = gga.split(',').collect();
        let (gga_msl_m, gga_sep_m): (f64, f64) = (fields[9].parse().unwrap(), fields[11].parse().unwrap());
        let rx_sod = rx.time.to_calendar(-f64::from(leap_s)).sec_of_day;
        let sod = |iso: &str| {
            let d = second_of_day(iso) - rx_sod;
            // across midnight
            d - (d / 86_400.0).round() * 86_400.0
        };
        let (f64_of, hae) = (|k: &str| tpv[k].as_f64().unwrap(), tpv["altHAE"].as_f64().unwrap());
        assert!((gga_msl_m + gga_sep_m - hae).abs() < 0.01, "{gga}");
        assert!((gga_msl_m - f64_of("altMSL")).abs() < 0.006, "{gga}");
        out.push(Compared {
            tpv_time_s: sod(tpv["time"].as_str().unwrap()),
            solution_time_s: solution_time(&s.outcome).diff_s(&rx.time),
            tag_time_s: s.outcome.time.diff_s(&rx.time),
            same_text: tpv["time"] == rx.time.utc_rfc3339(leap_s).as_str(),
            separation_m: gga_sep_m - (rx.height_m - rx.height_msl_m),
            msl_m: f64_of("altMSL") - rx.height_msl_m,
            hae_m: hae - rx.height_m,
        });
    }
    out
}

fn stats(name: &str, v: &[f64]) -> (f64, f64, f64) {
    let mut abs: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let mut sorted = v.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = common::quantile(&sorted, 0.5);
    let (p95, max) = (common::quantile(&abs, 0.95), *abs.last().unwrap());
    let (lo, hi) = v.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    println!("  {name}: median {median:+.4}, |x| p95 {p95:.4} max {max:.4}, range {lo:+.4}..{hi:+.4}");
    (median, lo, hi)
}

/// Asserts for one log: `epochs` compared at least, the receiver's geoid
/// `offset_m` below ours.
fn check(rel: &str, epochs: usize, offset_m: f64) {
    let c = compare(rel);
    println!("{rel}: {} fixed epochs with a NAV-PVT", c.len());
    assert!(c.len() >= epochs, "{} epochs", c.len());
    let ms = |f: fn(&Compared) -> f64| c.iter().map(|x| f(x) * 1e3).collect::<Vec<_>>();
    let (_, lo, hi) = stats("TPV time - NAV-PVT UTC, ms", &ms(|x| x.tpv_time_s));
    assert!(lo >= -1.0 && hi <= 1.0, "TPV time off by {lo}..{hi} ms");
    let us: Vec<f64> = c.iter().map(|x| x.solution_time_s * 1e6).collect();
    let (_, lo, hi) = stats("solution time (unrounded) - NAV-PVT UTC, us", &us);
    assert!(lo >= -1.0 && hi <= 1.0, "solution time off by {lo}..{hi} us");
    stats("time tag - NAV-PVT UTC, ms", &ms(|x| x.tag_time_s));
    let same = c.iter().filter(|x| x.same_text).count();
    println!("  TPV time text the same as NAV-PVT's to the ms: {same} of {}", c.len());
    assert_eq!(same, c.len());
    let m = |f: fn(&Compared) -> f64| c.iter().map(f).collect::<Vec<_>>();
    let (median, lo, hi) = stats("GGA separation - receiver's, m", &m(|x| x.separation_m));
    assert!(
        (median - offset_m).abs() < 0.05 && hi - lo < 0.05,
        "{median} {lo}..{hi}"
    );
    stats("altHAE - NAV-PVT height, m", &m(|x| x.hae_m));
    stats("altMSL - NAV-PVT hMSL, m", &m(|x| x.msl_m));
    for x in &c {
        // the MSL difference is the ellipsoidal one less the geoids' (to rounding)
        assert!((x.msl_m - (x.hae_m - x.separation_m)).abs() < 0.01, "{x:?}");
    }
}

#[test]
fn cold_start_against_nav_pvt() {
    check(COLD_START, 500, 1.80);
}

#[test]
fn walk_against_nav_pvt() {
    // 134 s at 4 Hz, 4 ephemerides decoded: 70 epochs with a fix
    check(WALK, 70, 5.28);
}

/// The bare time tag of the cold start is not the solution's time: the
/// correction is what brings the TPV within the millisecond.
#[test]
fn cold_start_tag_is_off_by_the_clock_bias() {
    let c = compare(COLD_START);
    let off = c.iter().filter(|x| x.tag_time_s.abs() > 1e-3).count();
    println!("cold start: {off} of {} time tags more than 1 ms from NAV-PVT", c.len());
    assert!(off > c.len() / 2, "{off}");
}
