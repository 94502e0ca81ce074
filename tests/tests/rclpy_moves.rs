//! Moves published by rclpy are obeyed by the Rust simulator. tests/py/play_controller.py plays
//! the controller in lockstep for 30 steps and records readings, outcome and pose around every
//! move; this test checks each step against the contract: LEFT turns the yaw by +45°, RIGHT by
//! −45°, both in place with result NOTHING; AHEAD advances one cell along the heading
//! (wrapping on the torus), captures a target adjacent ahead (one target fewer) or collides
//! with an adjacent wall (the robot stays); and the readings of every step are the ray cast of
//! the latched map and targets from the pose. Then rclpy raises OPERATOR_HALT and the simulator
//! stops.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::{Value, json};
use support::{Stack, i, u};

const LEFT: u64 = 0;
const AHEAD: u64 = 1;
const RIGHT: u64 = 2;
const NOTHING: u64 = 0;
const CAPTURE: u64 = 1;
const COLLISION: u64 = 2;
const WALL: u64 = 1;
const TARGET: u64 = 2;

/// The cell step of a yaw (map frame, y up): east (0°) is (1, 0), north-east (45°) is (1, 1).
fn delta(yaw: i64) -> (i64, i64) {
    let r = (yaw as f64).to_radians();
    (r.cos().round() as i64, r.sin().round() as i64)
}

#[test]
fn moves_from_rclpy_are_obeyed_by_the_simulator() {
    let mut st = Stack::new("rclpy_moves", 33);
    let steps = 30;
    st.spawn(
        "play",
        st.py_cmd(
            "play_controller.py",
            &["--steps", &steps.to_string(), "--halt", "--timeout", "35"],
        ),
    );
    // No `rate`: the file's simulator runs in lockstep.
    let plan = st.plan(&["simulator"], &[("seed", "5")]);
    st.launch(&plan);
    let status = st.wait("play", Duration::from_secs(45));
    let r = st.result("play");
    assert!(
        status.success(),
        "play_controller.py failed: {status}\n{}",
        st.logs()
    );
    assert_eq!(r["errors"], json!([]), "{}\n{}", r["errors"], st.logs());

    let map = &r["map"];
    assert_eq!(map["frame_id"], json!("map"), "no latched map: {r}");
    let (w, h) = (u(map, "width") as i64, u(map, "height") as i64);
    let trace = r["trace"].as_array().unwrap();
    assert_eq!(trace.len(), steps, "{r}");

    let mut checked_pose = 0;
    let mut checked_readings = 0;
    let mut seen = [0usize; 3]; // moves
    let mut results = [0usize; 3];
    for e in trace {
        let k = u(e, "step");
        let readings = e["readings"].as_array().unwrap();
        for (n, frame) in ["left", "ahead", "right"].iter().enumerate() {
            assert_eq!(
                readings[n][2],
                json!(frame),
                "step {k}: frame ids {readings:?}"
            );
        }
        let mv = u(e, "move");
        seen[mv as usize] += 1;
        let out = &e["outcome"];
        let result = u(out, "result");
        results[result as usize] += 1;
        let ahead = &readings[1];
        let adjacent = ahead[1].as_f64() == Some(0.0);
        let want = match mv {
            AHEAD if adjacent && ahead[0] == json!(TARGET) => CAPTURE,
            AHEAD if adjacent && ahead[0] == json!(WALL) => COLLISION,
            _ => NOTHING,
        };
        assert_eq!(
            result, want,
            "step {k}: move {mv} with ahead {ahead:?} gave {out}"
        );

        // The readings are what the map, the targets and the pose say they should be.
        if let Some(expected) = e.get("expected_readings").and_then(Value::as_array) {
            for n in 0..3 {
                assert_eq!(
                    expected[n][0], readings[n][0],
                    "step {k} sensor {n}: kinds {expected:?} vs {readings:?} at {}",
                    e["pose_before"]
                );
                assert_eq!(
                    expected[n][1].as_f64(),
                    readings[n][1].as_f64(),
                    "step {k} sensor {n}: distances {expected:?} vs {readings:?}"
                );
            }
            checked_readings += 1;
        }

        let (Some(b), Some(a)) = (e["pose_before"].as_object(), e["pose_after"].as_object()) else {
            continue;
        };
        let (bx, by, byaw) = (
            b["col"].as_i64().unwrap(),
            b["row"].as_i64().unwrap(),
            b["yaw"].as_i64().unwrap(),
        );
        let (ax, ay, ayaw) = (
            a["col"].as_i64().unwrap(),
            a["row"].as_i64().unwrap(),
            a["yaw"].as_i64().unwrap(),
        );
        assert_eq!(byaw % 45, 0, "step {k}: yaw {byaw}");
        match mv {
            LEFT => {
                assert_eq!((ax, ay), (bx, by), "step {k}: LEFT moved the robot");
                assert_eq!(
                    ayaw,
                    (byaw + 45) % 360,
                    "step {k}: LEFT turned {byaw} -> {ayaw}"
                );
            }
            RIGHT => {
                assert_eq!((ax, ay), (bx, by), "step {k}: RIGHT moved the robot");
                assert_eq!(
                    ayaw,
                    (byaw + 315) % 360,
                    "step {k}: RIGHT turned {byaw} -> {ayaw}"
                );
            }
            _ => {
                assert_eq!(ayaw, byaw, "step {k}: AHEAD turned the robot");
                if result == COLLISION {
                    assert_eq!((ax, ay), (bx, by), "step {k}: a collision moved the robot");
                } else {
                    let (dx, dy) = delta(byaw);
                    assert_eq!(
                        (ax, ay),
                        ((bx + dx).rem_euclid(w), (by + dy).rem_euclid(h)),
                        "step {k}: AHEAD from ({bx},{by}) at {byaw}°"
                    );
                }
            }
        }
        checked_pose += 1;
    }
    // Targets: one fewer per capture, as the outcomes report.
    for pair in trace.windows(2) {
        let (prev, next) = (&pair[0]["outcome"], &pair[1]["outcome"]);
        let drop = i(prev, "targets_remaining") - i(next, "targets_remaining");
        assert_eq!(
            drop,
            if u(next, "result") == CAPTURE { 1 } else { 0 },
            "targets_remaining {prev} -> {next}"
        );
    }
    assert!(
        checked_pose >= steps - 1,
        "only {checked_pose} steps had poses before and after: {}",
        r["poses_received"]
    );
    assert!(
        checked_readings >= steps - 1,
        "only {checked_readings} steps had map, targets and pose"
    );
    assert!(seen.iter().all(|&n| n > 0), "moves used {seen:?}");
    assert!(
        results[CAPTURE as usize] > 0 && results[COLLISION as usize] > 0,
        "results seen {results:?}"
    );

    // OPERATOR_HALT from rclpy stops the simulator.
    let status = st.wait("simulator", Duration::from_secs(5));
    assert!(
        status.success(),
        "simulator exited with {status} after OPERATOR_HALT\n{}",
        st.logs()
    );
}
