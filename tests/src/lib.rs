//! Helpers for the system tests: where the built binaries and the ROS 2 venv are, processes
//! that are killed when a test ends, and the network-safety check every DDS test makes first.
//!
//! The tests run inside `launch_scripts/netns.sh` (the README's test command does that), so
//! every DDS participant they start sees only loopback. Each test uses its own ROS domain id so
//! tests running in parallel in that namespace never see each other.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repo")
        .to_path_buf()
}

/// A release binary of the workspace (`launch_scripts/test.sh` builds them all before the tests).
pub fn bin(name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("target"));
    let path = target.join("release").join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --workspace --release` first",
        path.display()
    );
    path
}

/// The Python of the ROS 2 venv (`launch_scripts/setup_ros.sh` makes it).
pub fn venv_python() -> PathBuf {
    let p = repo_root().join(".venv-ros/bin/python");
    assert!(
        p.exists(),
        "{} missing: run launch_scripts/setup_ros.sh",
        p.display()
    );
    p
}

/// Panics unless this process's network namespace has no interface but loopback. Every test
/// that opens DDS calls this first: nothing a test starts may reach a real network.
pub fn require_loopback_only() {
    let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev readable");
    let others: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .filter(|name| *name != "lo")
        .collect();
    assert!(
        others.is_empty(),
        "refusing to start DDS: this network namespace has interfaces {others:?}; run the tests through \
         launch_scripts/test.sh (or launch_scripts/netns.sh cargo test ...)"
    );
}

/// A child process killed (and reaped) when dropped, so a failing test leaves nothing behind.
pub struct Proc {
    pub child: Child,
    pub name: String,
}

impl Proc {
    pub fn spawn(name: &str, cmd: &mut Command) -> Proc {
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        Proc {
            child,
            name: name.to_string(),
        }
    }

    /// Waits up to `timeout` for the process to exit by itself; its exit status if it did.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return Some(status);
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGINT, as Ctrl-C would send, then waits up to `timeout`.
    pub fn interrupt(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let _ = Command::new("kill")
            .arg("-INT")
            .arg(self.child.id().to_string())
            .status();
        self.wait_timeout(timeout)
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A fresh scratch directory under the target directory, removed and recreated.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = repo_root().join("target").join("test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
