//! The node stack over DDS, as separate processes: kohonav_simulator + kohonav_controller in
//! lockstep move exactly as `kohonav experiment --runs 1`, with and without sensor noise; bad
//! moves are dropped and counted; the beacons (OPERATOR_HALT, SENSOR_TIMEOUT, STUCK) do what docs/protocol.md says; a
//! resumed controller continues at the driver's step.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release` (after `cargo build --workspace --release`). Domains 10..=19.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use kohonav_tests::{Run, bin, require_loopback_only, scratch_dir};
use learners::kohonen::{KohonenParams, ReadingPreset};
use learners::{AnyPolicy, Policy, PolicyKind, PolicyParams};
use serde_json::Value;
use sim_world::rng::rng_from_seed;
use sim_world::{Outcome, RunSeeds, World, WorldConfig};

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

/// `kohonav experiment --policy P --runs 1 --seed S --json [--sensor-noise N]`: with one run,
/// the mean steps of target k is that run's count.
fn experiment_counts(policy: &str, seed: u64, noise: Option<&str>) -> Vec<f64> {
    // A rules policy is named rules:FILE and reported as rules.
    let key = if policy.starts_with("rules:") {
        "rules"
    } else {
        policy
    };
    let out = Command::new(bin("kohonav"))
        .args(["experiment", "--policy", policy, "--runs", "1", "--json"])
        .args(["--seed", &seed.to_string()])
        .args(noise.map(|n| ["--sensor-noise", n]).into_iter().flatten())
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
    determinism_with(policy, seed, domain, None, &[]);
}

/// The DDS stack (simulator with `noise` and `sim_args`) against `kohonav experiment` with the
/// same noise: the same steps for every target. Returns the simulator's summary.
fn determinism_with(
    policy: &str,
    seed: u64,
    domain: u16,
    noise: Option<&str>,
    sim_args: &[&str],
) -> Value {
    let expected = experiment_counts(policy, seed, noise);
    assert_eq!(expected.len(), 40);
    let key = if policy.starts_with("rules:") {
        "rules"
    } else {
        policy
    };
    let name = match noise {
        Some(_) => format!("lockstep_noisy_{key}_{seed}"),
        None => format!("lockstep_{key}_{seed}"),
    };
    let mut run = Run::new(&name, domain);
    let seed_arg = seed.to_string();
    let mut args = vec![("seed", seed_arg.as_str()), ("policy", policy)];
    args.extend(noise.map(|n| ("sensor_noise", n)));
    let mut plan = run.stack(&["controller", "simulator"], &args);
    plan.node_mut("simulator").unwrap().args(sim_args);
    run.launch(&plan);
    let (ctl, sim) = (run.node("controller"), run.node("simulator"));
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
    assert_eq!(str_of(&c, "policy"), key, "{c}");
    eprintln!(
        "{policy} seed {seed}: {total} steps, {:.0} steps/s over DDS, {} re-sends",
        s["steps_per_s"].as_f64().unwrap(),
        s["resends"]
    );
    s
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

/// The further-work variants run in the node stack unchanged otherwise (issue #10).
#[test]
fn lockstep_over_dds_moves_exactly_as_the_experiment_variants() {
    // One domain, one after the other: tests of a binary run in parallel.
    determinism("kohonen-dither", 1, 19);
    determinism("kohonen-gate", 1, 19);
    determinism("kohonen-2d", 1, 19);
    // The committed rules read from a network (docs/rules/seed3.rules) in the controller.
    let rules = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/rules/seed3.rules");
    let policy = format!("rules:{}", rules.display());
    determinism(&policy, 1, 19);
    determinism(&policy, 4, 19);
}

/// With unreliable sensors the stack still moves exactly as `kohonav experiment` with the same
/// noise: the simulator draws each step's readings once from the world seed's noise stream.
/// Re-sends (`--resend-after 0.0001`: each of the simulator's 50 ms housekeeping ticks
/// re-publishes the current step) must publish the same readings and not move the stream.
#[test]
fn lockstep_over_dds_with_sensor_noise_moves_exactly_as_the_experiment() {
    let noise = "sigma=1,miss=0.1,swap=0.02";
    for (policy, seed) in [("kohonen", 1), ("fixed", 2)] {
        let s = determinism_with(policy, seed, 10, Some(noise), &["--resend-after", "0.0001"]);
        assert_eq!(s["sensor_noise"], noise, "{s}");
        assert!(
            s["resends"].as_u64().unwrap() > 0,
            "the re-send path was taken: {s}"
        );
    }
    // Without noise the same seed takes other steps, so the noise did reach the robot.
    assert_ne!(
        experiment_counts("kohonen", 1, Some(noise)),
        experiment_counts("kohonen", 1, None)
    );
}

/// Malformed moves from another process are dropped and counted; the simulator goes on.
#[test]
fn bad_moves_are_dropped_and_counted() {
    let mut run = Run::new("lockstep_bad_moves", 13);
    let mut plan = run.stack(&["simulator"], &[]);
    plan.node_mut("simulator")
        .unwrap()
        .args(&["--progress-every", "1"]);
    run.launch(&plan);
    let sim = run.node("simulator");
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
    assert!(log.contains("warn: /simulator: bad_move"), "{log}");
}

/// OPERATOR_HALT from an operator's tool stops both nodes cleanly (real-time clock, so the
/// run would otherwise go on for long).
#[test]
fn operator_halt_stops_controller_and_simulator() {
    let mut run = Run::new("lockstep_operator_halt", 14);
    let mut plan = run.stack(&["controller", "simulator"], &[("rate", "100")]);
    plan.node_mut("simulator")
        .unwrap()
        .args(&["--progress-every", "20"]);
    run.launch(&plan);
    let (ctl, sim) = (run.node("controller"), run.node("simulator"));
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
    // The controller followed the real-time driver: it acted on most steps. (Whether each
    // move came within the 10 ms period, so that the robot did not stand still, is speed: in
    // a CI run beside heavy load all 79 steps stood still while the controller acted on them.)
    let (steps, acts) = (s["steps"].as_u64().unwrap(), c["acts"].as_u64().unwrap());
    assert!(
        acts * 2 > steps,
        "the controller acted on {acts} of {steps} steps"
    );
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
    let mut plan = run.stack(&["controller", "simulator"], &[("policy", "fixed")]);
    plan.node_mut("controller")
        .unwrap()
        .args(&["--stuck-steps", "30"]);
    run.launch(&plan);
    let (ctl, sim) = (run.node("controller"), run.node("simulator"));
    run.expect_exit_ok(sim, Duration::from_secs(20));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    let s = run.json("simulator.json");
    let c = run.json("controller.json");
    assert_eq!(str_of(&s, "stop_reason"), "stuck", "{s}");
    assert_eq!(s["steps"], 30, "{s}");
    assert_eq!(str_of(&c, "stop_reason"), "stuck");
    assert_eq!(c["beacons"], serde_json::json!(["stuck"]));
}

/// The learner steps in the Kohonen state file at `path`, None while there is none; a file
/// that is there but does not load fails the test.
fn saved_steps(path: &Path) -> Option<u64> {
    let bytes = match std::fs::read(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        r => r.unwrap_or_else(|e| panic!("reading {}: {e}", path.display())),
    };
    match learners::state::from_bytes(&bytes) {
        Ok(AnyPolicy::Kohonen(k)) => Some(k.steps()),
        Ok(p) => panic!("{} holds a {} state", path.display(), p.kind()),
        Err(e) => panic!("{} does not load: {e}", path.display()),
    }
}

/// What the offline twin of a resumed lockstep run (sim_world and learners, no DDS) did.
struct Twin {
    steps_per_target: Vec<u64>,
    steps: u64,
    mission_complete: bool,
    /// The fresh learner's state after `saved` steps, as a state file.
    fresh_at_saved: Vec<u8>,
    /// The resumed learner's final state, as a state file.
    resumed_final: Vec<u8>,
}

/// The resumed lockstep run of `seed` without DDS: the fresh learner (as controller 1 with
/// `--seed`) makes the moves of steps 0..`first` and its state after `saved` steps is kept;
/// then the learner of the state file `state` makes `acts` moves from step `first` on,
/// learning from the first `learned` of their outcomes.
fn resumed_twin(seed: u64, saved: u64, first: u64, state: &[u8], acts: u64, learned: u64) -> Twin {
    assert!(
        saved <= first,
        "saved {saved} steps, killed at step {first}"
    );
    let seeds = RunSeeds::new(seed, 0);
    let mut world = World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world))
        .expect("the world of the seed");
    let params = PolicyParams {
        kohonen: KohonenParams::preset(ReadingPreset::Corrected),
        ..PolicyParams::default()
    };
    let mut fresh = AnyPolicy::new(PolicyKind::Kohonen, &params, seeds.policy).unwrap();
    let mut steps_per_target = Vec::new();
    let mut since = 0;
    let mut step = |world: &mut World, p: &mut AnyPolicy, learn: bool| {
        let mv = p.act(&world.sense());
        let outcome = world.apply(mv);
        if learn {
            p.outcome(outcome);
        }
        since += 1;
        if outcome == Outcome::Capture {
            steps_per_target.push(since);
            since = 0;
        }
    };
    let mut fresh_at_saved = Vec::new();
    for t in 0..first {
        if t == saved {
            fresh_at_saved = learners::state::to_bytes(&fresh);
        }
        step(&mut world, &mut fresh, true);
    }
    if saved == first {
        fresh_at_saved = learners::state::to_bytes(&fresh);
    }
    let mut resumed = learners::state::from_bytes(state).expect("the saved state loads");
    for i in 0..acts {
        step(&mut world, &mut resumed, i < learned);
    }
    Twin {
        steps_per_target,
        steps: first + acts,
        mission_complete: world.targets_remaining() == 0,
        fresh_at_saved,
        resumed_final: learners::state::to_bytes(&resumed),
    }
}

/// A Kohonen controller killed mid-run and restarted with --resume continues the learner of
/// its state file (step count, weights, values, activities, random stream) at the driver's
/// current step: the run, and the resumed controller's final state, equal byte for byte an
/// offline run in which the learner of seed 1 makes the first moves and the learner from the
/// file (the fresh one after the saved steps) the rest. A resume that read only the policy
/// name, or the step count, would move differently.
#[test]
fn resumed_controller_continues_at_the_drivers_step() {
    let mut run = Run::new("lockstep_resume", 17);
    let state = run.path("learner.state");
    let state_s = state.to_str().unwrap().to_string();
    let sim = run.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--lockstep",
            "--seed",
            "1",
            // A bound on a resumed learner's slow last targets; the twin follows either end.
            "--max-steps",
            "20000",
            "--summary",
            run.path("simulator.json").to_str().unwrap(),
        ],
    );
    let c1 = run.spawn(
        "controller1",
        "kohonav_controller",
        &[
            "--policy",
            "kohonen",
            "--seed",
            "1",
            "--state",
            &state_s,
            "--save-every",
            "200",
        ],
    );
    run.wait_for("the save of step 200", Duration::from_secs(30), |r| {
        assert!(
            !r.log("controller1").contains("MISSION_COMPLETE"),
            "the run ended before the first save\n{}",
            r.logs()
        );
        saved_steps(&state).filter(|&s| s >= 200)
    });
    run.kill9(c1);
    let saved_state = std::fs::read(&state).unwrap();
    let saved = saved_steps(&state).unwrap();
    // Another seed and reading on the command line: a resumed learner keeps the file's.
    let c2 = run.spawn(
        "controller2",
        "kohonav_controller",
        &[
            "--resume",
            "--state",
            &state_s,
            "--seed",
            "2",
            "--reading",
            "spec",
            "--summary",
            run.path("controller2.json").to_str().unwrap(),
        ],
    );
    run.expect_exit_ok(sim, Duration::from_secs(60));
    let s = run.json("simulator.json");
    let mission_complete = match str_of(&s, "stop_reason") {
        "mission_complete" => true,
        "max_steps" => false,
        other => panic!("simulator stopped by {other}: {s}"),
    };
    if mission_complete {
        run.expect_exit_ok(c2, Duration::from_secs(10));
    } else {
        run.interrupt_ok(c2);
    }
    let c2 = run.json("controller2.json");
    assert_eq!(c2["resumed"], true);
    assert_eq!(str_of(&c2, "policy"), "kohonen", "{c2}");
    assert_eq!(
        str_of(&c2, "reading"),
        "corrected",
        "the file's reading: {c2}"
    );
    let num = |v: &Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("no {k} in {v}"));
    let (first, acts, learned) = (
        num(&c2, "first_step"),
        num(&c2, "acts"),
        num(&c2, "outcomes_applied"),
    );
    // In lockstep every outcome is learned before the next move; only the last one can be
    // cut off by the stop at --max-steps.
    assert!(
        learned == acts || (!mission_complete && learned + 1 == acts),
        "{c2}"
    );

    let twin = resumed_twin(1, saved, first, &saved_state, acts, learned);
    assert!(
        twin.fresh_at_saved == saved_state,
        "the state file holds the learner of seed 1 after its {saved} steps"
    );
    assert_eq!(
        u64s(&s["steps_per_target"]),
        twin.steps_per_target,
        "the resumed run's captures: DDS vs the offline twin (saved at {saved}, resumed at step \
         {first})"
    );
    assert_eq!(s["steps"].as_u64(), Some(twin.steps), "{s}");
    assert_eq!(twin.mission_complete, mission_complete);
    assert!(
        std::fs::read(&state).unwrap() == twin.resumed_final,
        "controller 2's final state is the learner from the file after its {acts} moves"
    );
    let final_steps = saved_steps(&state).unwrap();
    assert_eq!(final_steps, saved + acts);
    eprintln!(
        "resume: state saved after {saved} steps, controller killed, the resumed one followed \
         the driver from step {first} and made {acts} moves ({} to the end: {}), learner steps \
         {final_steps}; captures and final state equal the offline twin's",
        s["stop_reason"], s["targets_captured"]
    );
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
