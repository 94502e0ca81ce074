//! Per-robot views of a fleet bag (one bag, several robots' namespaces): `kohonav bag info`,
//! `bag evaluate`, `bag plot` and `kohonav_replay` with `--robot`. The fleet bag is made here
//! from two committed sample bags (bags/samples/), the first robot's under `/r1`, the
//! second's under `/r2`, so each robot's view can be checked against its own bag. Domain 172.

use std::process::{Command, Output, Stdio};
use std::time::Duration;

use kohonav_tests::{Proc, bin, repo_root, require_loopback_only, scratch_dir};
use serde_json::Value;

fn kohonav(args: &[&str]) -> Output {
    Command::new(bin("kohonav"))
        .args(args)
        .output()
        .expect("kohonav runs")
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("--json prints JSON")
}

fn refused(args: &[&str], needle: &str) {
    let out = kohonav(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

/// A fleet bag made of two sample bags, the first under `/r1` (its `/world/map` shared, left
/// outside every robot's namespace), the second under `/r2` (its map dropped).
fn two_robot_bag(dir: &std::path::Path) -> std::path::PathBuf {
    use std::sync::Arc;
    let samples = repo_root().join("bags/samples");
    let out = dir.join("fleet.mcap");
    let mut writer = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&out).unwrap(),
    ))
    .unwrap();
    for (k, sample) in ["kohonen-seed1-targets10", "lion-seed1-targets10"]
        .iter()
        .enumerate()
    {
        let bytes = std::fs::read(samples.join(sample).join("bag/bag_0.mcap")).unwrap();
        let offset = 100 * k as u16;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let topic = if m.channel.topic.starts_with("/world/") {
                if k > 0 {
                    continue;
                }
                m.channel.topic.clone()
            } else {
                format!("/r{}{}", k + 1, m.channel.topic)
            };
            let schema = m.channel.schema.as_ref().map(|s| {
                Arc::new(mcap::Schema {
                    id: s.id + offset,
                    ..(**s).clone()
                })
            });
            let channel = Arc::new(mcap::Channel {
                id: m.channel.id + offset,
                topic,
                schema,
                message_encoding: m.channel.message_encoding.clone(),
                metadata: m.channel.metadata.clone(),
            });
            writer
                .write(&mcap::Message {
                    channel,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data.clone(),
                })
                .unwrap();
        }
    }
    writer.finish().unwrap();
    out
}

/// Per-robot views of a fleet bag: `bag info` gives each robot's moves, captures, collisions
/// and steps per target (those of the sample it came from) and the fleet's sums; `--robot`
/// gives one robot's view; `bag evaluate --robot` agrees as on the robot's own bag, and
/// refuses a fleet bag without `--robot`.
#[test]
fn bag_info_and_evaluate_per_robot_of_a_fleet_bag() {
    let dir = scratch_dir("fleet_bag_views");
    let fleet = two_robot_bag(&dir);
    let fleet = fleet.to_str().unwrap();
    let samples = repo_root().join("bags/samples");
    let sample = |s: &str| samples.join(s).join("bag").display().to_string();
    let (kohonen, lion) = (
        sample("kohonen-seed1-targets10"),
        sample("lion-seed1-targets10"),
    );
    let info = |args: &[&str]| json_of(&kohonav(&[&["bag", "info", "--json"][..], args].concat()));
    let (one, two, all) = (info(&[&kohonen]), info(&[&lion]), info(&[fleet]));
    let robots = all["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 2, "{all}");
    for (robot, own) in robots.iter().zip([&one, &two]) {
        for key in ["steps", "captures", "collisions", "steps_per_target"] {
            assert_eq!(robot[key], own[key], "{key}: {robot} vs {own}");
        }
    }
    assert_eq!(
        (robots[0]["robot"].as_str(), robots[1]["robot"].as_str()),
        (Some("/r1"), Some("/r2"))
    );
    let sum = |key: &str| one[key].as_u64().unwrap() + two[key].as_u64().unwrap();
    for key in ["steps", "captures", "collisions", "messages"] {
        if key == "messages" {
            // The second sample's map is left out.
            assert!(all[key].as_u64().unwrap() < sum(key), "{all}");
        } else {
            assert_eq!(all[key].as_u64().unwrap(), sum(key), "{key}: {all}");
        }
    }
    let spt: Vec<u64> = serde_json::from_value(all["steps_per_target"].clone()).unwrap();
    assert_eq!(spt.len() as u64, sum("captures"), "{all}");
    // One robot's view is that robot's own bag's (plus the shared map).
    let r2 = info(&[fleet, "--robot", "r2"]);
    for key in [
        "steps",
        "captures",
        "collisions",
        "steps_per_target",
        "beacons",
    ] {
        assert_eq!(r2[key], two[key], "{key}");
    }
    assert!(
        r2["topics"]
            .as_array()
            .unwrap()
            .iter()
            .all(|t| !t["topic"].as_str().unwrap().starts_with("/r1/")),
        "{r2}"
    );
    let evaluate = |args: &[&str]| {
        json_of(&kohonav(
            &[
                &["bag", "evaluate", "--policy", "kohonen", "--json"][..],
                args,
            ]
            .concat(),
        ))
    };
    let own = evaluate(&[&kohonen]);
    let view = evaluate(&[fleet, "--robot", "/r1"]);
    assert_eq!(own["agreed"], view["agreed"]);
    assert_eq!(own["compared"], view["compared"]);
    assert!(own["compared"].as_u64().unwrap() > 0);
    refused(
        &["bag", "evaluate", fleet],
        "holds 2 robots (/r1, /r2): choose one (--robot)",
    );
    refused(
        &["bag", "plot", fleet, "--out", "/dev/null"],
        "choose one (--robot)",
    );
    refused(
        &["bag", "info", fleet, "--robot", "r3"],
        "no robot \"r3\" recorded (robots: /r1, /r2)",
    );
}

/// `kohonav_replay --robot r2` of the fleet bag, in lockstep into a live controller of the
/// second sample's policy: every one of that robot's recorded moves is made again, as
/// replaying its own bag does; without `--robot` the replay refuses the fleet bag before DDS.
#[test]
fn replay_of_one_robot_of_a_fleet_bag_reproduces_its_moves() {
    require_loopback_only();
    let dir = scratch_dir("fleet_bag_replay");
    let fleet = two_robot_bag(&dir);
    let out = Command::new(bin("kohonav_replay"))
        .arg(&fleet)
        .args(["--domain", "172"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("holds 2 robots (/r1, /r2): choose one (--robot)"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let mut controller = Proc::spawn(
        "controller",
        Command::new(bin("kohonav_controller"))
            .args(["--domain", "172", "--policy", "lion", "--seed", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let summary = dir.join("replay.json");
    let mut replay = Proc::spawn(
        "replay",
        Command::new(bin("kohonav_replay"))
            .arg(&fleet)
            .args([
                "--robot",
                "r2",
                "--compare",
                "--lockstep",
                "--domain",
                "172",
            ])
            .arg("--summary")
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let status = replay
        .wait_timeout(Duration::from_secs(60))
        .expect("the replay finishes");
    assert!(status.success(), "replay: {status}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let lion = repo_root().join("bags/samples/lion-seed1-targets10/bag");
    let moves =
        json_of(&kohonav(&["bag", "info", "--json", lion.to_str().unwrap()]))["steps"].clone();
    assert_eq!(s["compare"]["agreement"], 1.0, "{s}");
    assert_eq!(s["compare"]["compared"], moves, "{s}");
    assert_eq!(s["compare"]["missing"], 0, "{s}");
    assert!(
        controller
            .wait_timeout(Duration::from_secs(10))
            .is_some_and(|s| s.success()),
        "the controller did not finish on the replayed MISSION_COMPLETE"
    );
}
