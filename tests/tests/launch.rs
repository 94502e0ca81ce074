//! `kohonav launch launch/train.launch.yaml` starts the whole stack (recorder, controller,
//! simulator) from the launch file, with overridden `seed:=` and `domain:=`: the run moves
//! exactly as `kohonav experiment --runs 1 --seed S` (the simulator's world is run 0 of seed S,
//! `RunSeeds::new(S, 0)`, and the controller takes the same seed), every node stops cleanly and
//! the launcher reports each one's exit. Bad arguments are refused before anything starts.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release --test launch` (after `cargo build --workspace --release`). Domains 91..=99.

use std::process::{Command, Stdio};

use kohonav_tests::{
    bin, experiment_steps, read_json as json, require_loopback_only, scratch_dir, train_launch_file,
};

/// Seed 4: a complete Kohonen run of 1445 steps, another world than the default seed 1.
const SEED: u64 = 4;

#[test]
fn the_launch_file_runs_the_stack_with_overridden_seed_and_domain() {
    require_loopback_only();
    let expected = experiment_steps(SEED);
    assert_eq!(expected.len(), 40);
    let dir = scratch_dir("launch_train");
    let logs = dir.join("logs");
    let out = Command::new(bin("kohonav"))
        .arg("launch")
        .arg(train_launch_file())
        .arg(format!("seed:={SEED}"))
        .arg("domain:=91")
        .arg(format!("run_dir:={}", dir.display()))
        .arg("--log-dir")
        .arg(&logs)
        .env_remove("ROS_DOMAIN_ID")
        .env("ROS_DISTRO", "kilted")
        .stdin(Stdio::null())
        .output()
        .expect("running kohonav launch");
    let report = String::from_utf8_lossy(&out.stderr);
    let node_logs = ["recorder", "controller", "simulator"]
        .map(|n| std::fs::read_to_string(logs.join(format!("{n}.log"))).unwrap_or_default())
        .join("\n---\n");
    assert!(
        out.status.success(),
        "kohonav launch: {}\n{report}\n{node_logs}",
        out.status
    );
    assert!(
        report.contains("launch: ended: simulator exited"),
        "{report}"
    );
    for node in ["recorder", "controller", "simulator"] {
        assert!(
            report.contains(&format!("launch: {node}: exit status 0")),
            "{node} exited cleanly: {report}"
        );
    }

    let s = json(&dir.join("simulator.json"));
    let c = json(&dir.join("controller.json"));
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(s["seed"], SEED, "the simulator took seed:= {s}");
    assert_eq!(c["seed"], SEED, "the controller took the same seed: {c}");
    let got: Vec<u64> = s["steps_per_target"]
        .as_array()
        .expect("steps_per_target")
        .iter()
        .map(|x| x.as_u64().expect("a count"))
        .collect();
    assert_eq!(
        got, expected,
        "the launched stack vs kohonav experiment --runs 1 --seed {SEED}"
    );
    // The recorder of the file recorded the run into run_dir/bag and the controller saved its
    // state to run_dir/learner.state.
    assert!(dir.join("bag/metadata.yaml").is_file(), "no bag in {dir:?}");
    assert!(dir.join("learner.state").is_file(), "no state in {dir:?}");
}

#[test]
fn bad_launch_arguments_start_nothing() {
    let dir = scratch_dir("launch_bad_args");
    let launch = |args: &[&str]| {
        let out = Command::new(bin("kohonav"))
            .arg("launch")
            .arg(train_launch_file())
            .args(args)
            .arg(format!("run_dir:={}", dir.display()))
            .output()
            .expect("running kohonav launch");
        assert!(!out.status.success(), "{args:?} was accepted");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = launch(&["domain:=92", "seeed:=2"]);
    assert!(err.contains("unknown launch argument 'seeed'"), "{err}");
    let err = launch(&["seed:=2"]);
    assert!(err.contains("'domain' has no default"), "{err}");
    let err = launch(&["domain:=92", "--bin-dir", "/nonexistent"]);
    assert!(err.contains("kohonav_recorder is missing"), "{err}");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "nothing started, nothing written"
    );
}
