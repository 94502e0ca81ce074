//! kohonav bags without DDS: a rosbag2 directory (`metadata.yaml` and one `.mcap`) or a bare
//! `.mcap` file.
//!
//! * [`read`]: kohonav's own bounds-checked MCAP reader ([`Bag`], [`read_records`]) and
//!   [`mcap_path`], which finds the `.mcap` of a bag directory;
//! * [`metadata`]: rosbag2's `metadata.yaml` (version 9) as serde structs, read and written
//!   with `serde_yaml_ng`;
//! * [`recover`]: turns the bag of a recorder that died into a complete one;
//! * [`atomic`]: write-fsync-rename-fsync, for metadata.yaml, state and summary files.
//!
//! Used by `kohonav bag ...`, the recorder and the replay node.

pub mod atomic;
pub mod metadata;
pub mod read;
pub mod recover;

pub use read::{Bag, ReadRecords, Record, mcap_path, read_records};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file operation failed: `what` says which, the source why.
    #[error("{what}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// The input is not a (readable) bag; the message says why.
    #[error("{0}")]
    Bag(String),
    #[error("{what}")]
    Mcap {
        what: String,
        #[source]
        source: mcap::McapError,
    },
    #[error("{what}")]
    Yaml {
        what: String,
        #[source]
        source: serde_yaml_ng::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

/// `map_err` helper: an I/O error with what was being done.
pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> Error {
    let what = what.into();
    move |source| Error::Io { what, source }
}
