//! An rclpy node decodes what the Rust simulator and controller publish, with the generated
//! Python `kohonav_msgs` (and nav_msgs / geometry_msgs): the three sensor topics, the outcome,
//! the moves, the pose and the latched map and targets, each checked against
//! docs/protocol.md by tests/py/listen.py.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::{Value, json};
use support::{Stack, f, u};

#[test]
fn rclpy_decodes_sensors_outcome_and_moves_from_the_rust_nodes() {
    let mut st = Stack::new("rclpy_sensors", 32);
    // rclpy listens first; the simulator runs in real time, so the listener may join anywhere.
    st.spawn(
        "listen",
        st.py_cmd("listen.py", &["--steps", "60", "--timeout", "25"]),
    );
    let plan = st.plan(
        &["controller", "simulator"],
        &[("seed", "11"), ("policy", "fixed"), ("rate", "50")],
    );
    st.launch(&plan);
    let status = st.wait("listen", Duration::from_secs(40));
    let r = st.result("listen");
    assert!(
        status.success(),
        "listen.py failed: {status}\n{}",
        st.logs()
    );

    // Every message decoded and passed the contract checks.
    assert_eq!(
        r["violations"],
        json!([]),
        "contract violations seen by rclpy: {}\n{}",
        r["violations"],
        st.logs()
    );
    assert_eq!(u(&r, "n_violations"), 0);
    // A real-time controller may skip a step whose readings came in late (counted by it as a
    // stale reading); at 50 Hz on an idle machine it skips none, under CI load a few.
    assert!(
        u(&r, "move_gaps") <= 3,
        "{} moves skipped: {r}",
        r["move_gaps"]
    );
    assert!(
        u(&r, "complete_steps") >= 60,
        "only {} complete steps: {r}\n{}",
        r["complete_steps"],
        st.logs()
    );
    let counts = &r["counts"];
    for frame in ["left", "ahead", "right"] {
        let n = counts[format!("sensors/{frame}")].as_u64().unwrap_or(0);
        assert!(n >= 60, "{n} readings on /robot/sensors/{frame}: {counts}");
    }
    assert!(
        counts["outcome"].as_u64().unwrap_or(0) >= 59,
        "outcomes: {counts}"
    );
    assert!(
        counts["cmd_move"].as_u64().unwrap_or(0) >= 59,
        "moves: {counts}"
    );
    assert!(
        counts["pose"].as_u64().unwrap_or(0) >= 59,
        "poses: {counts}"
    );
    // Moves answered the readings and the outcomes agree with what the readings predicted.
    assert!(
        u(&r, "cross_checked") >= 55,
        "only {} steps cross-checked: {r}",
        r["cross_checked"]
    );

    // Values are of the generated Python types and in range.
    let sample = r["samples"]["sensors/ahead"].as_str().unwrap();
    assert!(
        sample.starts_with("kohonav_msgs.msg.SensorReading("),
        "{sample}"
    );
    assert!(
        r["samples"]["outcome"]
            .as_str()
            .unwrap()
            .starts_with("kohonav_msgs.msg.Outcome(")
    );
    for k in r["kinds_seen"].as_array().unwrap() {
        assert!([0, 1, 2].contains(&k.as_u64().unwrap()), "kind {k}");
    }
    assert!(
        r["kinds_seen"].as_array().unwrap().len() >= 2,
        "60 steps in the default world see more than one kind: {r}"
    );
    let max_range = r["max_range"].as_array().unwrap();
    assert_eq!(
        max_range.len(),
        1,
        "one max_range for every reading: {max_range:?}"
    );
    assert!(max_range[0].as_f64().unwrap() >= 1.0);

    // The latched world, as a late-joining rclpy node gets it.
    let map: &Value = &r["map"];
    assert_eq!(map["frame_id"], json!("map"), "{map}");
    assert_eq!(f(map, "resolution"), 1.0);
    assert_eq!(u(map, "cells"), u(map, "width") * u(map, "height"));
    assert!(
        map["values"].as_array().unwrap().contains(&json!(100)),
        "walls are 100: {map}"
    );
    let targets = &r["targets"];
    assert_eq!(targets["frame_id"], json!("map"), "{targets}");
    let remaining = r["last_targets_remaining"].as_i64().unwrap();
    assert!(remaining > 0, "{r}");
    // The latched list and the outcomes come from two writers, and DDS orders samples only per
    // writer: the list the probe saw last can lag the newest outcome (by a capture or more), or
    // lead it by the one capture whose list went out just before its outcome (the simulator
    // publishes the new list, then the step; seen in CI: 36 listed, 37 remaining).
    let count = u(targets, "count") as i64;
    assert!(
        count >= remaining - 1,
        "targets {targets} vs {remaining} remaining"
    );
}
