//! Files that must never be seen half-written (metadata.yaml, learner state, summaries).

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{Result, io};

/// `path` with `.tmp` appended to its file name.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: to `path.tmp`, fsync, rename over `path`, fsync the
/// directory. A crash leaves either the old file or the new one, never a mix.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic_write_with(path, bytes, || {})
}

/// [`atomic_write`], calling `before_rename` once `path.tmp` is complete and synced, just
/// before it replaces `path`: the moment a crash leaves the old `path` intact and a complete
/// `.tmp` beside it (the controller's test-only pause before the rename hooks in here).
pub fn atomic_write_with(path: &Path, bytes: &[u8], before_rename: impl FnOnce()) -> Result<()> {
    let tmp = tmp_path(path);
    let written = (|| {
        // Truncates a stale `.tmp` a crash left behind.
        let mut f = File::create(&tmp).map_err(io(format!("creating {}", tmp.display())))?;
        f.write_all(bytes)
            .map_err(io(format!("writing {}", tmp.display())))?;
        f.sync_all()
            .map_err(io(format!("syncing {}", tmp.display())))
    })();
    if written.is_err() {
        // A failed write leaves nothing beside `path` (a full disk must not keep a partial file).
        let _ = fs::remove_file(&tmp);
        return written;
    }
    before_rename();
    fs::rename(&tmp, path).map_err(io(format!("renaming onto {}", path.display())))?;
    sync_dir_of(path)
}

/// Fsyncs the directory holding `path`, so a rename into it survives a power loss.
pub fn sync_dir_of(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io(format!("syncing directory {}", dir.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("kohonav_bag_atomic_{name}_{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn writes_and_replaces() {
        let dir = scratch("replaces");
        let p = dir.join("state.bin");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert!(!tmp_path(&p).exists());
        assert_eq!(tmp_path(&p), dir.join("state.bin.tmp"));
        let err = atomic_write(&dir.join("nope/x"), b"x").unwrap_err();
        assert!(err.to_string().starts_with("creating "), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    /// A crash between the complete `.tmp` and the rename (a panic in the hook: nothing after
    /// it runs) leaves the old file whole and the new bytes in `.tmp`; the next save replaces
    /// the stale, longer `.tmp` and the file, and leaves no `.tmp`.
    #[test]
    fn a_crash_before_the_rename_keeps_the_old_file_and_the_next_save_succeeds() {
        let dir = scratch("crash");
        let p = dir.join("state.bin");
        let old = b"the previous complete save".to_vec();
        atomic_write(&p, &old).unwrap();
        let new = vec![b'n'; 64 * 1024];
        let crashed = std::panic::catch_unwind(|| {
            atomic_write_with(&p, &new, || panic!("crash before the rename")).unwrap();
        });
        assert!(crashed.is_err(), "the hook ran");
        // (assert! rather than assert_eq!: no 64 KiB of bytes in a failure message)
        assert!(fs::read(&p).unwrap() == old, "the old file is intact");
        assert!(
            fs::read(tmp_path(&p)).unwrap() == new,
            "a complete .tmp is left"
        );
        atomic_write(&p, b"next").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"next");
        assert!(
            !tmp_path(&p).exists(),
            "the stale .tmp was used and renamed"
        );
        // A crash before any save: no file, only the .tmp, and the next save makes the file.
        let q = dir.join("fresh.bin");
        let crashed = std::panic::catch_unwind(|| {
            atomic_write_with(&q, b"first", || panic!("crash before the rename")).unwrap();
        });
        assert!(crashed.is_err());
        assert!(!q.exists());
        atomic_write(&q, b"second").unwrap();
        assert_eq!(fs::read(&q).unwrap(), b"second");
        assert!(!tmp_path(&q).exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
