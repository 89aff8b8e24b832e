//! The native Unix socket: every client receives the `coastnav replay` JSON
//! lines, one per epoch. The socket file is created with the configured mode,
//! a stale one (nobody listening) replaced, a live one refused, and removed at exit.

use std::io::ErrorKind;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio::io::AsyncReadExt;
use tokio::net::{UnixListener, UnixStream};

use crate::serve::publisher::Publisher;
use crate::serve::publisher::{JsonLine, Subscription};
use crate::serve::{accept_loop, forward_epochs, run_client, Outbox, Shutdown};
use crate::DaemonError;

/// The listening socket; its file is removed when this is dropped.
#[derive(Debug)]
pub struct UnixServer {
    listener: UnixListener,
    path: PathBuf,
}

impl UnixServer {
    pub fn bind(path: &Path, mode: u32) -> Result<Self, DaemonError> {
        remove_stale(path)?;
        let err = |source| DaemonError::Socket {
            path: path.to_path_buf(),
            source,
        };
        let listener = UnixListener::bind(path).map_err(err)?;
        let server = UnixServer {
            listener,
            path: path.to_path_buf(),
        };
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).map_err(err)?;
        Ok(server)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub async fn serve(self, publisher: Arc<Publisher>, shutdown: Shutdown) {
        let listener = &self.listener;
        let mut n = 0u64;
        let handle = |stream: UnixStream| {
            n += 1;
            let sub = publisher.subscribe(format!("unix#{n}"));
            client(stream, sub, publisher.queue_depth, shutdown.clone())
        };
        accept_loop(
            "unix socket",
            || async { listener.accept().await.map(|(s, _)| s) },
            handle,
            shutdown.clone(),
        )
        .await;
    }
}

impl Drop for UnixServer {
    fn drop(&mut self) {
        if let Err(e) = std::fs::remove_file(&self.path) {
            tracing::warn!("cannot remove {}: {e}", self.path.display());
        }
    }
}

/// A socket file left by a daemon that died is removed; one that answers is
/// another daemon's; anything else is not ours to delete.
fn remove_stale(path: &Path) -> Result<(), DaemonError> {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return Ok(());
    };
    if !meta.file_type().is_socket() {
        return Err(DaemonError::NotASocket(path.to_path_buf()));
    }
    match std::os::unix::net::UnixStream::connect(path) {
        Ok(_) => Err(DaemonError::AlreadyRunning(path.to_path_buf())),
        Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
            tracing::info!("removing stale socket {}", path.display());
            std::fs::remove_file(path).map_err(|source| DaemonError::Socket {
                path: path.to_path_buf(),
                source,
            })
        }
        Err(source) => Err(DaemonError::Socket {
            path: path.to_path_buf(),
            source,
        }),
    }
}

async fn client(stream: UnixStream, mut sub: Subscription, queue_depth: usize, mut shutdown: Shutdown) {
    sub.count_as_client();
    let (mut rd, wr) = stream.into_split();
    let outbox = Outbox::new(queue_depth);
    // clients have nothing to say; reading notices a client that closed before
    // the next epoch, and keeps its stray bytes from piling up in the kernel
    let discard_input = async {
        let mut scratch = [0u8; 512];
        while matches!(rd.read(&mut scratch).await, Ok(n) if n > 0) {}
        std::future::pending::<()>().await
    };
    let forward = async {
        tokio::select! {
            () = forward_epochs(&mut sub, &outbox, JsonLine, &mut shutdown) => {}
            () = discard_input => {}
        }
    };
    run_client(&outbox, wr, forward).await;
}
