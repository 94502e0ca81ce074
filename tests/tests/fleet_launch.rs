//! The fleet as a graph (issue #22, item 4): `launch_scripts/train.sh --robots 3` starts the
//! fleet simulator, three controllers (`/r1/controller` .. `/r3/controller`, each its own
//! process) and one recorder from the launch file `kohonav launch-file fleet --robots 3`
//! writes, and every robot takes exactly the steps of `kohonav run --robots 3` with the same
//! seed; the bag holds every robot's topics. One robot's OPERATOR_HALT (on `/r2/robot/beacon`)
//! halts that robot alone while the others step on; one on the fleet's `/robot/beacon` stops
//! the whole fleet, through the same file under `kohonav launch`. (`ros2 launch` of the same
//! generated file: tests/tests/ros2_tools.rs.)
//! `nice -n 10 launch_scripts/netns.sh cargo test --release -p kohonav_tests --test fleet_launch`
//! (after `cargo build --workspace --release`). Domains 220..=222 (train.sh picks its own).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use kohonav_tests::{Run, bin, headless_fleet, read_json, repo_root, scratch_dir};
use serde_json::Value;

const SEED: u64 = 2;

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().expect("a count"))
        .collect()
}

/// `kohonav bag info --json BAG`.
fn bag_info(bag: &Path) -> Value {
    let out = Command::new(bin("kohonav"))
        .args(["bag", "info", "--json"])
        .arg(bag)
        .output()
        .expect("kohonav bag info");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("bag info JSON")
}

/// Every robot's step topics are in the bag, and the world's map.
fn assert_every_robots_topics(info: &Value, robots: u32) {
    let topics: Vec<&str> = info["topics"]
        .as_array()
        .expect("topics")
        .iter()
        .map(|t| t["topic"].as_str().expect("a name"))
        .collect();
    for k in 1..=robots {
        for t in [
            "sensors/left",
            "sensors/ahead",
            "sensors/right",
            "outcome",
            "cmd_move",
            "beacon",
            "pose",
        ] {
            let name = format!("/r{k}/robot/{t}");
            assert!(topics.contains(&name.as_str()), "{name} not in {topics:?}");
        }
    }
    assert!(topics.contains(&"/world/map"), "{topics:?}");
}

/// The one run directory train.sh made under `dir`.
fn run_dir(dir: &Path) -> PathBuf {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("the bag directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs.pop().unwrap()
}

#[test]
fn train_sh_robots_3_moves_every_robot_as_the_headless_fleet() {
    kohonav_tests::require_loopback_only();
    let want = headless_fleet(3, SEED, &[]);
    let dir = scratch_dir("fleet_launch_train");
    // cargo off PATH: train.sh must not build (the test harness holds the build lock).
    let path: Vec<PathBuf> = std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
        .filter(|d| !d.join("cargo").exists())
        .collect();
    let out = Command::new(repo_root().join("launch_scripts/train.sh"))
        .args(["--robots", "3", "--seed", &SEED.to_string(), "--bag-dir"])
        .arg(&dir)
        .env("PATH", std::env::join_paths(path).unwrap())
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::null())
        .output()
        .expect("running train.sh");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        out.status.success(),
        "train.sh --robots 3:\n{stdout}\n{stderr}"
    );
    let run = run_dir(&dir);
    assert!(
        run.file_name()
            .unwrap()
            .to_string_lossy()
            .contains("-3robots-"),
        "{}",
        run.display()
    );
    // The graph came from the generator's file, kept in the run directory.
    let generated = Command::new(bin("kohonav"))
        .args(["launch-file", "fleet", "--robots", "3"])
        .output()
        .expect("kohonav launch-file");
    assert!(generated.status.success());
    assert_eq!(
        std::fs::read(run.join("fleet.launch.yaml")).expect("fleet.launch.yaml"),
        generated.stdout
    );

    let s = read_json(&run.join("simulator.json"));
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(s["robots"], 3);
    assert_eq!(s["steps"], want.world_steps, "world steps");
    assert_eq!(s["targets_captured"], 40);
    assert_eq!(u64s(&s["fleet_steps_per_target"]), want.fleet);
    let info = bag_info(&run.join("bag"));
    assert_eq!(info["captures"], 40, "{info}");
    assert_eq!(info["undecodable"], 0, "{info}");
    assert_every_robots_topics(&info, 3);
    for (k, (steps, collisions)) in want.robots.iter().enumerate() {
        let name = format!("r{}", k + 1);
        let r = &s["per_robot"][k];
        assert_eq!(r["name"], name.as_str());
        assert_eq!(&u64s(&r["steps_per_target"]), steps, "{name}");
        assert_eq!(r["collisions"], *collisions, "{name}");
        assert_eq!(r["steps"], want.world_steps, "{name}");
        assert!(r["halted"].is_null(), "{name}: {r}");
        // Each robot its own controller process, with its own summary and log.
        let c = read_json(&run.join(format!("{name}.controller.json")));
        assert_eq!(c["stop_reason"], "mission_complete", "{name}: {c}");
        assert_eq!(
            c["acts"], want.world_steps,
            "{name}: one move per world step"
        );
        assert_eq!(c["captures"], steps.len() as u64, "{name}");
        let log = std::fs::read_to_string(run.join(format!("logs/{name}.controller.log")))
            .expect("a log per controller");
        assert!(log.contains(&format!("/{name}/controller")), "{log}");
        assert!(
            run.join(format!("{name}.learner.state")).is_file(),
            "{name}"
        );
        // The bag: every move of every robot, its steps per target.
        let b = &info["robots"][k];
        assert_eq!(b["robot"], format!("/{name}"), "{info}");
        // Every step's move recorded; a controller answering a re-sent step sends its move
        // again, which the bag holds too and counts apart (resent_moves).
        assert_eq!(b["steps"], want.world_steps, "{name}: every move recorded");
        let resends = s["resends"].as_u64().expect("re-sends");
        assert!(
            b["resent_moves"].as_u64().expect("resent_moves") <= resends,
            "{name}: {b} with {resends} re-sends"
        );
        assert_eq!(&u64s(&b["steps_per_target"]), steps, "{name}");
        // train.sh's summary: each robot's steps and captures.
        let line = format!(
            "{name}: {} steps, {} targets, {collisions} collisions; steps per target: {steps:?}",
            want.world_steps,
            steps.len()
        );
        assert!(stderr.contains(&line), "no '{line}' in:\n{stderr}");
        assert!(
            stderr.contains(&format!("{name}: controller stopped")),
            "{stderr}"
        );
    }
    assert!(
        stderr.contains(&format!("fleet: robot steps per target: {:?}", want.fleet)),
        "{stderr}"
    );
    assert!(stdout.contains("bag: "), "{stdout}");
}

/// `kohonav launch FILE` of a fleet, logs in DIR/logs; its index in the run.
fn launch_fleet(run: &mut Run, robots: u32, args: &[&str]) -> usize {
    let file = run.path("fleet.launch.yaml");
    let st = Command::new(bin("kohonav"))
        .args([
            "launch-file",
            "fleet",
            "--robots",
            &robots.to_string(),
            "--out",
        ])
        .arg(&file)
        .status()
        .expect("kohonav launch-file");
    assert!(st.success());
    let mut cmd = Command::new(bin("kohonav"));
    cmd.arg("launch")
        .arg(&file)
        .arg(format!("domain:={}", run.domain))
        .arg(format!("run_dir:={}", run.dir.display()))
        .args(args)
        .arg("--log-dir")
        .arg(run.path("logs"))
        .arg("--bin-dir")
        .arg(kohonav_tests::bin_dir())
        .env("ROS_DISTRO", "kilted")
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("AMENT_PREFIX_PATH");
    run.spawn_command("launch", &mut cmd)
}

fn node_log(run: &Run, label: &str) -> String {
    std::fs::read_to_string(run.path(&format!("logs/{label}.log"))).unwrap_or_default()
}

/// `kohonav_inject --domain D [--namespace NS] send beacon:operator_halt`, to its end.
fn operator_halt(run: &mut Run, log: &str, namespace: Option<&str>) {
    let mut args = Vec::new();
    if let Some(ns) = namespace {
        args.extend(["--namespace", ns]);
    }
    // The inject's default wait for the subscriber (10 s). Once, beside heavy load, it passed
    // without a match: the match's event had been dropped (ros2-client patch 24).
    args.extend(["send", "beacon:operator_halt", "--linger", "1.0"]);
    let i = run.spawn(log, "kohonav_inject", &args);
    run.expect_exit_ok(i, Duration::from_secs(60));
}

/// The world steps of the simulator's progress lines so far (`progress: world step N, ...`).
fn progress_steps(run: &Run) -> Vec<u64> {
    node_log(run, "simulator")
        .lines()
        .filter_map(|l| l.split("progress: world step ").nth(1))
        .filter_map(|rest| rest.split(',').next()?.parse().ok())
        .collect()
}

/// r2's OPERATOR_HALT halts r2 alone: its controller stops, it stands still and gets no more
/// steps, r1 and r3 step on (and the recorder records on); then one halt on the fleet's
/// `/robot/beacon` stops the simulator, and the launch stops the rest, every node cleanly. A
/// 300×300 world with 1000 targets, which the fleet does not capture before the halts; each
/// halt is sent once the simulator's progress lines show the fleet stepping.
#[test]
fn one_robots_operator_halt_halts_it_alone_and_one_command_halts_the_fleet() {
    let mut run = Run::new("fleet_launch_halt", 220);
    let launch = launch_fleet(
        &mut run,
        3,
        &[
            "seed:=2",
            "size:=300",
            "targets:=1000",
            "max_steps:=200000",
            "wait_for_subscribers:=2",
        ],
    );
    run.wait_until("the fleet to step", Duration::from_secs(60), |r| {
        progress_steps(r).iter().any(|&s| s > 0)
    });
    operator_halt(&mut run, "halt_r2", Some("r2"));
    run.wait_until("r2's controller to stop", Duration::from_secs(30), |r| {
        node_log(r, "r2.controller").contains("controller stopped")
    });
    let halted_at: u64 = run.wait_for("r2's halt", Duration::from_secs(30), |r| {
        let log = node_log(r, "simulator");
        let rest = log.split("r2 halted at world step ").nth(1)?;
        rest.split(',').next()?.parse().ok()
    });
    // The others step on meanwhile.
    run.wait_until("the fleet to step on", Duration::from_secs(60), |r| {
        progress_steps(r).iter().any(|&s| s > halted_at)
    });
    assert!(
        !node_log(&run, "r1.controller").contains("controller stopped"),
        "r1 stopped with r2:\n{}",
        node_log(&run, "r1.controller")
    );
    operator_halt(&mut run, "halt_fleet", None);
    run.expect_exit_ok(launch, Duration::from_secs(60));

    let s = run.json("simulator.json");
    assert_eq!(s["stop_reason"], "operator_halt", "{s}");
    let steps = s["steps"].as_u64().expect("steps");
    let r2 = &s["per_robot"][1];
    assert_eq!(r2["halted"], "operator_halt", "{s}");
    let r2_steps = r2["steps"].as_u64().expect("r2's steps");
    assert!(r2_steps > 0, "r2 stepped before its halt: {s}");
    assert!(
        r2_steps < steps,
        "the fleet stepped on after r2's halt: {r2_steps} of {steps}"
    );
    for k in [0, 2] {
        let r = &s["per_robot"][k];
        assert!(r["halted"].is_null(), "{r}");
        assert_eq!(r["steps"], steps, "{r}");
    }
    let sim_log = node_log(&run, "simulator");
    assert!(
        sim_log.contains(&format!(
            "r2 halted at world step {r2_steps}, 2 of 3 robots still running"
        )),
        "{sim_log}"
    );
    let c2 = run.json("r2.controller.json");
    assert_eq!(c2["stop_reason"], "operator_halt", "{c2}");
    for k in [1, 3] {
        // Stopped by the launch after the simulator's end (SIGINT), not by r2's halt.
        let c = run.json(&format!("r{k}.controller.json"));
        assert_eq!(c["stop_reason"], "sigint", "r{k}: {c}");
    }
    let report = run.log("launch");
    assert!(
        report.contains("launch: ended: simulator exited"),
        "{report}"
    );
    // The recorder recorded on after r2's halt, and stopped with the launch.
    let info = bag_info(&run.path("bag"));
    assert_every_robots_topics(&info, 3);
    let recorded = |k: usize| info["robots"][k]["steps"].as_u64().expect("moves");
    // The steps with a recorded move: every step played, and perhaps the move in flight when
    // the robot (or the fleet) was halted, recorded but not played. (A move sent again for a
    // re-sent step counts once.)
    assert!((r2_steps..=r2_steps + 1).contains(&recorded(1)), "{info}");
    for k in [0, 2] {
        assert!((steps..=steps + 1).contains(&recorded(k)), "{info}");
    }
    assert!(
        node_log(&run, "recorder").contains("SIGINT"),
        "{}",
        node_log(&run, "recorder")
    );
}
