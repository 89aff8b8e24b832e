//! Real gpsd beside `coastnav run` in tests: Debian's gpsd 3.22 started on a
//! pty (`-N -n -b`: foreground, no waiting for a client, read-only so it never
//! writes to the "receiver"), a u-blox log fed to ptys at its real pace, and
//! clients that collect what a daemon sends. Included with `#[path]` beside
//! `common/daemon.rs` (tests/gpsd_conformance.rs, tests/gpsd_clients.rs).
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use coastnav_core::ubx::{RXM_RAWX, SYNC};

use crate::harness::{retry, RUN_LIMIT};

/// Where Debian installs the daemon (package `gpsd`; `.ci/run` installs it).
pub const GPSD: &str = "/usr/sbin/gpsd";

/// gpsd itself must be there (`.ci/run` installs it): the test fails, naming the package.
pub fn require_gpsd() {
    assert!(
        Path::new(GPSD).is_file(),
        "{GPSD} missing: apt-get install gpsd (.ci/run installs it, without starting the service)"
    );
}

/// Split a UBX stream before every RXM-RAWX frame: one chunk per epoch, as a
/// receiver sends it.
pub fn epochs_of(ubx: &[u8]) -> Vec<&[u8]> {
    let starts: Vec<usize> = (0..ubx.len().saturating_sub(3))
        .filter(|&i| ubx[i..i + 4] == [SYNC[0], SYNC[1], RXM_RAWX.0, RXM_RAWX.1])
        .collect();
    let mut cuts = vec![0];
    cuts.extend(starts.iter().copied().filter(|&s| s > 0));
    cuts.push(ubx.len());
    cuts.windows(2).map(|w| &ubx[w[0]..w[1]]).collect()
}

/// A loopback port free a moment ago (gpsd takes its port as a number).
pub fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// A running gpsd reading `device`, listening on 127.0.0.1:`port`; killed on drop.
pub struct RealGpsd {
    child: Child,
    pub addr: String,
    stderr: Arc<Mutex<String>>,
}

impl RealGpsd {
    pub fn start(device: &Path) -> RealGpsd {
        let port = free_port();
        let mut child = Command::new(GPSD)
            .args(["-N", "-n", "-b", "-S", &port.to_string()])
            .arg(device)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("start {GPSD}: {e}"));
        let stderr = Arc::new(Mutex::new(String::new()));
        let (pipe, log) = (child.stderr.take().unwrap(), stderr.clone());
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                log.lock().unwrap().push_str(&(line + "\n"));
            }
        });
        let addr = format!("127.0.0.1:{port}");
        // listening once a connection is accepted (bounded)
        drop(retry(|| TcpStream::connect(&addr)));
        RealGpsd { child, addr, stderr }
    }

    pub fn log(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }
}

impl Drop for RealGpsd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A client of a gpsd-protocol server: it sends `request` and collects every
/// byte until the server closes or [`Watcher::finish`] is called.
pub struct Watcher {
    stream: TcpStream,
    reader: JoinHandle<Vec<u8>>,
}

impl Watcher {
    /// Connect and send `request` (a WATCH); returns once the daemon has answered
    /// it, so that what the daemon sends from then on (a DEVICE notice when the
    /// source gives its first bytes, say) is this watcher's whatever the load.
    pub fn start(addr: &str, request: &str) -> Watcher {
        let mut stream = retry(|| TcpStream::connect(addr));
        stream.set_read_timeout(Some(RUN_LIMIT)).unwrap();
        stream.write_all(request.as_bytes()).unwrap();
        let mut head = Vec::new();
        let mut buf = [0u8; 4096];
        while !answered(&head) {
            match stream.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => head.extend_from_slice(&buf[..n]),
            }
        }
        let mut rd = stream.try_clone().unwrap();
        let reader = std::thread::spawn(move || {
            let mut all = head;
            let _ = rd.read_to_end(&mut all);
            all
        });
        Watcher { stream, reader }
    }

    /// Hang up; everything received.
    pub fn finish(self) -> Vec<u8> {
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
        self.reader.join().unwrap()
    }
}

/// The WATCH reply line has come whole.
fn answered(bytes: &[u8]) -> bool {
    const WATCH: &[u8] = b"{\"class\":\"WATCH\"";
    bytes
        .windows(WATCH.len())
        .position(|w| w == WATCH)
        .is_some_and(|at| bytes[at..].contains(&b'\n'))
}

/// Write `epochs` into every pty master at one epoch a second (the log's rate),
/// the first at once; each epoch reaches all masters within microseconds.
pub fn feed_at_real_pace(masters: &mut [&mut dyn Write], epochs: &[&[u8]]) {
    let t0 = Instant::now();
    for (k, e) in epochs.iter().enumerate() {
        let due = t0 + Duration::from_secs(k as u64);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        for m in masters.iter_mut() {
            m.write_all(e).unwrap();
            m.flush().unwrap();
        }
    }
}

/// The daemon's lines (CR LF or LF), empty ones dropped.
pub fn lines_of(bytes: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(bytes)
        .lines()
        .map(str::to_string)
        .filter(|l| !l.is_empty())
        .collect()
}

/// `tests/data/<rel>` as a path, for files the tests write next to their data.
pub fn data_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel)
}
