//! Files that must never be seen half-written.

use std::path::Path;

use crate::{Error, Result};

// One atomic writer for the whole workspace: kohonav_bag's (it also writes metadata.yaml).
pub use kohonav_bag::atomic::{atomic_write, atomic_write_with, tmp_path};

/// Checks that the directory `path` would be written in exists (so a bad output path fails
/// before a run starts, not after it).
pub fn check_writable_location(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::Io {
            what: format!("the directory of {}", path.display()),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
        });
    }
    if path.is_dir() {
        return Err(Error::Io {
            what: format!("{}", path.display()),
            source: std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_the_location() {
        let dir = std::env::temp_dir().join(format!("kohonav_node_fsutil_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(check_writable_location(&dir.join("state.bin")).is_ok());
        assert!(check_writable_location(&dir.join("nope/x")).is_err());
        assert!(check_writable_location(&dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
