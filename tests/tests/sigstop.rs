//! A node stopped with SIGSTOP and continued with SIGCONT rejoins and the run goes on: the
//! simulator, and the controller, each stopped for 5 s and for 60 s (longer than rustdds's 50 s
//! participant lease, so the peers drop the stopped node and it drops them) in the middle of a
//! recorded lockstep run (seed 1, Kohonen). Every run must reach MISSION_COMPLETE with every
//! node exiting 0, and record every step from the stop on.
//!
//! SENSOR_TIMEOUT comes and goes as docs/protocol.md says, seen by an rclpy operator probe and
//! in the bag (read with the PyPI mcap readers): with the simulator stopped, the controller
//! raises it once, `--sensor-timeout` (2 s) after the readings stopped and before SIGCONT, and
//! carries on when they come back (moves go on; MISSION_COMPLETE follows it as the last
//! beacon, there is no "cleared" code). A stopped controller does not count its own stop as
//! silence: it raises none.
//!
//! Without rustdds patches 3 and 4 (vendor/PATCHES.md) these runs stand still after SIGCONT:
//! the stopped node's DDS threads end on EINTR, and after 60 s the peers never match again.
//!
//! The simulator and the controller wait for their two subscribers before the first step
//! (`--wait-for-subscribers 2`), so the bag must hold every step of the run, from step 0.
//! Without the wait a recorder that matched late under load (seen in CI and locally: first
//! recorded move at the stop, step 504..508) missed the steps before it. One limit: after a
//! stop beyond the lease, the samples of the stop's step can be lost (written while the peers
//! had dropped the stopped node); they may be missing only if the recorder counted them.
//!
//! The four runs go concurrently, on domains 190..=193 (the 60 s ones set the test's length).

#[path = "rclpy_support/mod.rs"]
mod support;

use std::ops::Range;
use std::process::Command;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use kohonav_msgs::Beacon;
use serde_json::{Value, json};
use support::{Stack, i, s, u};

/// The step at which the node is stopped (of the 1581 the seed-1 mission takes).
const STOP_AT: u64 = 500;
/// The controller's default `--sensor-timeout`.
const SENSOR_TIMEOUT_S: f64 = 2.0;

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock after 1970")
        .as_nanos() as i64
}

fn signal(st: &mut Stack, name: &str, sig: &str) {
    let pid = st.proc(name).child.id().to_string();
    let status = Command::new("kill")
        .args([&format!("-{sig}"), &pid])
        .status()
        .expect("kill");
    assert!(status.success(), "kill -{sig} {name}");
}

/// Polls `<name>.err` until it contains `what`.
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
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn log(st: &Stack, name: &str) -> String {
    std::fs::read_to_string(st.dir.join(format!("{name}.err"))).unwrap_or_default()
}

fn json_file(st: &Stack, file: &str) -> Value {
    let p = st.dir.join(file);
    let text = std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("{}: {e}\n{}", p.display(), st.logs()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn stamp_ns(b: &Value) -> i64 {
    i(b, "stamp_sec") * 1_000_000_000 + i(b, "stamp_nanosec")
}

/// One recorded lockstep run in which `who` is stopped for `stop` at step [`STOP_AT`]; returns
/// a line for the test's output.
fn stopped_run(who: &str, stop: Duration, domain: u16) -> String {
    let mut st = Stack::new(&format!("sigstop_{who}_{}s", stop.as_secs()), domain);
    let case = format!("{who} stopped {} s", stop.as_secs());
    // An rclpy operator on the beacon topic from the start, until MISSION_COMPLETE.
    let mission_complete = Beacon::MISSION_COMPLETE.to_string();
    let probe = st.py_cmd(
        "beacon_probe.py",
        &["--expect", &mission_complete, "--timeout", "180"],
    );
    st.spawn("probe", probe);
    let mut plan = st.plan(
        &["recorder", "controller", "simulator"],
        &[("seed", "1"), ("wait_for_subscribers", "2")],
    );
    plan.node_mut("simulator")
        .unwrap()
        .args(&["--progress-every", &STOP_AT.to_string()]);
    st.launch(&plan);
    wait_for_log(
        &st,
        "simulator",
        &format!("progress: step {STOP_AT},"),
        Duration::from_secs(60),
    );
    let t_stop = now_ns();
    signal(&mut st, who, "STOP");
    std::thread::sleep(stop);
    let t_cont = now_ns();
    signal(&mut st, who, "CONT");

    let status = st.wait("simulator", Duration::from_secs(90));
    assert!(
        status.success(),
        "simulator exited with {status}\n{}",
        st.logs()
    );
    let sim = json_file(&st, "simulator.json");
    assert_eq!(
        s(&sim, "stop_reason"),
        "mission_complete",
        "{sim}\n{}",
        st.logs()
    );
    assert_eq!(u(&sim, "targets_captured"), 40, "{sim}");
    // The controller stops by itself after MISSION_COMPLETE (1 s linger); the recorder, as a
    // launcher would stop it, on SIGINT.
    let status = st.wait("controller", Duration::from_secs(15));
    assert!(
        status.success(),
        "controller exited with {status}\n{}",
        st.logs()
    );
    let status = st
        .interrupt("recorder", Duration::from_secs(20))
        .unwrap_or_else(|| panic!("the recorder did not stop\n{}", st.logs()));
    assert!(
        status.success(),
        "recorder exited with {status}\n{}",
        st.logs()
    );
    // A stopped controller is its beacon's writer: after a stop beyond its 50 s lease, Fast DDS
    // (the rclpy probe) dropped it and did not always match its writer again (once in CI the
    // probe never saw MISSION_COMPLETE; rustdds peers, the recorder among them, did: patch 4
    // is on rustdds's side only). There the bag alone speaks for the beacons.
    let fastdds_view = who != "controller" || stop < Duration::from_secs(50);
    if fastdds_view {
        let status = st.wait("probe", Duration::from_secs(30));
        assert!(
            status.success(),
            "beacon_probe.py exited with {status}\n{}",
            st.logs()
        );
    } else {
        st.interrupt("probe", Duration::from_secs(10));
    }
    for node in ["simulator", "controller", "recorder"] {
        let l = log(&st, node);
        for lost in ["poll failed", "Failed in waiting of poll", "panicked"] {
            assert!(!l.contains(lost), "{node}: {lost:?} in its log\n{l}");
        }
    }

    let ctl = json_file(&st, "controller.json");
    assert_eq!(s(&ctl, "stop_reason"), "mission_complete", "{ctl}");
    let total = u(&sim, "steps");
    assert!(total > STOP_AT, "{sim}");
    let acts = u(&ctl, "acts");
    assert!(
        acts + 2 >= total && acts <= total + 2,
        "one move per step, give or take a re-synced one: {acts} moves, {total} steps"
    );
    let sim_stopped = who == "simulator";
    let (want, timeouts) = if sim_stopped {
        (json!(["sensor_timeout", "mission_complete"]), 1)
    } else {
        (json!(["mission_complete"]), 0)
    };
    assert_eq!(ctl["beacons"], want, "{ctl}\n{}", log(&st, "controller"));
    assert_eq!(u(&ctl, "sensor_timeouts"), timeouts, "{ctl}");

    let mut timeout_line = String::from("no SENSOR_TIMEOUT");
    let reasons: Vec<u64> = if fastdds_view {
        // The operator's view: what came on /robot/beacon, and when it was raised.
        let probe = st.result("probe");
        assert_eq!(probe["expected_seen"], json!(true), "{probe}");
        let beacons = probe["beacons"].as_array().expect("beacons").clone();
        let reasons: Vec<u64> = beacons.iter().map(|b| u(b, "reason")).collect();
        let s_of = |ns: i64| (ns - t_stop) as f64 / 1e9;
        let stop_s = s_of(t_cont);
        let mc = beacons.last().expect("a beacon");
        assert!(
            stamp_ns(mc) > t_cont,
            "MISSION_COMPLETE raised {:.3} s after the stop, before SIGCONT at {stop_s:.3} s",
            s_of(stamp_ns(mc))
        );
        if sim_stopped {
            let want = [Beacon::SENSOR_TIMEOUT, Beacon::MISSION_COMPLETE].map(u64::from);
            assert_eq!(reasons, want, "{probe}");
            let b = &beacons[0];
            let at = s_of(stamp_ns(b));
            assert!(
                (SENSOR_TIMEOUT_S - 0.1..stop_s).contains(&at),
                "SENSOR_TIMEOUT raised {at:.3} s after the stop: not {SENSOR_TIMEOUT_S} s after \
                 the readings stopped and before SIGCONT at {stop_s:.3} s: {b}"
            );
            let silence: f64 = s(b, "detail")
                .strip_prefix("no sensor reading for ")
                .and_then(|d| d.strip_suffix(" s"))
                .and_then(|d| d.parse().ok())
                .unwrap_or_else(|| panic!("detail: {b}"));
            assert!(silence >= SENSOR_TIMEOUT_S, "{b}");
            let back = log(&st, "controller");
            assert!(back.contains("readings are back"), "{back}");
            timeout_line = format!(
                "SENSOR_TIMEOUT at {at:.2} s of the stop (step {})",
                b["step"]
            );
        } else {
            assert_eq!(reasons, [u64::from(Beacon::MISSION_COMPLETE)], "{probe}");
        }
        reasons
    } else {
        vec![u64::from(Beacon::MISSION_COMPLETE)]
    };

    // The bag: every step of the run (both writers waited for the recorder), and the same
    // beacons.
    let bag = st.dir.join("bag");
    let (status, b) = st.run_py(
        "contents",
        "mcap_contents.py",
        &[bag.to_str().unwrap()],
        Duration::from_secs(60),
    );
    assert!(status.success(), "mcap_contents.py failed\n{}", st.logs());
    assert_eq!(b["errors"], json!([]), "{}", b["errors"]);
    let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).expect("metadata.yaml");
    let beyond_lease = stop > Duration::from_secs(50);
    let moved = b["moves"].as_array().unwrap().iter().map(|m| &m[0]);
    let missing = missing_steps(moved, total);
    check_recorded(
        &case,
        "/robot/cmd_move",
        &missing,
        &metadata,
        beyond_lease,
        &st,
    );
    for frame in ["left", "ahead", "right"] {
        let read = b["readings"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r[1] == json!(frame))
            .map(|r| &r[0]);
        let missing = missing_steps(read, total);
        let topic = format!("/robot/sensors/{frame}");
        check_recorded(&case, &topic, &missing, &metadata, beyond_lease, &st);
    }
    let bag_reasons: Vec<u64> = b["beacons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x[1].as_u64().unwrap())
        .collect();
    assert_eq!(bag_reasons, reasons, "the bag's beacons: {}", b["beacons"]);

    let same = u64s(&sim["steps_per_target"]) == kohonav_tests::experiment_steps(1);
    format!(
        "{who} stopped {} s at step {STOP_AT}: mission complete after {total} steps ({acts} \
         moves), {timeout_line}; per-target steps {} the uninterrupted run's",
        stop.as_secs(),
        if same { "equal" } else { "differ from" }
    )
}

/// Every step of `topic` is in the bag, but for one limit (README, "Faults"): after a stop
/// beyond the 50 s lease, samples written at the stop (before it, or on waking before the
/// peers matched again, the lockstep re-send included) can be lost. Those may be missing only
/// if they are steps of the stop (within 50 of [`STOP_AT`]) and the recorder counted each as
/// missed in DDS (metadata.yaml's `kohonav_recorder.missed_in_dds.TOPIC`): never silently.
fn check_recorded(
    case: &str,
    topic: &str,
    missing: &[Range<u64>],
    metadata: &str,
    beyond_lease: bool,
    st: &Stack,
) {
    if missing.is_empty() {
        return;
    }
    let key = format!("kohonav_recorder.missed_in_dds.{topic}: '");
    let counted: u64 = metadata
        .lines()
        .find_map(|l| l.trim().strip_prefix(key.as_str()))
        .and_then(|v| v.trim_end_matches('\'').parse().ok())
        .unwrap_or(0);
    let n: u64 = missing.iter().map(|r| r.end - r.start).sum();
    let at_stop = missing
        .iter()
        .all(|r| r.start >= STOP_AT && r.end <= STOP_AT + 50);
    assert!(
        beyond_lease && at_stop && n <= counted,
        "{case}: the bag has no {topic} sample for steps {missing:?} ({n}; the recorder counted \
         {counted} missed in DDS)\n{}",
        st.logs()
    );
    eprintln!(
        "{case}: {topic}: steps {missing:?} lost at the stop, counted by the recorder ({counted} missed in DDS)"
    );
}

/// The steps of `0..total` that none of `steps` names, as ranges (`[500..508]`, not 8 numbers).
fn missing_steps<'a>(steps: impl Iterator<Item = &'a Value>, total: u64) -> Vec<Range<u64>> {
    let mut seen = vec![false; total as usize];
    for k in steps {
        let k = k.as_u64().unwrap_or_else(|| panic!("not a step: {k}"));
        if let Some(s) = seen.get_mut(k as usize) {
            *s = true;
        }
    }
    let mut missing: Vec<Range<u64>> = Vec::new();
    for (k, _) in seen.iter().enumerate().filter(|(_, s)| !**s) {
        let k = k as u64;
        match missing.last_mut() {
            Some(r) if r.end == k => r.end = k + 1,
            _ => missing.push(k..k + 1),
        }
    }
    missing
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().unwrap_or_else(|| panic!("not a count: {x}")))
        .collect()
}

#[test]
fn a_stopped_node_rejoins_and_the_run_goes_on() {
    let cases = [
        ("simulator", 60, 190),
        ("controller", 60, 191),
        ("simulator", 5, 192),
        ("controller", 5, 193),
    ];
    let lines: Vec<String> = std::thread::scope(|scope| {
        let runs: Vec<_> = cases
            .iter()
            .map(|&(who, secs, domain)| {
                scope.spawn(move || stopped_run(who, Duration::from_secs(secs), domain))
            })
            .collect();
        runs.into_iter()
            .map(|r| r.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    for l in lines {
        eprintln!("{l}");
    }
}
