//! QoS as a ROS 2 user meets it: the operator's first command, `ros2 topic pub --once
//! /robot/beacon kohonav_msgs/msg/Beacon "{reason: 3}"` (rclpy's default QoS: reliable,
//! volatile, keep last 10), halts every node of the stack, and the recorder records that
//! beacon once; a latched beacon still reaches a node that joins after it was raised, and an
//! rclpy subscriber joining later; a peer whose QoS cannot match gets the warning rclpy would
//! print, naming the topic and the policy, once.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use serde_json::{Value, json};
use support::Stack;

/// Polls `<name>.<ext>` of the stack until it contains `what`.
fn wait_for_text(st: &Stack, file: &str, what: &str, timeout: Duration) -> String {
    let path = st.dir.join(file);
    let end = Instant::now() + timeout;
    loop {
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        if text.contains(what) {
            return text;
        }
        assert!(
            Instant::now() < end,
            "no {what:?} in {} within {timeout:?}\n{}",
            path.display(),
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn summary(st: &Stack, node: &str) -> Value {
    let path = st.dir.join(format!("{node}.json"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}\n{}", path.display(), st.logs()));
    serde_json::from_str(&text).expect("summary JSON")
}

#[test]
fn a_default_qos_operator_halt_stops_the_whole_stack() {
    let mut st = Stack::new("rclpy_qos_halt", 151);
    let plan = st.plan(
        &["recorder", "controller", "simulator"],
        &[("seed", "1"), ("rate", "20")],
    );
    st.launch(&plan);
    wait_for_text(
        &st,
        "simulator.err",
        "loopback only",
        Duration::from_secs(20),
    );
    // The three volatile beacon readers match; the latched ones cannot (rclpy says so). Held
    // 5 s: a node that has not yet matched the writer when the sample comes drops it and gets
    // it at the writer's next HEARTBEAT (Fast DDS: every 3 s).
    let (status, r) = st.run_py(
        "operator",
        "beacon_pub.py",
        &["--reason", "3", "--wait-subs", "3", "--hold", "5"],
        Duration::from_secs(30),
    );
    assert!(status.success(), "beacon_pub.py: {status}\n{}", st.logs());
    assert_eq!(r["matched"], json!(true), "{r}\n{}", st.logs());
    for n in ["simulator", "controller", "recorder"] {
        let status = st.wait(n, Duration::from_secs(20));
        assert!(status.success(), "{n} exited with {status}\n{}", st.logs());
    }
    for n in ["simulator", "controller"] {
        let s = summary(&st, n);
        assert_eq!(s["stop_reason"], json!("operator_halt"), "{n}: {s}");
    }
    assert_eq!(summary(&st, "controller")["beacons"], json!([]));
    let rec = std::fs::read_to_string(st.dir.join("recorder.err")).unwrap();
    assert!(
        rec.contains("stopped (halting beacon OPERATOR_HALT)"),
        "{}",
        st.logs()
    );
    // Recorded once, although a beacon can reach the recorder through two readers.
    let beacon_line = rec
        .lines()
        .find(|l| l.trim_start().starts_with("/robot/beacon "))
        .unwrap_or_else(|| panic!("no /robot/beacon in the recorder's summary\n{rec}"));
    assert_eq!(
        beacon_line.split_whitespace().nth(2),
        Some("1"),
        "{beacon_line}"
    );
    // No node complains about the operator's writer: one of its beacon readers matches it.
    for n in ["simulator", "controller"] {
        let err = std::fs::read_to_string(st.dir.join(format!("{n}.err"))).unwrap();
        assert!(!err.contains("incompatible QoS"), "{n}:\n{err}");
    }
}

#[test]
fn a_latched_beacon_reaches_a_node_and_a_probe_that_join_later() {
    let mut st = Stack::new("rclpy_qos_latched", 152);
    // Raised before any node is up; the writer keeps it for late joiners.
    st.spawn(
        "operator",
        st.py_cmd(
            "beacon_pub.py",
            &["--reason", "3", "--latched", "--hold", "20"],
        ),
    );
    wait_for_text(&st, "operator.out", "PUBLISHED", Duration::from_secs(20));
    let plan = st.plan(&["controller"], &[("seed", "2"), ("policy", "fixed")]);
    st.launch(&plan);
    let status = st.wait("controller", Duration::from_secs(20));
    assert!(status.success(), "controller: {status}\n{}", st.logs());
    let c = summary(&st, "controller");
    assert_eq!(c["stop_reason"], json!("operator_halt"), "{c}");
    // Seen through both readers at most once: one halt, nothing raised.
    assert_eq!(c["beacons"], json!([]), "{c}");
    let (status, r) = st.run_py(
        "probe",
        "beacon_probe.py",
        &["--expect", "3", "--timeout", "10"],
        Duration::from_secs(30),
    );
    assert!(status.success(), "beacon_probe.py: {status}\n{}", st.logs());
    assert_eq!(r["expected_seen"], json!(true), "{r}\n{}", st.logs());
}

#[test]
fn an_incompatible_peer_is_reported_once_with_topic_and_policy() {
    let mut st = Stack::new("rclpy_qos_warn", 153);
    let plan = st.plan(
        &["recorder", "controller"],
        &[("seed", "2"), ("policy", "fixed")],
    );
    st.launch(&plan);
    for node in ["recorder", "controller"] {
        wait_for_text(
            &st,
            &format!("{node}.err"),
            "loopback only",
            Duration::from_secs(20),
        );
    }
    st.spawn("peer", st.py_cmd("qos_peer.py", &["--hold", "6"]));
    let reliability = "New publisher discovered on topic '/robot/outcome', offering incompatible QoS. \
                       No messages will be received from it. Last incompatible policy: RELIABILITY";
    let durability = "New subscription discovered on topic '/robot/cmd_move', requesting incompatible QoS. \
                      No messages will be sent to it. Last incompatible policy: DURABILITY";
    wait_for_text(&st, "controller.err", reliability, Duration::from_secs(15));
    wait_for_text(&st, "controller.err", durability, Duration::from_secs(15));
    // Several more polls of discovery pass while the peer stays.
    let status = st.wait("peer", Duration::from_secs(20));
    assert!(status.success(), "qos_peer.py: {status}\n{}", st.logs());
    let err = std::fs::read_to_string(st.dir.join("controller.err")).unwrap();
    assert_eq!(err.matches(reliability).count(), 1, "{err}");
    assert_eq!(err.matches(durability).count(), 1, "{err}");
    assert!(err.contains("warn: /controller: New publisher"), "{err}");
    // The recorder's own raw readers are watched too: its reliable outcome reader cannot take
    // the best-effort writer's samples.
    let rec = std::fs::read_to_string(st.dir.join("recorder.err")).unwrap();
    assert_eq!(rec.matches(reliability).count(), 1, "{rec}");
    assert!(rec.contains("warn: /recorder: New publisher"), "{rec}");
}
