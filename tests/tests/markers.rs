//! The viewer markers (`/robot/sensor_rays`, `visualization_msgs/msg/MarkerArray`): a lockstep
//! mission recorded by the recorder, its markers decoded by the real readers of the ROS venv
//! (tests/py/bag_markers.py: mcap_ros2 from the bag's schema and rclpy with the installed
//! visualization_msgs), checked against the bag's own sensor, pose and target messages and, for
//! step 0, against the markers of the world the simulator draws; `kohonav bag info` lists the
//! topic. The table's type hashes against rclpy's endpoints. And the Foxglove layout of
//! docs/foxglove, which must name only protocol topics.
//!
//! Domain ids 170..179. The DDS test checks first that it runs in a loopback-only network
//! namespace (launch_scripts/netns.sh).

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Duration;

use clap::Parser;
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::visualization_msgs::{Marker, MarkerArray};
use kohonav_protocol::topics;
use kohonav_simulator::rays;
use kohonav_simulator::{Args, Config};
use kohonav_tests::{Run, bin, repo_root, venv_python};
use serde_json::Value;

/// Runs a tests/py script on `bag`; its `RESULT` JSON.
fn py_result(script: &str, bag: &std::path::Path) -> Value {
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py").join(script))
        .arg(bag)
        .output()
        .unwrap_or_else(|e| panic!("running {script}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "{script} printed no RESULT: {stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{script}: {e}: {line}"))
}

#[test]
fn a_recorded_mission_has_decodable_markers_of_every_step() {
    let mut run = Run::new("markers_mission", 170);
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
        // Every step's markers (the default publishes at most 30 a second).
        .args(&["--progress-interval", "0", "--rays-rate", "0"]);
    run.launch(&rest);
    run.expect_exit_ok(run.node("simulator"), Duration::from_secs(120));
    run.expect_exit_ok(rec, Duration::from_secs(20));
    let bag = run.path("bag");
    let sim = run.json("simulator.json");
    let steps = sim["steps"].as_u64().unwrap();

    let r = py_result("bag_markers.py", &bag);
    assert_eq!(r["ok"], true, "{:#}", r["failures"]);
    // One marker message per pose: every step published, re-sends add none (the recorder may
    // match after step 0 went out; the step after the last move goes out too).
    let count = r["count"].as_u64().unwrap();
    assert_eq!(Some(count), r["poses"].as_u64(), "{r}");
    assert!(
        (steps.saturating_sub(1)..=steps + 1).contains(&count),
        "{count} marker messages for {steps} steps"
    );

    // The colour of each class is the one the simulator documents.
    let colour = |c: kohonav_msgs::std_msgs::ColorRGBA| {
        [c.r, c.g, c.b, c.a].map(|v| Value::from(f64::from(v)))
    };
    for (kind, want) in [
        ("0", rays::EMPTY_COLOR),
        ("1", rays::WALL_COLOR),
        ("2", rays::TARGET_COLOR),
    ] {
        if let Some(got) = r["colour_by_kind"].get(kind) {
            assert_eq!(got.as_array().unwrap()[..], colour(want), "kind {kind}");
        }
    }
    assert!(
        r["colour_by_kind"].as_object().unwrap().len() >= 2,
        "a whole mission sees walls and targets: {r}"
    );

    // The first recorded step (the recorder may match the simulator's volatile writers after
    // step 0 went out), field by field as rclpy decoded it, against the markers of the world of
    // seed 3 with 10 targets after the recorded moves before it.
    let first: MarkerArray = serde_json::from_value(r["first"].clone()).unwrap();
    let first_step = r["first_step"].as_u64().expect("the first markers' step") as usize;
    let stamp: Time = first.markers[0].header.stamp;
    let args = [
        "kohonav_simulator",
        "--domain",
        "0",
        "--seed",
        "3",
        "--targets",
        "10",
    ];
    let mut world = Config::from_args(Args::try_parse_from(args).unwrap())
        .unwrap()
        .validate()
        .unwrap();
    for (k, m) in r["moves"].as_array().unwrap()[..first_step]
        .iter()
        .enumerate()
    {
        let code = m
            .as_u64()
            .unwrap_or_else(|| panic!("no recorded move of step {k}"));
        world.apply(sim_world::Move::from_code(code as u8).unwrap());
    }
    let expected = rays::sensor_rays(&world, &world.sense(), stamp);
    assert_eq!(first, expected, "step {first_step}");
    assert!(first.markers.iter().all(|m| m.action == Marker::ADD));

    // The generic bag checks (schema = the golden rosbag2 text, topic_type_hash = the RIHS01
    // hash of the installed visualization_msgs/msg/MarkerArray.json, both decoders agree).
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py/read_bag.py"))
        .arg(&bag)
        .arg("--no-loss")
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(out.status.success(), "read_bag.py: {report}");
    assert_eq!(
        report["counts"][topics::SENSOR_RAYS.path].as_u64(),
        Some(count)
    );

    // `kohonav bag info` lists the topic with its type and count.
    let out = Command::new(bin("kohonav"))
        .args(["bag", "info", "--json"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    let listed = info["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == topics::SENSOR_RAYS.path)
        .unwrap_or_else(|| {
            panic!(
                "bag info does not list {}: {info}",
                topics::SENSOR_RAYS.path
            )
        });
    assert_eq!(listed["type_name"], "visualization_msgs/msg/MarkerArray");
    assert_eq!(listed["count"].as_u64(), Some(count));
}

/// The hashes of the topic table (MarkerArray's among them) are those rclpy's own endpoints
/// carry in discovery.
#[test]
fn rclpy_reports_the_type_hashes_of_the_topic_table() {
    kohonav_tests::require_loopback_only();
    let types: BTreeSet<&str> = topics::ALL.iter().map(|t| t.type_name).collect();
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py/type_hash.py"))
        .arg("171")
        .args(&types)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| panic!("{stdout}\n{}", String::from_utf8_lossy(&out.stderr)));
    let hashes: Value = serde_json::from_str(line).unwrap();
    for t in &topics::ALL {
        assert_eq!(
            hashes[t.type_name], t.type_hash,
            "{} ({})",
            t.path, t.type_name
        );
    }
}

/// The topic a Foxglove message path names (`/robot/outcome.step` -> `/robot/outcome`).
fn topic_of(path: &str) -> &str {
    let end = path.find(['.', '{', '[']).unwrap_or(path.len());
    &path[..end]
}

/// Every string value in `v` that starts with `/` (topics and message paths).
fn slash_strings<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
    match v {
        Value::String(s) if s.starts_with('/') => out.push(s),
        Value::Array(a) => a.iter().for_each(|x| slash_strings(x, out)),
        Value::Object(o) => o.values().for_each(|x| slash_strings(x, out)),
        _ => {}
    }
}

/// The panel ids of a layout tree (a panel id, or `{first, second, direction, ...}`).
fn panels<'a>(node: &'a Value, out: &mut Vec<&'a str>) {
    match node {
        Value::String(id) => out.push(id),
        Value::Object(o) => {
            panels(&o["first"], out);
            panels(&o["second"], out);
        }
        other => panic!("layout node {other}"),
    }
}

/// The string constant `export const NAME = "..."` or the array `export const NAME = [...]` of
/// a Foxglove user script.
fn script_const<'a>(source: &'a str, name: &str) -> Vec<&'a str> {
    let decl = format!("export const {name} = ");
    let rest = &source[source.find(&decl).unwrap_or_else(|| panic!("no {decl}")) + decl.len()..];
    let value = &rest[..rest.find(';').unwrap()];
    value.split('"').skip(1).step_by(2).collect()
}

#[test]
fn the_foxglove_layout_parses_and_names_only_protocol_topics() {
    let path = repo_root().join("docs/foxglove/kohonav_layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    // What Foxglove's "Export layout" writes.
    let keys: BTreeSet<&str> = layout
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    assert_eq!(
        keys,
        BTreeSet::from([
            "configById",
            "globalVariables",
            "userNodes",
            "playbackConfig",
            "layout"
        ])
    );
    let config = layout["configById"].as_object().unwrap();
    let mut ids = Vec::new();
    panels(&layout["layout"], &mut ids);
    let ids: BTreeSet<&str> = ids.into_iter().collect();
    let configured: BTreeSet<&str> = config.keys().map(|k| k.as_str()).collect();
    assert_eq!(ids, configured, "every panel placed once and configured");
    for id in &ids {
        let kind = id.split('!').next().unwrap();
        assert!(["3D", "Plot", "RawMessages"].contains(&kind), "{id}");
    }

    // User scripts read protocol topics and publish under /studio_script/.
    let protocol: BTreeSet<&str> = topics::ALL.iter().map(|t| t.path).collect();
    let mut outputs = BTreeSet::new();
    for (name, script) in layout["userNodes"].as_object().unwrap() {
        let source = script["sourceCode"].as_str().unwrap();
        for input in script_const(source, "inputs") {
            assert!(protocol.contains(input), "script {name} reads {input}");
        }
        let [output] = script_const(source, "output")[..] else {
            panic!("script {name}: one output")
        };
        assert!(output.starts_with("/studio_script/"), "{output}");
        outputs.insert(output);
    }

    let mut referenced = Vec::new();
    for panel in config.values() {
        slash_strings(panel, &mut referenced);
        if let Some(t) = panel.get("topics") {
            referenced.extend(t.as_object().unwrap().keys().map(|k| k.as_str()));
        }
    }
    let referenced: BTreeSet<&str> = referenced.into_iter().map(topic_of).collect();
    for t in &referenced {
        assert!(
            protocol.contains(t) || outputs.contains(t),
            "the layout names {t}, not a protocol topic"
        );
    }
    // Map, pose, targets, rays, beacons, and the plots' outcome and steps per capture.
    for t in [
        topics::MAP.path,
        topics::POSE.path,
        topics::TARGETS.path,
        topics::SENSOR_RAYS.path,
        topics::BEACON.path,
        topics::OUTCOME.path,
        "/studio_script/steps_per_capture",
    ] {
        assert!(referenced.contains(t), "the layout does not show {t}");
    }
}
