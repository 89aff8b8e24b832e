//! The reconnect loop every live source shares ([`supervise`]): connect,
//! stream bytes, and on loss (refused, reset, end of stream, silence) say
//! `Down`, back off and reconnect, until shutdown. TCP is the plain tokio
//! stream; the serial source adapts its port to the same `AsyncRead`.

use std::future::Future;
use std::io;
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt};
use tokio::sync::{mpsc, watch};
use tracing::{debug, info, warn};

use crate::source::SourceEvent;

/// How a live source watches and re-establishes its link.
#[derive(Debug, Clone, PartialEq)]
pub struct Supervision {
    /// Wait after the first failure; doubled after each further one...
    pub backoff_initial_s: f64,
    /// ...up to this. Reset once a connection has delivered bytes.
    pub backoff_max_s: f64,
    /// No byte for this long = link lost. A u-blox at 1 Hz sends every second,
    /// so 5 s is five missed epochs, never a slow one.
    pub silence_timeout_s: f64,
    /// Bound on one connection attempt (a TCP SYN to a dead host, a receiver
    /// set-up of four messages with up to 1 s for each ACK).
    pub connect_timeout_s: f64,
}

impl Default for Supervision {
    fn default() -> Self {
        Supervision {
            backoff_initial_s: 0.5,
            backoff_max_s: 10.0,
            silence_timeout_s: 5.0,
            connect_timeout_s: 10.0,
        }
    }
}

/// Bytes asked for per read: more than a u-blox sends in one epoch burst at
/// 115200 baud is not needed, the engine decodes incrementally.
const READ_CHUNK_BYTES: usize = 4096;

/// The reconnect loop. `connect` opens the link and describes it (sent as `Up`);
/// every byte read is sent as `Bytes`, unchanged; a lost link is sent as `Down`
/// with why. Returns on shutdown or when nobody listens on `tx` any more.
pub async fn supervise<C, F, R>(
    label: &str,
    policy: &Supervision,
    mut connect: C,
    tx: &mpsc::Sender<SourceEvent>,
    shutdown: &mut watch::Receiver<bool>,
) where
    C: FnMut() -> F,
    F: Future<Output = io::Result<(R, String)>>,
    R: AsyncRead + Unpin,
{
    let mut backoff = Backoff::new(policy);
    let mut last_failure: Option<String> = None;
    let connect_timeout = Duration::from_secs_f64(policy.connect_timeout_s);
    loop {
        let attempt = tokio::select! {
            r = tokio::time::timeout(connect_timeout, connect()) => r,
            _ = stopped(shutdown) => return,
        };
        let attempt = attempt.unwrap_or_else(|_| Err(io::Error::new(io::ErrorKind::TimedOut, "connect timed out")));
        match attempt {
            Ok((reader, what)) => {
                info!(source = label, "{what}");
                last_failure = None;
                if !send(tx, SourceEvent::Up(what), shutdown).await {
                    return;
                }
                let (why, delivered) = match pump(reader, policy, tx, shutdown).await {
                    Pumped::Stopped => return,
                    Pumped::Lost { why, delivered } => (why, delivered),
                };
                if delivered {
                    backoff.reset();
                }
                warn!(source = label, "lost: {why}; retrying in {} s", backoff.peek_s());
                if !send(tx, SourceEvent::Down(why), shutdown).await {
                    return;
                }
            }
            Err(e) => {
                let why = e.to_string();
                // A missing receiver is retried forever: say so once, not every retry.
                if last_failure.as_deref() != Some(why.as_str()) {
                    warn!(
                        source = label,
                        "cannot connect: {why}; retrying in {} s",
                        backoff.peek_s()
                    );
                } else {
                    debug!(
                        source = label,
                        "cannot connect: {why}; retrying in {} s",
                        backoff.peek_s()
                    );
                }
                last_failure = Some(why);
            }
        }
        tokio::select! {
            _ = tokio::time::sleep(backoff.next()) => {}
            _ = stopped(shutdown) => return,
        }
    }
}

enum Pumped {
    Stopped,
    Lost { why: String, delivered: bool },
}

async fn pump<R: AsyncRead + Unpin>(
    mut reader: R,
    policy: &Supervision,
    tx: &mpsc::Sender<SourceEvent>,
    shutdown: &mut watch::Receiver<bool>,
) -> Pumped {
    let silence = Duration::from_secs_f64(policy.silence_timeout_s);
    let mut buf = vec![0u8; READ_CHUNK_BYTES];
    let mut delivered = false;
    loop {
        let read = tokio::select! {
            r = tokio::time::timeout(silence, reader.read(&mut buf)) => r,
            _ = stopped(shutdown) => return Pumped::Stopped,
        };
        let why = match read {
            Ok(Ok(0)) => "end of stream".to_string(),
            Ok(Ok(n)) => {
                delivered = true;
                if !send(tx, SourceEvent::Bytes(buf[..n].to_vec()), shutdown).await {
                    return Pumped::Stopped;
                }
                continue;
            }
            Ok(Err(e)) => format!("read error: {e}"),
            Err(_) => format!("silent for {} s", policy.silence_timeout_s),
        };
        return Pumped::Lost { why, delivered };
    }
}

/// Send unless shut down first (a full channel must not hold shutdown up);
/// false: stop (shutdown, or the receiving end is gone).
async fn send(tx: &mpsc::Sender<SourceEvent>, event: SourceEvent, shutdown: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        r = tx.send(event) => r.is_ok(),
        _ = stopped(shutdown) => false,
    }
}

/// Resolves once shutdown is requested, or its sender is dropped (nobody could
/// ever request it: the daemon is going away).
pub async fn stopped(shutdown: &mut watch::Receiver<bool>) {
    let _ = shutdown.wait_for(|stop| *stop).await;
}

/// Exponential backoff: initial, doubling, capped.
#[derive(Debug, Clone)]
struct Backoff {
    initial_s: f64,
    max_s: f64,
    next_s: f64,
}

impl Backoff {
    fn new(policy: &Supervision) -> Self {
        Backoff {
            initial_s: policy.backoff_initial_s,
            max_s: policy.backoff_max_s,
            next_s: policy.backoff_initial_s,
        }
    }

    fn peek_s(&self) -> f64 {
        self.next_s
    }

    fn next(&mut self) -> Duration {
        let now_s = self.next_s;
        self.next_s = (self.next_s * 2.0).min(self.max_s);
        Duration::from_secs_f64(now_s)
    }

    fn reset(&mut self) {
        self.next_s = self.initial_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_to_its_cap_and_resets() {
        let mut b = Backoff::new(&Supervision::default());
        let waits: Vec<f64> = (0..7).map(|_| b.next().as_secs_f64()).collect();
        assert_eq!(waits, [0.5, 1.0, 2.0, 4.0, 8.0, 10.0, 10.0]);
        b.reset();
        assert_eq!(b.next().as_secs_f64(), 0.5);
    }
}
