//! The recorder (`kohonav_recorder`) against real readers: a Rust publisher
//! (`kohonav_recorder_selftest_pub`) or rclpy publishes a known set of messages over DDS, the
//! recorder writes a bag, and tests/py/read_bag.py checks it with the mcap 1.6.0 /
//! mcap_ros2 0.6.0 / rclpy readers of the ROS venv (counts, topics, types, ros2 profile,
//! ros2msg schemas, cdr, zstd chunks, indexes, summary, metadata.yaml).
//!
//! Domain ids 21..29. Every test that opens DDS checks first that it runs in a loopback-only
//! network namespace (launch_scripts/netns.sh).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use kohonav_tests::{Proc, Run, bin, repo_root, require_loopback_only, scratch_dir, venv_python};
use serde_json::Value;

fn recorder(domain: u16, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("kohonav_recorder"));
    c.arg("--domain")
        .arg(domain.to_string())
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("ROS_DISTRO", "kilted")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

fn selftest_pub(domain: u16, extra: &[&str]) -> Command {
    let mut c = Command::new(bin("kohonav_recorder_selftest_pub"));
    c.arg("--domain")
        .arg(domain.to_string())
        .args(extra)
        .env("ROS_DISTRO", "kilted")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn read_pipe(p: &mut Proc, stderr: bool) -> String {
    let mut s = String::new();
    if stderr {
        if let Some(mut e) = p.child.stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
    } else if let Some(mut o) = p.child.stdout.take() {
        let _ = o.read_to_string(&mut s);
    }
    s
}

/// Waits for the publisher to finish; its JSON summary (stdout) written to `expect`.
fn finish_pub(mut p: Proc, expect: &Path) -> Value {
    let status = p.wait_timeout(Duration::from_secs(90));
    let out = read_pipe(&mut p, false);
    let err = read_pipe(&mut p, true);
    assert!(
        status.is_some_and(|s| s.success()),
        "selftest publisher failed ({status:?}): {out}\n{err}"
    );
    std::fs::write(expect, &out).unwrap();
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("publisher output {out:?}: {e}"))
}

fn signal(p: &Proc, sig: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(p.child.id().to_string())
        .status();
}

/// Waits up to `timeout` for the recorder to exit; (status, its stderr).
fn finish_recorder(mut p: Proc, timeout: Duration) -> (Option<ExitStatus>, String) {
    let status = p.wait_timeout(timeout);
    let err = read_pipe(&mut p, true);
    (status, err)
}

/// Runs tests/py/read_bag.py; its JSON report, asserting that every check passed.
fn read_bag(bag: &Path, expect: Option<&Path>, no_loss: bool) -> Value {
    let mut c = Command::new(venv_python());
    c.arg(repo_root().join("tests/py/read_bag.py")).arg(bag);
    if let Some(e) = expect {
        c.arg("--expect").arg(e);
    }
    if no_loss {
        c.arg("--no-loss");
    }
    let out = c.output().expect("run read_bag.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let r: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "read_bag.py output {stdout:?}: {e}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert!(
        out.status.success() && r["ok"] == Value::Bool(true),
        "read_bag.py found problems in {}: {:#}",
        bag.display(),
        r["failures"]
    );
    r
}

fn custom(bag: &Path, key: &str) -> String {
    let meta = kohonav_bag::metadata::MetadataFile::read(bag)
        .unwrap()
        .rosbag2_bagfile_information;
    meta.custom_data
        .as_ref()
        .and_then(|c| c.get(&format!("kohonav_recorder.{key}")))
        .unwrap_or_else(|| panic!("no custom_data {key} in {meta:#?}"))
        .clone()
}

#[test]
fn records_every_topic_and_the_python_readers_agree() {
    require_loopback_only();
    let dir = scratch_dir("bags_every_topic");
    let bag = dir.join("run1");
    let expect = dir.join("expect.json");
    // The publisher starts first: its latched map, targets and beacon reach the recorder only
    // through transient local.
    let publisher = Proc::spawn(
        "selftest_pub",
        &mut selftest_pub(21, &["--count", "300", "--rate", "600", "--garbage", "3"]),
    );
    std::thread::sleep(Duration::from_millis(1000));
    let rec = Proc::spawn("recorder", &mut recorder(21, &bag, &[]));
    let published = finish_pub(publisher, &expect);
    signal(&rec, "INT");
    let (status, err) = finish_recorder(rec, Duration::from_secs(15));
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{err}"
    );
    assert!(err.contains("nothing dropped"), "{err}");
    assert!(err.contains("(3 did not decode, recorded anyway)"), "{err}");
    assert_eq!(published["published"]["/robot/sensors/left"], 300);
    let r = read_bag(&bag, Some(&expect), true);
    assert_eq!(r["counts"]["/world/map"], 1, "{r}");
    assert_eq!(r["counts"]["/robot/cmd_move"], 303, "{r}");
    assert_eq!(r["undecodable"]["/robot/cmd_move"], 3, "{r}");
    assert_eq!(custom(&bag, "stop_reason"), "SIGINT");
}

#[test]
fn sigterm_finishes_the_bag_and_operator_halt_is_ignored_without_stop_on_halt() {
    require_loopback_only();
    let dir = scratch_dir("bags_sigterm");
    let bag = dir.join("term");
    let expect = dir.join("expect.json");
    let rec = Proc::spawn(
        "recorder",
        &mut recorder(22, &bag, &["--stop-on-halt", "false", "--namespace", "/r2"]),
    );
    let publisher = Proc::spawn(
        "selftest_pub",
        &mut selftest_pub(
            22,
            &[
                "--namespace",
                "/r2",
                "--count",
                "50",
                "--halt",
                "OPERATOR_HALT",
                "--linger",
                "1.5",
            ],
        ),
    );
    finish_pub(publisher, &expect);
    let mut rec = rec;
    assert!(
        rec.child.try_wait().unwrap().is_none(),
        "the recorder stopped on a halting beacon although --stop-on-halt false"
    );
    signal(&rec, "TERM");
    let (status, err) = finish_recorder(rec, Duration::from_secs(15));
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{err}"
    );
    let r = read_bag(&bag, Some(&expect), true);
    // The SENSOR_TIMEOUT published before the recorder matched, and the OPERATOR_HALT.
    assert_eq!(r["counts"]["/r2/robot/beacon"], 2, "{r}");
    assert_eq!(custom(&bag, "stop_reason"), "SIGTERM");
}

#[test]
fn a_halting_beacon_stops_the_recorder_after_the_drain() {
    require_loopback_only();
    let dir = scratch_dir("bags_halt");
    let bag = dir.join("halt");
    let expect = dir.join("expect.json");
    let rec = Proc::spawn(
        "recorder",
        &mut recorder(23, &bag, &["--halt-drain", "0.5"]),
    );
    let publisher = Proc::spawn(
        "selftest_pub",
        &mut selftest_pub(
            23,
            &[
                "--count",
                "40",
                "--halt",
                "MISSION_COMPLETE",
                "--linger",
                "4",
            ],
        ),
    );
    // The recorder stops by itself, 0.5 s after the beacon, while the publisher lingers.
    let (status, err) = finish_recorder(rec, Duration::from_secs(40));
    let stopped_at = Instant::now();
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{err}"
    );
    assert!(
        err.contains("stopped (halting beacon MISSION_COMPLETE)"),
        "{err}"
    );
    finish_pub(publisher, &expect);
    assert!(
        stopped_at.elapsed() > Duration::from_secs(2),
        "the recorder did not stop before the publisher's linger ended"
    );
    let r = read_bag(&bag, Some(&expect), true);
    assert_eq!(r["counts"]["/robot/beacon"], 2, "{r}");
    assert_eq!(
        custom(&bag, "stop_reason"),
        "halting beacon MISSION_COMPLETE"
    );
}

#[test]
fn rclpy_publisher_bytes_are_recorded_exactly() {
    require_loopback_only();
    let dir = scratch_dir("bags_rclpy");
    let bag = dir.join("rclpy");
    let expect = dir.join("expect.json");
    let mut py = Command::new(venv_python());
    py.arg(repo_root().join("tests/py/bag_rclpy_pub.py"))
        .args(["--count", "60", "--out"])
        .arg(&expect)
        .env("ROS_DOMAIN_ID", "24")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        // A 100 ms writer heartbeat: a sample rustdds missed while matching is repaired soon.
        .env(
            "FASTDDS_DEFAULT_PROFILES_FILE",
            repo_root().join("tests/fastdds/heartbeat_100ms.xml"),
        )
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut publisher = Proc::spawn("bag_rclpy_pub", &mut py);
    // Late: the latched map must come through transient local from Fast DDS.
    std::thread::sleep(Duration::from_millis(1500));
    let rec = Proc::spawn("recorder", &mut recorder(24, &bag, &[]));
    let status = publisher.wait_timeout(Duration::from_secs(60));
    let err = read_pipe(&mut publisher, true);
    assert!(
        status.is_some_and(|s| s.success()),
        "bag_rclpy_pub.py: {status:?}\n{err}"
    );
    signal(&rec, "INT");
    let (status, rec_err) = finish_recorder(rec, Duration::from_secs(15));
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{rec_err}"
    );
    let r = read_bag(&bag, Some(&expect), true);
    assert_eq!(r["counts"]["/robot/sensors/left"], 60, "{r}");
    assert_eq!(r["counts"]["/world/map"], 1, "{r}");
    let e: Value = serde_json::from_str(&std::fs::read_to_string(&expect).unwrap()).unwrap();
    assert_eq!(e["graph"]["recorder_in_graph"], true, "{e}");
}

#[test]
fn an_unwritable_or_used_output_directory_fails_clearly() {
    // No DDS is opened (the bag is created first), but stay safe if that ever changes.
    require_loopback_only();
    let dir = scratch_dir("bags_unwritable");
    let file = dir.join("a_file");
    std::fs::write(&file, b"not a directory").unwrap();
    let used = dir.join("used");
    std::fs::create_dir_all(&used).unwrap();
    std::fs::write(used.join("metadata.yaml"), b"old").unwrap();
    for (out, expected) in [
        (file.join("bag"), "cannot create output directory"),
        (used.clone(), "already exists and is not empty"),
        (
            PathBuf::from("/proc/kohonav_bag"),
            "cannot create output directory",
        ),
    ] {
        let start = Instant::now();
        let rec = Proc::spawn("recorder", &mut recorder(29, &out, &[]));
        let (status, err) = finish_recorder(rec, Duration::from_secs(10));
        assert_eq!(
            status.and_then(|s| s.code()),
            Some(1),
            "{}: {status:?}\n{err}",
            out.display()
        );
        assert!(err.contains(expected), "{}: {err}", out.display());
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "slow failure for {}",
            out.display()
        );
    }
    assert_eq!(std::fs::read(used.join("metadata.yaml")).unwrap(), b"old");
}

#[test]
fn a_full_disk_is_an_error_exit_not_a_hang() {
    require_loopback_only();
    let dir = scratch_dir("bags_full_disk");
    let mnt = dir.join("tiny");
    std::fs::create_dir_all(&mnt).unwrap();
    // A 256 KiB tmpfs, mounted in a private mount namespace of the recorder's shell only.
    let script = format!(
        "mount -t tmpfs -o size=256k tmpfs '{m}' && exec '{r}' --domain 26 --out '{m}/bag'",
        m = mnt.display(),
        r = bin("kohonav_recorder").display()
    );
    let mut cmd = Command::new("unshare");
    cmd.args(["-m", "sh", "-c", &script])
        .env("ROS_DISTRO", "kilted")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let rec = Proc::spawn("recorder", &mut cmd);
    std::thread::sleep(Duration::from_millis(500));
    // 20k PoseStamped/s for 3 s: about 2.5 MB, ten times the file system.
    let publisher = Proc::spawn(
        "selftest_pub",
        &mut selftest_pub(
            26,
            &[
                "--flood-rate",
                "20000",
                "--flood-seconds",
                "3",
                "--linger",
                "0",
            ],
        ),
    );
    let (status, err) = finish_recorder(rec, Duration::from_secs(30));
    drop(publisher);
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{status:?}\n{err}");
    assert!(err.contains("No space left on device"), "{err}");
}

#[test]
fn keeps_up_with_a_flood_of_10k_messages_per_second() {
    require_loopback_only();
    let dir = scratch_dir("bags_flood");
    let bag = dir.join("flood");
    let expect = dir.join("expect.json");
    let rec = Proc::spawn("recorder", &mut recorder(25, &bag, &[]));
    std::thread::sleep(Duration::from_millis(500));
    let publisher = Proc::spawn(
        "selftest_pub",
        &mut selftest_pub(25, &["--flood-rate", "10000", "--flood-seconds", "3"]),
    );
    let published = finish_pub(publisher, &expect);
    signal(&rec, "INT");
    let (status, err) = finish_recorder(rec, Duration::from_secs(20));
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{err}"
    );
    eprintln!("flood: {}\n{err}", published["flood"]);
    assert_eq!(published["published"]["/robot/pose"], 30000);
    assert!(err.contains("nothing dropped"), "{err}");
    let r = read_bag(&bag, Some(&expect), true);
    assert_eq!(r["counts"]["/robot/pose"], 30000, "{r}");
}

#[test]
fn records_a_lockstep_mission_until_mission_complete() {
    let mut run = Run::new("bags_mission", 27);
    let plan = run.stack(
        &["recorder", "controller", "simulator"],
        &[("seed", "3"), ("targets", "10")],
    );
    run.launch(&plan.clone().only(&["recorder"]).unwrap());
    let rec = run.node("recorder");
    std::thread::sleep(Duration::from_millis(500));
    let mut rest = plan.only(&["controller", "simulator"]).unwrap();
    rest.node_mut("simulator")
        .unwrap()
        .args(&["--progress-interval", "0"]);
    run.launch(&rest);
    run.expect_exit_ok(run.node("simulator"), Duration::from_secs(120));
    // The controller's MISSION_COMPLETE stops the recorder.
    run.expect_exit_ok(rec, Duration::from_secs(20));
    let err = run.log("recorder");
    assert!(
        err.contains("stopped (halting beacon MISSION_COMPLETE)"),
        "{err}"
    );
    let bag = run.path("bag");
    let sim_summary = run.path("simulator.json");
    let r = read_bag(&bag, None, true);
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&sim_summary).unwrap()).unwrap();
    let steps = s["steps"].as_u64().unwrap();
    assert!(steps > 0);
    assert_eq!(
        r["counts"]["/robot/cmd_move"].as_u64(),
        Some(steps),
        "{r}\n{s}"
    );
    assert_eq!(
        r["counts"]["/robot/outcome"].as_u64(),
        Some(steps),
        "{r}\n{s}"
    );
    assert_eq!(r["counts"]["/world/map"], 1, "{r}");
    assert!(
        r["counts"]["/robot/sensors/left"].as_u64().unwrap() >= steps,
        "{r}"
    );
}

/// As rosbag2 does, a topic enters the bag when a publisher of it is seen: a replay of poses
/// from the middle of the real-time sample, with a map publisher that sends nothing (the
/// sample's one map is before the offset), gives a bag of two topics, the map with 0 messages
/// and its publisher's offer (reliable, transient local); the other seven are not there.
#[test]
fn a_topic_enters_the_bag_when_a_publisher_of_it_is_seen() {
    require_loopback_only();
    let dir = scratch_dir("bags_publisher_seen");
    let bag = dir.join("seen");
    let rec = Proc::spawn("recorder", &mut recorder(161, &bag, &[]));
    std::thread::sleep(Duration::from_millis(800));
    let sample = repo_root().join("bags/samples/fixed-seed1-rate100/bag");
    let mut replay = Proc::spawn(
        "replay",
        Command::new(bin("kohonav_replay"))
            .arg(&sample)
            .args([
                "--domain",
                "161",
                "--rate",
                "5",
                "--topics",
                "/robot/pose,/world/map",
                "--start-offset",
                "0.5",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let status = replay.wait_timeout(Duration::from_secs(60));
    assert!(status.is_some_and(|s| s.success()), "replay: {status:?}");
    std::thread::sleep(Duration::from_millis(500));
    signal(&rec, "INT");
    let (status, err) = finish_recorder(rec, Duration::from_secs(15));
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{err}"
    );
    let r = read_bag(&bag, None, true);
    let meta = kohonav_bag::metadata::MetadataFile::read(&bag)
        .unwrap()
        .rosbag2_bagfile_information;
    let listed: Vec<&str> = meta
        .topics_with_message_count
        .iter()
        .map(|t| t.topic_metadata.name.as_str())
        .collect();
    assert_eq!(listed, ["/world/map", "/robot/pose"], "{r}");
    let map = &meta.topics_with_message_count[0];
    assert_eq!(map.message_count, 0);
    let offers = &map.topic_metadata.offered_qos_profiles;
    assert_eq!(offers.len(), 1, "{offers:?}");
    assert_eq!(
        (
            offers[0].reliability.as_str(),
            offers[0].durability.as_str()
        ),
        ("reliable", "transient_local")
    );
    let poses = meta.topics_with_message_count[1].message_count;
    assert!(poses > 0 && r["counts"]["/robot/pose"] == poses, "{r}");
    // The stderr report names the same two topics.
    assert!(
        err.contains("/world/map") && !err.contains("/robot/outcome"),
        "{err}"
    );
}
