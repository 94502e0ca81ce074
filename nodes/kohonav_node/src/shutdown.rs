//! SIGINT / SIGTERM as a future. Installing the handlers replaces the default "terminate at
//! once", so the node can drop its DDS entities and tell its peers it is gone (killed without
//! handlers, a node stays in the others' graph for the 50 s participant lease).

use tokio::signal::unix::{Signal, SignalKind, signal};

use crate::{Error, Result};

/// Handlers installed when created (so a signal that arrives before the first poll is not
/// lost); [`Shutdown::recv`] resolves with the signal's name.
pub struct Shutdown {
    int: Signal,
    term: Signal,
}

impl Shutdown {
    /// Installs the SIGINT and SIGTERM handlers. Must run inside a tokio runtime.
    pub fn install() -> Result<Shutdown> {
        let int = signal(SignalKind::interrupt()).map_err(|source| Error::Signal {
            signal: "SIGINT",
            source,
        })?;
        let term = signal(SignalKind::terminate()).map_err(|source| Error::Signal {
            signal: "SIGTERM",
            source,
        })?;
        Ok(Shutdown { int, term })
    }

    /// The next SIGINT or SIGTERM: `"SIGINT"` or `"SIGTERM"`.
    pub async fn recv(&mut self) -> &'static str {
        tokio::select! {
            _ = self.int.recv() => "SIGINT",
            _ = self.term.recv() => "SIGTERM",
        }
    }
}
