use thiserror::Error;

/// What can go wrong in the shared node code.
#[derive(Debug, Error)]
pub enum Error {
    /// A domain id or namespace that is not valid.
    #[error(transparent)]
    Names(#[from] crate::names::NameError),
    #[error(transparent)]
    Discovery(#[from] crate::discovery::DiscoveryError),
    #[error("invalid ROS name {name:?}: {reason}")]
    Name { name: String, reason: String },
    #[error("DDS security: {0}")]
    Security(#[from] crate::security::SecurityError),
    #[error("DDS: {0}")]
    Dds(#[from] ros2_client::CreateError),
    #[error("creating ROS node {name}: {reason}")]
    Node { name: String, reason: String },
    #[error("installing the {signal} handler: {source}")]
    Signal {
        signal: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;
