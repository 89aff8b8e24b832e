//! A u-blox receiver on a serial port (`serial:/dev/ttyACM0?baud=115200&setup=auto`).
//!
//! The port is read through tokio's reactor ([`SerialStream`]: the `TTYPort`'s
//! fd in an `AsyncFd`) rather than a `spawn_blocking` read loop: no thread to
//! stop, no read timeout to poll a stop flag with, dropping the stream closes
//! the device at once, and the same value is the `AsyncRead + AsyncWrite` the
//! receiver set-up and the shared reconnect loop ([`supervise`]) take.
//!
//! A missing device is not fatal: a daemon waits for its receiver (it is
//! retried with backoff, and reported once). [`check_device`] is for a CLI that
//! wants to fail fast on a path that does not exist at all.

use std::io::{self, Read, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::pin::Pin;
use std::task::{ready, Context, Poll};
use std::time::Duration;

use serialport::TTYPort;
use tokio::io::unix::AsyncFd;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, ReadBuf};
use tokio::sync::{mpsc, watch};
use tracing::{error, info};

use crate::source::supervise::{supervise, Supervision};
use crate::source::ubx_setup::{self, SetupMode, DEFAULT_RATE_MS};
use crate::source::SourceEvent;

/// A serial device that cannot be used: the receiver port, or the NMEA-out port.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("serial device {path}: {source}")]
    NoDevice {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("serial device {path}: not a character device")]
    NotADevice { path: PathBuf },
}

/// Whether `path` names a character device (following symlinks, as udev's
/// `/dev/serial/by-id/...` are). For a clear error at start-up; the source
/// itself waits for a missing device.
pub fn check_device(path: &Path) -> Result<(), DeviceError> {
    let meta = std::fs::metadata(path).map_err(|source| DeviceError::NoDevice {
        path: path.to_path_buf(),
        source,
    })?;
    if !meta.file_type().is_char_device() {
        return Err(DeviceError::NotADevice {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Stream the receiver on `path` into `tx` until `shutdown` is true; with a
/// `setup` mode, enable RAWX, SFRBX and NAV-PVT at 1 Hz on every (re)connection.
pub async fn run_serial(
    path: &Path,
    baud: u32,
    setup: Option<SetupMode>,
    tx: mpsc::Sender<SourceEvent>,
    shutdown: watch::Receiver<bool>,
) {
    let setup = setup.map(|mode| (mode, DEFAULT_RATE_MS));
    run_serial_with(path, baud, setup, &Supervision::default(), tx, shutdown).await
}

/// [`run_serial`] with a set-up mode and rate in ms (`None`: no set-up) and a
/// supervision policy.
pub async fn run_serial_with(
    path: &Path,
    baud: u32,
    setup: Option<(SetupMode, u16)>,
    policy: &Supervision,
    tx: mpsc::Sender<SourceEvent>,
    mut shutdown: watch::Receiver<bool>,
) {
    let label = format!("serial:{}", path.display());
    let connect = || connect(path, baud, setup);
    supervise(&label, policy, connect, &tx, &mut shutdown).await
}

/// The port after set-up: first what the receiver sent while being set up, then
/// the port itself.
type SetUpPort = tokio::io::Chain<io::Cursor<Vec<u8>>, SerialStream>;

async fn connect(path: &Path, baud: u32, setup: Option<(SetupMode, u16)>) -> io::Result<(SetUpPort, String)> {
    let mut port = SerialStream::open(path, baud)?;
    let mut early = Vec::new();
    let mut what = format!("opened {} at {baud} baud", path.display());
    if let Some((mode, rate_ms)) = setup {
        // A receiver that refuses set-up may still be configured already: stream
        // what it sends rather than retrying a set-up that will fail again.
        match ubx_setup::setup_mode(&mut port, mode, rate_ms, &mut early).await {
            Ok(report) => {
                info!(device = %path.display(), "receiver set up ({:?}): {}", report.generation, report.acked.join(", "));
                what.push_str(&format!(", receiver set up ({:?}, {rate_ms} ms)", report.generation));
            }
            Err(e) => error!(device = %path.display(), "receiver set-up failed: {e}; streaming as configured"),
        }
    }
    Ok((AsyncReadExt::chain(io::Cursor::new(early), port), what))
}

/// A serial port read and written through the tokio reactor.
///
/// The `TTYPort` keeps its blocking fd but gets a zero timeout: its `read` and
/// `write` first `poll` the fd for that long, so they never block, and report
/// "not ready" as `TimedOut`, turned into `WouldBlock` for the reactor. A
/// hang-up (USB unplugged, pty closed) is an error, never a hang.
pub struct SerialStream {
    fd: AsyncFd<TTYPort>,
}

impl SerialStream {
    pub fn open(path: &Path, baud: u32) -> io::Result<Self> {
        let port = serialport::new(path.to_string_lossy(), baud)
            .timeout(Duration::ZERO)
            .open_native()
            .map_err(|e| {
                let e = io::Error::from(e);
                io::Error::new(e.kind(), format!("{}: {e}", path.display()))
            })?;
        Self::from_port(port)
    }

    /// Wrap a port opened elsewhere (e.g. one end of `TTYPort::pair()`).
    pub fn from_port(mut port: TTYPort) -> io::Result<Self> {
        serialport::SerialPort::set_timeout(&mut port, Duration::ZERO)?;
        // SAFETY: a TTYPort owns its fd: it is open from creation until the
        // TTYPort's drop, and `as_raw_fd` always returns that same fd.
        let fd = unsafe { AsyncFd::register(port) }?;
        Ok(SerialStream { fd })
    }
}

fn not_ready_is_would_block<T>(r: io::Result<T>) -> io::Result<T> {
    r.map_err(|e| match e.kind() {
        io::ErrorKind::TimedOut => io::ErrorKind::WouldBlock.into(),
        _ => e,
    })
}

impl AsyncRead for SerialStream {
    fn poll_read(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        loop {
            let mut guard = ready!(this.fd.poll_read_ready_mut(cx))?;
            let unfilled = buf.initialize_unfilled();
            match guard.try_io(|fd| not_ready_is_would_block(fd.get_mut().read(unfilled))) {
                Ok(Ok(n)) => {
                    buf.advance(n);
                    return Poll::Ready(Ok(()));
                }
                Ok(Err(e)) => return Poll::Ready(Err(e)),
                Err(_would_block) => continue,
            }
        }
    }
}

impl AsyncWrite for SerialStream {
    fn poll_write(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        loop {
            let mut guard = ready!(this.fd.poll_write_ready_mut(cx))?;
            match guard.try_io(|fd| not_ready_is_would_block(fd.get_mut().write(buf))) {
                Ok(result) => return Poll::Ready(result),
                Err(_would_block) => continue,
            }
        }
    }

    /// Bytes written are in the kernel's queue; waiting for them to leave the
    /// UART (`tcdrain`) would block the reactor.
    fn poll_flush(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Poll::Ready(Ok(()))
    }

    fn poll_shutdown(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Poll::Ready(Ok(()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_device_names_a_missing_path() {
        let e = check_device(Path::new("/dev/coastnav-no-such-tty")).unwrap_err();
        assert!(e.to_string().contains("/dev/coastnav-no-such-tty"), "{e}");
        let e = check_device(Path::new("/etc/hostname")).unwrap_err();
        assert!(matches!(e, DeviceError::NotADevice { .. }), "{e}");
        check_device(Path::new("/dev/null")).unwrap();
    }
}
