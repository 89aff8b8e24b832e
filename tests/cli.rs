//! The `coastnav` binary as a user runs it: `replay` of real recordings into
//! the documented JSON lines (README "Output"), the summary on stderr, and
//! clean failures (exit 1, one line `coastnav: error: ...`; clap usage errors
//! exit 2) for bad input and bad options.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use coastnav_core::gnss::geodesy::{EnuFrame, Lla};
use nalgebra::Vector3;
use serde_json::Value;

use common::{coastnav, data, ecef_of};

const ZIMM_OBS: &str = "goGPS_MATLAB/zimm0010.21o.gz";
const CBW_NAV: &str = "nav-solutions_data/cbw10010.21n";
const COLDSTART: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";
/// ZIMM, IGS coordinate (m, ECEF).
const ZIMM_ECEF: [f64; 3] = [4331296.838, 567556.163, 4633134.116];
const C_MPS: f64 = 299_792_458.0;
/// README: the reasons a satellite is not used.
const SAT_REASONS: [&str; 6] = [
    "no ephemeris",
    "unhealthy",
    "ephemeris outside fit interval",
    "invalid pseudorange",
    "below elevation mask",
    "no solution",
];

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn no_panic(o: &Output) {
    let all = text(&o.stderr) + &text(&o.stdout);
    assert!(!all.contains("panicked"), "panic: {all}");
}

/// JSON lines of a successful run.
fn lines(s: &str) -> Vec<Value> {
    s.lines()
        .enumerate()
        .map(|(i, l)| {
            let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("line {}: {e}: {l}", i + 1));
            assert!(v.is_object(), "line {}: not an object", i + 1);
            v
        })
        .collect()
}

fn num(v: &Value, path: &str) -> f64 {
    let mut x = v;
    for k in path.split('.') {
        x = x.get(k).unwrap_or_else(|| panic!("no {path} in {v}"));
    }
    x.as_f64().unwrap_or_else(|| panic!("{path} is not a number in {v}"))
}

fn nums<const N: usize>(v: &Value, key: &str) -> [f64; N] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} is not an array in {v}"));
    assert_eq!(a.len(), N, "{key}: {v}");
    std::array::from_fn(|i| a[i].as_f64().unwrap_or_else(|| panic!("{key}[{i}] not a number")))
}

/// `YYYY-MM-DDTHH:MM:SS.sssZ`
fn is_rfc3339_utc(s: &str) -> bool {
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| r.into_iter().all(|i| b.get(i).is_some_and(u8::is_ascii_digit));
    b.len() == 24
        && digits(0..4)
        && b[4] == b'-'
        && digits(5..7)
        && b[7] == b'-'
        && digits(8..10)
        && b[10] == b'T'
        && digits(11..13)
        && b[13] == b':'
        && digits(14..16)
        && b[16] == b':'
        && digits(17..19)
        && b[19] == b'.'
        && digits(20..23)
        && b[23] == b'Z'
}

/// Every line against the README schema; returns the fixed lines' ECEF positions.
fn check_schema(all: &[Value]) -> Vec<Vector3<f64>> {
    let mut fixed = Vec::new();
    for (i, v) in all.iter().enumerate() {
        let at = format!("line {}", i + 1);
        assert!(v["time"]["week"].is_u64(), "{at}: time.week");
        num(v, "time.tow_s");
        assert!(
            is_rfc3339_utc(v["time"]["utc"].as_str().unwrap_or_default()),
            "{at}: time.utc {}",
            v["time"]["utc"]
        );
        let avail = v["integrity"]["available"]
            .as_bool()
            .unwrap_or_else(|| panic!("{at}: integrity.available"));
        assert!(
            avail || v["integrity"]["reason"].is_string(),
            "{at}: unavailable integrity without a reason"
        );
        let mode = v["mode"].as_str().unwrap_or_default();
        assert!(mode == "snapshot" || mode == "clock-aided", "{at}: mode {mode}");
        if mode == "clock-aided" {
            for k in [
                "bias_sigma_m",
                "drift_mps",
                "drift_s_per_s",
                "drift_sigma_mps",
                "predicted_bias_m",
            ] {
                num(&v["clock"], k);
            }
        }
        let sats = v["sats"].as_array().unwrap_or_else(|| panic!("{at}: sats"));
        let mut used = 0;
        for s in sats {
            let prn = s["prn"].as_u64().unwrap_or_else(|| panic!("{at}: prn in {s}"));
            assert!((1..=32).contains(&prn), "{at}: prn {prn}");
            for k in ["el_deg", "az_deg", "residual_m"] {
                assert!(s.get(k).is_some_and(|x| x.is_null() || x.is_f64()), "{at}: {k} in {s}");
            }
            num(s, "cno_dbhz");
            if s["used"].as_bool().unwrap_or_else(|| panic!("{at}: used in {s}")) {
                used += 1;
                assert!(s.get("reason").is_none(), "{at}: reason on a used satellite {s}");
                let el = num(s, "el_deg");
                assert!(
                    (-90.0..=90.0).contains(&el) && (0.0..=360.0).contains(&num(s, "az_deg")),
                    "{at}: {s}"
                );
                num(s, "residual_m");
            } else {
                let r = s["reason"]
                    .as_str()
                    .unwrap_or_else(|| panic!("{at}: unused without reason {s}"));
                assert!(SAT_REASONS.contains(&r), "{at}: undocumented reason {r:?}");
            }
        }
        assert_eq!(v["sats_used"].as_u64(), Some(used), "{at}: sats_used");
        match v["fix"].as_str() {
            Some("3d") => {
                assert!(v.get("reason").is_none(), "{at}: reason with a fix");
                let ecef = Vector3::from(nums::<3>(v, "ecef_m"));
                let (lat, lon, h) = (num(v, "lat_deg"), num(v, "lon_deg"), num(v, "height_m"));
                // the geodetic fields are the same point as ecef_m
                assert!(
                    (ecef_of(lat, lon, h) - ecef).norm() < 2e-3,
                    "{at}: lat/lon/height vs ecef_m"
                );
                let sigma = nums::<3>(v, "sigma_enu_m");
                assert!(sigma.iter().all(|s| *s > 0.0), "{at}: sigma {sigma:?}");
                let (bias_m, bias_s) = (num(v, "clock.bias_m"), num(v, "clock.bias_s"));
                assert!(
                    (bias_s * C_MPS - bias_m).abs() < 1e-3 + 1e-9 * bias_m.abs(),
                    "{at}: clock"
                );
                let dop = |k: &str| num(v, &format!("dop.{k}"));
                let (g, p, hd, vd, t) = (dop("gdop"), dop("pdop"), dop("hdop"), dop("vdop"), dop("tdop"));
                assert!(
                    0.0 < hd && hd <= p && vd <= p && p <= g && t <= g,
                    "{at}: dop {}",
                    v["dop"]
                );
                assert!(used >= 4, "{at}: fix from {used} satellites");
                fixed.push(ecef);
            }
            Some("none") => {
                let r = v["reason"]
                    .as_str()
                    .unwrap_or_else(|| panic!("{at}: no reason for fix none"));
                assert!(!r.is_empty());
                for k in [
                    "ecef_m",
                    "lat_deg",
                    "lon_deg",
                    "height_m",
                    "sigma_enu_m",
                    "clock",
                    "dop",
                ] {
                    assert!(v.get(k).is_none(), "{at}: {k} without a fix");
                }
                assert_eq!(used, 0, "{at}");
            }
            other => panic!("{at}: fix {other:?}"),
        }
    }
    fixed
}

fn tmp_file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn replay_zimm_writes_the_documented_lines() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("zimm.jsonl");
    let o = coastnav(&[&"replay", &data(ZIMM_OBS), &"--nav", &data(CBW_NAV), &"--out", &out]);
    no_panic(&o);
    let stderr = text(&o.stderr);
    assert!(o.status.success(), "exit {:?}: {stderr}", o.status);
    assert!(o.stdout.is_empty(), "stdout with --out: {}", text(&o.stdout));
    assert!(
        stderr.lines().any(|l| l.starts_with("epochs 2880, fixes ")),
        "summary: {stderr}"
    );
    let all = lines(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(all.len(), 2880);
    let fixed = check_schema(&all);
    eprintln!("ZIMM: {} fixes; stderr:\n{stderr}", fixed.len());
    assert!(fixed.len() > 2000, "{} fixes", fixed.len());

    // time: the first epoch, 30-s steps; GPS - UTC = 18 s
    assert_eq!(all[0]["time"]["week"], 2138);
    assert_eq!(num(&all[0], "time.tow_s"), 432_000.0);
    assert_eq!(all[0]["time"]["utc"], "2020-12-31T23:59:42.000Z");
    assert_eq!(all[2879]["time"]["utc"], "2021-01-01T23:59:12.000Z");
    assert!(all
        .windows(2)
        .all(|w| num(&w[1], "time.tow_s") - num(&w[0], "time.tow_s") == 30.0));

    // position: the first fix within 10 m of ZIMM, in ECEF and in lat/lon/height
    let zimm = Vector3::from(ZIMM_ECEF);
    let zimm_lla = Lla::from_ecef(&zimm);
    assert!((zimm_lla.lat_deg() - 46.8771).abs() < 1e-3 && (zimm_lla.lon_deg() - 7.4653).abs() < 1e-3);
    assert!((zimm_lla.height_m - 956.0).abs() < 2.0);
    let first = all.iter().find(|v| v["fix"] == "3d").unwrap();
    let (lat, lon, h) = (num(first, "lat_deg"), num(first, "lon_deg"), num(first, "height_m"));
    let north_m = (lat - zimm_lla.lat_deg()).to_radians() * 6_371_000.0;
    let east_m = (lon - zimm_lla.lon_deg()).to_radians() * 6_371_000.0 * lat.to_radians().cos();
    assert!(
        north_m.abs() < 10.0 && east_m.abs() < 10.0,
        "first fix {north_m:.1} m N, {east_m:.1} m E of ZIMM"
    );
    assert!((h - zimm_lla.height_m).abs() < 10.0, "first fix height {h} m");
    assert!((Vector3::from(nums::<3>(first, "ecef_m")) - zimm).norm() < 10.0);
    // and nearly every fix
    let frame = EnuFrame::at(zimm);
    let far = fixed.iter().filter(|p| frame.enu_of_point(p).norm() > 10.0).count();
    eprintln!("ZIMM: {far} of {} fixes farther than 10 m", fixed.len());
    assert!(far * 100 <= fixed.len(), "{far} fixes farther than 10 m");
}

#[test]
fn replay_ubx_carries_the_receivers_own_fix() {
    let o = coastnav(&[&"replay", &data(COLDSTART)]);
    no_panic(&o);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let all = lines(&text(&o.stdout));
    assert_eq!(all.len(), 562);
    let fixed = check_schema(&all);
    assert!(fixed.len() > 500, "{} fixes", fixed.len());
    let mut with = 0;
    for v in &all {
        let Some(rf) = v.get("receiver_fix") else { continue };
        with += 1;
        let (lat, lon, h) = (num(rf, "lat_deg"), num(rf, "lon_deg"), num(rf, "height_m"));
        assert_eq!(rf.as_object().unwrap().len(), 3, "receiver_fix keys: {rf}");
        if v["fix"] == "3d" {
            // the receiver's fix and ours are the same place, give or take the errors
            let ours = Vector3::from(nums::<3>(v, "ecef_m"));
            let d = EnuFrame::at(ecef_of(lat, lon, h)).enu_of_point(&ours);
            assert!(d.x.hypot(d.y) < 50.0 && d.z.abs() < 100.0, "ours vs receiver: {d:?}");
        }
    }
    eprintln!(
        "16dBatt: {} lines, {} fixes, {with} with receiver_fix",
        all.len(),
        fixed.len()
    );
    assert!(with > 500, "{with} lines with receiver_fix");
}

#[test]
fn rinex_without_nav_is_an_error_that_says_what_to_do() {
    let o = coastnav(&[&"replay", &data(ZIMM_OBS)]);
    fails_with_one_line("RINEX obs without --nav", &o, "--nav");
}

/// Our own errors: exit 1, nothing on stdout, exactly one line on stderr.
fn fails_with_one_line(what: &str, o: &Output, needle: &str) {
    no_panic(o);
    let stderr = text(&o.stderr);
    eprintln!("{what}: {stderr}");
    assert_eq!(o.status.code(), Some(1), "{what}: {stderr}");
    assert!(o.stdout.is_empty(), "{what}: stdout {}", text(&o.stdout));
    let errs: Vec<&str> = stderr.lines().collect();
    assert_eq!(errs.len(), 1, "{what}: stderr is not one line: {stderr:?}");
    assert!(errs[0].starts_with("coastnav: error: "), "{what}: {stderr}");
    assert!(
        errs[0].to_lowercase().contains(needle),
        "{what}: {stderr:?} does not say {needle:?}"
    );
}

#[test]
fn bad_input_fails_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let missing = d.join("missing.ubx");
    let name = |p: &Path| p.display().to_string().to_lowercase();
    fails_with_one_line("missing file", &coastnav(&[&"replay", &missing]), &name(&missing));
    let empty = tmp_file(d, "empty.ubx", b"");
    fails_with_one_line("empty file", &coastnav(&[&"replay", &empty]), "empty file");
    let lorem = tmp_file(d, "notes.txt", "Lorem ipsum dolor sit amet.\n".repeat(1000).as_bytes());
    fails_with_one_line(
        "text file",
        &coastnav(&[&"replay", &lorem]),
        "no ubx frames or rinex header",
    );
    let source = tmp_file(d, "cli.rs", include_bytes!("cli.rs"));
    fails_with_one_line("this test's source", &coastnav(&[&"replay", &source]), &name(&source));
    fails_with_one_line("a directory", &coastnav(&[&"replay", &d]), "directory");
    fails_with_one_line("nav as FILE", &coastnav(&[&"replay", &data(CBW_NAV)]), "--nav");
    fails_with_one_line(
        "obs as --nav",
        &coastnav(&[&"replay", &data(COLDSTART), &"--nav", &data(ZIMM_OBS)]),
        "not a rinex navigation file",
    );
    fails_with_one_line(
        "--elevation-mask 100",
        &coastnav(&[
            &"replay",
            &data(ZIMM_OBS),
            &"--nav",
            &data(CBW_NAV),
            &"--elevation-mask",
            &"100",
        ]),
        "elevation",
    );
    fails_with_one_line(
        "--out into a missing folder",
        &coastnav(&[&"replay", &data(COLDSTART), &"--out", &d.join("no/such/dir/out.jsonl")]),
        "cannot create",
    );
}

/// Usage errors are clap's: exit 2, its message on stderr, nothing on stdout.
#[test]
fn usage_errors_exit_2() {
    let cases: [(&str, Vec<&dyn AsRef<std::ffi::OsStr>>); 4] = [
        ("unknown flag", vec![&"replay", &"--bogus", &"x.ubx"]),
        ("no FILE", vec![&"replay"]),
        (
            "mask not a number",
            vec![&"replay", &"x.ubx", &"--elevation-mask", &"high"],
        ),
        ("unknown command", vec![&"fly"]),
    ];
    for (what, args) in cases {
        let o = coastnav(&args);
        no_panic(&o);
        let stderr = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {stderr}");
        assert!(o.stdout.is_empty(), "{what}");
        assert!(stderr.starts_with("error: "), "{what}: {stderr}");
    }
}

/// A file that looks like UBX (a sync pair in random bytes) but holds no epoch:
/// exit 1 with the error line.
#[test]
fn ubx_looking_file_without_epochs_fails() {
    let dir = tempfile::tempdir().unwrap();
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut bytes: Vec<u8> = (0..100_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    bytes[10..12].copy_from_slice(&[0xb5, 0x62]);
    let p = tmp_file(dir.path(), "noise.ubx", &bytes);
    let o = coastnav(&[&"replay", &p]);
    no_panic(&o);
    let stderr = text(&o.stderr);
    eprintln!("noise.ubx: {stderr}");
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(o.stdout.is_empty());
    let last = stderr.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("coastnav: error: ") && last.contains("no GPS observation epochs"),
        "{stderr}"
    );
}

/// README: "a file with no GNSS data ... exits with status 1 and one line".
#[test]
fn ubx_looking_file_without_epochs_is_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = vec![0u8; 1000];
    bytes[10..12].copy_from_slice(&[0xb5, 0x62]);
    let p = tmp_file(dir.path(), "zeros.ubx", &bytes);
    fails_with_one_line(
        "UBX-looking file without epochs",
        &coastnav(&[&"replay", &p]),
        "no gps observation epochs",
    );
}

/// `coastnav replay ... | head -1`: the reader leaves early; that is not our error.
#[test]
fn a_closed_pipe_ends_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .args([
            "replay".as_ref(),
            data(ZIMM_OBS).as_os_str(),
            "--nav".as_ref(),
            data(CBW_NAV).as_os_str(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("{\"time\""), "{first}");
    let o = child.wait_with_output().unwrap();
    let stderr = text(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.contains("error"), "{stderr}");
}

/// `coastnav sim` writes a session (gzip when asked) that `coastnav replay` reads.
#[test]
fn sim_then_replay() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/scenarios/example.toml");
    let ubx = dir.path().join("example.ubx.gz");
    let truth = dir.path().join("example.truth.json");
    let o = coastnav(&[&"sim", &"--scenario", &scenario, &"--out", &ubx, &"--truth", &truth]);
    no_panic(&o);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let t: Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    assert_eq!(t["epochs"].as_array().unwrap().len(), 600);
    assert_eq!(t["faults"][0]["prn"], 12);
    let o = coastnav(&[&"replay", &ubx]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(lines(&text(&o.stdout)).len(), 600);
    // a scenario with an unknown key names it
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&scenario)
            .unwrap()
            .replace("seed = 42", "seed = 42\nsede = 1"),
    )
    .unwrap();
    let o = coastnav(&[&"sim", &"--scenario", &bad, &"--out", &ubx, &"--truth", &truth]);
    fails_with_one_line("unknown scenario key", &o, "sede");
}
