//! Beacons between the Rust controller and an operator's rclpy tool: a controller whose
//! readings stop (the rclpy driver plays 20 steps and leaves) raises SENSOR_TIMEOUT, which an
//! rclpy node joining later still receives (the beacon is latched: reliable, transient local);
//! an OPERATOR_HALT published from rclpy stops the controller.
//!
//! "Later" is checked, not assumed: the probe starts only once the controller has logged the
//! beacon, and the beacon's stamp must be earlier than the moment the probe subscribed.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use serde_json::json;
use support::Stack;

/// Polls `<name>.err` of the stack until it contains `what`.
fn wait_for_log(st: &Stack, name: &str, what: &str, timeout: Duration) {
    let path = st.dir.join(format!("{name}.err"));
    let end = Instant::now() + timeout;
    while !std::fs::read_to_string(&path).is_ok_and(|t| t.contains(what)) {
        assert!(
            Instant::now() < end,
            "no {what:?} in {} within {timeout:?}\n{}",
            path.display(),
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn late_rclpy_operator_sees_sensor_timeout_and_halts_the_controller() {
    let mut st = Stack::new("rclpy_beacons", 36);
    // The file's controller writes its summary to <run_dir>/controller.json.
    let summary = st.dir.join("controller.json");
    let mut plan = st.plan(&["controller"], &[("seed", "2"), ("policy", "fixed")]);
    plan.node_mut("controller")
        .unwrap()
        .set_param("sensor_timeout", "0.5");
    st.launch(&plan);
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
    // Join only after the controller raised SENSOR_TIMEOUT (0.5 s after the last reading; the
    // line is logged just before the beacon goes out, and the stamp check below covers that).
    wait_for_log(
        &st,
        "controller",
        "raising SENSOR_TIMEOUT at step 19",
        Duration::from_secs(10),
    );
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
    // Raised before the probe subscribed: only the latched copy can have reached it.
    let stamp_ns = timeout["stamp_sec"].as_i64().unwrap() * 1_000_000_000
        + timeout["stamp_nanosec"].as_i64().unwrap();
    let subscribed_ns = r["subscribed_at_ns"].as_i64().unwrap();
    assert!(
        stamp_ns < subscribed_ns,
        "the beacon was stamped {:.3} s after the probe subscribed, so it was not latched delivery: {r}",
        (stamp_ns - subscribed_ns) as f64 / 1e9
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
    let c: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&summary)
            .unwrap_or_else(|e| panic!("{}: {e}\n{}", summary.display(), st.logs())),
    )
    .expect("controller summary JSON");
    assert_eq!(c["stop_reason"], json!("operator_halt"), "{c}");
    assert_eq!(
        c["beacons"],
        json!(["sensor_timeout"]),
        "it raised SENSOR_TIMEOUT once and nothing else: {c}"
    );
    eprintln!(
        "latched SENSOR_TIMEOUT: stamped {:.3} s before the probe subscribed, delivered {} s after",
        (subscribed_ns - stamp_ns) as f64 / 1e9,
        timeout["after_s"]
    );
}
