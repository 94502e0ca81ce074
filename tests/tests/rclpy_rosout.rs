//! `/rosout`: an rclpy subscriber with rclpy's rosout QoS (rcl's: reliable, transient local,
//! keep last 1000) receives the nodes' log lines as `rcl_interfaces/msg/Log`, with rcl's
//! logger names and severity bytes, and the file, function and line they were logged at: the
//! start-up lines, a warning (provoked: the listener also holds best-effort writers on the
//! simulator's and the controller's reliable inputs, which they report) and the lines logged
//! while the nodes stop on SIGINT.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use serde_json::Value;
use support::{Stack, i, s};

/// The `LOG {json}` lines rosout_listen.py has printed so far.
fn records(st: &Stack) -> Vec<Value> {
    std::fs::read_to_string(st.dir.join("listen.out"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.strip_prefix("LOG "))
        .map(|j| serde_json::from_str(j).expect("LOG json"))
        .collect()
}

/// Whether `name` logged a line at `level` containing `text`.
fn has(recs: &[Value], name: &str, level: i64, text: &str) -> bool {
    recs.iter()
        .any(|r| s(r, "name") == name && i(r, "level") == level && s(r, "msg").contains(text))
}

/// Polls the listener's records until every `(name, level, text)` has come.
fn wait_for(st: &Stack, wanted: &[(&str, i64, &str)], timeout: Duration) -> Vec<Value> {
    let end = Instant::now() + timeout;
    loop {
        let recs = records(st);
        let missing: Vec<_> = wanted
            .iter()
            .filter(|(n, l, t)| !has(&recs, n, *l, t))
            .collect();
        if missing.is_empty() {
            return recs;
        }
        assert!(
            Instant::now() < end,
            "no /rosout record for {missing:?} within {timeout:?}; got {} records\n{}",
            recs.len(),
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

const INFO: i64 = 20;
const WARN: i64 = 30;

#[test]
fn rclpy_rosout_subscriber_gets_the_nodes_log_lines() {
    let mut st = Stack::new("rclpy_rosout", 150);
    st.spawn("listen", st.py_cmd("rosout_listen.py", &["--incompatible"]));
    let ready = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(st.dir.join("listen.out")).is_ok_and(|t| t.contains("READY")) {
        assert!(Instant::now() < ready, "listener not ready\n{}", st.logs());
        std::thread::sleep(Duration::from_millis(20));
    }
    // Real time, so the stack is still running when the checks below are done.
    let plan = st.plan(
        &["recorder", "controller", "simulator"],
        &[("seed", "1"), ("rate", "20")],
    );
    st.launch(&plan);
    let incompatible = "offering incompatible QoS";
    let recs = wait_for(
        &st,
        &[
            ("simulator", INFO, "loopback only"),
            ("controller", INFO, "loopback only"),
            ("recorder", INFO, "(loopback only)"),
            ("simulator", WARN, incompatible),
            ("controller", WARN, incompatible),
        ],
        Duration::from_secs(20),
    );
    // The warnings name what rclpy would.
    assert!(has(&recs, "simulator", WARN, "'/robot/cmd_move'"));
    assert!(has(&recs, "controller", WARN, "'/robot/outcome'"));
    assert!(has(&recs, "simulator", WARN, "RELIABILITY"));

    // Lines logged while a node stops still go out.
    for n in ["simulator", "controller", "recorder"] {
        let status = st.interrupt(n, Duration::from_secs(20));
        assert!(
            status.is_some_and(|s| s.success()),
            "{n} after SIGINT: {status:?}\n{}",
            st.logs()
        );
    }
    let recs = wait_for(
        &st,
        &[
            ("simulator", INFO, "stopping"),
            ("controller", INFO, "stopping"),
        ],
        Duration::from_secs(10),
    );

    let ours: Vec<&Value> = recs
        .iter()
        .filter(|r| ["simulator", "controller", "recorder"].contains(&s(r, "name")))
        .collect();
    // Nothing from the DDS stack's own targets, and every record says where it was logged.
    for r in &ours {
        assert!([10, 20, 30, 40, 50].contains(&i(r, "level")), "{r}");
        assert!(s(r, "file").ends_with(".rs"), "{r}");
        assert!(s(r, "function").starts_with("kohonav"), "{r}");
        assert!(i(r, "line") > 0, "{r}");
        assert!(
            i(r, "sec") > 1_700_000_000,
            "stamped with the wall clock: {r}"
        );
    }
    let names: std::collections::BTreeSet<&str> = ours.iter().map(|r| s(r, "name")).collect();
    eprintln!(
        "/rosout: {} records from {names:?} ({} in all)",
        ours.len(),
        recs.len()
    );
    // Each warning once per peer, not once per poll.
    let warnings = ours
        .iter()
        .filter(|r| s(r, "name") == "simulator" && s(r, "msg").contains(incompatible))
        .count();
    assert_eq!(warnings, 1, "{ours:?}");
}
