//! `--sensor-noise` as a user runs it: the noise reaches the robot the same way in `run`,
//! `experiment` and `diagnose`; no noise is no change at all.

use std::process::{Command, Output};

use serde_json::Value;

const NOISE: &str = "sigma=1,miss=0.1,swap=0.02";

fn kohonav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args(args)
        .output()
        .expect("kohonav runs")
}

fn ok(args: &[&str]) -> String {
    let out = kohonav(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&ok(args)).expect("--json prints JSON")
}

/// The steps per target `kohonav run` prints.
fn run_steps(args: &[&str]) -> Vec<u64> {
    let text = ok(&[&["run"], args].concat());
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("steps per target: "))
        .unwrap_or_else(|| panic!("no steps line in {text}"));
    serde_json::from_str(line).unwrap()
}

#[test]
fn run_and_experiment_see_the_same_noise() {
    for policy in ["kohonen", "lion"] {
        let steps = run_steps(&["--policy", policy, "--seed", "3", "--sensor-noise", NOISE]);
        let doc = json(&[
            "experiment",
            "--policy",
            policy,
            "--runs",
            "1",
            "--seed",
            "3",
            "--sensor-noise",
            NOISE,
            "--json",
        ]);
        assert_eq!(doc["sensor_noise"], NOISE);
        let per_run: Vec<Vec<u64>> =
            serde_json::from_value(doc["policies"][policy]["per_run_steps"].clone()).unwrap();
        assert_eq!(per_run, vec![steps.clone()], "{policy}");
        let plain = run_steps(&["--policy", policy, "--seed", "3"]);
        assert_ne!(steps, plain, "{policy}: the noise changed the run");
    }
}

#[test]
fn no_noise_is_no_change() {
    let args = ["experiment", "--runs", "3", "--seed", "5"];
    let plain = ok(&args);
    let off = ok(&[&args[..], &["--sensor-noise", "off"]].concat());
    let zeros = ok(&[&args[..], &["--sensor-noise", "sigma=0,miss=0"]].concat());
    assert_eq!(off, plain);
    assert_eq!(zeros, plain);
    assert!(!plain.contains("Sensor noise"), "{plain}");
    let noisy = ok(&[&args[..], &["--sensor-noise", NOISE]].concat());
    assert!(
        noisy.contains(&format!("Sensor noise: {NOISE} ")),
        "the table says it is noisy: {noisy}"
    );
    let doc = json(&["experiment", "--runs", "1", "--json"]);
    assert_eq!(doc["sensor_noise"], "sigma=0,miss=0,swap=0");
    let diag = ok(&[
        "diagnose",
        "--policy",
        "fixed",
        "--runs",
        "2",
        "--sensor-noise",
        NOISE,
    ]);
    assert!(diag.contains(&format!("Sensor noise: {NOISE} ")), "{diag}");
}

/// Runs `args`, expecting a clear error: non-zero exit, `needle` in stderr, no panic.
fn refused(args: &[&str], needle: &str) {
    let out = kohonav(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn bad_noise_settings_get_clear_messages() {
    refused(
        &["experiment", "--sensor-noise", "miss=2"],
        "miss must be a probability in 0..=1, got 2",
    );
    refused(
        &["run", "--sensor-noise", "sigma=1,fog=1"],
        "unknown key \"fog\" (keys: sigma, miss, swap)",
    );
    refused(
        &["diagnose", "--sensor-noise", "sigma=-1"],
        "sigma must be a finite number of cells >= 0",
    );
}
