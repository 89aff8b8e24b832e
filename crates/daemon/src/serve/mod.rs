//! What both listeners share: the accept loop, its clients' tasks, and the
//! shutdown that lets each client receive what is already published.

pub mod gpsd;
pub mod nmea_out;
pub mod publisher;
pub mod raw;
pub mod unix;

use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncWrite, AsyncWriteExt};
use tokio::sync::{watch, Notify};
use tokio::task::JoinSet;

use crate::serve::publisher::{Published, Subscription};

/// How long clients get at shutdown to take the epochs already published.
pub const DRAIN_TIMEOUT: Duration = Duration::from_secs(2);
/// After a failed accept (out of file descriptors, say): wait before the next.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);

/// Set to `true` once: stop accepting, drain, close.
pub type Shutdown = watch::Receiver<bool>;

/// Resolves when the shutdown is signalled.
pub async fn stopped(shutdown: &mut Shutdown) {
    // a dropped sender also means stop
    let _ = shutdown.wait_for(|stop| *stop).await;
}

/// Accept connections and run `handle` for each until the shutdown, then give
/// the clients [`DRAIN_TIMEOUT`] to finish.
pub async fn accept_loop<S, A, AF, H, HF>(what: &str, mut accept: A, mut handle: H, mut shutdown: Shutdown)
where
    A: FnMut() -> AF,
    AF: Future<Output = std::io::Result<S>>,
    H: FnMut(S) -> HF,
    HF: Future<Output = ()> + Send + 'static,
{
    let mut clients = JoinSet::new();
    loop {
        tokio::select! {
            conn = accept() => match conn {
                Ok(stream) => {
                    clients.spawn(handle(stream));
                }
                Err(e) => {
                    tracing::warn!("{what}: accept failed: {e}");
                    tokio::time::sleep(ACCEPT_BACKOFF).await;
                }
            },
            // reap finished clients, so that connect/disconnect cycles leave nothing behind
            Some(_) = clients.join_next(), if !clients.is_empty() => {}
            () = stopped(&mut shutdown) => break,
        }
    }
    let drained = tokio::time::timeout(DRAIN_TIMEOUT, async { while clients.join_next().await.is_some() {} }).await;
    if drained.is_err() {
        tracing::info!("{what}: {} clients still busy at shutdown, closed", clients.len());
    }
}

/// One client's outgoing messages: a bounded queue that loses its oldest when a
/// message comes while it is full, so that a client that does not read holds up
/// neither the engine nor the others, nor grows memory.
#[derive(Debug)]
pub struct Outbox<T> {
    state: Mutex<OutboxState<T>>,
    ready: Notify,
    depth: usize,
}

#[derive(Debug)]
struct OutboxState<T> {
    queue: VecDeque<T>,
    closed: bool,
}

impl<T> Outbox<T> {
    pub fn new(depth: usize) -> Self {
        Outbox {
            state: Mutex::new(OutboxState {
                queue: VecDeque::with_capacity(depth.min(64)),
                closed: false,
            }),
            ready: Notify::new(),
            depth: depth.max(1),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, OutboxState<T>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Queue a message; `false` when the oldest was dropped to make room.
    pub fn push(&self, message: T) -> bool {
        let kept_all = {
            let mut s = self.lock();
            s.queue.push_back(message);
            let full = s.queue.len() > self.depth;
            if full {
                s.queue.pop_front();
            }
            !full
        };
        self.ready.notify_one();
        kept_all
    }

    /// No more messages: `pop` returns what is left, then `None`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_one();
    }

    pub async fn pop(&self) -> Option<T> {
        loop {
            {
                let mut s = self.lock();
                if let Some(m) = s.queue.pop_front() {
                    return Some(m);
                }
                if s.closed {
                    return None;
                }
            }
            // notify_one keeps a permit: a push between the unlock and here is not missed
            self.ready.notified().await;
        }
    }
}

/// Move each published epoch into `outbox` as `wrap(epoch)`, counting what the
/// outbox loses, until the publisher goes; at the shutdown, what is already
/// published is moved too.
pub async fn forward_epochs<T>(
    sub: &mut Subscription,
    outbox: &Outbox<T>,
    wrap: impl Fn(Arc<Published>) -> T,
    shutdown: &mut Shutdown,
) {
    let send = |sub: &mut Subscription, p| {
        if !outbox.push(wrap(p)) {
            sub.lost(1);
        }
    };
    loop {
        tokio::select! {
            p = sub.next() => match p {
                Some(p) => send(sub, p),
                None => return,
            },
            () = stopped(shutdown) => {
                while let Some(p) = sub.try_next() {
                    send(sub, p);
                }
                return;
            }
        }
    }
}

/// Run a client: `forward` fills the outbox (from the publisher and the
/// client's requests) while its messages are written out. When `forward` ends
/// (shutdown), what is queued is still written; when the client goes, both stop.
pub async fn run_client<T: AsRef<[u8]>>(
    outbox: &Outbox<T>,
    mut wr: impl AsyncWrite + Unpin,
    forward: impl Future<Output = ()>,
) {
    let writer = async {
        while let Some(m) = outbox.pop().await {
            if wr.write_all(m.as_ref()).await.is_err() {
                return;
            }
        }
        let _ = wr.shutdown().await;
    };
    tokio::pin!(writer, forward);
    tokio::select! {
        () = &mut writer => return,
        () = &mut forward => {}
    }
    outbox.close();
    writer.await;
}
