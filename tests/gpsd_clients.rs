//! The receiver's own bytes through coastnav's gpsd port, as gpsd passes them
//! (gpsd.c `raw_report`), and the stock clients that use them: `raw:2` gives
//! every UBX frame and NMEA sentence verbatim, `raw:1` hex lines, `nmea:true`
//! the receiver's sentences beside coastnav's own; `gpspipe -R` receives UBX
//! frames whose checksums verify, one for each frame fed; `gpspipe -r` NMEA;
//! gpsmon, run under a pty, shows coastnav's u-blox stream on its screen.

use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use coastnav_core::ubx;
use serialport::SerialPort;

mod common;
#[path = "common/gpsd.rs"]
mod gpsd_harness;
#[path = "common/daemon.rs"]
mod harness;

use gpsd_harness::{epochs_of, feed_at_real_pace, lines_of, Watcher};
use harness::{accept_within, pty, wait_for_log, Daemon, RUN_LIMIT};

const COLD_START: &str = "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz";

/// A packet of the fed stream, split here independently of the daemon: a UBX
/// frame whose checksum verifies, or an NMEA sentence line.
#[derive(Debug, Clone, PartialEq)]
enum Packet {
    Frame(Vec<u8>),
    Sentence(Vec<u8>),
}

fn frame_at(b: &[u8]) -> Option<usize> {
    if b.len() < ubx::OVERHEAD || !b.starts_with(&ubx::SYNC) {
        return None;
    }
    let len = usize::from(u16::from_le_bytes([b[4], b[5]])) + ubx::OVERHEAD;
    (b.len() >= len && ubx::checksum(&b[2..len - 2]) == [b[len - 2], b[len - 1]]).then_some(len)
}

fn packets(b: &[u8]) -> Vec<Packet> {
    let (mut out, mut i) = (Vec::new(), 0);
    while i < b.len() {
        if let Some(len) = frame_at(&b[i..]) {
            out.push(Packet::Frame(b[i..i + len].to_vec()));
            i += len;
        } else if b[i] == b'$' {
            let end = b[i..].iter().position(|&c| c == b'\n').map_or(b.len(), |p| i + p + 1);
            out.push(Packet::Sentence(b[i..end].to_vec()));
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

fn frames(p: &[Packet]) -> usize {
    p.iter().filter(|p| matches!(p, Packet::Frame(_))).count()
}

/// `$BODY*hh\r\n` with its checksum.
fn sentence(body: &str) -> String {
    let sum = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{sum:02X}\r\n")
}

/// The first `n` epochs of the cold-start log, a receiver TXT sentence (as a
/// u-blox with NMEA on sends) before each, written to `dir`.
fn log_with_nmea(dir: &Path, n: usize) -> (std::path::PathBuf, Vec<u8>, Vec<String>) {
    let all = common::data_bytes(COLD_START);
    let mut bytes = Vec::new();
    let mut txts = Vec::new();
    for (k, e) in epochs_of(&all)[..n].iter().enumerate() {
        let t = sentence(&format!("GPTXT,01,01,02,receiver epoch {k}"));
        bytes.extend(t.as_bytes());
        bytes.extend(*e);
        txts.push(t);
    }
    let path = dir.join("head.ubx");
    std::fs::write(&path, &bytes).unwrap();
    (path, bytes, txts)
}

fn replay(ubx: &Path, dir: &Path, clients: usize) -> Daemon {
    Daemon::serving(
        &format!("replay:{}?pace=max", ubx.display()),
        dir,
        "127.0.0.1:0",
        &["--exit-at-end", "--wait-clients", &clients.to_string()],
    )
}

/// What a watcher got after the daemon's own VERSION/DEVICES/WATCH lines.
fn after_watch(bytes: &[u8]) -> &[u8] {
    let at = bytes
        .windows(17)
        .position(|w| w == b"{\"class\":\"WATCH\",")
        .expect("a WATCH reply");
    let end = at + bytes[at..].iter().position(|&c| c == b'\n').unwrap() + 1;
    &bytes[end..]
}

#[test]
fn raw_modes_pass_the_receivers_bytes_as_gpsd_does() {
    let dir = tempfile::tempdir().unwrap();
    let (ubx, bytes, txts) = log_with_nmea(dir.path(), 30);
    let fed = packets(&bytes);
    assert_eq!(frames(&fed), 1425, "frames in the first 30 epochs");
    let d = replay(&ubx, dir.path(), 4);
    let raw2 = Watcher::start(d.gpsd(), "?WATCH={\"raw\":2}\n");
    let raw1 = Watcher::start(d.gpsd(), "?WATCH={\"raw\":1}\n");
    let nmea = Watcher::start(d.gpsd(), "?WATCH={\"enable\":true,\"nmea\":true}\n");
    let json = Watcher::start(d.gpsd(), "?WATCH={\"enable\":true,\"json\":true}\n");
    let (status, log) = d.wait();
    assert!(status.success(), "{log}");
    let (raw2, raw1, nmea, json) = (raw2.finish(), raw1.finish(), nmea.finish(), json.finish());
    // raw 2: every frame and sentence, byte for byte, nothing else
    let got = after_watch(&raw2);
    assert_eq!(packets(got), fed);
    assert_eq!(
        got,
        fed.iter()
            .flat_map(|p| match p {
                Packet::Frame(b) | Packet::Sentence(b) => b.clone(),
            })
            .collect::<Vec<u8>>()
    );
    // raw 1: each frame as a hex line, sentences verbatim
    let expected: Vec<String> = fed
        .iter()
        .map(|p| match p {
            Packet::Frame(b) => b.iter().map(|x| format!("{x:02x}")).collect(),
            Packet::Sentence(s) => String::from_utf8(s.trim_ascii_end().to_vec()).unwrap(),
        })
        .collect();
    assert_eq!(lines_of(after_watch(&raw1)), expected);
    // nmea: the receiver's sentences in order, beside coastnav's own
    let nmea = lines_of(after_watch(&nmea));
    let theirs: Vec<&String> = nmea
        .iter()
        .filter(|l| l.starts_with("$GPTXT,01,01,02,receiver"))
        .collect();
    let txts: Vec<&str> = txts.iter().map(|t| t.trim_end()).collect();
    assert_eq!(theirs, txts);
    assert!(
        nmea.iter().any(|l| l.starts_with("$GPGGA,")),
        "coastnav's GGA: {nmea:?}"
    );
    assert!(nmea.iter().all(|l| l.starts_with('$')), "{nmea:?}");
    // JSON only: no byte of the receiver's
    let json = lines_of(&json);
    assert!(
        json.len() > 60 && json.iter().all(|l| l.starts_with("{\"class\":")),
        "{json:?}"
    );
}

/// Run `program args` until it exits (the daemon closing at the end of the
/// replay) or `limit`; its stdout.
fn output_of(program: &str, args: &[&str], limit: Duration) -> Vec<u8> {
    let mut child = Command::new(program)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{program}: {e}"));
    let mut out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut all = Vec::new();
        let _ = out.read_to_end(&mut all);
        all
    });
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    reader.join().unwrap()
}

#[test]
fn gpspipe_gets_verified_ubx_frames_and_nmea() {
    let gpspipe = common::require_tool("gpspipe_gets_verified_ubx_frames_and_nmea", "gpspipe", "gpsd-clients")
        .expect("gpspipe (gpsd-clients) is installed here");
    let gpspipe = gpspipe.to_str().unwrap().to_string();
    let dir = tempfile::tempdir().unwrap();
    let (ubx, bytes, _) = log_with_nmea(dir.path(), 30);
    let fed = packets(&bytes);
    let d = replay(&ubx, dir.path(), 2);
    let addr = d.gpsd().to_string();
    let binary = {
        let (p, a) = (gpspipe.clone(), addr.clone());
        std::thread::spawn(move || output_of(&p, &["-R", &a], RUN_LIMIT))
    };
    let text = output_of(&gpspipe, &["-r", &addr], RUN_LIMIT);
    let binary = binary.join().unwrap();
    let (status, log) = d.wait();
    assert!(status.success(), "{log}");
    // gpspipe -R: the daemon's JSON greeting, then only the receiver's bytes
    let got = packets(after_watch(&binary));
    let verified = got
        .iter()
        .filter(|p| matches!(p, Packet::Frame(f) if frame_at(f) == Some(f.len())))
        .count();
    assert_eq!((verified, frames(&got)), (frames(&fed), frames(&fed)));
    assert_eq!(got, fed);
    // gpspipe -r: NMEA, every checksum right: the receiver's and coastnav's own
    let lines = lines_of(after_watch(&text));
    assert!(
        lines.iter().filter(|l| l.starts_with("$GPGGA,")).count() >= 9,
        "{lines:?}"
    );
    assert_eq!(
        lines
            .iter()
            .filter(|l| l.starts_with("$GPTXT,01,01,02,receiver"))
            .count(),
        30
    );
    for l in &lines {
        let (body, sum) = l[1..].rsplit_once('*').unwrap_or_else(|| panic!("{l}"));
        assert_eq!(format!("{:02X}", body.bytes().fold(0u8, |a, b| a ^ b)), sum, "{l}");
    }
}

/// The text on a terminal screen, roughly: escape sequences dropped.
fn screen_text(raw: &[u8]) -> String {
    let s = String::from_utf8_lossy(raw);
    let mut out = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            // CSI: ESC [ params final-byte; other escapes: one more character
            if chars.peek() == Some(&'[') {
                chars.next();
                for d in chars.by_ref() {
                    if ('@'..='~').contains(&d) {
                        break;
                    }
                }
                out.push(' ');
            } else {
                chars.next();
            }
        } else if !c.is_control() || c == '\n' {
            out.push(c);
        }
    }
    out
}

#[test]
fn gpsmon_shows_coastnavs_ublox_stream() {
    const FED: usize = 25;
    let gpsmon = common::require_tool("gpsmon_shows_coastnavs_ublox_stream", "gpsmon", "gpsd-clients")
        .expect("gpsmon (gpsd-clients) is installed here");
    let all = common::data_bytes(COLD_START);
    let epochs = epochs_of(&all);
    let (mut rx_master, _rx_slave, rx_tty) = pty();
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::serving(
        &format!("serial:{}", rx_tty.display()),
        dir.path(),
        "127.0.0.1:0",
        &["-v"],
    );
    wait_for_log(&d, "source up", 1);
    // gpsmon's terminal: a pty of 120 x 40 (curses reads LINES/COLUMNS)
    let (term_master, term_slave, term_tty) = pty();
    let tty = || {
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&term_tty)
            .unwrap();
        Stdio::from(f)
    };
    let mut mon = Command::new(&gpsmon)
        .arg(d.gpsd())
        .env("TERM", "xterm")
        .env("LINES", "40")
        .env("COLUMNS", "120")
        .stdin(tty())
        .stdout(tty())
        .stderr(tty())
        .spawn()
        .unwrap();
    drop(term_slave);
    let mut screen_pipe = term_master.try_clone_native().unwrap();
    screen_pipe.set_timeout(Duration::from_millis(100)).unwrap();
    let screen = std::thread::spawn(move || {
        let (mut all, mut buf) = (Vec::new(), [0u8; 4096]);
        let deadline = Instant::now() + RUN_LIMIT;
        // the pty gives EIO once gpsmon is gone
        while Instant::now() < deadline {
            match screen_pipe.read(&mut buf) {
                Ok(n) if n > 0 => all.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                _ => break,
            }
        }
        all
    });
    // 25 s of the cold start at its pace: the first fixes come at epoch ~21
    std::thread::sleep(Duration::from_millis(500));
    feed_at_real_pace(&mut [&mut rx_master], &epochs[..FED]);
    std::thread::sleep(Duration::from_millis(1500));
    // the command `q` quits gpsmon
    let mut keys = term_master.try_clone_native().unwrap();
    keys.write_all(b"q\r").unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while mon.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let quit = mon.try_wait().unwrap();
    let _ = mon.kill();
    let _ = mon.wait();
    drop(term_master);
    drop(keys);
    let text = screen_text(&screen.join().unwrap());
    let (st, log) = d.terminate();
    assert!(st.success(), "{log}");
    assert!(
        quit.is_some_and(|s| s.success()),
        "gpsmon did not quit on q: {quit:?}\n{text}"
    );
    // its u-blox monitor (the driver it picks from the packets themselves) with its panels
    for shown in ["u-blox>", "NAV_SOL", "NAV_DOP"] {
        assert!(text.contains(shown), "gpsmon's screen has no {shown:?}:\n{text}");
    }
    // and its packet log: every frame fed, in order, as `(length) b562...`
    // (the lengths only: curses skips characters already on the screen)
    let fed: Vec<usize> = packets(&epochs[..FED].concat())
        .iter()
        .filter_map(|p| match p {
            Packet::Frame(f) => Some(f.len()),
            Packet::Sentence(_) => None,
        })
        .collect();
    assert_eq!(fed.len(), 1163);
    assert_eq!(packet_log(&text), fed);
}

/// The lengths in gpsmon's packet log lines on the screen, `(length) b562...`.
fn packet_log(text: &str) -> Vec<usize> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find(") b5") {
        let open = rest[..at].rfind('(').unwrap_or(at);
        out.extend(rest[open + 1..at].parse::<usize>().ok());
        rest = &rest[at + 2..];
    }
    out
}

/// The number after `key ` in the daemon's final status line.
fn stopped_count(log: &str, key: &str) -> u64 {
    let line = log
        .lines()
        .find(|l| l.starts_with("coastnav: stopped"))
        .unwrap_or_else(|| panic!("no final status: {log}"));
    let rest = &line[line.find(key).unwrap_or_else(|| panic!("{key}: {line}")) + key.len()..];
    rest.trim_start().split([',', ' ']).next().unwrap().parse().unwrap()
}

/// A raw client that never reads (hex: twice the log's 3 MB, more than the
/// loopback socket buffers hold) loses whole messages, counted and logged,
/// while the engine runs the whole log at full speed.
#[test]
fn a_raw_client_that_never_reads_holds_nothing_up() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("coastnav.toml");
    std::fs::write(&config, "[daemon]\nqueue_depth = 4\n").unwrap();
    let d = Daemon::serving(
        &format!("replay:{}?pace=max", common::data(COLD_START).display()),
        dir.path(),
        "127.0.0.1:0",
        &[
            "--config",
            config.to_str().unwrap(),
            "--exit-at-end",
            "--wait-clients",
            "1",
        ],
    );
    let mut stalled = std::net::TcpStream::connect(d.gpsd()).unwrap();
    stalled.write_all(b"?WATCH={\"raw\":1}\n").unwrap();
    let t0 = Instant::now();
    let (status, log) = d.wait();
    assert!(status.success(), "{log}");
    // every epoch of the log solved (as `coastnav replay` counts them)
    assert_eq!(stopped_count(&log, "epochs"), 562, "{log}");
    assert!(stopped_count(&log, "dropped messages") > 0, "{log}");
    assert!(log.contains("is too slow:"), "{log}");
    let status_line = log.lines().find(|l| l.starts_with("coastnav: stopped")).unwrap();
    println!(
        "stalled raw 1 client: whole log in {:.2} s; {status_line}",
        t0.elapsed().as_secs_f64()
    );
    drop(stalled);
}

/// A receiver shared over TCP (a loopback listener playing str2str): its
/// frames and sentences reach a `raw` 2 watcher byte for byte, as a serial or
/// replayed receiver's do.
#[test]
fn a_tcp_receivers_bytes_pass_through() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes, _) = log_with_nmea(dir.path(), 10);
    let expected: Vec<u8> = packets(&bytes)
        .into_iter()
        .flat_map(|p| match p {
            Packet::Frame(b) | Packet::Sentence(b) => b,
        })
        .collect();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let d = Daemon::serving(
        &format!("tcp:{addr}"),
        dir.path(),
        "127.0.0.1:0",
        &["--wait-clients", "1"],
    );
    let mut watcher = std::net::TcpStream::connect(d.gpsd()).unwrap();
    watcher.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    watcher.write_all(b"?WATCH={\"raw\":2}\n").unwrap();
    // the daemon connects once its watcher is in
    let mut receiver = accept_within(&listener);
    receiver.write_all(&bytes).unwrap();
    let (mut got, mut buf) = (Vec::new(), [0u8; 65536]);
    let deadline = Instant::now() + RUN_LIMIT;
    while Instant::now() < deadline
        && !(got.windows(8).any(|w| w == b"\"WATCH\",") && after_watch(&got).len() >= expected.len())
    {
        match watcher.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!(after_watch(&got), expected);
    let (status, log) = d.terminate();
    assert!(status.success(), "{log}");
}

/// gpsd's `gpsrinex` against coastnav: it builds a RINEX 3 observation file from
/// the RAW class alone, so each of its observations must be the receiver's own
/// measurement, here checked against coastnav's decoder on the same bytes.
#[test]
fn gpsrinex_writes_the_receivers_measurements_from_our_raw() {
    use coastnav_core::ingest::rinex::obs::ObsReader;
    use coastnav_core::ingest::ubx::UbxDecoder;
    use coastnav_core::obs::IngestEvent;

    const EPOCHS: usize = 60;
    let gpsrinex = common::require_tool(
        "gpsrinex_writes_the_receivers_measurements_from_our_raw",
        "gpsrinex",
        "gpsd-clients",
    )
    .expect("gpsrinex (gpsd-clients) is installed here");
    let dir = tempfile::tempdir().unwrap();
    let bytes = common::data_bytes(COLD_START);
    let ubx = dir.path().join("coldstart.ubx");
    std::fs::write(&ubx, &bytes).unwrap();
    let d = replay(&ubx, dir.path(), 1);
    let rinex = dir.path().join("gpsrinex.obs");
    let args = [
        "-n",
        &EPOCHS.to_string(),
        "-i",
        "1",
        "-f",
        rinex.to_str().unwrap(),
        d.gpsd(),
    ]
    .map(String::from);
    output_of(
        gpsrinex.to_str().unwrap(),
        &args.each_ref().map(String::as_str),
        RUN_LIMIT,
    );
    let (status, log) = d.wait();
    assert!(status.success(), "{log}");
    let written: Vec<_> = ObsReader::open(&rinex)
        .unwrap_or_else(|e| panic!("gpsrinex's file: {e}"))
        .map(|e| e.unwrap())
        .collect();
    assert_eq!(written.len(), EPOCHS);
    let mut decoder = UbxDecoder::new();
    let mut events = Vec::new();
    decoder.push(&bytes, &mut events);
    decoder.finish(&mut events);
    let fed: Vec<_> = events
        .into_iter()
        .filter_map(|e| match e {
            IngestEvent::Observations(o) => Some(o),
            _ => None,
        })
        .collect();
    let mut compared = 0;
    for e in &written {
        let f = fed
            .iter()
            .find(|f| f.time.diff_s(&e.time).abs() < 1e-6)
            .unwrap_or_else(|| panic!("gpsrinex epoch {:?} is not one of the log's", e.time));
        assert!(!e.sats.is_empty());
        for s in &e.sats {
            let r = f
                .sats
                .iter()
                .find(|r| r.sat == s.sat && r.signal == s.signal)
                .unwrap_or_else(|| panic!("{} {:?}: not in the log's epoch", s.sat, s.signal));
            // RINEX's three decimals
            assert!((s.pseudorange_m - r.pseudorange_m).abs() <= 5e-4, "{}", s.sat);
            if let (Some(a), Some(b)) = (s.carrier_cycles, r.carrier_cycles) {
                assert!((a - b).abs() <= 5e-4, "{}", s.sat);
            }
            compared += 1;
        }
    }
    // the cold start's epochs after the first fixes hold 15-20 GPS and Galileo satellites
    assert!(compared >= 10 * EPOCHS, "{compared} observations compared");
}
