//! `--sensor-noise` and `kohonav robustness` as a user runs them: the noise reaches the robot
//! the same way in `run`, `experiment` and every robustness cell; no noise is no change at all.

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

fn cell<'a>(doc: &'a Value, noise: &str) -> &'a Value {
    doc["cells"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["sensor_noise"] == noise)
        .unwrap_or_else(|| panic!("no cell {noise}"))
}

#[test]
fn robustness_cells_are_paired_experiments() {
    let dir = std::env::temp_dir().join(format!("kohonav-robustness-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("robustness.svg");
    let doc = json(&[
        "robustness",
        "--policy",
        "kohonen,fixed",
        "--runs",
        "12",
        "--seed",
        "4",
        "--sigma",
        "0,2",
        "--miss",
        "0,0.2",
        "--swap",
        "0,0.05",
        "--json",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(doc["cells"].as_array().unwrap().len(), 8);
    assert_eq!(doc["grid"]["miss"], serde_json::json!([0.0, 0.2]));
    // Each cell is `kohonav experiment` with that noise, run for run.
    for noise in ["sigma=0,miss=0,swap=0", "sigma=2,miss=0.2,swap=0.05"] {
        let exp = json(&[
            "experiment",
            "--policy",
            "all",
            "--runs",
            "12",
            "--seed",
            "4",
            "--sensor-noise",
            noise,
            "--json",
        ]);
        let c = cell(&doc, noise);
        for policy in ["kohonen", "fixed"] {
            let p = &c["policies"][policy];
            let e = &exp["policies"][policy];
            assert_eq!(
                p["all_40"]["mean"], e["segments"]["all_40"],
                "{noise} {policy}"
            );
            assert_eq!(
                p["final"]["mean"], e["segments"]["final"],
                "{noise} {policy}"
            );
            assert_eq!(p["all_40"]["ci95"], e["segments_ci95"]["all_40"]);
            assert_eq!(p["total_steps"], e["total_steps"]);
        }
        assert!(
            c["policies"]["lion"].is_null(),
            "only the policies asked for"
        );
    }
    // Every reading takes the same draws whatever the settings, so σ changes only distances:
    // the fixed behaviour, which looks only at classes, runs the same at σ = 0 and σ = 2.
    for (a, b) in [
        ("sigma=0,miss=0.2,swap=0.05", "sigma=2,miss=0.2,swap=0.05"),
        ("sigma=0,miss=0,swap=0", "sigma=2,miss=0,swap=0"),
    ] {
        let (pa, pb) = (&cell(&doc, a)["policies"], &cell(&doc, b)["policies"]);
        assert_eq!(pa["fixed"], pb["fixed"], "{a} vs {b}");
        assert_ne!(pa["kohonen"], pb["kohonen"], "{a} vs {b}");
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    assert_eq!(text.matches(r#"<circle class="mean fixed""#).count(), 16);
    assert!(text.contains("σ = 2") && text.contains("aim 150"));
    std::fs::remove_dir_all(&dir).unwrap();

    let table = ok(&[
        "robustness",
        "--policy",
        "fixed",
        "--runs",
        "3",
        "--sigma",
        "0",
        "--miss",
        "0.1",
    ]);
    assert!(
        table.contains("all 40 targets") && table.contains("target 40 (the last)"),
        "{table}"
    );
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
    refused(
        &["robustness", "--miss", "0.1,0.1", "--runs", "1"],
        "--miss: 0.1 is given twice",
    );
    refused(
        &["robustness", "--swap", "1.5", "--runs", "1"],
        "swap must be a probability",
    );
    refused(
        &["robustness", "--sigma", "-3", "--runs", "1"],
        "sigma must be a finite number",
    );
    refused(
        &["robustness", "--policy", "kohonen,tiger"],
        "unknown policy \"tiger\"",
    );
    refused(&["robustness", "--runs", "0"], "--runs must be at least 1");
}
