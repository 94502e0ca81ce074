//! The node stack over DDS, as separate processes: kohonav_simulator + kohonav_controller in
//! lockstep move exactly as `kohonav experiment --runs 1`; bad moves are dropped and counted;
//! the beacons (OPERATOR_HALT, SENSOR_TIMEOUT, STUCK) do what docs/protocol.md says; a
//! resumed controller continues at the driver's step.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release` (after `cargo build --workspace --release`). Domains 11..=19.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use kohonav_tests::{Run, bin, require_loopback_only, scratch_dir};
use serde_json::Value;

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().unwrap_or_else(|| panic!("not a count: {x}")))
        .collect()
}

fn str_of<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("no string {key} in {v}"))
}

/// `kohonav experiment --policy P --runs 1 --seed S --json`: with one run, the mean steps of
/// target k is that run's count.
fn experiment_counts(policy: &str, seed: u64) -> Vec<f64> {
    // A rules policy is named rules:FILE and reported as rules.
    let key = if policy.starts_with("rules:") {
        "rules"
    } else {
        policy
    };
    let out = Command::new(bin("kohonav"))
        .args(["experiment", "--policy", policy, "--runs", "1", "--json"])
        .args(["--seed", &seed.to_string()])
        .stderr(Stdio::null())
        .output()
        .expect("running kohonav experiment");
    assert!(out.status.success(), "kohonav experiment failed");
    let v: Value = serde_json::from_slice(&out.stdout).expect("experiment JSON");
    let p = &v["policies"][key];
    assert_eq!(p["capped_runs"], 0, "seed {seed} must be a complete run");
    p["mean_steps_per_target"]
        .as_array()
        .expect("means")
        .iter()
        .map(|m| m.as_f64().expect("every target captured"))
        .collect()
}

fn determinism(policy: &str, seed: u64, domain: u16) {
    let expected = experiment_counts(policy, seed);
    assert_eq!(expected.len(), 40);
    let name = if policy.starts_with("rules:") {
        "rules"
    } else {
        policy
    };
    let mut run = Run::new(&format!("lockstep_{name}_{seed}"), domain);
    let ctl = run.spawn(
        "controller",
        "kohonav_controller",
        &[
            "--policy",
            policy,
            "--seed",
            &seed.to_string(),
            "--summary",
            run.path("controller.json").to_str().unwrap(),
        ],
    );
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--lockstep",
            "--seed",
            &seed.to_string(),
            "--summary",
            run.path("simulator.json").to_str().unwrap(),
        ],
    );
    run.expect_exit_ok(sim, Duration::from_secs(45));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    let s = run.json("simulator.json");
    let c = run.json("controller.json");
    assert_eq!(str_of(&s, "stop_reason"), "mission_complete", "{s}");
    assert_eq!(str_of(&c, "stop_reason"), "mission_complete", "{c}");
    let got: Vec<f64> = u64s(&s["steps_per_target"])
        .into_iter()
        .map(|n| n as f64)
        .collect();
    assert_eq!(
        got, expected,
        "{policy} seed {seed}: DDS lockstep vs kohonav experiment"
    );
    let total: f64 = expected.iter().sum();
    assert_eq!(s["steps"].as_f64(), Some(total));
    assert_eq!(
        c["acts"].as_f64(),
        Some(total),
        "one move per step, no more"
    );
    assert_eq!(c["outcomes_applied"].as_f64(), Some(total));
    assert_eq!(c["beacons"], serde_json::json!(["mission_complete"]));
    eprintln!(
        "{policy} seed {seed}: {total} steps, {:.0} steps/s over DDS",
        s["steps_per_s"].as_f64().unwrap()
    );
}

#[test]
fn lockstep_over_dds_moves_exactly_as_the_experiment_kohonen() {
    determinism("kohonen", 1, 11);
    determinism("kohonen", 2, 11);
}

#[test]
fn lockstep_over_dds_moves_exactly_as_the_experiment_fixed() {
    determinism("fixed", 1, 12);
    determinism("fixed", 7, 12);
}

/// The committed rules read from a network (docs/rules/seed3.rules) in the controller.
#[test]
fn lockstep_over_dds_moves_exactly_as_the_experiment_rules() {
    let rules = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/rules/seed3.rules");
    let policy = format!("rules:{}", rules.display());
    determinism(&policy, 1, 19);
    determinism(&policy, 4, 19);
}

/// Malformed moves from another process are dropped and counted; the simulator goes on.
#[test]
fn bad_moves_are_dropped_and_counted() {
    let mut run = Run::new("lockstep_bad_moves", 13);
    let summary = run.path("simulator.json");
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--seed",
            "1",
            "--progress-every",
            "1",
            "--summary",
            summary.to_str().unwrap(),
        ],
    );
    let inj = run.spawn(
        "inject",
        "kohonav_inject",
        &[
            "send",
            "garbage",
            "move:0:7",    // unknown move code
            "move:5000:1", // more than 1000 steps ahead
            "move:3:1",    // ahead, before its readings
            "move:0:1",    // step 0: executed
            "move:0:2",    // step 0 again: stale now
            "move:1:0",    // step 1: executed
            "--linger",
            "1.0",
        ],
    );
    run.expect_exit_ok(inj, Duration::from_secs(20));
    run.wait_until(
        "the simulator to take both good moves",
        Duration::from_secs(5),
        |r| r.log("simulator").contains("progress: step 2,"),
    );
    run.interrupt_ok(sim);
    let s = run.json("simulator.json");
    assert_eq!(str_of(&s, "stop_reason"), "sigint");
    assert_eq!(s["steps"], 2, "the two good moves were executed: {s}");
    let m = &s["messages"];
    for (kind, n) in [
        ("undecodable_move", 1),
        ("bad_move", 1),
        ("far_future_move", 1),
        ("early_move", 1),
        ("stale_move", 1),
    ] {
        assert_eq!(m[kind], n, "{kind} in {m}\n{}", run.logs());
    }
    let log = run.log("simulator");
    assert!(log.contains("warn: simulator: bad_move"), "{log}");
}

/// OPERATOR_HALT from an operator's tool stops both nodes cleanly (real-time clock, so the
/// run would otherwise go on for long).
#[test]
fn operator_halt_stops_controller_and_simulator() {
    let mut run = Run::new("lockstep_operator_halt", 14);
    let ctl = run.spawn(
        "controller",
        "kohonav_controller",
        &["--summary", run.path("controller.json").to_str().unwrap()],
    );
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--rate",
            "100",
            "--progress-every",
            "20",
            "--summary",
            run.path("simulator.json").to_str().unwrap(),
        ],
    );
    run.wait_until("40 steps", Duration::from_secs(15), |r| {
        r.log("simulator").contains("progress: step 40,")
    });
    let t0 = Instant::now();
    let inj = run.spawn(
        "inject",
        "kohonav_inject",
        &["send", "beacon:operator_halt:test"],
    );
    run.expect_exit_ok(sim, Duration::from_secs(15));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    run.expect_exit_ok(inj, Duration::from_secs(10));
    assert!(t0.elapsed() < Duration::from_secs(12));
    let s = run.json("simulator.json");
    let c = run.json("controller.json");
    assert_eq!(str_of(&s, "stop_reason"), "operator_halt", "{s}");
    assert_eq!(str_of(&c, "stop_reason"), "operator_halt", "{c}");
    assert!(s["steps"].as_u64().unwrap() >= 40);
    assert!(c["acts"].as_u64().unwrap() > 0);
    assert_eq!(
        c["beacons"],
        serde_json::json!([]),
        "the controller raised none"
    );
    // At 100 Hz the controller keeps up: most steps had their move.
    let (steps, still) = (
        s["steps"].as_u64().unwrap(),
        s["stand_stills"].as_u64().unwrap(),
    );
    assert!(still * 2 < steps, "{still} of {steps} steps stood still");
}

/// SENSOR_TIMEOUT when the driver dies; the controller carries on by itself with a new one.
/// The new driver runs 20 000 lockstep steps: more than twice the 8192 moves after which the
/// dead driver's move reader, still matched for its 50 s lease, would stall the controller's
/// move writer, so the controller has to renew it (asserted).
#[test]
fn sensor_timeout_is_raised_and_the_controller_resumes() {
    let mut run = Run::new("lockstep_sensor_timeout", 15);
    let watch = run.spawn("watch", "kohonav_inject", &["watch-beacons"]);
    let ctl = run.spawn(
        "controller",
        "kohonav_controller",
        &[
            "--sensor-timeout",
            "0.5",
            "--summary",
            run.path("controller.json").to_str().unwrap(),
        ],
    );
    let sim_a = run.spawn(
        "simulator_a",
        "kohonav_simulator",
        &["--rate", "50", "--progress-every", "10"],
    );
    run.wait_until("simulator A to step", Duration::from_secs(15), |r| {
        r.log("simulator_a").contains("progress: step 10,")
    });
    run.kill9(sim_a);
    run.wait_until(
        "SENSOR_TIMEOUT on the beacon topic",
        Duration::from_secs(5),
        |r| r.out("watch").contains("reason=sensor_timeout"),
    );
    let sim_b = run.spawn(
        "simulator_b",
        "kohonav_simulator",
        &[
            "--lockstep",
            // Sparse enough that no learner finishes it within the 20 000 steps (see crash.rs).
            "--size",
            "300",
            "--targets",
            "300",
            "--max-steps",
            "20000",
            "--summary",
            run.path("simulator_b.json").to_str().unwrap(),
        ],
    );
    run.expect_exit_ok(sim_b, Duration::from_secs(90));
    let b = run.json("simulator_b.json");
    assert_eq!(str_of(&b, "stop_reason"), "max_steps", "{b}");
    assert_eq!(
        b["steps"], 20000,
        "the controller drove the new simulator: {b}"
    );
    run.interrupt_ok(ctl);
    run.interrupt_ok(watch);
    let c = run.json("controller.json");
    assert_eq!(str_of(&c, "stop_reason"), "sigint");
    assert!(c["sensor_timeouts"].as_u64().unwrap() >= 1, "{c}");
    assert_eq!(c["beacons"][0], "sensor_timeout", "{c}");
    assert!(
        c["syncs"].as_u64().unwrap() >= 2,
        "re-synced to the new driver: {c}"
    );
    let log = run.log("controller");
    assert!(log.contains("readings are back"), "{log}");
    let renewed = c["messages"]["publisher_renewed"].as_u64().unwrap_or(0);
    assert!(
        renewed >= 1,
        "20 000 moves after the old driver died without renewing the move writer: {c}"
    );
}

/// STUCK: no capture for --stuck-steps steps halts the controller and the simulator.
#[test]
fn stuck_halts_the_stack() {
    let mut run = Run::new("lockstep_stuck", 16);
    // The fixed behaviour needs 36 steps for the first target of seed 1.
    let ctl = run.spawn(
        "controller",
        "kohonav_controller",
        &[
            "--policy",
            "fixed",
            "--stuck-steps",
            "30",
            "--summary",
            run.path("controller.json").to_str().unwrap(),
        ],
    );
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &["--summary", run.path("simulator.json").to_str().unwrap()],
    );
    run.expect_exit_ok(sim, Duration::from_secs(20));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    let s = run.json("simulator.json");
    let c = run.json("controller.json");
    assert_eq!(str_of(&s, "stop_reason"), "stuck", "{s}");
    assert_eq!(s["steps"], 30, "{s}");
    assert_eq!(str_of(&c, "stop_reason"), "stuck");
    assert_eq!(c["beacons"], serde_json::json!(["stuck"]));
}

/// A controller stopped mid-run and restarted with --resume continues from its saved state at
/// the driver's current step, and the run completes.
#[test]
fn resumed_controller_continues_at_the_drivers_step() {
    let mut run = Run::new("lockstep_resume", 17);
    let state = run.path("learner.state");
    let state = state.to_str().unwrap().to_string();
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--seed",
            "1",
            "--rate",
            "400",
            "--progress-every",
            "100",
            "--summary",
            run.path("simulator.json").to_str().unwrap(),
        ],
    );
    let c1 = run.spawn(
        "controller1",
        "kohonav_controller",
        &[
            "--policy",
            "fixed",
            "--state",
            &state,
            "--save-every",
            "50",
            "--summary",
            run.path("controller1.json").to_str().unwrap(),
        ],
    );
    run.wait_until("300 steps", Duration::from_secs(20), |r| {
        r.log("simulator").contains("progress: step 300,")
    });
    run.interrupt_ok(c1);
    let c1 = run.json("controller1.json");
    let stopped_at = c1["last_step"].as_u64().unwrap();
    assert!(stopped_at >= 299, "{c1}");
    assert!(c1["state_saves"].as_u64().unwrap() >= 2, "{c1}");
    assert!(Path::new(&state).exists());
    let c2 = run.spawn(
        "controller2",
        "kohonav_controller",
        &[
            "--resume",
            "--state",
            &state,
            "--summary",
            run.path("controller2.json").to_str().unwrap(),
        ],
    );
    run.expect_exit_ok(sim, Duration::from_secs(30));
    run.expect_exit_ok(c2, Duration::from_secs(10));
    let s = run.json("simulator.json");
    let c2 = run.json("controller2.json");
    assert_eq!(str_of(&s, "stop_reason"), "mission_complete", "{s}");
    assert_eq!(c2["resumed"], true);
    assert_eq!(
        str_of(&c2, "policy"),
        "fixed",
        "the policy comes from the state file"
    );
    let first = c2["first_step"].as_u64().unwrap();
    assert!(
        first > stopped_at,
        "controller 2 started at the driver's step {first}, after controller 1's last {stopped_at}"
    );
    assert_eq!(s["targets_captured"], 40);
}

/// --resume with a missing or corrupt state file fails before any DDS traffic, clearly.
#[test]
fn resume_refuses_a_missing_or_corrupt_state() {
    require_loopback_only();
    let dir = scratch_dir("lockstep_resume_errors");
    let missing = dir.join("nope.state");
    let out = Command::new(bin("kohonav_controller"))
        .args(["--domain", "18", "--resume", "--state"])
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot read the state file"), "{err}");
    let corrupt = dir.join("corrupt.state");
    std::fs::write(&corrupt, b"KOHONAV-LEARNER-STATE 1\n0000000000000000\n{}").unwrap();
    let out = Command::new(bin("kohonav_controller"))
        .args(["--domain", "18", "--resume", "--state"])
        .arg(&corrupt)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is not a usable learner state"), "{err}");
    assert!(err.contains("checksum"), "{err}");
}
