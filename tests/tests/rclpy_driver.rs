//! Driver swap: tests/py/driver.py, an rclpy robot driver with its own grid world written from
//! docs/protocol.md alone, takes the simulator's place. The Rust controller (Kohonen learner)
//! and recorder, unchanged, take it through a training run until every target is captured:
//! the controller relays MISSION_COMPLETE, the driver exits 0, and the bag holds exactly what
//! the driver published.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::{Value, json};
use support::{Stack, u};

#[test]
fn rust_controller_and_recorder_train_on_an_rclpy_driver() {
    let mut st = Stack::new("rclpy_driver", 35);
    // The file's recorder writes <run_dir>/bag; the driver takes the simulator's place.
    let bag = st.dir.join("bag");
    let log = st.dir.join("driver_log.json");
    let plan = st.plan(
        &["recorder", "controller"],
        &[("seed", "4"), ("policy", "kohonen")],
    );
    st.launch(&plan);
    // --subscribers 2: the driver starts once the controller and the recorder both listen.
    let (status, r) = st.run_py(
        "driver",
        "driver.py",
        &[
            "--seed",
            "4",
            "--subscribers",
            "2",
            "--log",
            log.to_str().unwrap(),
            "--stall",
            "10",
        ],
        Duration::from_secs(50),
    );
    assert!(
        status.success(),
        "driver.py exited with {status}: {r}\n{}",
        st.logs()
    );
    assert_eq!(r["exit"], json!("mission_complete"), "{r}");
    let steps = u(&r, "steps");
    assert!(steps >= 10, "{r}");
    assert_eq!(u(&r, "captures"), 10);
    assert_eq!(u(&r, "targets_remaining"), 0);
    assert_eq!(r["beacon"]["reason"], json!(0), "MISSION_COMPLETE: {r}");
    assert_eq!(
        u(&r, "stale_moves"),
        0,
        "in lockstep no move comes late: {r}"
    );
    assert_eq!(u(&r, "bad_moves"), 0, "{r}");
    eprintln!(
        "driver: {steps} steps, {:.0} steps/s",
        r["steps_per_s"].as_f64().unwrap()
    );

    // The controller and the recorder stop on SIGINT (the controller may have stopped already
    // after MISSION_COMPLETE); the recorder closes the bag.
    for n in ["controller", "recorder"] {
        let status = if st.running(n) {
            st.interrupt(n, Duration::from_secs(10))
        } else {
            st.proc(n).wait_timeout(Duration::ZERO)
        };
        let status = status.unwrap_or_else(|| panic!("{n} did not stop\n{}", st.logs()));
        assert!(status.success(), "{n} exited with {status}\n{}", st.logs());
    }

    // The bag holds the driver's messages, byte-for-value.
    let (status, b) = st.run_py(
        "contents",
        "mcap_contents.py",
        &[bag.to_str().unwrap()],
        Duration::from_secs(30),
    );
    assert!(status.success(), "mcap_contents.py failed\n{}", st.logs());
    assert_eq!(b["errors"], json!([]), "{}", b["errors"]);
    let sent: Value = serde_json::from_str(&std::fs::read_to_string(&log).unwrap()).unwrap();
    // Three topics: the recorder's log-time order may interleave them differently.
    let sorted = |v: &Value| {
        let mut all: Vec<String> = v.as_array().unwrap().iter().map(Value::to_string).collect();
        all.sort();
        all
    };
    assert_eq!(
        b["readings"].as_array().unwrap().len(),
        3 * (steps as usize + 1),
        "readings recorded"
    );
    assert!(
        sorted(&b["readings"]) == sorted(&sent["readings"]),
        "recorded readings differ from what the driver published"
    );
    assert_eq!(
        b["outcomes"], sent["outcomes"],
        "recorded outcomes differ from what the driver published"
    );
    assert_eq!(u(&b, "poses"), u(&sent, "poses"), "poses");
    let recorded_moves = b["moves"].as_array().unwrap();
    let executed = sent["moves"].as_array().unwrap();
    assert_eq!(executed.len() as u64, steps);
    assert!(
        recorded_moves.len() >= executed.len(),
        "{} moves recorded, {} executed",
        recorded_moves.len(),
        executed.len()
    );
    assert_eq!(
        &recorded_moves[..executed.len()],
        &executed[..],
        "recorded moves differ from the moves the driver executed"
    );
    let beacons = b["beacons"].as_array().unwrap();
    assert!(
        beacons.iter().any(|x| x[1] == json!(0)),
        "no MISSION_COMPLETE in the bag: {beacons:?}"
    );
    assert_eq!(b["map"]["width"], json!(20));
    assert_eq!(b["map"]["height"], json!(20));
    assert_eq!(b["map"]["frame_id"], json!("map"));
    assert_eq!(
        b["targets"],
        json!(0),
        "the last targets list recorded is empty"
    );
    for (t, ty) in [
        ("/robot/sensors/ahead", "kohonav_msgs/msg/SensorReading"),
        ("/robot/outcome", "kohonav_msgs/msg/Outcome"),
        ("/robot/cmd_move", "kohonav_msgs/msg/Move"),
        ("/world/map", "nav_msgs/msg/OccupancyGrid"),
    ] {
        assert_eq!(b["topics"][t]["schema"], json!(ty), "{t}: {}", b["topics"]);
        assert_eq!(b["topics"][t]["message_encoding"], json!("cdr"), "{t}");
    }
}
