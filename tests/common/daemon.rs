//! Running the real `coastnav run` from tests and benchmarks: start it, wait
//! for it to serve, read its log, measure it, stop it. Included with `#[path]`
//! (tests/daemon.rs, benches/latency.rs), not through `common`.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serialport::SerialPort;

pub const STARTUP: Duration = Duration::from_secs(30);
pub const RUN_LIMIT: Duration = Duration::from_secs(60);

/// `coastnav run ARGS` started, its stderr piped (and `RUST_LOG` unset).
pub fn spawn_run(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .arg("run")
        .args(args)
        .env_remove("RUST_LOG")
        .stderr(Stdio::piped())
        .spawn()
        .expect("start coastnav run")
}

/// A running `coastnav run`, its stderr collected.
pub struct Daemon {
    pub child: Child,
    pub stderr: Arc<Mutex<String>>,
    gpsd: Option<String>,
}

impl Daemon {
    pub fn start(args: &[&str]) -> Daemon {
        let mut child = spawn_run(args);
        let stderr = Arc::new(Mutex::new(String::new()));
        let (ready_tx, ready_rx) = mpsc::channel();
        let pipe = child.stderr.take().unwrap();
        let log = stderr.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                if line.starts_with("coastnav: serving") {
                    let _ = ready_tx.send(line.clone());
                }
                log.lock().unwrap().push_str(&(line + "\n"));
            }
        });
        let ready = ready_rx
            .recv_timeout(STARTUP)
            .unwrap_or_else(|_| panic!("daemon not serving: {}", stderr.lock().unwrap()));
        let gpsd = ready
            .split(" and gpsd ")
            .nth(1)
            .filter(|a| *a != "off")
            .map(String::from);
        Daemon { child, stderr, gpsd }
    }

    /// `coastnav run --source SOURCE --socket DIR/coastnav.sock --gpsd GPSD EXTRA...`:
    /// the shape of most daemon tests (`gpsd` "127.0.0.1:0" or "off").
    pub fn serving(source: &str, dir: &Path, gpsd: &str, extra: &[&str]) -> Daemon {
        let sock = dir.join("coastnav.sock");
        let args = [
            &["--source", source, "--socket", sock.to_str().unwrap(), "--gpsd", gpsd][..],
            extra,
        ]
        .concat();
        Daemon::start(&args)
    }

    /// Its stderr so far.
    pub fn log(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    pub fn gpsd(&self) -> &str {
        self.gpsd.as_deref().expect("gpsd on")
    }

    /// Wait for the exit; its status and all of stderr.
    pub fn wait(mut self) -> (ExitStatus, String) {
        let status = wait_with_limit(&mut self.child, RUN_LIMIT);
        // the reader thread ends with the pipe
        let deadline = Instant::now() + Duration::from_secs(5);
        while !self.stderr.lock().unwrap().contains("coastnav: stopped") && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let text = self.stderr.lock().unwrap().clone();
        (status, text)
    }

    pub fn terminate(self) -> (ExitStatus, String) {
        let ok = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        self.wait()
    }

    pub fn rss_kb(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn wait_with_limit(child: &mut Child, limit: Duration) -> ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "process did not exit within {limit:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A pty pair and the slave's path. Both ends are close-on-exec: `pair()`
/// opens them without it, and a daemon started meanwhile (by this test or one
/// beside it) would otherwise hold the master open, so that closing it here
/// would never hang up the slave.
pub fn pty() -> (serialport::TTYPort, serialport::TTYPort, PathBuf) {
    let (master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    let cloexec = |p: serialport::TTYPort| p.try_clone_native().expect("dup the pty with FD_CLOEXEC");
    (cloexec(master), cloexec(slave), PathBuf::from(name))
}

pub fn wait_for_log(d: &Daemon, needle: &str, count: usize) {
    let deadline = Instant::now() + STARTUP;
    while d.stderr.lock().unwrap().matches(needle).count() < count {
        assert!(
            Instant::now() < deadline,
            "no {needle:?} x{count} in: {}",
            d.stderr.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Connect, retrying while the listener comes up (bounded).
pub fn retry<T>(mut f: impl FnMut() -> std::io::Result<T>) -> T {
    let deadline = Instant::now() + STARTUP;
    loop {
        match f() {
            Ok(s) => return s,
            Err(e) if Instant::now() > deadline => panic!("cannot connect: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

pub fn unix(path: &Path) -> UnixStream {
    let s = retry(|| UnixStream::connect(path));
    s.set_read_timeout(Some(RUN_LIMIT)).unwrap();
    s
}

/// The next connection on `listener` within the start-up bound.
pub fn accept_within(listener: &std::net::TcpListener) -> std::net::TcpStream {
    listener.set_nonblocking(true).unwrap();
    let deadline = Instant::now() + STARTUP;
    loop {
        match listener.accept() {
            Ok((conn, _)) => {
                conn.set_nonblocking(false).unwrap();
                return conn;
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => panic!("no connection from the daemon: {e}"),
        }
    }
}
