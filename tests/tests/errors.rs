//! Every binary reports a user's mistake the same way (kohonav_protocol::exit): one line
//! `error: what: why` on stderr, exit status 1 for a value it refuses or a file it cannot use,
//! clap's 2 (and clap's `error: ...` with its usage) for a command line that does not parse, and
//! never a stack backtrace, even with RUST_BACKTRACE=1 and RUST_LIB_BACKTRACE=1 set. Negative
//! numbers reach the options' own range checks (`--rate -1`, not "unexpected argument '-1'"); a
//! node's value outside its option's range (the range of its ROS parameter) is a usage error,
//! 2, in clap's words.
//!
//! Every case fails before DDS: no participant is created, so no namespace is needed. The
//! binaries that take a domain get one of this file's (180..=189) all the same.

use std::fs::File;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use kohonav_tests::{Proc, bin, repo_root, scratch_dir};

/// Runs `binary args` with backtraces asked for; it must exit within 30 s (a binary still
/// running has not refused its arguments before DDS) with `status`, and its stderr must hold
/// exactly one error line (the only line for status 1; the first line, followed by clap's
/// tips, for status 2), containing `needle`, and no backtrace.
fn refused(binary: &str, args: &[&str], status: i32, needle: &str) {
    static RUNS: AtomicUsize = AtomicUsize::new(0);
    let dir = repo_root().join("target/test-scratch/errors-stderr");
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join(format!(
        "{binary}-{}.log",
        RUNS.fetch_add(1, Ordering::Relaxed)
    ));
    let mut p = Proc::spawn(
        binary,
        Command::new(bin(binary))
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .env("RUST_LIB_BACKTRACE", "1")
            .stdout(Stdio::null())
            .stderr(File::create(&log).unwrap()),
    );
    let exit = p.wait_timeout(Duration::from_secs(30));
    let err = std::fs::read_to_string(&log).unwrap();
    std::fs::remove_file(&log).unwrap();
    let case = format!("{binary} {args:?}: status {exit:?}, stderr:\n{err}");
    assert_eq!(exit.and_then(|s| s.code()), Some(status), "{case}");
    for trace in ["stack backtrace", "Stack backtrace", "panicked", "   0: "] {
        assert!(!err.contains(trace), "{case}");
    }
    let lines: Vec<&str> = err.lines().collect();
    let first = lines.first().copied().unwrap_or_default();
    assert!(first.starts_with("error: "), "{case}");
    assert!(first.contains(needle), "{case}");
    assert_eq!(
        lines.iter().filter(|l| l.contains("error:")).count(),
        1,
        "{case}"
    );
    if status == 1 {
        assert_eq!(lines.len(), 1, "{case}");
    } else {
        assert!(
            err.contains("For more information, try '--help'."),
            "{case}"
        );
    }
}

fn sample_bag() -> String {
    repo_root()
        .join("bags/samples/fixed-seed1-targets10/bag")
        .display()
        .to_string()
}

/// A path whose directory does not exist.
fn missing(dir: &Path, file: &str) -> String {
    dir.join("no-such-dir").join(file).display().to_string()
}

#[test]
fn the_cli_reports_errors_in_one_line() {
    let dir = scratch_dir("errors-cli");
    let launch = repo_root().join("launch/train.launch.yaml");
    let launch = launch.to_str().unwrap();
    refused(
        "kohonav",
        &["launch", launch, "--linger", "-1"],
        1,
        "--linger must be a number of seconds >= 0, got -1",
    );
    let state = missing(&dir, "x.state");
    refused(
        "kohonav",
        &["network", "rules", &state],
        1,
        &format!("{state}: "),
    );
    refused(
        "kohonav",
        &["run", "--policy", &format!("rules:{state}")],
        1,
        &state,
    );
    refused(
        "kohonav",
        &["experiment", "--runs", "-1"],
        2,
        "invalid value '-1' for '--runs <RUNS>'",
    );
    refused(
        "kohonav",
        &["experiment", "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );
}

#[test]
fn the_nodes_report_errors_in_one_line() {
    let dir = scratch_dir("errors-nodes");
    let summary = missing(&dir, "summary.json");

    let sim = |args: &[&str], status, needle: &str| {
        let mut all = vec!["--domain", "180"];
        all.extend(args);
        refused("kohonav_simulator", &all, status, needle);
    };
    sim(
        &["--rate", "-1"],
        2,
        "invalid value '-1' for '--rate <HZ>': must be in (0, 100000]",
    );
    sim(
        &["--progress-interval", "-1"],
        2,
        "invalid value '-1' for '--progress-interval <SECS>': must be in [0, 1000000]",
    );
    sim(&["--summary", &summary], 1, &summary);
    sim(
        &["--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );

    let state = missing(&dir, "x.state");
    let ctl = |args: &[&str], status, needle: &str| {
        let mut all = vec!["--domain", "181"];
        all.extend(args);
        refused("kohonav_controller", &all, status, needle);
    };
    ctl(
        &["--sensor-timeout", "-1"],
        2,
        "invalid value '-1' for '--sensor-timeout <SECS>': must be in (0, 1000000]",
    );
    ctl(&["--resume", "--state", &state], 1, &state);
    let rules = missing(&dir, "x.rules");
    ctl(&["--policy", &format!("rules:{rules}")], 1, &rules);
    ctl(
        &["--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );

    let bag = missing(&dir, "bag");
    let rec = |args: &[&str], status, needle: &str| {
        let mut all = vec!["--domain", "182"];
        all.extend(args);
        refused("kohonav_recorder", &all, status, needle);
    };
    rec(
        &["--out", &bag, "--halt-drain", "-1"],
        2,
        "invalid value '-1' for '--halt-drain <SECONDS>': must be in [0, 1000000]",
    );
    rec(
        &["--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );
    // Its `recover` alias, parsed apart. (`--out` makes missing directories.)
    refused("kohonav_recorder", &["recover", &bag], 1, &bag);
    refused(
        "kohonav_recorder",
        &["recover", &bag, "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );

    let sample = sample_bag();
    let replay = |args: &[&str], status, needle: &str| {
        let mut all = vec!["--domain", "183"];
        all.extend(args);
        refused("kohonav_replay", &all, status, needle);
    };
    replay(
        &[&sample, "--rate", "-2"],
        2,
        "invalid value '-2' for '--rate <RATE>': must be in (0, 1.7976931348623157e308]",
    );
    replay(&[&bag], 1, &bag);
    replay(
        &[&sample, "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );
}

#[test]
fn the_tools_and_the_bench_report_errors_in_one_line() {
    let dir = scratch_dir("errors-tools");
    let work = dir.join("work").display().to_string();
    refused(
        "kohonav_bench",
        &["soak", "--seconds", "-1", "--work-dir", &work],
        1,
        "the soak's duration (--minutes, --seconds) must be positive, got -1 s",
    );
    let bins = missing(&dir, "bin");
    refused(
        "kohonav_bench",
        &["dds", "--bin-dir", &bins, "--work-dir", &work],
        1,
        &format!("--bin-dir {bins}: no such directory"),
    );
    refused(
        "kohonav_bench",
        &["soak", "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );

    // The tools take no file.
    refused(
        "kohonav_inject",
        &["--domain", "184", "send", "--wait", "-1", "beacon:stuck"],
        1,
        "--wait must be a number of seconds in 0..=1e6, got -1",
    );
    refused(
        "kohonav_inject",
        &["--domain", "184", "watch-beacons", "--timeout", "-1"],
        1,
        "--timeout must be a number of seconds in 0..=1e6, got -1",
    );
    refused(
        "kohonav_inject",
        &["--domain", "184", "send", "--no-such-flag", "beacon:stuck"],
        2,
        "unexpected argument '--no-such-flag'",
    );
    refused(
        "kohonav_hostile",
        &["--domain", "185", "--duration", "-1"],
        1,
        "--duration must be >= 0, got -1",
    );
    refused(
        "kohonav_hostile",
        &["--domain", "185", "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );
    refused(
        "kohonav_recorder_selftest_pub",
        &["--domain", "186", "--rate", "-1"],
        1,
        "--rate must be a number of rounds per second >= 0, got -1",
    );
    refused(
        "kohonav_recorder_selftest_pub",
        &["--domain", "186", "--no-such-flag"],
        2,
        "unexpected argument '--no-such-flag'",
    );
}
