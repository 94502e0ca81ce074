//! `kohonav_replay` logs no false errors: while it waits for readers it asks its publishers for
//! their subscriber counts, which ros2-client 0.12.1 answered with one
//! `get_subscription_count: Publisher GUID ... not known to node` error line per publisher
//! and poll until a reader matched (vendor/PATCHES.md, patch 20). Domain 140.

use std::fs::File;
use std::process::{Command, Stdio};
use std::time::Duration;

use kohonav_tests::{Proc, bin, repo_root, require_loopback_only, scratch_dir};

#[test]
fn a_replay_without_readers_logs_no_unknown_publisher_errors() {
    require_loopback_only();
    let dir = scratch_dir("replay_quiet");
    let err_path = dir.join("replay.err");
    // No reader at all: the replay polls its publishers for the whole 1.5 s it waits.
    let mut p = Proc::spawn(
        "replay",
        Command::new(bin("kohonav_replay"))
            .arg(repo_root().join("bags/samples/fixed-seed1-targets10/bag"))
            .args(["--domain", "140", "--summary"])
            .arg(dir.join("replay.json"))
            .stdout(Stdio::null())
            .stderr(File::create(&err_path).unwrap()),
    );
    let status = p
        .wait_timeout(Duration::from_secs(60))
        .expect("replay finishes");
    let err = std::fs::read_to_string(&err_path).unwrap();
    assert!(status.success(), "replay failed: {status}\n{err}");
    // The log reaches the file (the node announces itself), so the check below sees it.
    assert!(err.contains("/replay: domain 140"), "{err}");
    let false_errors: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("not known to node"))
        .collect();
    assert!(
        false_errors.is_empty(),
        "{} false error lines, e.g. {:?}",
        false_errors.len(),
        false_errors.first()
    );
    // Nor any other error: a log line is "kohonav_replay <secs> <level>...".
    let errors: Vec<&str> = err
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .nth(2)
                .is_some_and(|lvl| lvl.starts_with("error"))
        })
        .collect();
    assert!(errors.is_empty(), "{errors:?}");
}
