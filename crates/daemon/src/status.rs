//! The daemon's counters, the periodic status line and the final summary.

use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use tokio::sync::watch;

/// Shared by the engine thread, the publisher and the client tasks.
#[derive(Debug)]
pub struct Stats {
    epochs: AtomicU64,
    fixes: AtomicU64,
    integrity_available: AtomicU64,
    dropped: AtomicU64,
    /// Clients receiving epochs now; a watch so that a start can wait for them.
    clients: watch::Sender<usize>,
}

impl Default for Stats {
    fn default() -> Self {
        Stats {
            epochs: AtomicU64::new(0),
            fixes: AtomicU64::new(0),
            integrity_available: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            clients: watch::Sender::new(0),
        }
    }
}

impl Stats {
    /// One epoch published; `integrity_available` as its clients see it.
    pub fn record(&self, fix: bool, integrity_available: bool) {
        self.epochs.fetch_add(1, Ordering::Relaxed);
        self.fixes.fetch_add(u64::from(fix), Ordering::Relaxed);
        let available = integrity_available;
        self.integrity_available
            .fetch_add(u64::from(available), Ordering::Relaxed);
    }

    pub fn add_dropped(&self, n: u64) {
        self.dropped.fetch_add(n, Ordering::Relaxed);
    }

    /// Count a client for as long as the guard lives.
    pub fn client(self: &std::sync::Arc<Self>) -> ClientGuard {
        self.clients.send_modify(|n| *n += 1);
        ClientGuard(self.clone())
    }

    /// Resolves once at least `n` clients are subscribed.
    pub async fn wait_for_clients(&self, n: usize) {
        let mut rx = self.clients.subscribe();
        // the sender lives in `self`: the wait cannot fail
        let _ = rx.wait_for(|c| *c >= n).await;
    }

    pub fn snapshot(&self) -> Status {
        Status {
            epochs: self.epochs.load(Ordering::Relaxed),
            fixes: self.fixes.load(Ordering::Relaxed),
            integrity_available: self.integrity_available.load(Ordering::Relaxed),
            clients: *self.clients.borrow(),
            dropped: self.dropped.load(Ordering::Relaxed),
        }
    }
}

/// Un-counts its client when dropped.
#[derive(Debug)]
pub struct ClientGuard(std::sync::Arc<Stats>);

impl Drop for ClientGuard {
    fn drop(&mut self) {
        self.0.clients.send_modify(|n| *n = n.saturating_sub(1));
    }
}

/// The counters at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status {
    pub epochs: u64,
    pub fixes: u64,
    pub integrity_available: u64,
    pub clients: usize,
    /// Messages lost by clients that fell more than `queue_depth` behind.
    pub dropped: u64,
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pct = if self.epochs == 0 {
            0.0
        } else {
            100.0 * self.integrity_available as f64 / self.epochs as f64
        };
        write!(
            f,
            "epochs {}, fixes {}, integrity available {pct:.1}%, clients {}, dropped messages {}",
            self.epochs, self.fixes, self.clients, self.dropped
        )
    }
}

/// Log the status every `interval` until the task is dropped.
pub async fn report_every(stats: std::sync::Arc<Stats>, interval: Duration) {
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tick.tick().await; // the first tick is immediate: nothing to say yet
    loop {
        tick.tick().await;
        tracing::info!("status: {}", stats.snapshot());
    }
}
