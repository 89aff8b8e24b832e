//! A receiver shared over TCP (`tcp:HOST:PORT`: str2str, ser2net), through
//! the reconnect loop every live source shares (`source::supervise`).

use tokio::net::TcpStream;
use tokio::sync::{mpsc, watch};

use crate::source::supervise::{supervise, Supervision};
use crate::source::SourceEvent;

/// Stream a receiver on `addr` into `tx` until `shutdown` is true (or its sender
/// is dropped, or `tx` is closed).
pub async fn run_tcp(addr: &str, tx: mpsc::Sender<SourceEvent>, shutdown: watch::Receiver<bool>) {
    run_tcp_with(addr, &Supervision::default(), tx, shutdown).await
}

pub async fn run_tcp_with(
    addr: &str,
    policy: &Supervision,
    tx: mpsc::Sender<SourceEvent>,
    mut shutdown: watch::Receiver<bool>,
) {
    let label = format!("tcp:{addr}");
    let connect = || async {
        let stream = TcpStream::connect(addr).await?;
        let peer = stream.peer_addr().map_or_else(|_| addr.to_string(), |p| p.to_string());
        Ok((stream, format!("connected to {addr} ({peer})")))
    };
    supervise(&label, policy, connect, &tx, &mut shutdown).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[tokio::test]
    async fn shutdown_stops_a_source_that_cannot_connect() {
        let (tx, _rx) = mpsc::channel(4);
        let (stop, shutdown) = watch::channel(false);
        // Port 1 on loopback: refused at once, so the task sits in its backoff.
        let task = tokio::spawn(async move { run_tcp("127.0.0.1:1", tx, shutdown).await });
        tokio::task::yield_now().await;
        stop.send(true).unwrap();
        tokio::time::timeout(Duration::from_secs(2), task)
            .await
            .unwrap()
            .unwrap();
    }
}
