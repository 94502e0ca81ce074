//! A reader killed with SIGKILL in the middle of a long replay does not stall the replay for
//! the readers still alive. The killed reader stays matched for its DDS lease (50 s for a
//! rustdds participant, 20 s for Fast DDS) and never acknowledges again, and rustdds blocks a
//! reliable writer at 8192 unacknowledged samples; `kohonav_replay` renews such a writer
//! (`kohonav_node::RenewingPublisher`, as the simulator and the controller do) instead of
//! losing every message until the lease ends. The killed reader is a `kohonav_recorder` in one
//! test and an rclpy listener (`tests/py/replay_listen.py`) in the other; the live reader is
//! a `kohonav_recorder`, whose bag has every pose it received with its receive time.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release --test replay_renew` (after `cargo build --workspace --release`). Domains 195 and
//! 196.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use kohonav_bag::Bag;
use kohonav_msgs::decode;
use kohonav_msgs::geometry_msgs::PoseStamped;
use kohonav_tests::bin;
use serde_json::Value;
use support::Stack;

/// The recorded flood: poses at this rate for [`FLOOD_SECONDS`], replayed at half the pace.
const FLOOD_RATE: &str = "5000";
const FLOOD_SECONDS: &str = "5";
const POSES: u64 = 25_000;
const REPLAY_RATE: &str = "0.5";
/// The longest pause the live reader may see between two poses: a renewal costs the 100 ms
/// write timeout and the 0.5 s the replay gives the live readers to match the new writer; a
/// stall behind the dead reader lasts until its lease ends.
const MAX_GAP: Duration = Duration::from_secs(2);

/// Who reads the replay and is killed.
#[derive(Clone, Copy)]
enum Victim {
    Recorder,
    Rclpy,
}

/// `binary --domain D args...`, a kohonav binary on the stack's domain.
fn node(st: &Stack, binary: &str, args: &[&str]) -> Command {
    let mut c = Command::new(bin(binary));
    c.arg("--domain").arg(st.domain.to_string()).args(args);
    c
}

/// Waits until `<name>.<ext>` of the stack contains `what`; panics with every log after
/// `timeout`.
fn wait_for_output(st: &Stack, name: &str, ext: &str, what: &str, timeout: Duration) {
    let path = st.dir.join(format!("{name}.{ext}"));
    let end = Instant::now() + timeout;
    while !std::fs::read_to_string(&path).is_ok_and(|t| t.contains(what)) {
        assert!(
            Instant::now() < end,
            "no {what:?} in {} after {timeout:?}\n{}",
            path.display(),
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// SIGKILL: no handler runs, nothing is flushed or said goodbye to.
fn kill9(st: &mut Stack, name: &str) {
    let pid = st.proc(name).child.id().to_string();
    let status = Command::new("kill").args(["-KILL", &pid]).status();
    assert!(status.is_ok_and(|s| s.success()), "kill -9 {name}");
    let s = st.wait(name, Duration::from_secs(5));
    assert!(
        s.code().is_none(),
        "{name} was not killed by the signal: {s}"
    );
}

/// The flood's `position.x` (its index) of every pose of the bag at `dir`, in bag order,
/// and the largest gap between the receive times of two poses in a row.
fn poses_of(dir: &Path) -> (Vec<u64>, Duration) {
    let bag = Bag::open(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let mut xs = Vec::new();
    let mut max_gap = 0;
    let mut last: Option<u64> = None;
    for r in bag.on("/robot/pose") {
        let p: PoseStamped = decode(&r.data).expect("a recorded pose decodes");
        xs.push(p.pose.position.x as u64);
        if let Some(t) = last {
            max_gap = max_gap.max(r.log_time.saturating_sub(t));
        }
        last = Some(r.log_time);
    }
    (xs, Duration::from_nanos(max_gap))
}

fn u64_at(v: &Value, path: &[&str]) -> u64 {
    path.iter()
        .fold(v, |v, k| &v[k])
        .as_u64()
        .unwrap_or_else(|| panic!("no count {path:?} in {v}"))
}

/// The bag of a recorded flood of [`POSES`] poses, evenly spaced, each with its index in
/// position.x.
fn record_flood(st: &mut Stack) -> std::path::PathBuf {
    let source = st.dir.join("source");
    let rec = node(st, "kohonav_recorder", &["--out", source.to_str().unwrap()]);
    st.spawn("source_recorder", rec);
    wait_for_output(
        st,
        "source_recorder",
        "err",
        "loopback only",
        Duration::from_secs(10),
    );
    let flood = node(
        st,
        "kohonav_recorder_selftest_pub",
        &["--flood-rate", FLOOD_RATE, "--flood-seconds", FLOOD_SECONDS],
    );
    st.spawn("flood", flood);
    let status = st.wait("flood", Duration::from_secs(60));
    assert!(status.success(), "flood: {status}\n{}", st.logs());
    let status = st.interrupt("source_recorder", Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "source recorder: {status:?}\n{}",
        st.logs()
    );
    let out = std::fs::read_to_string(st.dir.join("flood.out")).unwrap_or_default();
    let flood: Value = serde_json::from_str(out.trim()).expect("the flood's summary");
    assert_eq!(u64_at(&flood, &["flood", "messages"]), POSES, "{flood}");
    let (recorded, recorded_gap) = poses_of(&source);
    assert_eq!(
        recorded,
        (0..POSES).collect::<Vec<_>>(),
        "the source bag has every pose of the flood, in order"
    );
    // At half the pace, no recorded pause comes near the gap the live reader is allowed.
    assert!(recorded_gap < MAX_GAP / 4, "{recorded_gap:?}");
    source
}

/// `victim` and a live recorder read a 25,000-pose replay; the victim is killed with SIGKILL
/// about 4000 poses in. The replay renews its pose writer (at least once: more than twice
/// 8192 poses follow the kill), runs to the end of the bag and exits 0, and the live recorder
/// gets every pose, with no pause longer than [`MAX_GAP`].
fn killed_reader_mid_replay(test: &str, domain: u16, victim: Victim) {
    let mut st = Stack::new(test, domain);
    let source = record_flood(&mut st);

    let victim_cmd = match victim {
        Victim::Recorder => {
            let out = st.dir.join("victim");
            node(&st, "kohonav_recorder", &["--out", out.to_str().unwrap()])
        }
        // It would stop 2 s after the last message; it is killed long before.
        Victim::Rclpy => st.py_cmd("replay_listen.py", &["--timeout", "300", "--idle", "300"]),
    };
    st.spawn("victim", victim_cmd);
    if let Victim::Rclpy = victim {
        wait_for_output(&st, "victim", "out", "LISTENING", Duration::from_secs(30));
    }
    let live_bag = st.dir.join("live");
    let live = node(
        &st,
        "kohonav_recorder",
        &["--out", live_bag.to_str().unwrap()],
    );
    st.spawn("live", live);
    let summary = st.dir.join("replay.json");
    let replay = node(
        &st,
        "kohonav_replay",
        &[
            source.to_str().unwrap(),
            "--topics",
            "/robot/pose",
            "--rate",
            REPLAY_RATE,
            "--wait-for-subscribers",
            "2",
            "--summary",
            summary.to_str().unwrap(),
        ],
    );
    st.spawn("replay", replay);
    wait_for_output(&st, "replay", "err", "replaying", Duration::from_secs(40));
    // About 4000 poses in (2500 a second).
    std::thread::sleep(Duration::from_millis(1600));
    kill9(&mut st, "victim");
    // Minutes: a replay stalled behind the dead reader goes on only after its lease.
    let status = st.wait("replay", Duration::from_secs(120));
    assert!(status.success(), "replay: {status}\n{}", st.logs());
    let status = st.interrupt("live", Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "live recorder: {status:?}\n{}",
        st.logs()
    );

    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap())
        .expect("the replay's summary");
    eprintln!("replay summary: {s}");
    assert_eq!(u64_at(&s, &["published", "/robot/pose"]), POSES, "{s}");
    assert_eq!(s["stopped_by"], "end of bag", "{s}");
    for lost in ["publish_failed", "not_published"] {
        assert!(s["warnings"][lost].is_null(), "{lost}: {s}");
    }
    let renewals = u64_at(&s, &["writer_renewals"]);
    assert!(renewals >= 1, "the pose writer was never renewed: {s}");
    assert_eq!(
        u64_at(&s, &["warnings", "publisher_renewed"]),
        renewals,
        "{s}"
    );
    let log = std::fs::read_to_string(st.dir.join("replay.err")).unwrap_or_default();
    assert!(log.contains("publisher_renewed: /robot/pose"), "{log}");

    let (got, gap) = poses_of(&live_bag);
    let got_set: BTreeSet<u64> = got.iter().copied().collect();
    let missing: Vec<u64> = (0..POSES).filter(|x| !got_set.contains(x)).collect();
    assert!(
        missing.is_empty(),
        "the live reader lacks {} of {POSES} poses (first {:?}, last {:?}); replay: {s}",
        missing.len(),
        missing.first(),
        missing.last()
    );
    assert_eq!(got.len() as u64, POSES, "no pose twice");
    assert!(
        gap < MAX_GAP,
        "the live reader waited {gap:?} for a pose; replay: {s}"
    );
    eprintln!(
        "{test}: {renewals} writer renewals, the live reader got all {POSES} poses, its \
         longest wait {gap:?}"
    );
}

#[test]
fn a_killed_recorder_does_not_stall_a_replay_for_the_live_one() {
    killed_reader_mid_replay("replay_renew_recorder", 195, Victim::Recorder);
}

#[test]
fn a_killed_rclpy_listener_does_not_stall_a_replay_for_the_live_one() {
    killed_reader_mid_replay("replay_renew_rclpy", 196, Victim::Rclpy);
}
