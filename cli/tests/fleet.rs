//! `kohonav run --robots N` and `kohonav experiment --robots N`: one world, many robots.

use std::process::{Command, Output};

use kohonav::experiment::{ExperimentConfig, fleet_run, training_run};
use learners::PolicyKind;
use serde_json::Value;
use sim_world::{RunSeeds, SensorNoise};

fn kohonav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args(args)
        .output()
        .expect("kohonav runs")
}

fn stdout_of(out: &Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

#[test]
fn one_robot_is_todays_run_bit_for_bit() {
    let noisy: SensorNoise = "sigma=1,miss=0.1,swap=0.02".parse().unwrap();
    for kind in [PolicyKind::Kohonen, PolicyKind::Lion, PolicyKind::Fixed] {
        for noise in [SensorNoise::NONE, noisy] {
            for run in 0..3 {
                let mut config = ExperimentConfig::new(vec![kind], 3, 4);
                config.sensor_noise = noise;
                let seeds = RunSeeds::new(4, run);
                let alone = training_run(&config, kind, seeds).unwrap();
                let fleet = fleet_run(&config, kind, seeds).unwrap();
                assert_eq!(
                    fleet.robots,
                    std::slice::from_ref(&alone),
                    "{kind} {noise} run {run}"
                );
                assert_eq!(fleet.fleet, alone);
                assert_eq!(fleet.world_steps, alone.total_steps);
            }
        }
    }
    // The commands: --robots 1 prints what the command always printed.
    for args in [
        &["run", "--seed", "5"][..],
        &["run", "--seed", "5", "--sensor-noise", "miss=0.2"][..],
        &[
            "experiment",
            "--policy",
            "kohonen,fixed",
            "--runs",
            "4",
            "--seed",
            "3",
        ][..],
        &[
            "experiment",
            "--policy",
            "lion",
            "--runs",
            "2",
            "--seed",
            "3",
            "--json",
        ][..],
    ] {
        let plain = stdout_of(&kohonav(args));
        let mut one = args.to_vec();
        one.extend(["--robots", "1"]);
        assert_eq!(stdout_of(&kohonav(&one)), plain, "{args:?}");
    }
}

/// `kohonav run --robots 3 --seed 1` against the committed output. After a deliberate
/// change: `KOHONAV_BLESS=1 cargo test --release -p kohonav --test fleet`.
#[test]
fn three_robots_match_the_committed_run() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/run_robots3_seed1.txt");
    let actual = stdout_of(&kohonav(&["run", "--robots", "3", "--seed", "1"]));
    assert_eq!(
        actual,
        stdout_of(&kohonav(&["run", "--robots", "3", "--seed", "1"])),
        "a seed reproduces a fleet's run"
    );
    if std::env::var_os("KOHONAV_BLESS").is_some() {
        std::fs::write(&path, &actual).unwrap();
        panic!("{} blessed; rerun without KOHONAV_BLESS", path.display());
    }
    let expected = std::fs::read_to_string(&path).unwrap();
    assert_eq!(actual, expected, "see {}", path.display());
}

/// The numbers of one robot's line `rK: S steps, T targets, C collisions; ...: [..]`.
fn robot_line(line: &str) -> (u64, usize, u64, Vec<u64>) {
    let num = |s: &str| s.trim().split(' ').next().unwrap().parse::<u64>().unwrap();
    let (head, list) = line.split_once("; steps per target: ").unwrap();
    let parts: Vec<&str> = head.split_once(": ").unwrap().1.split(", ").collect();
    let list: Vec<u64> = serde_json::from_str(list).unwrap();
    (num(parts[0]), num(parts[1]) as usize, num(parts[2]), list)
}

#[test]
fn a_fleets_run_adds_up_and_the_experiment_agrees_with_it() {
    let text = stdout_of(&kohonav(&["run", "--robots", "3", "--seed", "2"]));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    assert!(lines[0].starts_with("kohonen seed 2, 3 robots: "), "{text}");
    let world_steps: u64 = lines[0]
        .split(": ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let robots: Vec<_> = lines[1..4].iter().map(|l| robot_line(l)).collect();
    let captured: usize = robots.iter().map(|r| r.1).sum();
    assert_eq!(captured, 40, "every target captured once, by one robot");
    assert!(lines[0].contains("40 targets"), "{}", lines[0]);
    let collisions: u64 = robots.iter().map(|r| r.2).sum();
    assert!(lines[0].contains(&format!("{collisions} collisions")));
    for (k, r) in robots.iter().enumerate() {
        assert!(lines[k + 1].starts_with(&format!("r{}: ", k + 1)));
        assert_eq!(r.0, world_steps, "each robot moves once per world step");
        assert_eq!(r.3.len(), r.1);
        assert!(r.3.iter().sum::<u64>() <= world_steps);
    }
    let fleet: Vec<u64> = serde_json::from_str(lines[4].rsplit_once(": ").unwrap().1).unwrap();
    assert_eq!(fleet.len(), 40);
    let total: u64 = fleet.iter().sum();
    assert!(
        total <= 3 * world_steps && total > 3 * (world_steps - 1),
        "{total}"
    );
    assert!(lines[4].starts_with(&format!("fleet: {} robot steps", 3 * world_steps)));

    // Run 0 of `experiment --robots 3` is this run: per robot and for the fleet.
    let doc: Value = serde_json::from_str(&stdout_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "2",
        "--seed",
        "2",
        "--robots",
        "3",
        "--json",
    ])))
    .unwrap();
    assert_eq!(doc["robots"], 3);
    for (k, r) in robots.iter().enumerate() {
        let runs = &doc["per_robot"][format!("r{}", k + 1)]["policies"]["kohonen"];
        assert_eq!(
            runs["per_run_steps"][0],
            serde_json::json!(r.3),
            "r{}",
            k + 1
        );
        assert!(runs["plausibility"].is_null());
    }
    let f = &doc["fleet"]["policies"]["kohonen"];
    assert_eq!(f["per_run_steps"][0], serde_json::json!(fleet));
    // The fleet's Figure 5 is its per-target counts: all 40 is their mean over the runs.
    let per_run: Vec<f64> = f["per_run_steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let v: Vec<u64> = serde_json::from_value(r.clone()).unwrap();
            v.iter().sum::<u64>() as f64 / v.len() as f64
        })
        .collect();
    let mean = per_run.iter().sum::<f64>() / per_run.len() as f64;
    let got = f["segments"]["all_40"].as_f64().unwrap();
    assert!((got - mean).abs() < 1e-9, "{got} vs {mean}");
    // A different seed, a different fleet run.
    assert_ne!(
        text,
        stdout_of(&kohonav(&["run", "--robots", "3", "--seed", "3"]))
    );
    // The table names the fleet and every robot.
    let table = stdout_of(&kohonav(&[
        "experiment",
        "--policy",
        "fixed",
        "--runs",
        "2",
        "--robots",
        "2",
    ]));
    for needle in ["Fleet of 2 robots", "== fleet ==", "== r1 ==", "== r2 =="] {
        assert!(table.contains(needle), "{needle}: {table}");
    }
}

#[test]
fn bad_fleets_are_refused_with_clear_messages() {
    for (args, needle) in [
        (
            &["run", "--robots", "0"][..],
            "--robots must be 1..=1024, got 0",
        ),
        (
            &["run", "--robots", "5000"][..],
            "--robots must be 1..=1024",
        ),
        (&["run", "--robots", "-1"][..], "invalid value '-1'"),
        (
            &["run", "--robots", "2", "--state-out", "/nonexistent/x"][..],
            "--state-out saves one learner",
        ),
        (
            &[
                "experiment",
                "--policy",
                "fixed",
                "--runs",
                "1",
                "--robots",
                "0",
            ][..],
            "--robots must be 1..=1024, got 0",
        ),
        (
            &[
                "experiment",
                "--policy",
                "fixed",
                "--runs",
                "1",
                "--robots",
                "30",
                "--size",
                "5",
                "--targets",
                "20",
            ][..],
            "20 targets and 30 robots",
        ),
    ] {
        let out = kohonav(args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
