//! Bags replayed onto DDS (`kohonav_replay`), against live controllers and recorders, beside the
//! offline replay (`kohonav bag evaluate`). Uses the committed sample bags in bags/samples/.
//! Domains 51..=59, and 160 (rclpy listeners).

#[path = "rclpy_support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use kohonav::bag::Bag;
use kohonav_tests::{Proc, bin, repo_root, require_loopback_only, scratch_dir};
use serde_json::Value;

const POLICIES: [&str; 3] = ["kohonen", "lion", "fixed"];

fn sample(policy: &str) -> PathBuf {
    repo_root().join(format!("bags/samples/{policy}-seed1-targets10/bag"))
}

fn controller(domain: u16, policy: &str) -> Proc {
    Proc::spawn(
        "controller",
        Command::new(bin("kohonav_controller"))
            .args([
                "--domain",
                &domain.to_string(),
                "--policy",
                policy,
                "--seed",
                "1",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
}

fn recorder(domain: u16, out: &Path) -> Proc {
    Proc::spawn(
        "recorder",
        Command::new(bin("kohonav_recorder"))
            // The replayed MISSION_COMPLETE beacon must not end the recording early.
            .args([
                "--domain",
                &domain.to_string(),
                "--stop-on-halt",
                "false",
                "--out",
            ])
            .arg(out)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    )
}

/// Runs the replay to its end and returns its JSON summary.
fn replay(domain: u16, bag: &Path, args: &[&str], dir: &Path) -> Value {
    let summary = dir.join("replay.json");
    let mut p = Proc::spawn(
        "replay",
        Command::new(bin("kohonav_replay"))
            .arg(bag)
            .args(["--domain", &domain.to_string(), "--summary"])
            .arg(&summary)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let status = p
        .wait_timeout(Duration::from_secs(60))
        .expect("replay finishes");
    assert!(status.success(), "replay {args:?} failed: {status}");
    serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap()
}

fn evaluate(bag: &Path, policy: &str) -> Value {
    let out = Command::new(bin("kohonav"))
        .args(["bag", "evaluate"])
        .arg(bag)
        .args(["--policy", policy, "--seed", "1", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn recorded_moves(bag: &Path) -> u64 {
    kohonav::bag::info(bag, None).unwrap().steps as u64
}

#[test]
fn lockstep_replay_into_the_same_controller_reproduces_every_move() {
    require_loopback_only();
    for (i, policy) in POLICIES.iter().enumerate() {
        let domain = 51 + i as u16;
        let dir = scratch_dir(&format!("replay-same-{policy}"));
        let mut c = controller(domain, policy);
        let s = replay(domain, &sample(policy), &["--compare", "--lockstep"], &dir);
        let cmp = &s["compare"];
        assert_eq!(cmp["agreement"], 1.0, "{policy}: {s}");
        assert_eq!(
            cmp["compared"].as_u64(),
            Some(recorded_moves(&sample(policy))),
            "{policy}: {s}"
        );
        assert_eq!(cmp["missing"], 0, "{policy}: {s}");
        // The offline replay agrees.
        let e = evaluate(&sample(policy), policy);
        assert_eq!(e["agreement"], 1.0, "{policy}: {e}");
        // The controller relayed the end of the mission and stopped by itself.
        assert!(
            c.wait_timeout(Duration::from_secs(10))
                .is_some_and(|s| s.success()),
            "{policy}: controller did not finish"
        );
    }
}

#[test]
fn replay_into_another_policy_reports_the_same_agreement_as_bag_evaluate() {
    require_loopback_only();
    let bag = sample("kohonen");
    for (i, other) in ["fixed", "lion"].iter().enumerate() {
        let domain = 54 + i as u16;
        let dir = scratch_dir(&format!("replay-other-{other}"));
        let _c = controller(domain, other);
        let s = replay(domain, &bag, &["--compare", "--lockstep"], &dir);
        let e = evaluate(&bag, other);
        let (live, offline) = (&s["compare"], &e);
        assert!(live["agreement"].as_f64().unwrap() < 1.0, "{other}: {s}");
        assert_eq!(live["compared"], offline["compared"], "{other}: {s} vs {e}");
        assert_eq!(live["agreed"], offline["agreed"], "{other}: {s} vs {e}");
        assert_eq!(
            live["first_disagreement"], offline["first_disagreement"],
            "{other}"
        );
    }
}

/// Log times of a bag's messages (beacons left out: the replay does not publish them unless
/// asked), in order.
fn times(bag: &Path) -> Vec<u64> {
    let b = Bag::open(bag).unwrap();
    let mut t: Vec<u64> = b
        .records
        .iter()
        .filter(|r| !r.topic.ends_with("/robot/beacon"))
        .map(|r| r.log_time)
        .collect();
    t.sort_unstable();
    t
}

/// The real-time sample (100 steps/s): its gaps come from the simulator's clock.
fn realtime_sample() -> PathBuf {
    repo_root().join("bags/samples/fixed-seed1-rate100/bag")
}

fn replay_and_record(domain: u16, name: &str, args: &[&str]) -> (Vec<u64>, Value) {
    let dir = scratch_dir(name);
    let out = dir.join("bag");
    let mut r = recorder(domain, &out);
    std::thread::sleep(Duration::from_millis(800));
    let s = replay(domain, &realtime_sample(), args, &dir);
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        r.interrupt(Duration::from_secs(10))
            .is_some_and(|s| s.success()),
        "recorder did not finish"
    );
    (times(&out), s)
}

#[test]
fn paced_replay_keeps_the_recorded_gaps() {
    require_loopback_only();
    let original = times(&realtime_sample());
    let gaps = |t: &[u64]| {
        t.windows(2)
            .map(|w| (w[1] - w[0]) as f64 / 1e6)
            .collect::<Vec<f64>>()
    };
    let duration = |t: &[u64]| (t[t.len() - 1] - t[0]) as f64 / 1e9;

    let (at1, s1) = replay_and_record(57, "replay-rate1", &["--rate", "1"]);
    assert_eq!(
        at1.len(),
        original.len(),
        "every replayed message was recorded: {s1}"
    );
    let mut err: Vec<f64> = gaps(&at1)
        .iter()
        .zip(gaps(&original))
        .map(|(a, b)| (a - b).abs())
        .collect();
    err.sort_by(f64::total_cmp);
    let median = err[err.len() / 2];
    assert!(median < 5.0, "median gap error {median} ms at --rate 1");
    assert!(
        s1["pacing"]["median_abs_error_ms"].as_f64().unwrap() < 5.0,
        "{s1}"
    );

    let (at10, s10) = replay_and_record(58, "replay-rate10", &["--rate", "10"]);
    assert_eq!(at10.len(), original.len(), "{s10}");
    let ratio = duration(&original) / duration(&at10);
    assert!(
        (7.0..=13.0).contains(&ratio),
        "--rate 10 replayed {ratio:.1}x faster"
    );
}

#[test]
fn topic_filter_offset_and_loop() {
    require_loopback_only();
    let dir = scratch_dir("replay-filter");
    let out = dir.join("bag");
    let mut r = recorder(59, &out);
    std::thread::sleep(Duration::from_millis(800));
    // Paced (5x), so a reliable keep-last reader is never outrun and every count is exact.
    let bag = realtime_sample();
    let s = replay(59, &bag, &["--rate", "5", "--topics", "/robot/pose"], &dir);
    let poses = Bag::open(&bag).unwrap().on("/robot/pose").count() as u64;
    assert_eq!(s["published"]["/robot/pose"].as_u64(), Some(poses), "{s}");
    assert_eq!(s["published"].as_object().unwrap().len(), 1, "{s}");
    // Skipping to the middle pose publishes fewer messages.
    let b = Bag::open(&bag).unwrap();
    let start = b.records.iter().map(|r| r.log_time).min().unwrap();
    let mut pose_times: Vec<u64> = b.on("/robot/pose").map(|r| r.log_time).collect();
    pose_times.sort_unstable();
    let half = format!(
        "{}",
        (pose_times[pose_times.len() / 2] - start) as f64 / 1e9
    );
    let later = replay(
        59,
        &bag,
        &[
            "--rate",
            "5",
            "--topics",
            "/robot/pose",
            "--start-offset",
            &half,
        ],
        &dir,
    );
    let later_poses = later["published"]["/robot/pose"].as_u64().unwrap();
    assert!(later_poses < poses && later_poses > 0, "{later}");
    std::thread::sleep(Duration::from_millis(500));
    assert!(r.interrupt(Duration::from_secs(10)).is_some());
    let recorded = Bag::open(&out).unwrap();
    assert!(
        recorded.records.iter().all(|r| r.topic == "/robot/pose"),
        "only the filtered topic went out"
    );
    assert_eq!(recorded.records.len() as u64, poses + later_poses);
    // As rosbag2 does, the recorder lists the topics it saw a publisher of, not every one.
    let meta = kohonav_bag::metadata::MetadataFile::read(&out)
        .unwrap()
        .rosbag2_bagfile_information;
    let listed: Vec<(&str, u64)> = meta
        .topics_with_message_count
        .iter()
        .map(|t| (t.topic_metadata.name.as_str(), t.message_count))
        .collect();
    assert_eq!(listed, [("/robot/pose", poses + later_poses)]);
    let bag = sample("fixed");

    // --loop runs until interrupted, counting its passes.
    let summary = dir.join("loop.json");
    let mut p = Proc::spawn(
        "replay-loop",
        Command::new(bin("kohonav_replay"))
            .arg(&bag)
            .args([
                "--domain",
                "59",
                "--fast",
                "--loop",
                "--topics",
                "/robot/pose",
                "--summary",
            ])
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        p.interrupt(Duration::from_secs(10))
            .is_some_and(|s| s.success())
    );
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(s["passes"].as_u64().unwrap() >= 2, "{s}");
    assert_eq!(s["stopped_by"], "SIGINT");
}

#[test]
fn bad_replay_arguments_are_refused_before_dds() {
    for (args, needle) in [
        // The range is the option's (`add = ...` on its clap argument), checked by clap.
        (
            vec!["--rate", "0"],
            "invalid value '0' for '--rate <RATE>': must be in (0, ",
        ),
        (
            vec!["--rate", "-2"],
            "invalid value '-2' for '--rate <RATE>': must be in (0, ",
        ),
        (vec!["--topics", "/nope"], "is not a kohonav topic"),
        (vec!["--start-offset", "-1"], "--start-offset"),
        (vec!["--loop", "--compare"], "do not go together"),
    ] {
        let out = Command::new(bin("kohonav_replay"))
            .arg(sample("fixed"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
    }
    let out = Command::new(bin("kohonav_replay"))
        .arg("/nonexistent.mcap")
        .output()
        .unwrap();
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("does not exist")
    );
}

/// listen.py's name of each topic a replay publishes.
const LISTENED: [(&str, &str); 9] = [
    ("sensors/left", "/robot/sensors/left"),
    ("sensors/ahead", "/robot/sensors/ahead"),
    ("sensors/right", "/robot/sensors/right"),
    ("outcome", "/robot/outcome"),
    ("cmd_move", "/robot/cmd_move"),
    ("beacon", "/robot/beacon"),
    ("map", "/world/map"),
    ("targets", "/world/targets"),
    ("pose", "/robot/pose"),
];

/// Two rclpy listeners, the second matched a second after the first: with
/// `--wait-for-subscribers 2` the replay waits for both, and each gets every message of the
/// bag on every topic.
#[test]
fn two_listeners_matched_a_second_apart_both_get_the_whole_replay() {
    let mut st = support::Stack::new("replay-two-listeners", 160);
    let bag = realtime_sample();
    let recorded = Bag::open(&bag).unwrap();
    let summary = st.dir.join("replay.json");
    let mut replay = Command::new(bin("kohonav_replay"));
    replay
        .arg(&bag)
        .args(["--domain", "160", "--wait-for-subscribers", "2"])
        .arg("--summary")
        .arg(&summary);
    st.spawn("replay", replay);
    let listener = |st: &support::Stack| st.py_cmd("replay_listen.py", &["--idle", "3"]);
    st.spawn("first", listener(&st));
    let out = st.dir.join("first.out");
    let ready = std::time::Instant::now();
    while !std::fs::read_to_string(&out)
        .unwrap_or_default()
        .contains("LISTENING")
    {
        assert!(
            ready.elapsed() < Duration::from_secs(30),
            "the first listener did not start\n{}",
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(1));
    st.spawn("second", listener(&st));
    let status = st.wait("replay", Duration::from_secs(60));
    assert!(status.success(), "replay: {status}\n{}", st.logs());
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    for name in ["first", "second"] {
        let status = st.wait(name, Duration::from_secs(60));
        assert!(status.success(), "{name}: {status}\n{}", st.logs());
        let r = st.result(name);
        for (short, topic) in LISTENED {
            let n = recorded.on(topic).count() as u64;
            assert!(n > 0, "the sample has no {topic}");
            assert_eq!(s["published"][topic], n, "{topic}: {s}");
            assert_eq!(r["counts"][short], n, "{name} on {topic}: {r}");
        }
        assert_eq!(r["n_violations"], 0, "{name}: {r}");
    }
}
