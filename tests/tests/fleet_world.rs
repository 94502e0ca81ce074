//! One world, many robots over DDS (issue #22): `kohonav_simulator --robots 3` serves three
//! robots in one participant, each under `rK/`, and three controllers (`--robot K`, `--ros-args
//! -r __ns:=/rK`, their usual relative topics) drive them in lockstep. Every robot's steps per
//! target, and the fleet's, are exactly those of `kohonav run --robots 3` with the same seed.
//! One `kohonav_recorder --robots 3` records them all (every node waits for its step topics'
//! two subscribers first, as train.sh runs them): `kohonav bag info` of the bag gives every
//! robot's moves, steps per target and collisions, and the fleet's, as the simulator counted.
//! `nice -n 10 launch_scripts/netns.sh cargo test --release -p kohonav_tests --test fleet_world`
//! (after `cargo build --workspace --release`). Domains 133 and 134.

use std::time::Duration;

use kohonav_tests::{Run, bin, headless_fleet};
use serde_json::Value;

const SEED: &str = "2";

/// World steps, per robot (steps per target, collisions), the fleet's steps per target.
type Headless = (u64, Vec<(Vec<u64>, u64)>, Vec<u64>);

/// `kohonav run --robots 3 --seed SEED EXTRA..`: world steps, each robot's steps per target and
/// collisions, and the fleet's steps per target.
fn headless(extra: &[&str]) -> Headless {
    let h = headless_fleet(3, SEED.parse().expect("a seed"), extra);
    (h.world_steps, h.robots, h.fleet)
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().expect("a count"))
        .collect()
}

#[test]
fn three_robots_in_one_world_move_exactly_as_the_headless_fleet() {
    fleet_over_dds("fleet_world", 133, &[]);
}

/// Each robot's readings through its own noise stream, on both sides.
#[test]
fn with_sensor_noise_too() {
    let noise = ["--sensor-noise", "sigma=1,miss=0.1,swap=0.02"];
    assert_ne!(headless(&noise), headless(&[]), "the noise changes the run");
    fleet_over_dds("fleet_world_noise", 134, &noise);
}

/// Simulator `--robots 3` and its three controllers (simulator flags `extra`, also given to
/// `kohonav run`) against the headless fleet.
fn fleet_over_dds(name: &str, domain: u16, extra: &[&str]) {
    let (world_steps, robots, fleet) = headless(extra);
    let mut run = Run::new(name, domain);
    let sim_summary = run.path("simulator.json");
    let bag = run.path("bag");
    let rec = run.spawn(
        "recorder",
        "kohonav_recorder",
        &["--robots", "3", "--out", bag.to_str().unwrap()],
    );
    let mut args = vec![
        "--seed",
        SEED,
        "--robots",
        "3",
        "--wait-for-subscribers",
        "2",
        "--summary",
        sim_summary.to_str().unwrap(),
    ];
    args.extend(extra);
    let sim = run.spawn("simulator", "kohonav_simulator", &args);
    let mut controllers = Vec::new();
    for k in 1..=3 {
        let summary = run.path(&format!("r{k}.json"));
        let i = run.spawn(
            &format!("r{k}"),
            "kohonav_controller",
            &[
                "--seed",
                SEED,
                "--robot",
                &k.to_string(),
                "--summary",
                summary.to_str().unwrap(),
                "--wait-for-subscribers",
                "2",
                "--ros-args",
                "-r",
                &format!("__ns:=/r{k}"),
            ],
        );
        controllers.push(i);
    }
    run.expect_exit_ok(sim, Duration::from_secs(180));
    for &i in &controllers {
        run.expect_exit_ok(i, Duration::from_secs(30));
    }
    // The recorder stops on the controllers' MISSION_COMPLETE.
    run.expect_exit_ok(rec, Duration::from_secs(30));
    let s = run.json("simulator.json");
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(s["robots"], 3);
    assert_eq!(s["steps"], world_steps, "world steps");
    assert_eq!(s["targets_captured"], 40);
    for (k, (steps, collisions)) in robots.iter().enumerate() {
        let r = &s["per_robot"][k];
        assert_eq!(r["name"], format!("r{}", k + 1));
        assert_eq!(&u64s(&r["steps_per_target"]), steps, "r{}", k + 1);
        assert_eq!(r["collisions"], *collisions, "r{}", k + 1);
        // Each controller learned from its own robot's outcomes only.
        let c = run.json(&format!("r{}.json", k + 1));
        assert_eq!(c["captures"], steps.len() as u64, "r{}: {c}", k + 1);
        assert_eq!(c["collisions"], *collisions, "r{}", k + 1);
        assert_eq!(
            c["acts"],
            world_steps,
            "r{}: one move per world step",
            k + 1
        );
        let log = run.log(&format!("r{}", k + 1));
        assert!(log.contains(&format!("/r{}/controller", k + 1)), "{log}");
    }
    assert_eq!(u64s(&s["fleet_steps_per_target"]), fleet);

    let out = std::process::Command::new(bin("kohonav"))
        .args(["bag", "info", "--json"])
        .arg(&bag)
        .output()
        .expect("kohonav bag info");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["undecodable"], 0, "{info}");
    assert_eq!(
        u64s(&info["steps_per_target"]),
        fleet,
        "the fleet's, from the bag"
    );
    assert_eq!(info["captures"], 40);
    for (k, (steps, collisions)) in robots.iter().enumerate() {
        let r = &info["robots"][k];
        assert_eq!(r["robot"], format!("/r{}", k + 1), "{info}");
        assert_eq!(r["steps"], world_steps, "r{}: every move recorded", k + 1);
        assert_eq!(&u64s(&r["steps_per_target"]), steps, "r{}", k + 1);
        assert_eq!(r["collisions"], *collisions, "r{}", k + 1);
    }
    // Each robot's three sensors, outcome, move, beacon and pose, and the shared map.
    let topics: Vec<&str> = info["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["topic"].as_str().unwrap())
        .collect();
    for k in 1..=3 {
        for t in [
            "sensors/left",
            "sensors/ahead",
            "sensors/right",
            "outcome",
            "cmd_move",
            "pose",
        ] {
            let name = format!("/r{k}/robot/{t}");
            assert!(topics.contains(&name.as_str()), "{name} not in {topics:?}");
        }
    }
    assert!(topics.contains(&"/world/map"), "{topics:?}");
}
