//! Issue 12, "no input hangs, panics or exhausts the machine": every reproducer of
//! tests/data/fuzz-repro/ (README.md there) through the real binary, under a deadline
//! and (on Linux) an address-space limit. Each must end with exit code 1 and one
//! `coastnav: error:` line naming the key or the problem, or succeed with the bad
//! record left out; never exit 101 (a panic) or die of a signal.

mod common;

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::data;

/// Every reproducer finishes well within this (they hung or ran for hours).
const DEADLINE: Duration = Duration::from_secs(20);
/// Address-space limit of the child: the reproducers asked for 7.5 to 42 GB.
const MEMORY_LIMIT_BYTES: u64 = 2 << 30;

struct Outcome {
    code: Option<i32>,
    stderr: String,
    elapsed: Duration,
}

/// `coastnav ARGS` with the deadline (killed on overrun) and the memory limit.
fn coastnav(args: &[&str]) -> Outcome {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_coastnav"));
    cmd.args(args)
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                let limit = libc::rlimit {
                    rlim_cur: MEMORY_LIMIT_BYTES,
                    rlim_max: MEMORY_LIMIT_BYTES,
                };
                if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    let start = Instant::now();
    let mut child = cmd.spawn().expect("start coastnav");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = Vec::new();
            let _ = r.read_to_end(&mut s);
            String::from_utf8_lossy(&s).into_owned()
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            panic!("coastnav {args:?} still running after {DEADLINE:?}: killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let elapsed = start.elapsed();
    let _ = out.join();
    let stderr = err.join().unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), None, "coastnav {args:?} died of a signal: {stderr}");
    }
    assert_ne!(status.code(), Some(101), "coastnav {args:?} panicked: {stderr}");
    Outcome {
        code: status.code(),
        stderr,
        elapsed,
    }
}

fn repro(name: &str) -> String {
    data(&format!("fuzz-repro/{name}")).to_str().unwrap().to_string()
}

/// Exit code 1 with exactly one error line, which contains every `needles`.
fn assert_fails_naming(o: &Outcome, needles: &[&str]) {
    let errors: Vec<&str> = o.stderr.lines().filter(|l| l.starts_with("coastnav: error:")).collect();
    assert_eq!(o.code, Some(1), "{}", o.stderr);
    assert_eq!(errors.len(), 1, "{}", o.stderr);
    for n in needles {
        assert!(errors[0].contains(n), "{n:?} not in {:?}", errors[0]);
    }
    assert!(o.elapsed < Duration::from_secs(5), "took {:?}", o.elapsed);
}

fn sim(scenario: &str, dir: &Path) -> Outcome {
    let (out, truth) = (dir.join("o.ubx"), dir.join("o.truth.json"));
    coastnav(&[
        "sim",
        "--scenario",
        scenario,
        "--out",
        out.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
    ])
}

#[test]
fn scenarios_with_absurd_numbers_fail_at_load_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (file, needles) in [
        ("scenario_start_inf.toml", &["scenario start:", "12:00:inf"][..]),
        (
            "scenario_bias_1e44.toml",
            &["scenario oscillator.initial_bias_s:", "1e44"],
        ),
        (
            "scenario_bias_1e44_fuzzer.toml",
            &["scenario oscillator.initial_bias_s:"],
        ),
        (
            "scenario_bias_nan.toml",
            &["scenario oscillator.initial_bias_s:", "NaN"],
        ),
        ("scenario_rate_denormal.toml", &["scenario rate_hz:", "5e-324"]),
        (
            "scenario_bias_m1e7.toml",
            &["scenario oscillator.initial_bias_s:", "-1e7"],
        ),
        (
            "scenario_jump_min40.toml",
            &["scenario oscillator.jumps:", "-2147483648"],
        ),
        (
            "scenario_week_20hz.toml",
            &["scenario duration_s:", "12096000 epochs", "GB of output (limit 2 GB)"],
        ),
    ] {
        let o = sim(&repro(file), dir.path());
        assert_fails_naming(&o, needles);
        assert!(!dir.path().join("o.ubx").exists(), "{file}: nothing written");
    }
}

#[test]
fn unbounded_files_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let o = sim("/dev/zero", dir.path());
    assert_fails_naming(&o, &["/dev/zero", "larger than the 1048576-byte limit"]);
    let ubx = repro("ubx_len65535_then_frames.ubx");
    let o = coastnav(&["replay", &ubx, "--oscillator", "/dev/zero"]);
    assert_fails_naming(&o, &["/dev/zero", "larger than the 1048576-byte limit"]);
    let o = coastnav(&["replay", &ubx, "--config", "/dev/zero"]);
    assert_fails_naming(&o, &["/dev/zero", "larger than the 1048576-byte limit"]);
}

/// RINEX nav records with a toe of 1e99 s or 1e16 s or an af0 of -1e300 s: skipped (they
/// looped forever in the week normalisation); the good records of the file still solve.
#[test]
fn nav_records_out_of_range_are_skipped() {
    let obs = data("goGPS_MATLAB/zimm0010.21o.gz");
    for file in ["nav_toe_1e99.n", "nav_toe_1e16.n", "nav_af0_m1e300.n"] {
        let o = coastnav(&["replay", obs.to_str().unwrap(), "--nav", &repro(file)]);
        assert_eq!(o.code, Some(0), "{file}: {}", o.stderr);
        assert!(o.stderr.contains("ephemerides 0"), "{file}: {}", o.stderr);
    }
}

/// The nav reader and NavStore count these (NavSkipCounts::out_of_range,
/// NavStore::rejected), and the replay summary says so.
#[test]
fn nav_records_out_of_range_are_counted_in_the_summary() {
    let obs = data("goGPS_MATLAB/zimm0010.21o.gz");
    let o = coastnav(&["replay", obs.to_str().unwrap(), "--nav", &repro("nav_toe_1e99.n")]);
    let skipped = o.stderr.lines().find(|l| l.starts_with("skipped:")).unwrap_or_default();
    assert!(skipped.contains("ephemerides out of range 1"), "{}", o.stderr);
}

#[test]
fn a_frame_claiming_65535_bytes_resyncs() {
    let o = coastnav(&["replay", &repro("ubx_len65535_then_frames.ubx")]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(o.stderr.contains("epochs "), "{}", o.stderr);
}

#[test]
fn an_epoch_line_of_200k_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let obs = dir.path().join("long.o");
    let gz = std::fs::read(data("fuzz-repro/obs_long_epoch_line_200k.o.gz")).unwrap();
    std::fs::write(&obs, coastnav_core::ingest::gzip::gunzip(&gz).unwrap()).unwrap();
    let nav = data("nav-solutions_data/cbw10010.21n");
    let o = coastnav(&["replay", obs.to_str().unwrap(), "--nav", nav.to_str().unwrap()]);
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    assert!(!o.stderr.contains("no GPS observation epochs"), "{}", o.stderr);
}

#[test]
fn configs_that_disable_integrity_fail_naming_the_key() {
    let ubx = data("../../replay/fault-step.ubx.gz");
    for (file, key) in [
        ("config_psat2.toml", "p_sat"),
        ("config_pl_tolerance_0.toml", "pl_tolerance_m"),
        ("config_error_correlation_1e308.toml", "error_correlation_s"),
    ] {
        let o = coastnav(&["replay", ubx.to_str().unwrap(), "--config", &repro(file)]);
        assert_fails_naming(&o, &[key]);
    }
}

/// `pace=x1e-300` panicked the replay thread (and the daemon said "epochs 0" and exited
/// 0); `x1e-14` was accepted and never sent an epoch. Both are refused when parsed.
#[test]
fn replay_pace_factors_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("coastnav.sock");
    let ubx = repro("ubx_len65535_then_frames.ubx");
    let run = |pace: &str| {
        let src = format!("replay:{ubx}?pace={pace}");
        let sock = sock.to_str().unwrap();
        coastnav(&[
            "run",
            "--source",
            &src,
            "--socket",
            sock,
            "--gpsd",
            "off",
            "--exit-at-end",
        ])
    };
    for pace in ["x1e-300", "x1e-14", "x1e300", "xnan"] {
        assert_fails_naming(&run(pace), &[&format!("pace={pace}"), "0.001..1000000"]);
    }
    // the fastest factor accepted still replays to the end and exits 0
    let o = run("x1e6");
    assert_eq!(o.code, Some(0), "{}", o.stderr);
}
