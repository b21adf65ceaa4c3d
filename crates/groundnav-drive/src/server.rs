//! A real groundnav server in this process, on its own runtime, so a drive (or a test) can
//! start it on a port, kill it mid-drive (every connection drops at once) and start it again
//! on the same port.

use groundnav_server::{AppState, ModelSource, ModelStore, ServerConfig};
use std::net::SocketAddr;

/// Why the local server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The runtime or the socket failed.
    #[error("local server on {addr}: {source}")]
    Io {
        /// The address asked for.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
    /// The models would not load.
    #[error("local server models: {0}")]
    Models(String),
}

/// A server running on its own two-thread runtime.
pub struct LocalServer {
    addr: SocketAddr,
    runtime: Option<tokio::runtime::Runtime>,
}

impl LocalServer {
    /// Starts the server with the embedded models on `bind` (port 0: any free port).
    pub fn start(bind: SocketAddr) -> Result<Self, ServerError> {
        Self::start_with(bind, Self::default_models(), ServerConfig::default())
    }

    /// The models embedded in the binary.
    pub fn default_models() -> ModelSource {
        ModelSource::Embedded(groundnav_segment::DEFAULT_MODELS_JSON)
    }

    /// Starts the server with the segmentation models of `models` on `bind`, configured as
    /// `config` (its `bind` is replaced by the address bound).
    pub fn start_with(
        bind: SocketAddr,
        models: ModelSource,
        config: ServerConfig,
    ) -> Result<Self, ServerError> {
        let io = |source| ServerError::Io { addr: bind, source };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("groundnav-sim-server")
            .enable_all()
            .build()
            .map_err(io)?;
        let listener = runtime.block_on(async {
            let socket = if bind.is_ipv4() {
                tokio::net::TcpSocket::new_v4()
            } else {
                tokio::net::TcpSocket::new_v6()
            }?;
            // The same port again right after a kill, with connections in TIME_WAIT.
            socket.set_reuseaddr(true)?;
            socket.bind(bind)?;
            socket.listen(64)
        });
        let listener = listener.map_err(io)?;
        let addr = listener.local_addr().map_err(io)?;
        let store = ModelStore::load(models).map_err(|e| ServerError::Models(e.to_string()))?;
        let config = ServerConfig {
            bind: addr,
            ..config
        };
        let state = AppState::new(config, store);
        runtime.spawn(async move {
            if let Err(e) = groundnav_server::serve(listener, state, std::future::pending()).await {
                tracing::error!("local server: {e}");
            }
        });
        Ok(LocalServer {
            addr,
            runtime: Some(runtime),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Its stream URL, `ws://ADDR/v1/stream`.
    pub fn stream_url(&self) -> String {
        format!("ws://{}/v1/stream", self.addr)
    }

    /// Kills it: the runtime is dropped with every task, so the listener and every open
    /// connection close at once (no draining), as when the server process dies.
    pub fn kill(mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

impl Drop for LocalServer {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}
