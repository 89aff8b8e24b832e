//! Live sources, receiver set-up and the raw recorder, against ptys, loopback
//! TCP and temp dirs. Every wait is bounded on the events channel (or on the
//! recorder's injected clock): no sleep-and-hope.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use coastnav_core::ubx::{frame, ACK_ACK, ACK_NAK, NAV_PVT};
use coastnav_daemon::record::{RecordConfig, RecordError, Recorder};
use coastnav_daemon::source::serial::{run_serial_with, SerialStream};
use coastnav_daemon::source::supervise::Supervision;
use coastnav_daemon::source::tcp::run_tcp_with;
use coastnav_daemon::source::ubx_setup::{self, Generation, SetupError, SetupMode};
use coastnav_daemon::source::SourceEvent;
use rand::{Rng, RngCore, SeedableRng};
use serialport::{SerialPort, TTYPort};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{mpsc, watch};

/// The cold-start u-blox log, stored gzipped in tests/data.
const LOG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz"
);
/// Longest wait for any one event; a healthy run takes milliseconds.
const EVENT_WAIT: Duration = Duration::from_secs(10);

/// Fast retries, so reconnection tests take well under a second of backoff.
fn quick(silence_timeout_s: f64) -> Supervision {
    Supervision {
        backoff_initial_s: 0.05,
        backoff_max_s: 0.2,
        silence_timeout_s,
        connect_timeout_s: 5.0,
    }
}

struct Source {
    rx: mpsc::Receiver<SourceEvent>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<()>,
}

impl Source {
    fn serial(path: PathBuf, setup: Option<(SetupMode, u16)>, policy: Supervision) -> Self {
        let (tx, rx) = mpsc::channel(64);
        let (stop, shutdown) = watch::channel(false);
        let task = tokio::spawn(async move { run_serial_with(&path, 115_200, setup, &policy, tx, shutdown).await });
        Source { rx, stop, task }
    }

    fn tcp(addr: String, policy: Supervision) -> Self {
        let (tx, rx) = mpsc::channel(64);
        let (stop, shutdown) = watch::channel(false);
        let task = tokio::spawn(async move { run_tcp_with(&addr, &policy, tx, shutdown).await });
        Source { rx, stop, task }
    }

    async fn next(&mut self) -> SourceEvent {
        tokio::time::timeout(EVENT_WAIT, self.rx.recv())
            .await
            .expect("no source event within the bound")
            .expect("source task ended")
    }

    async fn up(&mut self) -> String {
        match self.next().await {
            SourceEvent::Up(what) => what,
            other => panic!("expected Up, got {other:?}"),
        }
    }

    async fn down(&mut self) -> String {
        match self.next().await {
            SourceEvent::Down(why) => why,
            other => panic!("expected Down, got {other:?}"),
        }
    }

    /// Exactly `n` bytes of `Bytes` events (more, or any other event, fails).
    async fn bytes(&mut self, n: usize) -> Vec<u8> {
        let mut got = Vec::new();
        while got.len() < n {
            match self.next().await {
                SourceEvent::Bytes(b) => got.extend(b),
                other => panic!("after {} of {n} bytes: {other:?}", got.len()),
            }
        }
        assert_eq!(got.len(), n, "more bytes than sent");
        got
    }

    /// Stop, and the task ends promptly.
    async fn stop(self) {
        self.stop.send(true).unwrap();
        tokio::time::timeout(EVENT_WAIT, self.task).await.unwrap().unwrap();
    }
}

fn pty() -> (TTYPort, TTYPort, PathBuf) {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    master.set_timeout(Duration::from_secs(5)).unwrap();
    let name = slave.name().expect("slave name");
    (master, slave, PathBuf::from(name))
}

fn real_log(max_bytes: usize) -> Vec<u8> {
    let mut data = coastnav_core::ingest::gzip::gunzip(&std::fs::read(LOG).expect("UBX log")).expect("gunzip UBX log");
    data.truncate(max_bytes);
    data
}

/// Write `data` into a pty master from a thread, in chunks paced like a UART at
/// `baud` (10 bits a byte), as a receiver would deliver it.
fn feed(mut master: TTYPort, data: Vec<u8>, baud: u32) -> std::thread::JoinHandle<TTYPort> {
    std::thread::spawn(move || {
        const CHUNK: usize = 512;
        let per_chunk = Duration::from_secs_f64(CHUNK as f64 * 10.0 / baud as f64);
        let start = Instant::now();
        for (i, chunk) in data.chunks(CHUNK).enumerate() {
            master.write_all(chunk).expect("write to pty master");
            if let Some(wait) = (start + per_chunk * (i as u32 + 1)).checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        master
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_delivers_a_real_log_byte_for_byte() {
    let (master, _slave, path) = pty();
    let mut src = Source::serial(path, None, quick(5.0));
    assert!(src.up().await.contains("115200 baud"));
    let data = real_log(100_000);
    let feeder = feed(master, data.clone(), 115_200);
    let got = src.bytes(data.len()).await;
    assert!(got == data, "bytes differ from the log");
    let _master = feeder.join().unwrap();
    src.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_unplug_and_replug_through_a_symlink() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttyGNSS");
    let (mut master, slave, slave_path) = pty();
    std::os::unix::fs::symlink(&slave_path, &link).unwrap();
    let mut src = Source::serial(link.clone(), None, quick(5.0));
    src.up().await;
    let first = real_log(20_000);
    master.write_all(&first).unwrap();
    assert!(src.bytes(first.len()).await == first);

    // Unplug: the device goes away under the open port.
    drop(master);
    drop(slave);
    let why = src.down().await;
    // A hang-up: EIO/POLLHUP on Linux ("read error"), end of stream elsewhere.
    assert!(why.contains("read error") || why == "end of stream", "{why}");

    // Replug: a new device at the same (symlinked) path.
    let (mut master, _slave, slave_path) = pty();
    let tmp = dir.path().join("ttyGNSS.new");
    std::os::unix::fs::symlink(&slave_path, &tmp).unwrap();
    std::fs::rename(&tmp, &link).unwrap();
    src.up().await;
    let second = b"\xb5\x62after replug".to_vec();
    master.write_all(&second).unwrap();
    assert_eq!(src.bytes(second.len()).await, second);
    src.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_silence_is_down_then_retried() {
    let (mut master, _slave, path) = pty();
    // the silence is timed from the port's opening, which is before `up` reaches
    // the test (under load, by more than the timeout): time it from before the start
    let t0 = Instant::now();
    let mut src = Source::serial(path, None, quick(0.3));
    src.up().await;
    let why = src.down().await;
    assert!(why.starts_with("silent"), "{why}");
    assert!(t0.elapsed() >= Duration::from_millis(300));
    // Reconnects (the device is still there) and streams again.
    src.up().await;
    master.write_all(b"back").unwrap();
    assert_eq!(src.bytes(4).await, b"back");
    src.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missing_serial_device_is_waited_for() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttyLATER");
    let mut src = Source::serial(link.clone(), None, quick(5.0));
    // Nothing to open yet: no event, the source keeps retrying.
    assert!(tokio::time::timeout(Duration::from_millis(300), src.rx.recv())
        .await
        .is_err());
    let (mut master, _slave, slave_path) = pty();
    std::os::unix::fs::symlink(&slave_path, &link).unwrap();
    src.up().await;
    master.write_all(b"hello").unwrap();
    assert_eq!(src.bytes(5).await, b"hello");
    src.stop().await;
}

async fn bind(port: u16) -> tokio::net::TcpListener {
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_reuseaddr(true).unwrap();
    socket.bind(([127, 0, 0, 1], port).into()).unwrap();
    socket.listen(4).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tcp_streams_reconnects_and_resumes() {
    let listener = bind(0).await;
    let port = listener.local_addr().unwrap().port();
    let mut data = vec![0u8; 300_000];
    rand_chacha::ChaCha8Rng::seed_from_u64(7).fill_bytes(&mut data);

    let sent = data.clone();
    let server = tokio::spawn(async move {
        let (mut conn, _) = listener.accept().await.unwrap();
        // Gone entirely (not just this connection) until it comes back below.
        drop(listener);
        conn.write_all(&sent).await.unwrap();
    });
    let mut src = Source::tcp(format!("127.0.0.1:{port}"), quick(5.0));
    assert!(src.up().await.contains(&port.to_string()));
    assert!(src.bytes(data.len()).await == data);
    server.await.unwrap();
    assert_eq!(src.down().await, "end of stream");

    let listener = bind(port).await;
    let (mut conn, _) = tokio::time::timeout(EVENT_WAIT, listener.accept())
        .await
        .unwrap()
        .unwrap();
    src.up().await;
    conn.write_all(b"resumed").await.unwrap();
    assert_eq!(src.bytes(7).await, b"resumed");
    src.stop().await;
}

// --- receiver set-up --------------------------------------------------------

/// Hand-computed frames (Python, independent of the code under test) at 1000 ms:
/// CFG-VALSET RAWX, SFRBX, NAV-PVT, RATE-MEAS; CFG-MSG RAWX, SFRBX, NAV-PVT, CFG-RATE.
const F9_FRAMES: [&[u8]; 4] = [
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x0e, 0x00, 0x00, 0x01, 0x00, 0x00, 0xa7, 0x02, 0x91, 0x20, 0x01, 0xa5, 0x02, 0x91,
        0x20, 0x01, 0x53, 0xbe,
    ],
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x0e, 0x00, 0x00, 0x01, 0x00, 0x00, 0x34, 0x02, 0x91, 0x20, 0x01, 0x32, 0x02, 0x91,
        0x20, 0x01, 0x6d, 0x01,
    ],
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x0e, 0x00, 0x00, 0x01, 0x00, 0x00, 0x09, 0x00, 0x91, 0x20, 0x01, 0x07, 0x00, 0x91,
        0x20, 0x01, 0x13, 0x62,
    ],
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x0a, 0x00, 0x00, 0x01, 0x00, 0x00, 0x01, 0x00, 0x21, 0x30, 0xe8, 0x03, 0xd8, 0xc4,
    ],
];
const M8_FRAMES: [&[u8]; 4] = [
    &[
        0xb5, 0x62, 0x06, 0x01, 0x08, 0x00, 0x02, 0x15, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00, 0x28, 0x4e,
    ],
    &[
        0xb5, 0x62, 0x06, 0x01, 0x08, 0x00, 0x02, 0x13, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00, 0x26, 0x40,
    ],
    &[
        0xb5, 0x62, 0x06, 0x01, 0x08, 0x00, 0x01, 0x07, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00, 0x19, 0xe4,
    ],
    &[
        0xb5, 0x62, 0x06, 0x08, 0x06, 0x00, 0xe8, 0x03, 0x01, 0x00, 0x01, 0x00, 0x01, 0x39,
    ],
];

/// The signal sets, widest first (X20, F9, single band), made independently with
/// pyubx2 1.2's `UBXMessage.config_set(1, 0, [(key, 1), ...])` (RAM layer), keys from
/// its configuration database (the u-blox interface descriptions' CFG-SIGNAL
/// tables): X20 with BeiDou B3I beside B1I, F9 with B2I, the engine's pairs.
const SIGNAL_FRAMES: [&[u8]; 3] = [
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x4a, 0x00, 0x00, 0x01, 0x00, 0x00, 0x1f, 0x00, 0x31, 0x10, 0x01, 0x01, 0x00, 0x31,
        0x10, 0x01, 0x03, 0x00, 0x31, 0x10, 0x01, 0x04, 0x00, 0x31, 0x10, 0x01, 0x21, 0x00, 0x31, 0x10, 0x01, 0x07,
        0x00, 0x31, 0x10, 0x01, 0x09, 0x00, 0x31, 0x10, 0x01, 0x0a, 0x00, 0x31, 0x10, 0x01, 0x22, 0x00, 0x31, 0x10,
        0x01, 0x0d, 0x00, 0x31, 0x10, 0x01, 0x10, 0x00, 0x31, 0x10, 0x01, 0x24, 0x00, 0x31, 0x10, 0x01, 0x12, 0x00,
        0x31, 0x10, 0x01, 0x15, 0x00, 0x31, 0x10, 0x01, 0x63, 0x35,
    ],
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x40, 0x00, 0x00, 0x01, 0x00, 0x00, 0x1f, 0x00, 0x31, 0x10, 0x01, 0x01, 0x00, 0x31,
        0x10, 0x01, 0x03, 0x00, 0x31, 0x10, 0x01, 0x21, 0x00, 0x31, 0x10, 0x01, 0x07, 0x00, 0x31, 0x10, 0x01, 0x0a,
        0x00, 0x31, 0x10, 0x01, 0x22, 0x00, 0x31, 0x10, 0x01, 0x0d, 0x00, 0x31, 0x10, 0x01, 0x0e, 0x00, 0x31, 0x10,
        0x01, 0x24, 0x00, 0x31, 0x10, 0x01, 0x12, 0x00, 0x31, 0x10, 0x01, 0x15, 0x00, 0x31, 0x10, 0x01, 0xc6, 0xdf,
    ],
    &[
        0xb5, 0x62, 0x06, 0x8a, 0x2c, 0x00, 0x00, 0x01, 0x00, 0x00, 0x1f, 0x00, 0x31, 0x10, 0x01, 0x01, 0x00, 0x31,
        0x10, 0x01, 0x21, 0x00, 0x31, 0x10, 0x01, 0x07, 0x00, 0x31, 0x10, 0x01, 0x22, 0x00, 0x31, 0x10, 0x01, 0x0d,
        0x00, 0x31, 0x10, 0x01, 0x24, 0x00, 0x31, 0x10, 0x01, 0x12, 0x00, 0x31, 0x10, 0x01, 0x7a, 0xf6,
    ],
];

#[test]
fn setup_messages_are_byte_exact() {
    for (generation, expected) in [(Generation::F9, F9_FRAMES), (Generation::M8, M8_FRAMES)] {
        let got = ubx_setup::messages(generation, 1000);
        assert_eq!(got.len(), expected.len());
        for (msg, want) in got.iter().zip(expected) {
            assert_eq!(msg.frame, want, "{}", msg.name);
        }
    }
    let signals = ubx_setup::signal_messages(Generation::F9);
    assert_eq!(signals.len(), SIGNAL_FRAMES.len());
    for (msg, want) in signals.iter().zip(SIGNAL_FRAMES) {
        assert_eq!(msg.frame, want, "{}", msg.name);
    }
    assert!(ubx_setup::signal_messages(Generation::M8).is_empty());
    assert_eq!(
        frame(ACK_ACK, &[0x06, 0x8a]),
        [0xb5, 0x62, 0x05, 0x01, 0x02, 0x00, 0x06, 0x8a, 0x98, 0xc1]
    );
}

/// How the fake receiver answers one configuration frame.
#[derive(Clone, Copy)]
enum Answer {
    Ack,
    Nak,
}

/// Some of what a receiver outputs unasked: NMEA and a NAV-PVT.
fn chatter() -> Vec<u8> {
    let mut out = b"$GNGGA,,,,,,0,00,99.99,,,,,,*56\r\n".to_vec();
    out.extend(frame(NAV_PVT, &[0u8; 92]));
    out
}

/// What a fake receiver returns: its port, everything it wrote, every frame it got.
type Faked = (SerialStream, Vec<u8>, Vec<Vec<u8>>);

/// A fake u-blox on a pty master: for each complete UBX frame it receives, chatter
/// then the answer `answer(frame)`; after `frames` frames it returns.
/// (A silent receiver is just a master nobody writes to.)
async fn fake_receiver(master: TTYPort, answer: impl Fn(&[u8]) -> Answer, frames: usize) -> Faked {
    let mut port = SerialStream::from_port(master).unwrap();
    let (mut inbox, mut written, mut received) = (Vec::new(), Vec::new(), Vec::new());
    let mut buf = [0u8; 512];
    while received.len() < frames {
        let n = port.read(&mut buf).await.unwrap();
        inbox.extend_from_slice(&buf[..n]);
        while inbox.len() >= 8 && inbox.len() >= 8 + u16::from_le_bytes([inbox[4], inbox[5]]) as usize {
            let len = 8 + u16::from_le_bytes([inbox[4], inbox[5]]) as usize;
            let msg: Vec<u8> = inbox.drain(..len).collect();
            let mut reply = chatter();
            match answer(&msg) {
                Answer::Ack => reply.extend(frame(ACK_ACK, &msg[2..4])),
                Answer::Nak => reply.extend(frame(ACK_NAK, &msg[2..4])),
            }
            port.write_all(&reply).await.unwrap();
            written.extend(reply);
            received.push(msg);
        }
    }
    (port, written, received)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setup_succeeds_when_every_message_is_acked() {
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, |_| Answer::Ack, 5));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let mut passthrough = Vec::new();
    let report = ubx_setup::setup(&mut port, Generation::F9, 1000, &mut passthrough)
        .await
        .unwrap();
    assert_eq!(report.generation, Generation::F9);
    // the four messages, then the widest signal set, taken at once
    assert_eq!(report.acked.len(), 5);
    assert!(report.acked[4].ends_with("(X20)"), "{:?}", report.acked);
    assert!(report.declined.is_empty());
    let (_master, written, received) = fake.await.unwrap();
    assert_eq!(received[4], SIGNAL_FRAMES[0]);
    // Everything the receiver said meanwhile is kept, in order, for the engine.
    assert_eq!(passthrough, written);
}

/// A receiver that NAKs every signal set naming a key in `lacks` (the 4-byte
/// little-endian key ID inside the frame), ACKs everything else.
fn lacking(lacks: &'static [[u8; 4]]) -> impl Fn(&[u8]) -> Answer {
    move |f: &[u8]| {
        if lacks.iter().any(|k| f.windows(4).any(|w| w == k)) {
            Answer::Nak
        } else {
            Answer::Ack
        }
    }
}

/// CFG-SIGNAL-GPS_L5_ENA and CFG-SIGNAL-GPS_L2C_ENA, as they appear in a frame.
const L5_KEY: [u8; 4] = [0x04, 0x00, 0x31, 0x10];
const L2C_KEY: [u8; 4] = [0x03, 0x00, 0x31, 0x10];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setup_takes_the_widest_signal_set_the_receiver_has() {
    // an F9P (no L5): refuses the X20 set, takes the F9 one
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, lacking(&[L5_KEY]), 6));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let report = ubx_setup::setup(&mut port, Generation::F9, 1000, &mut Vec::new())
        .await
        .unwrap();
    let (_, _, received) = fake.await.unwrap();
    assert_eq!(received[4..], SIGNAL_FRAMES[..2]);
    assert_eq!(report.acked.len(), 5);
    assert!(report.acked[4].ends_with("(F9)"), "{:?}", report.acked);
    assert_eq!(report.declined.len(), 1);
    assert!(report.declined[0].ends_with("(X20)"));

    // an M10 (one band): refuses both dual-band sets, takes the single-band one
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, lacking(&[L5_KEY, L2C_KEY]), 7));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let report = ubx_setup::setup(&mut port, Generation::F9, 1000, &mut Vec::new())
        .await
        .unwrap();
    let (_, _, received) = fake.await.unwrap();
    assert_eq!(received[4..], SIGNAL_FRAMES);
    assert!(report.acked[4].ends_with("(single band)"), "{:?}", report.acked);
    assert_eq!(report.declined.len(), 2);

    // one that takes no signal set at all: set up still, with its own signals
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, lacking(&[[0x1f, 0x00, 0x31, 0x10]]), 7));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let report = ubx_setup::setup(&mut port, Generation::F9, 1000, &mut Vec::new())
        .await
        .unwrap();
    fake.await.unwrap();
    assert_eq!(report.acked.len(), 4);
    assert_eq!(report.declined.len(), 3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setup_names_the_message_the_receiver_rejects() {
    let (master, _slave, path) = pty();
    let rejected = ubx_setup::messages(Generation::F9, 1000)[2].clone();
    let target = rejected.frame.clone();
    let fake = tokio::spawn(fake_receiver(
        master,
        move |f| if f == target { Answer::Nak } else { Answer::Ack },
        3,
    ));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let err = ubx_setup::setup(&mut port, Generation::F9, 1000, &mut Vec::new())
        .await
        .unwrap_err();
    assert!(
        matches!(err, SetupError::Nak { message } if message == rejected.name),
        "{err}"
    );
    assert!(err.to_string().contains("CFG-MSGOUT-UBX_NAV_PVT"), "{err}");
    fake.await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setup_times_out_on_a_silent_receiver() {
    let (_master, _slave, path) = pty();
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let t0 = Instant::now();
    let err = ubx_setup::setup(&mut port, Generation::M8, 1000, &mut Vec::new())
        .await
        .unwrap_err();
    let waited = t0.elapsed();
    assert!(
        matches!(
            err,
            SetupError::Timeout {
                message: "CFG-MSG UBX-RXM-RAWX",
                ..
            }
        ),
        "{err}"
    );
    assert!(waited >= Duration::from_millis(ubx_setup::ACK_TIMEOUT_MS) && waited < Duration::from_secs(3));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setup_falls_back_to_m8_messages_when_valset_is_refused() {
    let (master, _slave, path) = pty();
    // An M8: NAKs CFG-VALSET (0x06 0x8a), takes CFG-MSG and CFG-RATE.
    let fake = tokio::spawn(fake_receiver(
        master,
        |f| {
            if f[2..4] == [0x06, 0x8a] {
                Answer::Nak
            } else {
                Answer::Ack
            }
        },
        5,
    ));
    let mut port = SerialStream::open(&path, 115_200).unwrap();
    let report = ubx_setup::setup_any(&mut port, 1000, &mut Vec::new()).await.unwrap();
    assert_eq!(report.generation, Generation::M8);
    fake.await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_source_sets_up_the_receiver_and_forwards_every_byte() {
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, |_| Answer::Ack, 5));
    let mut src = Source::serial(path, Some((SetupMode::Auto, 1000)), quick(5.0));
    let (mut port, mut written, received) = fake.await.unwrap();
    assert_eq!(received[..4], F9_FRAMES);
    assert_eq!(received[4], SIGNAL_FRAMES[0]);
    assert!(src.up().await.contains("receiver set up (F9"));
    port.write_all(b"after set-up").await.unwrap();
    written.extend(b"after set-up");
    assert_eq!(src.bytes(written.len()).await, written);
    src.stop().await;
}

/// `setup=m8`: the serial source sends exactly the four M8 frames, never a
/// CFG-VALSET, and streams once they are acknowledged.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_source_with_setup_m8_sends_only_the_m8_frames() {
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, |_| Answer::Ack, 4));
    let mut src = Source::serial(path, Some((SetupMode::Only(Generation::M8), 1000)), quick(5.0));
    let (mut port, mut written, received) = fake.await.unwrap();
    assert_eq!(received, M8_FRAMES);
    assert!(src.up().await.contains("receiver set up (M8"));
    assert_eq!(nothing_more(&mut port).await, b"");
    port.write_all(b"after set-up").await.unwrap();
    written.extend(b"after set-up");
    assert_eq!(src.bytes(written.len()).await, written);
    src.stop().await;
}

/// `setup=f9` on a receiver that refuses CFG-VALSET: no M8 fallback. The source
/// streams after the one refused frame (`Up` comes once set-up is over, so
/// anything more would already be waiting on the pty).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serial_source_with_setup_f9_does_not_fall_back() {
    let (master, _slave, path) = pty();
    let fake = tokio::spawn(fake_receiver(master, |_| Answer::Nak, 1));
    let mut src = Source::serial(path, Some((SetupMode::Only(Generation::F9), 1000)), quick(5.0));
    let (mut port, written, received) = fake.await.unwrap();
    assert_eq!(received, F9_FRAMES[..1]);
    let up = src.up().await;
    assert!(!up.contains("set up"), "{up}");
    assert_eq!(nothing_more(&mut port).await, b"");
    assert_eq!(src.bytes(written.len()).await, written);
    src.stop().await;
}

/// Whatever is already waiting on the port, without waiting for more. (A frame
/// of a wrong fallback would have been written a whole ACK timeout before `Up`.)
async fn nothing_more(port: &mut SerialStream) -> Vec<u8> {
    let mut buf = [0u8; 512];
    match tokio::time::timeout(Duration::ZERO, port.read(&mut buf)).await {
        Ok(r) => buf[..r.unwrap()].to_vec(),
        Err(_) => Vec::new(),
    }
}

// --- recorder ---------------------------------------------------------------

fn config(dir: &Path, max_bytes: Option<u64>, max_age_s: Option<f64>) -> RecordConfig {
    RecordConfig {
        dir: dir.to_path_buf(),
        max_bytes,
        max_age_s,
    }
}

#[test]
fn recorder_rotation_keeps_every_byte_in_order() {
    const MB: u64 = 1 << 20;
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut data = vec![0u8; 3 * MB as usize];
    rng.fill_bytes(&mut data);
    let t0 = Instant::now();
    let mut rec = Recorder::open(config(dir.path(), Some(MB), None), t0).unwrap();
    let mut created: Vec<PathBuf> = vec![rec.current_path().unwrap().to_path_buf()];
    let mut at = 0;
    while at < data.len() {
        let n = rng.gen_range(1..=8192).min(data.len() - at);
        rec.write(&data[at..at + n], t0).unwrap();
        at += n;
        let path = rec.current_path().unwrap();
        if created.last().map(PathBuf::as_path) != Some(path) {
            created.push(path.to_path_buf());
        }
    }
    rec.close().unwrap();

    assert!(created.len() >= 3, "{created:?}");
    let mut on_disk: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    on_disk.sort();
    assert_eq!(on_disk, created, "names sort in creation order");
    let mut joined = Vec::new();
    for path in &created {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() as u64 <= MB, "{}: {} bytes", path.display(), bytes.len());
        joined.extend(bytes);
    }
    assert!(joined == data, "recorded bytes differ");
}

#[test]
fn recorder_flushes_within_a_second() {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let mut rec = Recorder::open(config(dir.path(), None, None), t0).unwrap();
    let path = rec.current_path().unwrap().to_path_buf();
    rec.write(b"RAWX epoch", t0).unwrap();
    assert!(std::fs::read(&path).unwrap().is_empty(), "buffered, not yet written");
    rec.flush_if_due(t0 + Duration::from_millis(500)).unwrap();
    assert!(std::fs::read(&path).unwrap().is_empty(), "not due before 1 s");
    rec.flush_if_due(t0 + Duration::from_millis(1100)).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"RAWX epoch");
}

#[test]
fn recorder_rotates_by_age_and_reopens_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let mut rec = Recorder::open(config(dir.path(), None, Some(60.0)), t0).unwrap();
    let first = rec.current_path().unwrap().to_path_buf();
    rec.write(b"one", t0).unwrap();
    rec.write(b"two", t0 + Duration::from_secs(59)).unwrap();
    rec.write(b"three", t0 + Duration::from_secs(60)).unwrap();
    let second = rec.current_path().unwrap().to_path_buf();
    rec.reopen(t0 + Duration::from_secs(61)).unwrap();
    let third = rec.current_path().unwrap().to_path_buf();
    rec.write(b"four", t0 + Duration::from_secs(61)).unwrap();
    drop(rec);
    assert!(first != second && second != third && first != third);
    assert_eq!(std::fs::read(&first).unwrap(), b"onetwo");
    assert_eq!(std::fs::read(&second).unwrap(), b"three");
    assert_eq!(std::fs::read(&third).unwrap(), b"four", "flushed on drop");
}

#[test]
fn recorder_reports_a_bad_directory() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-dir");
    let err = Recorder::open(config(&missing, None, None), Instant::now())
        .err()
        .unwrap();
    assert!(matches!(err, RecordError::Dir { .. }), "{err}");
    assert!(err.to_string().contains("no-such-dir"), "{err}");

    let file = dir.path().join("a-file");
    std::fs::write(&file, b"").unwrap();
    let err = Recorder::open(config(&file, None, None), Instant::now()).err().unwrap();
    assert!(err.to_string().contains("not a directory"), "{err}");
}
