//! Beacons between the Rust controller and an operator's rclpy tool: a controller whose
//! readings stop (the rclpy driver plays 20 steps and leaves) raises SENSOR_TIMEOUT, which an
//! rclpy node joining later still receives (the beacon is latched: reliable, transient local);
//! an OPERATOR_HALT published from rclpy stops the controller.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::json;
use support::Stack;

#[test]
fn late_rclpy_operator_sees_sensor_timeout_and_halts_the_controller() {
    let mut st = Stack::new("rclpy_beacons", 36);
    st.spawn(
        "controller",
        st.node_cmd(
            "kohonav_controller",
            &[
                "--seed",
                "2",
                "--policy",
                "fixed",
                "--sensor-timeout",
                "0.5",
            ],
        ),
    );
    // The rclpy driver plays 20 steps with it and goes away: the readings stop.
    let (status, r) = st.run_py(
        "driver",
        "driver.py",
        &["--max-steps", "20", "--targets", "60", "--stall", "5"],
        Duration::from_secs(30),
    );
    assert_eq!(
        status.code(),
        Some(4),
        "driver.py should stop at --max-steps: {r}\n{}",
        st.logs()
    );
    assert_eq!(r["steps"], json!(20), "{r}");
    // Join well after the controller raised SENSOR_TIMEOUT (0.5 s after the last reading).
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        st.running("controller"),
        "SENSOR_TIMEOUT must not stop the controller\n{}",
        st.logs()
    );
    let (status, r) = st.run_py(
        "operator",
        "beacon_probe.py",
        &["--expect", "2", "--halt", "--timeout", "10"],
        Duration::from_secs(30),
    );
    assert!(
        status.success(),
        "beacon_probe.py failed: {status}\n{}",
        st.logs()
    );
    assert_eq!(
        r["expected_seen"],
        json!(true),
        "no SENSOR_TIMEOUT for a late joiner: {r}\n{}",
        st.logs()
    );
    let timeout = r["beacons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|b| b["reason"] == json!(2))
        .unwrap();
    assert!(
        timeout["after_s"].as_f64().unwrap() < 3.0,
        "the latched beacon came late: {timeout}"
    );
    assert!(
        timeout["stamp_sec"].as_i64().unwrap() > 0,
        "the beacon carries its time: {timeout}"
    );
    assert_eq!(timeout["step"], json!(19), "the last step taken: {timeout}");
    assert_eq!(r["halt_sent"], json!(true));

    // OPERATOR_HALT from rclpy stops the controller, cleanly.
    let status = st.wait("controller", Duration::from_secs(5));
    assert!(
        status.success(),
        "controller exited with {status} after OPERATOR_HALT\n{}",
        st.logs()
    );
}
