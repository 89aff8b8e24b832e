//! `coastnav run` as a user runs it, over loopback TCP and Unix sockets in temp
//! dirs: the native socket carries exactly `coastnav replay`'s lines, the gpsd
//! protocol answers and streams as gpsd_json(5) says, 120 clients are served in
//! step while one never reads, bad clients change nothing, and configuration
//! errors are one clear line. Nothing waits on a guessed sleep: the daemon prints
//! where it serves once bound, clients count towards `--wait-clients` before the
//! replay starts, and every wait is a bounded loop.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Shutdown, TcpStream};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use coastnav_core::schema::Line;
use coastnav_core::ubx::{RXM_RAWX, SYNC};
use coastnav_sim::generate::simulate;
use coastnav_sim::scenario::Scenario;
use serde_json::Value;

mod common;
#[path = "common/gpsd.rs"]
mod gpsd_harness;
#[path = "common/daemon.rs"]
mod harness;
use gpsd_harness::epochs_of;
use harness::{accept_within, pty, retry, spawn_run, unix, wait_for_log, wait_with_limit, Daemon, RUN_LIMIT, STARTUP};

fn replay_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("replay")
}

/// The first `duration_s` of the shipped static-tcxo session, as a UBX file.
fn session(dir: &Path, duration_s: f64) -> PathBuf {
    let mut s = Scenario::load(&replay_dir().join("static-tcxo.toml")).unwrap();
    s.duration_s = duration_s;
    let out = simulate(&s, &replay_dir()).unwrap();
    let path = dir.join("session.ubx");
    std::fs::write(&path, out.ubx).unwrap();
    path
}

fn source(ubx: &Path, pace: &str) -> String {
    format!("replay:{}?pace={pace}", ubx.display())
}

/// The daemon replaying `ubx` at `pace` onto `sock` (gpsd at `gpsd`, or "off"),
/// waiting for `clients` subscribers and exiting at the end; `extra` flags first.
fn replay_daemon(ubx: &Path, pace: &str, sock: &Path, gpsd: &str, clients: usize, extra: &[&str]) -> Daemon {
    let (src, clients) = (source(ubx, pace), clients.to_string());
    let mut args = extra.to_vec();
    args.extend([
        "--source",
        &src,
        "--socket",
        sock.to_str().unwrap(),
        "--gpsd",
        gpsd,
        "--exit-at-end",
        "--wait-clients",
        &clients,
    ]);
    Daemon::start(&args)
}

/// What `coastnav replay FILE --out` writes (the reference the daemon must equal).
fn replay_jsonl(file: &Path) -> Vec<u8> {
    let out = file.with_extension("expected.jsonl");
    let r = Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .args(["replay".as_ref(), file.as_os_str(), "--out".as_ref(), out.as_os_str()])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    std::fs::read(&out).unwrap()
}

/// A native-socket subscriber collecting every line (the schema types) until the daemon closes.
fn native_subscriber(sock: &Path) -> std::thread::JoinHandle<Vec<Line>> {
    let native = unix(sock);
    std::thread::spawn(move || {
        let parse = |l: String| serde_json::from_str(&l).unwrap_or_else(|e| panic!("{e}: {l}"));
        BufReader::new(native).lines().map(|l| parse(l.unwrap())).collect()
    })
}

fn tcp(addr: &str) -> TcpStream {
    let s = retry(|| TcpStream::connect(addr));
    s.set_read_timeout(Some(RUN_LIMIT)).unwrap();
    s
}

/// The number after `key ` in the daemon's final status line.
fn stopped_count(stderr: &str, key: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("coastnav: stopped"))
        .unwrap_or_else(|| panic!("no final status: {stderr}"));
    let rest = &line[line.find(key).unwrap_or_else(|| panic!("{key}: {line}")) + key.len()..];
    rest.trim_start().split([',', ' ']).next().unwrap().parse().unwrap()
}

fn json(line: &str) -> Value {
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

fn read_json_line(r: &mut impl BufRead) -> Value {
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    json(line.trim_end())
}

fn nmea_checksum_ok(sentence: &str) -> bool {
    let Some((body, sum)) = sentence.strip_prefix('$').and_then(|s| s.split_once('*')) else {
        return false;
    };
    let x = body.bytes().fold(0u8, |a, b| a ^ b);
    u8::from_str_radix(sum.trim_end(), 16) == Ok(x)
}

#[test]
fn unix_subscriber_gets_exactly_the_replay_lines() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 300.0);
    let expected = replay_jsonl(&ubx);
    let sock = dir.path().join("coastnav.sock");
    let d = replay_daemon(&ubx, "max", &sock, "off", 1, &[]);
    let mut got = Vec::new();
    unix(&sock).read_to_end(&mut got).unwrap();
    let (status, stderr) = d.wait();
    assert!(status.success(), "{stderr}");
    assert_eq!(
        String::from_utf8_lossy(&got).lines().count(),
        String::from_utf8_lossy(&expected).lines().count()
    );
    assert!(got == expected, "the socket's lines differ from `coastnav replay`'s");
    assert_eq!(stopped_count(&stderr, "epochs"), 300);
    assert!(!sock.exists(), "socket file left behind");
}

#[test]
fn gpsd_protocol_requests_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 30.0);
    let sock = dir.path().join("coastnav.sock");
    let d = replay_daemon(&ubx, "x20", &sock, "127.0.0.1:0", 3, &[]);
    let native = native_subscriber(&sock);

    // A: requests, then JSON + NMEA
    let a = tcp(d.gpsd());
    let mut ar = BufReader::new(a.try_clone().unwrap());
    let mut aw = a;
    let v = read_json_line(&mut ar);
    assert_eq!(
        (v["class"].as_str(), v["proto_major"].as_u64()),
        (Some("VERSION"), Some(3))
    );
    let mut ask = |req: &str| -> Value {
        aw.write_all(req.as_bytes()).unwrap();
        read_json_line(&mut ar)
    };
    // gpsd has no 80-character limit of its own: an unknown request is just that
    let long = format!("?{}\n", "X".repeat(80));
    let e = ask(&long);
    assert_eq!(e["class"], "ERROR", "{e}");
    assert_eq!(
        e["message"],
        format!("Unrecognized request '?{}'", "X".repeat(80)),
        "{e}"
    );
    assert_eq!(ask("?WATCH={\n")["class"], "ERROR");
    assert_eq!(ask("?DEVICES;\n")["class"], "DEVICES");
    assert_eq!(ask("?VERSION;\n")["class"], "VERSION");
    assert_eq!(ask("?POLL;\n")["class"], "POLL");
    let devices = ask("?WATCH={\"enable\":true,\"json\":true,\"nmea\":true}\n");
    assert_eq!(devices["class"], "DEVICES");
    assert_eq!(
        devices["devices"][0]["path"].as_str(),
        Some(source(&ubx, "x20").as_str())
    );
    let w = read_json_line(&mut ar);
    assert_eq!((w["class"].as_str(), w["nmea"].as_bool()), (Some("WATCH"), Some(true)));
    assert!(w.get("integrity").is_none(), "{w}");
    let a = std::thread::spawn(move || ar.lines().map(|l| l.unwrap()).collect::<Vec<String>>());

    // B: JSON + INTEGRITY (with the `;`), and a POLL once epochs flow
    let b = tcp(d.gpsd());
    let mut br = BufReader::new(b.try_clone().unwrap());
    let mut bw = b;
    assert_eq!(read_json_line(&mut br)["class"], "VERSION");
    bw.write_all(b"?WATCH={\"enable\":true,\"json\":true,\"integrity\":true};\r\n")
        .unwrap();
    assert_eq!(read_json_line(&mut br)["class"], "DEVICES");
    let w = read_json_line(&mut br);
    assert_eq!(
        (w["class"].as_str(), w["integrity"].as_bool()),
        (Some("WATCH"), Some(true))
    );
    let mut b_lines = Vec::new();
    let mut polled = false;
    for line in br.lines() {
        let line = line.unwrap();
        if !polled && line.contains("\"class\":\"TPV\"") {
            bw.write_all(b"?POLL;\n").unwrap();
            polled = true;
        }
        b_lines.push(json(&line));
    }

    let (status, stderr) = d.wait();
    assert!(status.success(), "{stderr}");
    let native = native.join().unwrap();
    let a_lines = a.join().unwrap();
    let epochs = native.len();
    assert_eq!(epochs as u64, stopped_count(&stderr, "epochs"));
    assert!(epochs >= 29, "{epochs} epochs");
    // TPV's time is the solution's (the tag less the clock bias)
    let by_time: HashMap<&str, &Line> = native
        .iter()
        .map(|v| (v.time.solution_utc.as_deref().unwrap_or(&v.time.utc), v))
        .collect();

    let (nmea, objects): (Vec<&String>, Vec<&String>) = a_lines.iter().partition(|l| l.starts_with('$'));
    let objects: Vec<Value> = objects.iter().map(|l| json(l)).collect();
    let class_count = |v: &[Value], c: &str| v.iter().filter(|o| o["class"] == c).count();
    for o in objects.iter().filter(|o| o["class"] == "TPV") {
        let n = by_time[o["time"].as_str().unwrap()]
            .fixed()
            .expect("a TPV of mode 3 has a native fix");
        assert_eq!(o["mode"], 3, "{o}");
        assert_eq!(o["lat"].as_f64(), Some(n.lat_deg));
        assert_eq!(o["lon"].as_f64(), Some(n.lon_deg));
    }
    assert_eq!(class_count(&objects, "TPV"), epochs);
    assert_eq!(class_count(&objects, "SKY"), epochs);
    assert_eq!(class_count(&objects, "GST"), epochs);
    assert_eq!(class_count(&objects, "INTEGRITY"), 0, "INTEGRITY without asking");
    assert!(nmea.iter().all(|s| nmea_checksum_ok(s)), "bad NMEA checksum");
    let gga = nmea.iter().filter(|s| s.starts_with("$GPGGA")).count();
    assert_eq!(gga, epochs);
    // turning NMEA on sends the alert-limit profile first
    assert!(
        nmea[0].starts_with("$GPTXT,01,01,02,COASTNAV RAIM PROFILE npa "),
        "{}",
        nmea[0]
    );
    assert_eq!(nmea.iter().filter(|s| s.starts_with("$GPTXT")).count(), 1);

    assert_eq!(class_count(&b_lines, "TPV"), epochs);
    assert_eq!(class_count(&b_lines, "INTEGRITY"), epochs);
    // every INTEGRITY with levels names the default profile and its HAL, and no VAL
    for o in b_lines
        .iter()
        .filter(|o| o["class"] == "INTEGRITY" && o.get("hpl").is_some())
    {
        assert_eq!(
            (o["profile"].as_str(), o["hal"].as_f64()),
            (Some("npa"), Some(556.0)),
            "{o}"
        );
        assert!(o.get("val").is_none(), "{o}");
    }
    let poll = b_lines.iter().find(|o| o["class"] == "POLL").expect("POLL answered");
    assert_eq!(poll["tpv"][0]["class"], "TPV", "{poll}");
    assert_eq!(poll["active"], 1);
}

/// Arrival time of each epoch line at one client.
/// One line from a gpsd client, CR LF kept (the exact bytes gpsd would send).
fn raw_line(r: &mut impl BufRead) -> String {
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    line
}

/// A line with its `"time":"..."` or `"activated":"..."` value replaced by `T`.
fn untime(line: &str, key: &str) -> String {
    let tag = format!("\"{key}\":\"");
    let Some(at) = line.find(&tag) else {
        return line.to_string();
    };
    let start = at + tag.len();
    let end = start + line[start..].find('"').unwrap();
    format!("{}T{}", &line[..start], &line[end..])
}

/// The requests users found answered unlike gpsd 3.22 (issue 15), byte for byte:
/// POLL before a WATCH, several requests on a line, ?DEVICE, an unknown device,
/// a WATCH without `enable` (gpsmon's, 114 characters), a bare `enable` that
/// turns no JSON on, `timing` echoed, DEVICE of a replayed file once data came.
#[test]
fn gpsd_requests_answered_as_gpsd_answers() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 30.0);
    let sock = dir.path().join("coastnav.sock");
    // two watchers start the replay: this client, then one more once this one's
    // raw 2 (gpsmon's) is off again, so that no receiver bytes come in between
    let d = replay_daemon(&ubx, "x5", &sock, "127.0.0.1:0", 2, &[]);
    let src = source(&ubx, "x5");
    let s = tcp(d.gpsd());
    let mut r = BufReader::new(s.try_clone().unwrap());
    let mut w = s;
    assert!(raw_line(&mut r).starts_with("{\"class\":\"VERSION\","));
    let mut send = |req: &str| w.write_all(req.as_bytes()).unwrap();

    // before any WATCH (and before any data: the replay waits for a watcher)
    send("?POLL;\r\n");
    assert_eq!(
        untime(&raw_line(&mut r), "time"),
        "{\"class\":\"POLL\",\"time\":\"T\",\"active\":0,\"tpv\":[],\"gst\":[],\"sky\":[]}\r\n"
    );
    let dev = format!("{{\"class\":\"DEVICE\",\"path\":\"{src}\",\"driver\":\"u-blox\"}}");
    send("?VERSION;?DEVICES;?DEVICE;\n");
    assert!(raw_line(&mut r).starts_with("{\"class\":\"VERSION\",\"release\":"));
    assert_eq!(
        raw_line(&mut r),
        format!("{{\"class\":\"DEVICES\",\"devices\":[{dev}]}}\r\n")
    );
    assert_eq!(raw_line(&mut r), format!("{dev}\r\n"));
    // a change we cannot make: the DEVICE as it is; another path: gpsd's "Can't open"
    send("?DEVICE={\"bps\":9600,\"parity\":\"E\"};?DEVICE={\"path\":\"/dev/ttyS9\",\"bps\":4800}\n");
    assert_eq!(raw_line(&mut r), format!("{dev}\r\n"));
    assert_eq!(
        raw_line(&mut r),
        "{\"class\":\"ERROR\",\"message\":\"Can't open /dev/ttyS9.\"}\r\n"
    );

    // a device we have not: gpsd's error alone; the policy stays, so ?WATCH shows it
    send("?WATCH={\"enable\":true,\"device\":\"/dev/ttyS9\"}\n");
    assert_eq!(
        raw_line(&mut r),
        "{\"class\":\"ERROR\",\"message\":\"No such device as /dev/ttyS9\"}\r\n"
    );
    send("?WATCH;\n");
    assert!(raw_line(&mut r).starts_with("{\"class\":\"DEVICES\","));
    let echo = |rest: &str| format!("{{\"class\":\"WATCH\",\"enable\":true,{rest}}}\r\n");
    assert_eq!(
        raw_line(&mut r),
        echo("\"json\":false,\"nmea\":false,\"raw\":0,\"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":false,\"device\":\"/dev/ttyS9\"")
    );
    // gpsmon's WATCH: no "enable", so enabled; the whole 114 characters read
    let gpsmon = "?WATCH={\"enable\":true,\"json\":false,\"nmea\":false,\"raw\":2,\"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":true};";
    assert_eq!(gpsmon.len(), 114);
    send("?WATCH={\"raw\":2,\"pps\":true}\n");
    assert!(raw_line(&mut r).starts_with("{\"class\":\"DEVICES\","));
    let gpsmon_echo = echo(
        "\"json\":false,\"nmea\":false,\"raw\":2,\"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":true",
    );
    assert_eq!(raw_line(&mut r), gpsmon_echo);
    send(&format!("{gpsmon}\r\n"));
    assert!(raw_line(&mut r).starts_with("{\"class\":\"DEVICES\","));
    assert_eq!(raw_line(&mut r), gpsmon_echo);
    // a bare enable turns no JSON on (gpsd 3.22: json keeps its value)
    send("?WATCH={\"enable\":true}\n");
    assert!(raw_line(&mut r).starts_with("{\"class\":\"DEVICES\","));
    assert_eq!(
        raw_line(&mut r),
        echo(
            "\"json\":false,\"nmea\":false,\"raw\":2,\"scaled\":false,\"timing\":false,\"split24\":false,\"pps\":false"
        )
    );
    // WATCH and POLL on one line: both answered, in order; timing echoed
    send("?WATCH={\"json\":true,\"raw\":0,\"timing\":true};?POLL;\n");
    assert!(raw_line(&mut r).starts_with("{\"class\":\"DEVICES\","));
    assert_eq!(
        raw_line(&mut r),
        echo("\"json\":true,\"nmea\":false,\"raw\":0,\"scaled\":false,\"timing\":true,\"split24\":false,\"pps\":false")
    );
    let poll = json(&raw_line(&mut r));
    assert_eq!(poll["class"], "POLL", "{poll}");
    let mut starter = tcp(d.gpsd());
    starter.write_all(b"?WATCH={\"enable\":true}\n").unwrap();
    // the reports flow; then DEVICES shows when data last came, as gpsd's `online`
    let tpv = loop {
        let v = json(&raw_line(&mut r));
        if v["class"] == "TPV" {
            break v;
        }
    };
    assert_eq!(
        (tpv["mode"].as_u64(), tpv["device"].as_str()),
        (Some(3), Some(src.as_str())),
        "{tpv}"
    );
    send("?DEVICES;\n");
    let devices = loop {
        let l = raw_line(&mut r);
        if l.starts_with("{\"class\":\"DEVICES\"") {
            break l;
        }
    };
    assert_eq!(
        untime(&devices, "activated"),
        format!(
            "{{\"class\":\"DEVICES\",\"devices\":[{{\"class\":\"DEVICE\",\"path\":\"{src}\",\"driver\":\"u-blox\",\
             \"activated\":\"T\",\"flags\":1,\"mincycle\":0.02}}]}}\r\n"
        )
    );
    drop(r);
    let (status, log) = d.wait();
    assert!(status.success(), "{log}");
}

/// A cold start (the first 20 RAWX without a time, then 12 s without a fix):
/// gpsd sends TPV mode 1 and SKY every cycle, so gpxlogger, which gives up after
/// 5 s without data, stays and writes the track once the fix comes. Paced as
/// the receiver sent it.
#[test]
fn gpxlogger_logs_a_cold_start() {
    let gpxlogger = common::require_tool("gpxlogger_logs_a_cold_start", "gpxlogger", "gpsd-clients")
        .expect("gpxlogger (gpsd-clients) is installed here");
    let dir = tempfile::tempdir().unwrap();
    let ubx = common::data("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz");
    let sock = dir.path().join("coastnav.sock");
    let d = replay_daemon(&ubx, "realtime", &sock, "127.0.0.1:0", 2, &[]);
    let src = source(&ubx, "realtime");
    let port = d.gpsd().rsplit(':').next().unwrap().to_string();
    let gpx = dir.path().join("track.gpx");
    let mut logger = Command::new(&gpxlogger)
        .args([
            "-e",
            "sockets",
            "-f",
            gpx.to_str().unwrap(),
            &format!("127.0.0.1:{port}"),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // our own watcher, to see the objects themselves
    let s = tcp(d.gpsd());
    let mut r = BufReader::new(s.try_clone().unwrap());
    let mut w = s;
    w.write_all(b"?WATCH={\"enable\":true,\"json\":true}\n").unwrap();
    let mut tpvs = Vec::new();
    let mut first_sky = None;
    while tpvs.len() < 40 {
        let l = raw_line(&mut r);
        if l.starts_with("{\"class\":\"TPV\"") {
            tpvs.push(l);
        } else if l.starts_with("{\"class\":\"SKY\"") {
            first_sky.get_or_insert(l);
        }
    }
    let untimed = format!("{{\"class\":\"TPV\",\"device\":\"{src}\",\"mode\":1}}\r\n");
    assert_eq!(tpvs.iter().filter(|t| **t == untimed).count(), 20, "{tpvs:?}");
    assert!(tpvs[..20].iter().all(|t| *t == untimed), "{tpvs:?}");
    // RAWX with week 0 has no measurements in this log: a SKY of none
    assert_eq!(
        first_sky.as_deref(),
        Some(
            format!("{{\"class\":\"SKY\",\"device\":\"{src}\",\"nSat\":0,\"uSat\":0,\"satellites\":[]}}\r\n").as_str()
        )
    );
    // then a time, no fix yet: mode 1 with time and leapseconds; then fixes
    let v = json(&tpvs[20]);
    assert_eq!(
        (v["mode"].as_u64(), v["time"].as_str()),
        (Some(1), Some("2025-04-25T06:37:49.996Z")),
        "{v}"
    );
    assert_eq!(v["leapseconds"].as_i64(), Some(18), "{v}");
    let fix = tpvs
        .iter()
        .map(|t| json(t))
        .find(|v| v["mode"] == 3)
        .expect("a fix within 40 s");
    // gpxlogger is still there and has written the fixes as track points
    let deadline = Instant::now() + RUN_LIMIT;
    let track = loop {
        assert!(logger.try_wait().unwrap().is_none(), "gpxlogger gave up");
        let t = std::fs::read_to_string(&gpx).unwrap_or_default();
        if t.matches("<trkpt").count() >= 3 {
            break t;
        }
        assert!(Instant::now() < deadline, "no track points: {t}");
        std::thread::sleep(Duration::from_millis(200));
    };
    let lat = fix["lat"].as_f64().unwrap();
    let first = &track[track.find("<trkpt lat=\"").unwrap() + 12..];
    let gpx_lat: f64 = first[..first.find('"').unwrap()].parse().unwrap();
    assert!((gpx_lat - lat).abs() < 1e-4, "{gpx_lat} vs {lat}");
    logger.kill().unwrap();
    logger.wait().unwrap();
    let (status, log) = d.terminate();
    assert!(status.success(), "{log}");
}

fn arrivals(lines: impl Iterator<Item = String>, is_epoch: impl Fn(&str) -> bool) -> Vec<Instant> {
    lines.filter(|l| is_epoch(l)).map(|_| Instant::now()).collect()
}

#[test]
fn fan_out_to_120_clients_while_one_stalls() {
    const UNIX_CLIENTS: usize = 100;
    const GPSD_CLIENTS: usize = 20;
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 120.0);
    let sock = dir.path().join("coastnav.sock");
    let config = dir.path().join("coastnav.toml");
    std::fs::write(&config, "[daemon]\nqueue_depth = 4\n").unwrap();
    let d = replay_daemon(
        &ubx,
        "x10",
        &sock,
        "127.0.0.1:0",
        UNIX_CLIENTS + GPSD_CLIENTS + 1,
        &["--config", config.to_str().unwrap()],
    );
    // connects and never reads: the engine and the others must not notice
    let stalled = unix(&sock);
    let mut clients = Vec::new();
    for _ in 0..UNIX_CLIENTS {
        let s = unix(&sock);
        clients.push(std::thread::spawn(move || {
            let lines = BufReader::new(s).lines().map(|l| l.unwrap());
            let mut tows = Vec::new();
            let times = arrivals(
                lines.inspect(|l| tows.push(json(l)["time"]["tow_s"].as_f64().unwrap())),
                |_| true,
            );
            assert!(tows.windows(2).all(|w| w[1] > w[0]), "out of order");
            times
        }));
    }
    for _ in 0..GPSD_CLIENTS {
        let mut s = tcp(d.gpsd());
        s.write_all(b"?WATCH={\"enable\":true,\"json\":true};\n").unwrap();
        clients.push(std::thread::spawn(move || {
            let lines = BufReader::new(s).lines().map(|l| l.unwrap());
            arrivals(lines, |l| l.contains("\"class\":\"TPV\""))
        }));
    }
    let per_client: Vec<Vec<Instant>> = clients.into_iter().map(|c| c.join().unwrap()).collect();
    let (status, stderr) = d.wait();
    drop(stalled);
    assert!(status.success(), "{stderr}");
    let epochs = stopped_count(&stderr, "epochs") as usize;
    assert_eq!(epochs, 120);
    for (i, c) in per_client.iter().enumerate() {
        assert_eq!(c.len(), epochs, "client {i} missed epochs");
    }
    // lag: behind the fastest client (spread), and behind the replay's schedule
    let first = per_client.iter().map(|c| c[0]).min().unwrap();
    let mut spread_s: Vec<f64> = Vec::new();
    let mut behind_schedule_s: f64 = 0.0;
    for k in 0..epochs {
        let at: Vec<Instant> = per_client.iter().map(|c| c[k]).collect();
        let (lo, hi) = (*at.iter().min().unwrap(), *at.iter().max().unwrap());
        spread_s.push(hi.duration_since(lo).as_secs_f64());
        let due = first + Duration::from_secs_f64(k as f64 * 0.1);
        behind_schedule_s = behind_schedule_s.max(hi.saturating_duration_since(due).as_secs_f64());
    }
    spread_s.sort_by(f64::total_cmp);
    let dropped = stopped_count(&stderr, "dropped messages");
    println!(
        "fan-out: {} clients x {epochs} epochs at 10/s; spread across clients median {:.1} ms, max {:.1} ms; \
         slowest client behind the schedule at most {:.1} ms; stalled client dropped {dropped}",
        per_client.len(),
        1e3 * spread_s[epochs / 2],
        1e3 * spread_s[epochs - 1],
        1e3 * behind_schedule_s
    );
    assert!(spread_s[epochs - 1] < 1.0, "clients out of step");
    assert!(behind_schedule_s < 1.5, "clients held up");
    assert!(dropped > 0, "the stalled client lost nothing?");
}

#[test]
fn bad_clients_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 300.0);
    let sock = dir.path().join("coastnav.sock");
    let d = Daemon::start(&[
        "--source",
        &source(&ubx, "x10"),
        "--socket",
        sock.to_str().unwrap(),
        "--gpsd",
        "127.0.0.1:0",
        "--wait-clients",
        "1",
    ]);
    let (tx, rx) = mpsc::channel::<f64>();
    let good = unix(&sock);
    std::thread::spawn(move || {
        for l in BufReader::new(good).lines().map_while(Result::ok) {
            if tx.send(json(&l)["time"]["tow_s"].as_f64().unwrap()).is_err() {
                return;
            }
        }
    });
    let mut tows = Vec::new();
    let take = |n: usize, tows: &mut Vec<f64>| {
        for _ in 0..n {
            tows.push(rx.recv_timeout(Duration::from_secs(10)).expect("good client starved"));
        }
    };
    take(5, &mut tows);
    let rss_before_kb = d.rss_kb();

    let mut noise = rand_bytes(64 * 1024);
    let mut garbage = tcp(d.gpsd());
    garbage.write_all(&noise).unwrap();
    let mut unix_garbage = unix(&sock);
    unix_garbage.write_all(&noise).unwrap();
    // a 1 MB line: read as gpsd reads it, in 8191-byte buffers: the first (it
    // begins with `?`) is one unrecognized request, the others are ignored; then
    // the connection still answers
    let mut long = tcp(d.gpsd());
    let mut long_r = BufReader::new(long.try_clone().unwrap());
    assert_eq!(read_json_line(&mut long_r)["class"], "VERSION");
    noise.iter_mut().for_each(|b| *b = b'a');
    long.write_all(b"?").unwrap();
    for _ in 0..16 {
        long.write_all(&noise).unwrap();
    }
    long.write_all(b"\n?VERSION;\n").unwrap();
    let e = read_json_line(&mut long_r);
    assert_eq!(e["message"], format!("Unrecognized request '?{}'", "a".repeat(8190)));
    assert_eq!(read_json_line(&mut long_r)["class"], "VERSION");
    // half-open connections, kept
    let mut half_open = Vec::new();
    for _ in 0..50 {
        let t = tcp(d.gpsd());
        t.shutdown(Shutdown::Write).unwrap();
        let u = unix(&sock);
        u.shutdown(Shutdown::Write).unwrap();
        half_open.push((t, u));
    }
    for i in 0..1000 {
        if i % 2 == 0 {
            drop(tcp(d.gpsd()));
        } else {
            drop(unix(&sock));
        }
    }
    let seen = tows.len();
    take(10, &mut tows);
    let rss_after_kb = d.rss_kb();
    println!(
        "bad clients: VmRSS {rss_before_kb} kB before, {rss_after_kb} kB after (64 KiB noise x2, a 1 MB line, \
         100 half-open, 1000 connect/disconnect); good client got {} epochs after",
        tows.len() - seen
    );
    assert!(tows.windows(2).all(|w| w[1] > w[0]), "good client out of order");
    assert!(rss_after_kb < rss_before_kb + 10 * 1024, "memory grew");
    drop(half_open);
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
    assert!(!sock.exists(), "socket file left behind");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

fn rand_bytes(n: usize) -> Vec<u8> {
    // xorshift: reproducible noise without a dependency
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect()
}

/// Runs `coastnav run` expected to fail at start: its one-line error.
fn refused(args: &[&str]) -> String {
    let mut child = spawn_run(args);
    let status = wait_with_limit(&mut child, Duration::from_secs(20));
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("coastnav: error: "), "{err}");
    err
}

#[test]
fn configuration_errors_are_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 10.0);
    let src = source(&ubx, "max");
    let sock = dir.path().join("s.sock");
    let base = ["--source", src.as_str(), "--socket", sock.to_str().unwrap()];
    let with_config = |text: &str| {
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let mut args = base.to_vec();
        let p = p.to_str().unwrap().to_string();
        args.extend(["--config", &p]);
        refused(&args)
    };
    let e = with_config("[daemon]\nsockt = \"/tmp/x\"\n");
    assert!(e.contains("sockt"), "{e}");
    let e = with_config("[daemon]\nsocket_mode = 0o1777\n");
    assert!(e.contains("daemon.socket_mode"), "{e}");
    let e = with_config("[daemon]\ngpsd = \"0.0.0.0:2947\"\n");
    assert!(e.contains("daemon.gpsd") && e.contains("listen_any"), "{e}");
    let e = refused(&["--socket", sock.to_str().unwrap()]);
    assert!(e.contains("daemon.source"), "{e}");
    let e = refused(&[
        "--source",
        "replay:/nonexistent.ubx",
        "--socket",
        sock.to_str().unwrap(),
    ]);
    assert!(e.contains("/nonexistent.ubx"), "{e}");

    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let mut args = base.to_vec();
    args.extend(["--gpsd", &addr]);
    let e = refused(&args);
    assert!(e.contains(&addr), "{e}");

    // NMEA out to a device that is not there, and a bad spec
    let mut args = base.to_vec();
    args.extend(["--gpsd", "off", "--nmea-out", "/dev/coastnav-no-such-tty?baud=4800"]);
    let e = refused(&args);
    assert!(e.contains("nmea_out") && e.contains("/dev/coastnav-no-such-tty"), "{e}");
    let mut args = base.to_vec();
    args.extend(["--gpsd", "off", "--nmea-out", "pty:"]);
    assert!(refused(&args).contains("daemon.nmea_out"));

    let live = UnixListener::bind(&sock).unwrap();
    let mut args = base.to_vec();
    args.extend(["--gpsd", "off"]);
    let e = refused(&args);
    assert!(
        e.contains(&format!("another coastnav is running on {}", sock.display())),
        "{e}"
    );
    drop(live);
    // now stale: replaced, served, removed
    let d = Daemon::start(&[&args[..], &["--exit-at-end"]].concat());
    let (status, stderr) = d.wait();
    assert!(status.success(), "{stderr}");
    assert!(!sock.exists());
}

#[test]
fn watch_prints_one_line_per_epoch_from_either_socket() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 20.0);
    let sock = dir.path().join("coastnav.sock");
    let d = replay_daemon(&ubx, "max", &sock, "127.0.0.1:0", 2, &[]);
    let watch = |how: &str, target: &str| {
        Command::new(env!("CARGO_BIN_EXE_coastnav"))
            .args(["watch", how, target])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let native = watch("--socket", sock.to_str().unwrap());
    let gpsd = watch("--gpsd", d.gpsd());
    let native = native.wait_with_output().unwrap();
    let gpsd = gpsd.wait_with_output().unwrap();
    let (status, stderr) = d.wait();
    assert!(
        status.success() && native.status.success() && gpsd.status.success(),
        "{stderr}"
    );
    let native = String::from_utf8(native.stdout).unwrap();
    let gpsd = String::from_utf8(gpsd.stdout).unwrap();
    let epochs = stopped_count(&stderr, "epochs") as usize;
    println!("watch:\n{}", native.lines().take(3).collect::<Vec<_>>().join("\n"));
    assert_eq!(native.lines().count(), epochs);
    assert_eq!(gpsd.lines().count(), epochs);
    for (n, g) in native.lines().zip(gpsd.lines()) {
        let head = |l: &str| l.split_whitespace().take(2).collect::<Vec<_>>().join(" ");
        assert_eq!(head(n), head(g));
        assert!(n.contains("sats ") && n.contains("HPL") && n.contains("VPL"), "{n}");
        // the profile, from the native line and from gpsd's INTEGRITY alike
        if n.contains("HPL ") && !n.contains("HPL      -") {
            assert!(n.contains(" [npa]") && g.contains(" [npa]"), "{n} / {g}");
        }
        // gpsd's SKY gives the same satellites-used count
        let sats = |l: &str| {
            l.split("sats")
                .nth(1)
                .unwrap()
                .split_whitespace()
                .next()
                .unwrap()
                .to_string()
        };
        assert_eq!(sats(n), sats(g));
    }
}

/// Point `link` at `target` atomically (a receiver re-plugged under the same name).
fn relink(link: &Path, target: &Path) {
    let tmp = link.with_extension("new");
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

/// A virtual serial receiver (pty pair behind a symlink) delivering a session an
/// epoch at a time, unplugged half-way and plugged back: the daemon reconnects,
/// logs the gap, and its solutions equal `coastnav replay` of the same bytes; its
/// recording holds exactly those bytes, and `coastnav replay` of the recording
/// gives the same solutions again.
#[test]
fn serial_receiver_unplugged_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let ubx_path = session(dir.path(), 60.0);
    let ubx = std::fs::read(&ubx_path).unwrap();
    let expected = replay_jsonl(&ubx_path);
    let link = dir.path().join("ttyGNSS");
    let (mut master, slave, slave_path) = pty();
    std::os::unix::fs::symlink(&slave_path, &link).unwrap();
    let sock = dir.path().join("coastnav.sock");
    let rec = dir.path().join("rec");
    let d = Daemon::start(&[
        "-v",
        "--source",
        &format!("serial:{}?baud=115200", link.display()),
        "--socket",
        sock.to_str().unwrap(),
        "--gpsd",
        "off",
        "--record",
        rec.to_str().unwrap(),
    ]);
    let mut client = unix(&sock);
    let collector = std::thread::spawn(move || {
        let mut got = Vec::new();
        let _ = client.read_to_end(&mut got);
        got
    });
    wait_for_log(&d, "source up", 1);
    let chunks = epochs_of(&ubx);
    let half = chunks.len() / 2;
    for c in &chunks[..half] {
        master.write_all(c).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    // unplug once the daemon has read everything (its recording has it all)
    let sent: usize = chunks[..half].iter().map(|c| c.len()).sum();
    let deadline = Instant::now() + STARTUP;
    while recorded(&rec).len() < sent {
        assert!(
            Instant::now() < deadline,
            "recording stalled at {} of {sent}",
            recorded(&rec).len()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(master);
    drop(slave);
    wait_for_log(&d, "source down", 1);
    let (mut master, _slave, slave_path) = pty();
    relink(&link, &slave_path);
    wait_for_log(&d, "source up", 2);
    for c in &chunks[half..] {
        master.write_all(c).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let deadline = Instant::now() + STARTUP;
    while recorded(&rec).len() < ubx.len() {
        assert!(
            Instant::now() < deadline,
            "recording stalled at {} of {}",
            recorded(&rec).len(),
            ubx.len()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // the last epoch is published when the stream ends: SIGTERM ends it
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
    let got = collector.join().unwrap();
    assert!(recorded(&rec) == ubx, "the recording differs from the bytes sent");
    let lines = |b: &[u8]| String::from_utf8_lossy(b).lines().map(String::from).collect::<Vec<_>>();
    let (got, expected) = (lines(&got), lines(&expected));
    // SIGTERM may come before the last epoch is flushed by the session's end: compare what came
    assert!(
        got.len() + 1 >= expected.len() && !got.is_empty(),
        "{} of {} lines",
        got.len(),
        expected.len()
    );
    assert_eq!(
        got[..],
        expected[..got.len()],
        "daemon solutions differ from coastnav replay's"
    );
    let all = dir.path().join("recorded.ubx");
    std::fs::write(&all, recorded(&rec)).unwrap();
    assert_eq!(lines(&replay_jsonl(&all)), expected, "replay of the recording differs");
}

/// The recording directory's files, in order, concatenated.
fn recorded(dir: &Path) -> Vec<u8> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    files.sort();
    files.iter().flat_map(|f| std::fs::read(f).unwrap()).collect()
}

/// Real gpsd clients against the daemon: `gpspipe -w` sees VERSION, DEVICES,
/// WATCH, then TPV (mode 3, the position of `coastnav replay`'s line of the same
/// time) and SKY; `gpspipe -r` gets NMEA whose checksums verify; the Python `gps`
/// client (its WATCH has no trailing `;`) reads TPV reports. In CI (`CI` set) both
/// clients must be there (`.ci/run` installs gpsd-clients and python3-gps); elsewhere
/// a missing one is reported on stderr as `SKIPPED:` (see `common::require_tool`).
#[test]
fn real_gpsd_clients() {
    const TEST: &str = "daemon::real_gpsd_clients";
    let Some(gpspipe) = common::require_tool(TEST, "gpspipe", "gpsd-clients") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 40.0);
    let sock = dir.path().join("coastnav.sock");
    let d = replay_daemon(&ubx, "x10", &sock, "127.0.0.1:0", 3, &[]);
    let native = native_subscriber(&sock);
    let addr = d.gpsd().to_string();
    let pipe = |flag: &str| {
        let mut cmd = Command::new(&gpspipe);
        cmd.args([flag, "-n", "40", &addr]);
        std::thread::spawn(move || cmd.output().unwrap())
    };
    let (json_pipe, nmea_pipe) = (pipe("-w"), pipe("-r"));
    let python = common::require_python_module(TEST, "gps", "python3-gps");
    let py = python.map(|python| {
        let (host, port) = addr.rsplit_once(':').unwrap();
        let script = format!(
            "import gps\ns = gps.gps(host='{host}', port={port}, mode=gps.WATCH_ENABLE | gps.WATCH_JSON)\nn = 0\nfor r in s:\n    if r['class'] == 'TPV' and r.get('mode') == 3:\n        n += 1\n        print('TPV', r['lat'], r['lon'])\n    if n == 3:\n        break\n"
        );
        std::thread::spawn(move || Command::new(python).args(["-c", &script]).output().unwrap())
    });
    let out = json_pipe.join().unwrap();
    assert!(
        out.status.success(),
        "gpspipe -w: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let objects: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(json)
        .collect();
    let classes: Vec<&str> = objects.iter().filter_map(|o| o["class"].as_str()).collect();
    assert_eq!(&classes[..3], ["VERSION", "DEVICES", "WATCH"], "{classes:?}");
    assert!(classes.contains(&"SKY"), "{classes:?}");
    let nmea = nmea_pipe.join().unwrap();
    let sentences: Vec<String> = String::from_utf8_lossy(&nmea.stdout)
        .lines()
        .filter(|l| l.starts_with('$'))
        .map(String::from)
        .collect();
    assert!(sentences.len() >= 10, "gpspipe -r: {sentences:?}");
    assert!(sentences.iter().all(|s| nmea_checksum_ok(s)), "{sentences:?}");
    if let Some(py) = py {
        let out = py.join().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "python gps: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(text.lines().filter(|l| l.starts_with("TPV ")).count(), 3, "{text}");
    }
    let (status, stderr) = d.wait();
    assert!(status.success(), "{stderr}");
    // the TPVs carry the native lines' positions, epoch by epoch
    let lines = native.join().unwrap();
    let fixes: Vec<(f64, f64)> = lines
        .iter()
        .filter_map(Line::fixed)
        .map(|p| (p.lat_deg, p.lon_deg))
        .collect();
    let tpvs: Vec<(f64, f64)> = objects
        .iter()
        .filter(|o| o["class"] == "TPV" && o["mode"] == 3)
        .map(|o| (o["lat"].as_f64().unwrap(), o["lon"].as_f64().unwrap()))
        .collect();
    assert!(!tpvs.is_empty(), "no 3-d TPV in {classes:?}");
    for t in &tpvs {
        assert!(
            fixes
                .iter()
                .any(|f| (f.0 - t.0).abs() < 1e-8 && (f.1 - t.1).abs() < 1e-8),
            "TPV {t:?} not a solution"
        );
    }
    // ... and their velocities: every line with a velocity has its TPV's speed and track
    let speeds: Vec<(f64, f64, f64)> = lines
        .iter()
        .filter_map(|l| Some((l.fixed()?, l.velocity.as_ref()?)))
        .map(|(p, v)| (p.lat_deg, v.speed_mps, v.track_deg))
        .collect();
    assert_eq!(speeds.len(), fixes.len(), "a velocity at every fix");
    let mut with_speed = 0;
    for o in objects.iter().filter(|o| o["class"] == "TPV" && o["mode"] == 3) {
        let lat = o["lat"].as_f64().unwrap();
        let Some(&(_, speed, track)) = speeds.iter().find(|s| (s.0 - lat).abs() < 1e-8) else {
            continue;
        };
        assert!((o["speed"].as_f64().expect("TPV speed") - speed).abs() < 1e-3, "{o}");
        let t = o["track"].as_f64().expect("TPV track");
        assert!(
            (0.0..360.0).contains(&t) && ((t - track + 180.0).rem_euclid(360.0) - 180.0).abs() < 0.01,
            "{o}"
        );
        with_speed += 1;
    }
    assert!(with_speed > 0, "no TPV with a speed");
}

/// A real u-blox log (the cold-start recording's first 41 RAWX epochs with their
/// NAV-PVT and SFRBX frames; the first 20 come before the receiver knows the time
/// and are skipped alike) written into a pty at its real rate, one epoch a second:
/// the daemon's lines equal `coastnav replay` of the same bytes.
#[test]
fn real_log_at_its_real_rate_through_a_pty() {
    let all = common::data_bytes("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz");
    let chunks = epochs_of(&all);
    let bytes: Vec<u8> = chunks[..41].concat();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("head.ubx");
    std::fs::write(&file, &bytes).unwrap();
    let expected = String::from_utf8(replay_jsonl(&file)).unwrap();
    let (mut master, _slave, slave_path) = pty();
    let sock = dir.path().join("coastnav.sock");
    let d = Daemon::serving(&format!("serial:{}", slave_path.display()), dir.path(), "off", &["-v"]);
    let client = unix(&sock);
    let reader = std::thread::spawn(move || {
        BufReader::new(client)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<String>>()
    });
    wait_for_log(&d, "source up", 1);
    for c in &chunks[..41] {
        master.write_all(c).unwrap();
        std::thread::sleep(Duration::from_secs(1));
    }
    let expected: Vec<&str> = expected.lines().collect();
    assert!(expected.len() >= 20, "{} epochs in the replay", expected.len());
    // SIGTERM ends the stream: the engine drains and publishes the last epoch too
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
    let got = reader.join().unwrap();
    assert_eq!(got.len(), expected.len(), "daemon: {stderr}");
    assert_eq!(got[..], expected[..], "daemon lines differ from coastnav replay's");
}

/// `n` lines from the subscriber, each within the bound.
fn take_lines(lines: &mpsc::Receiver<String>, n: usize, d: &Daemon) -> Vec<String> {
    (0..n)
        .map(|i| {
            lines
                .recv_timeout(RUN_LIMIT)
                .unwrap_or_else(|_| panic!("line {i} of {n} missing: {}", d.log()))
        })
        .collect()
}

/// A receiver shared over TCP (a loopback listener playing str2str or ser2net):
/// the daemon connects, its lines equal `coastnav replay`'s for the same bytes;
/// the receiver drops the connection half-way, the daemon reconnects, and the
/// stream resumes where it stopped with the engine's state kept.
#[test]
fn tcp_receiver_dropped_and_reconnected() {
    let dir = tempfile::tempdir().unwrap();
    let ubx_path = session(dir.path(), 60.0);
    let ubx = std::fs::read(&ubx_path).unwrap();
    let expected = String::from_utf8(replay_jsonl(&ubx_path)).unwrap();
    let expected: Vec<&str> = expected.lines().collect();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let sock = dir.path().join("coastnav.sock");
    // the source starts once the subscriber is in: it sees every epoch
    let d = Daemon::serving(
        &format!("tcp:{addr}"),
        dir.path(),
        "off",
        &["-v", "--wait-clients", "1"],
    );
    let client = unix(&sock);
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(client).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let chunks = epochs_of(&ubx);
    let half = chunks.len() / 2;
    // the simulator sends no NAV-PVT: each epoch is published at its RAWX
    let epochs_in = |cs: &[&[u8]]| {
        cs.iter()
            .filter(|c| c.starts_with(&[SYNC[0], SYNC[1], RXM_RAWX.0, RXM_RAWX.1]))
            .count()
    };

    let mut conn = accept_within(&listener);
    for c in &chunks[..half] {
        conn.write_all(c).unwrap();
    }
    let mut got = take_lines(&lines, epochs_in(&chunks[..half]), &d);
    drop(conn);
    wait_for_log(&d, "source down", 1);
    let mut conn = accept_within(&listener);
    wait_for_log(&d, "source up", 2);
    for c in &chunks[half..] {
        conn.write_all(c).unwrap();
    }
    got.extend(take_lines(&lines, epochs_in(&chunks[half..]), &d));
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
    assert_eq!(got.len(), expected.len());
    assert_eq!(got, expected, "daemon lines differ from coastnav replay's");
}

/// `--nmea-out` to a serial device (a pty slave): the sentences equal, byte for
/// byte, those a gpsd NMEA watcher gets; every sentence is framed with a valid
/// checksum and parses with the `nmea` crate; GGA and RMC once per epoch.
#[test]
fn nmea_out_to_a_serial_pty_carries_the_watchers_sentences() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 30.0);
    let epochs = String::from_utf8(replay_jsonl(&ubx)).unwrap().lines().count();
    let (master, _slave, slave_path) = pty();
    let nmea_out = format!("{}?baud=4800", slave_path.display());
    let d = nmea_daemon(
        dir.path(),
        &ubx,
        &nmea_out,
        &["--gpsd", "127.0.0.1:0", "--exit-at-end", "--wait-clients", "1"],
    );
    // the plotter: reads until it has seen every epoch's GGA (bounded by the read timeout)
    let plotter = std::thread::spawn(move || {
        let mut text = String::new();
        for line in plotter(master).lines() {
            let line = line.expect("NMEA from the daemon within the bound");
            text.push_str(&line);
            text.push('\n');
            // ZDA ends an epoch's sentences
            if text.matches("$GPGGA").count() == epochs && line.starts_with("$GPZDA") {
                break;
            }
        }
        text
    });
    let watcher = tcp(d.gpsd());
    let mut wr = watcher.try_clone().unwrap();
    wr.write_all(b"?WATCH={\"enable\":true,\"nmea\":true}\n").unwrap();
    let watched: String = BufReader::new(watcher)
        .lines()
        .map(Result::unwrap)
        .filter(|l| l.starts_with('$'))
        .map(|l| l + "\n")
        .collect();
    let (status, stderr) = d.wait();
    assert!(status.success(), "{stderr}");
    assert_eq!(stopped_count(&stderr, "dropped messages"), 0, "{stderr}");
    let plotted = plotter.join().unwrap();
    // the pty's line discipline may turn CR LF into LF LF: compare the sentences
    let sentences = |t: &str| {
        t.lines()
            .map(|l| l.trim_end().to_string())
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
    };
    let (plotted, watched) = (sentences(&plotted), sentences(&watched));
    assert_eq!(plotted, watched, "nmea_out differs from the gpsd NMEA watcher");
    let mut kinds: HashMap<String, usize> = HashMap::new();
    for s in &plotted {
        assert!(nmea_checksum_ok(s), "{s}");
        *kinds.entry(s[3..6].to_string()).or_default() += 1;
        // the crate reads GBS's error fields as a lat/lon pair (see tests/publish.rs)
        if !s.starts_with("$GPGBS") {
            ::nmea::parse_str(s).unwrap_or_else(|e| panic!("{s}: {e:?}"));
        }
    }
    for kind in ["GGA", "RMC", "GST", "GBS", "ZDA"] {
        assert_eq!(kinds.get(kind), Some(&epochs), "{kind}: {kinds:?}");
    }
    // the alert-limit profile, once, before the first sentence it applies to
    assert_eq!(kinds.get("TXT"), Some(&1), "{kinds:?}");
    assert_eq!(
        plotted[0],
        "$GPTXT,01,01,02,COASTNAV RAIM PROFILE npa HAL 556 M VAL NONE*12"
    );
    for kind in ["GSA", "GSV"] {
        assert!(kinds.get(kind).is_some_and(|n| *n >= epochs), "{kind}: {kinds:?}");
    }
}

/// `coastnav run` replaying `ubx` ten times faster than real time, its NMEA
/// out to `nmea_out`, with the `extra` flags.
fn nmea_daemon(dir: &Path, ubx: &Path, nmea_out: &str, extra: &[&str]) -> Daemon {
    let (src, sock) = (source(ubx, "x10"), dir.join("coastnav.sock"));
    let mut args = vec![
        "--source",
        &src,
        "--socket",
        sock.to_str().unwrap(),
        "--nmea-out",
        nmea_out,
    ];
    args.extend(extra);
    Daemon::start(&args)
}

/// A plotter's end of a serial line: reads bounded by the run limit.
fn plotter(mut port: serialport::TTYPort) -> BufReader<serialport::TTYPort> {
    serialport::SerialPort::set_timeout(&mut port, RUN_LIMIT).unwrap();
    BufReader::new(port)
}

/// The next GGA sentence from a plotter's port, checksum checked.
fn next_gga(port: &mut BufReader<serialport::TTYPort>) -> String {
    let mut line = String::new();
    while !line.starts_with("$GPGGA") {
        line.clear();
        port.read_line(&mut line).expect("NMEA within the bound");
    }
    assert!(nmea_checksum_ok(line.trim_end()), "{line}");
    line
}

/// `--nmea-out pty:PATH`: the daemon makes a pty, links it from PATH for a
/// plotter to open, and removes the link at exit.
#[test]
fn nmea_out_pty_is_linked_for_a_plotter() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 600.0);
    let link = dir.path().join("nmea");
    let d = nmea_daemon(dir.path(), &ubx, &format!("pty:{}", link.display()), &["--gpsd", "off"]);
    assert!(std::fs::read_link(&link).unwrap().starts_with("/dev/pts"));
    let port = serialport::new(link.to_string_lossy(), 4800)
        .open_native()
        .unwrap_or_else(|e| panic!("{}: {e}", link.display()));
    next_gga(&mut plotter(port));
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
    assert!(std::fs::symlink_metadata(&link).is_err(), "link left behind");
}

/// A plotter's serial adapter unplugged (the pty behind a symlink goes away):
/// the daemon logs it, keeps trying, and writes to the adapter plugged back.
#[test]
fn nmea_out_device_unplugged_and_back() {
    let dir = tempfile::tempdir().unwrap();
    let ubx = session(dir.path(), 600.0);
    let link = dir.path().join("ttyPLOTTER");
    let (master, slave, slave_path) = pty();
    std::os::unix::fs::symlink(&slave_path, &link).unwrap();
    let d = nmea_daemon(dir.path(), &ubx, link.to_str().unwrap(), &["-v", "--gpsd", "off"]);
    next_gga(&mut plotter(master));
    drop(slave);
    wait_for_log(&d, "write failed; reopening", 1);
    let (master, _slave, slave_path) = pty();
    relink(&link, &slave_path);
    wait_for_log(&d, "reopened", 1);
    next_gga(&mut plotter(master));
    let (status, stderr) = d.terminate();
    assert!(status.success(), "{stderr}");
}
