//! kohonav as a ROS 2 user meets it, through ROS 2's own tools (not rclpy's API): a colcon
//! workspace holding this checkout builds every package; `ros2 launch kohonav
//! train.launch.yaml` runs the seed-1 lockstep run to MISSION_COMPLETE with the bag of
//! `kohonav launch`'s run of the same file; `ros2 run` starts each node under a remapped
//! namespace, and `ros2 node list/info`, `ros2 topic info -v`, `ros2 param describe/get/set`,
//! `ros2 topic echo /rosout`, `ros2 topic pub --once` of an OPERATOR_HALT and `ros2 interface
//! show` show and do what they should; a `ros2 topic echo` started before `train.sh --here`
//! receives its moves.
//!
//! The `ros2` is a ROS 2 install's when one is on PATH, else the one
//! `launch_scripts/setup_ros.sh` installs into the venv from ../shared/ros2-tools
//! (`.venv-ros/ros2_cli.env` says which). With neither, each test prints one line saying so
//! and passes, except in CI (`CI=true`), where it fails.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p
//! kohonav_tests --release --test ros2_tools` (after `cargo build --workspace --release` and
//! `launch_scripts/setup_ros.sh`). Domains 211..=219 (215: the fleet's generated file).

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use kohonav_tests::{
    Proc, bin, experiment_steps, read_json as json, repo_root, require_loopback_only, scratch_dir,
};
use serde_json::Value;

/// Where `ros2` comes from (setup_ros.sh's finding).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tools {
    /// The venv's, from ../shared/ros2-tools: source .venv-ros/ros_env.sh first.
    Venv,
    /// A ROS 2 install's, already in this environment.
    System,
}

/// The tools, or `None` after saying why the test is skipped (never in CI).
fn tools() -> Option<Tools> {
    let file = repo_root().join(".venv-ros/ros2_cli.env");
    let text = std::fs::read_to_string(&file).unwrap_or_default();
    let field = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(k)?.strip_prefix('='))
            .map(str::to_string)
    };
    match field("KOHONAV_ROS2").as_deref() {
        Some("venv") => Some(Tools::Venv),
        Some("system") => Some(Tools::System),
        _ => {
            let why = field("KOHONAV_ROS2_WHY").unwrap_or_else(|| {
                format!(
                    "{} missing: run launch_scripts/setup_ros.sh",
                    file.display()
                )
            });
            assert_ne!(
                std::env::var("CI").as_deref(),
                Ok("true"),
                "CI runs the tests with ROS 2's own tools, but: {why}"
            );
            eprintln!("skipped: ROS 2's command line is missing: {why}");
            None
        }
    }
}

/// `bash -c SCRIPT` with ROS 2's environment, and the workspace's install sourced if given.
fn sh(tools: Tools, ws: Option<&Path>, script: &str) -> Command {
    let mut prelude = String::new();
    if tools == Tools::Venv {
        prelude += &format!(
            "source '{}' && ",
            repo_root().join(".venv-ros/ros_env.sh").display()
        );
    }
    if let Some(ws) = ws {
        prelude += &format!("source '{}' && ", ws.join("install/setup.bash").display());
    }
    let mut c = Command::new("bash");
    c.arg("-c")
        .arg(format!("{prelude}{script}"))
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_STATIC_PEERS")
        .stdin(Stdio::null());
    c
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs `script` to its end; panics with its output if it fails.
fn run_ok(tools: Tools, ws: Option<&Path>, domain: u16, script: &str) -> String {
    let o = sh(tools, ws, script)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap_or_else(|e| panic!("{script}: {e}"));
    let t = text(&o);
    assert!(o.status.success(), "{script}: {}\n{t}", o.status);
    t
}

/// Runs `script` until its output contains every one of `want` (discovery takes a moment).
fn poll_until(tools: Tools, ws: &Path, domain: u16, script: &str, want: &[&str]) -> String {
    let end = Instant::now() + Duration::from_secs(40);
    loop {
        let o = sh(tools, Some(ws), script)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .output()
            .unwrap_or_else(|e| panic!("{script}: {e}"));
        let t = text(&o);
        if o.status.success() && want.iter().all(|w| t.contains(w)) {
            return t;
        }
        let missing: Vec<&&str> = want.iter().filter(|w| !t.contains(**w)).collect();
        assert!(
            Instant::now() < end,
            "{script}: after 40 s still no {missing:?} ({})\n{t}",
            o.status
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The colcon workspace, built once for all tests of this file: `src/kohonav` is this checkout
/// (a symlink), built as a user would, with the release profile.
fn workspace(tools: Tools) -> &'static Path {
    static WS: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    WS.get_or_init(|| {
        // colcon must not walk into target/, where this workspace lives (setup_ros.sh puts
        // this marker there too).
        let target = repo_root().join("target");
        std::fs::write(target.join("COLCON_IGNORE"), "").map_err(|e| e.to_string())?;
        let ws = scratch_dir("ros2_ws");
        std::fs::create_dir_all(ws.join("src")).map_err(|e| e.to_string())?;
        std::os::unix::fs::symlink(repo_root(), ws.join("src/kohonav"))
            .map_err(|e| e.to_string())?;
        let start = Instant::now();
        // In a pseudo-terminal, as a user's shell runs it: without one, colcon-core reads
        // `cargo metadata`'s one-line JSON through asyncio's 64 KiB line limit, gets nothing
        // for this workspace (about 66 KB at this path) and colcon-cargo fails with a
        // JSONDecodeError (README, "In a ROS 2 workspace").
        let o = sh(
            tools,
            None,
            "script -qec 'colcon build --cargo-args --release --offline' /dev/null",
        )
        .current_dir(&ws)
        .output()
        .map_err(|e| e.to_string())?;
        eprintln!("colcon build: {:.1} s", start.elapsed().as_secs_f64());
        if !o.status.success() {
            return Err(format!(
                "colcon build in {}: {}\n{}",
                ws.display(),
                o.status,
                text(&o)
            ));
        }
        Ok(ws)
    })
    .as_deref()
    .unwrap_or_else(|e| panic!("{e}"))
}

fn numbers(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_u64().expect("a count"))
        .collect()
}

/// A run's bag as `kohonav bag info` reads it: per-target steps and each topic's count.
fn bag_summary(bag: &Path) -> (Vec<u64>, Vec<(String, u64)>) {
    let info = kohonav::bag::info(bag, None).unwrap_or_else(|e| panic!("{}: {e:#}", bag.display()));
    let topics = info
        .topics
        .into_iter()
        .map(|t| (t.topic, t.count as u64))
        .collect();
    (info.steps_per_target, topics)
}

#[test]
fn colcon_builds_every_package_and_ros2_finds_them() {
    let Some(t) = tools() else { return };
    let ws = workspace(t);
    let list = run_ok(
        t,
        None,
        0,
        &format!("cd '{}' && colcon list --names-only", ws.display()),
    );
    let mut names: Vec<&str> = list.lines().filter(|l| l.starts_with("kohonav")).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "kohonav",
            "kohonav_controller",
            "kohonav_msgs",
            "kohonav_recorder",
            "kohonav_replay",
            "kohonav_simulator"
        ],
        "colcon's packages (no crate, vendored copy or venv file taken for one):\n{list}"
    );
    let exes = run_ok(t, Some(ws), 0, "ros2 pkg executables");
    for node in [
        "kohonav_simulator",
        "kohonav_controller",
        "kohonav_recorder",
        "kohonav_replay",
    ] {
        assert!(
            exes.contains(&format!("{node} {node}\n")),
            "ros2 pkg executables:\n{exes}"
        );
    }
    assert!(exes.contains("kohonav kohonav\n"), "{exes}");
    let share = run_ok(t, Some(ws), 0, "ros2 pkg prefix --share kohonav");
    let share = Path::new(share.trim());
    assert!(share.starts_with(ws.join("install")), "{}", share.display());
    assert!(share.join("launch/train.launch.yaml").is_file());
    assert!(share.join("rules/seed3.rules").is_file());
    let beacon = run_ok(
        t,
        Some(ws),
        0,
        "ros2 interface show kohonav_msgs/msg/Beacon",
    );
    assert!(beacon.contains("uint8 OPERATOR_HALT=3"), "{beacon}");
    assert!(beacon.contains("std_msgs/Header header"), "{beacon}");
}

#[test]
fn ros2_launch_runs_train_to_mission_complete_as_kohonav_launch_does() {
    let Some(t) = tools() else { return };
    require_loopback_only();
    let ws = workspace(t);
    let expected = experiment_steps(1);
    let dir = scratch_dir("ros2_launch_train");
    let out = run_ok(
        t,
        Some(ws),
        211,
        &format!(
            "timeout -s INT 300 ros2 launch kohonav train.launch.yaml domain:=211 run_dir:='{}' seed:=1",
            dir.display()
        ),
    );
    for node in [
        "kohonav_recorder-1",
        "kohonav_controller-2",
        "kohonav_simulator-3",
    ] {
        assert!(
            out.contains(&format!("[INFO] [{node}]: process has finished cleanly")),
            "{node} exited 0:\n{out}"
        );
    }
    let s = json(&dir.join("simulator.json"));
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(
        numbers(&s["steps_per_target"]),
        expected,
        "ros2 launch vs kohonav run --seed 1"
    );
    let (bag_steps, bag_topics) = bag_summary(&dir.join("bag"));
    assert_eq!(bag_steps, expected, "the bag of ros2 launch's run");

    // The same file (the checkout's) through kohonav launch, which runs the installed
    // executables as ros2 launch does: the same run, the same bag.
    let dir2 = scratch_dir("ros2_launch_train_kohonav");
    let out2 = run_ok(
        t,
        Some(ws),
        212,
        &format!(
            "'{}' launch '{}' domain:=212 run_dir:='{}' seed:=1 --log-dir '{}'",
            bin("kohonav").display(),
            repo_root().join("launch/train.launch.yaml").display(),
            dir2.display(),
            dir2.join("logs").display()
        ),
    );
    let installed = ws.join("install/kohonav_simulator/lib/kohonav_simulator/kohonav_simulator");
    assert!(
        out2.contains(&format!(
            "launch: simulator: {} (ament index)",
            installed.display()
        )),
        "kohonav launch runs the installed simulator:\n{out2}"
    );
    let (steps2, topics2) = bag_summary(&dir2.join("bag"));
    assert_eq!(steps2, expected);
    // Every step topic has the same count; the viewer markers are paced by wall-clock time
    // (kohonav_simulator --rays-rate), so their count is not a property of the run.
    let steps_only = |t: Vec<(String, u64)>| -> Vec<(String, u64)> {
        t.into_iter()
            .filter(|(name, _)| name != "/robot/sensor_rays")
            .collect()
    };
    assert_eq!(
        steps_only(topics2),
        steps_only(bag_topics),
        "kohonav launch's bag vs ros2 launch's"
    );
}

/// The fleet's generated launch file (`kohonav launch-file fleet --robots 3`) under the real
/// `ros2 launch`: the installed fleet simulator, three controllers `/r1/controller` ..
/// `/r3/controller` and the recorder run to MISSION_COMPLETE, every robot with the steps of
/// `kohonav run --robots 3`, and the bag holds every robot's moves.
#[test]
fn ros2_launch_runs_the_generated_fleet_file_as_the_headless_fleet() {
    let Some(t) = tools() else { return };
    require_loopback_only();
    let ws = workspace(t);
    let want = kohonav_tests::headless_fleet(3, 2, &[]);
    let dir = scratch_dir("ros2_launch_fleet");
    let file = dir.join("fleet.launch.yaml");
    let st = Command::new(bin("kohonav"))
        .args(["launch-file", "fleet", "--robots", "3", "--out"])
        .arg(&file)
        .status()
        .expect("kohonav launch-file");
    assert!(st.success());
    let out = run_ok(
        t,
        Some(ws),
        215,
        &format!(
            "timeout -s INT 300 ros2 launch '{}' domain:=215 run_dir:='{}' seed:=2 wait_for_subscribers:=2",
            file.display(),
            dir.display()
        ),
    );
    for node in [
        "kohonav_recorder-1",
        "kohonav_controller-2",
        "kohonav_controller-3",
        "kohonav_controller-4",
        "kohonav_simulator-5",
    ] {
        assert!(
            out.contains(&format!("[INFO] [{node}]: process has finished cleanly")),
            "{node} exited 0:\n{out}"
        );
    }
    let s = json(&dir.join("simulator.json"));
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(s["steps"], want.world_steps, "{s}");
    assert_eq!(numbers(&s["fleet_steps_per_target"]), want.fleet);
    let info = kohonav::bag::info(&dir.join("bag"), None)
        .unwrap_or_else(|e| panic!("the fleet's bag: {e:#}"));
    assert_eq!(
        info.steps_per_target, want.fleet,
        "the fleet's, from the bag"
    );
    for (k, (steps, _)) in want.robots.iter().enumerate() {
        let name = format!("r{}", k + 1);
        assert_eq!(
            numbers(&s["per_robot"][k]["steps_per_target"]),
            *steps,
            "{name}: ros2 launch vs kohonav run --robots 3"
        );
        let c = json(&dir.join(format!("{name}.controller.json")));
        assert_eq!(c["stop_reason"], "mission_complete", "{name}: {c}");
        assert_eq!(c["acts"], want.world_steps, "{name}");
        // Every step's move recorded (a move sent again for a re-sent step counts once).
        let r = &info.robots[k];
        assert_eq!(r.robot, format!("/{name}"));
        assert_eq!(
            r.steps as u64, want.world_steps,
            "{name}: every move recorded"
        );
    }
}

#[test]
fn ros2_run_starts_each_node_under_its_name_and_the_ros2_cli_sees_it_right() {
    let Some(t) = tools() else { return };
    require_loopback_only();
    let ws = workspace(t);
    let d = 213;
    let dir = scratch_dir("ros2_run");
    let sample = repo_root().join("bags/samples/kohonen-seed1-targets10/bag");
    let start = |name: &str, script: String| {
        let mut c = sh(t, Some(ws), &format!("exec {script}"));
        c.env("ROS_DOMAIN_ID", d.to_string())
            .stdout(std::fs::File::create(dir.join(format!("{name}.out"))).unwrap())
            .stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap());
        // Its own process group: ros2 run leaves SIGINT to the terminal's group, as here.
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        Proc::spawn(name, &mut c)
    };
    let mut recorder = start(
        "recorder",
        format!(
            "ros2 run kohonav_recorder kohonav_recorder --ros-args -r __ns:=/r2 -p out:='{}'",
            dir.join("bag").display()
        ),
    );
    let mut controller = start(
        "controller",
        "ros2 run kohonav_controller kohonav_controller --ros-args -r __ns:=/r2 -p seed:=3".into(),
    );
    // At 5 steps a second: running for minutes, until the halt below.
    let mut simulator = start(
        "simulator",
        format!(
            "ros2 run kohonav_simulator kohonav_simulator --ros-args -r __ns:=/r2 -p seed:=3 -p rate:=5 -p summary:='{}'",
            dir.join("simulator.json").display()
        ),
    );
    let mut replay = start(
        "replay",
        format!(
            "ros2 run kohonav_replay kohonav_replay '{}' --loop --ros-args -r __ns:=/r3",
            sample.display()
        ),
    );
    let logs = || {
        ["recorder", "controller", "simulator", "replay"]
            .map(|n| {
                format!(
                    "--- {n}\n{}",
                    std::fs::read_to_string(dir.join(format!("{n}.log"))).unwrap_or_default()
                )
            })
            .join("\n")
    };

    poll_until(
        t,
        ws,
        d,
        "ros2 node list --no-daemon",
        &[
            "/r2/simulator\n",
            "/r2/controller\n",
            "/r2/recorder\n",
            "/r3/replay\n",
        ],
    );
    let info = poll_until(
        t,
        ws,
        d,
        "ros2 node info /r2/simulator --no-daemon",
        &[
            "/r2/robot/cmd_move: kohonav_msgs/msg/Move",
            "/r2/robot/sensors/ahead: kohonav_msgs/msg/SensorReading",
            "/r2/simulator/describe_parameters: rcl_interfaces/srv/DescribeParameters",
            "/rosout: rcl_interfaces/msg/Log",
        ],
    );
    let subscribers = &info[info.find("Subscribers:").unwrap()..info.find("Publishers:").unwrap()];
    assert!(subscribers.contains("/r2/robot/cmd_move"), "{info}");
    let topic = poll_until(
        t,
        ws,
        d,
        "ros2 topic info -v /r2/robot/cmd_move --no-daemon",
        &[
            "Publisher count: 1",
            "Subscription count: 2",
            "Node name: controller",
            "Node name: simulator",
            "Node name: recorder",
        ],
    );
    assert!(topic.contains("Node namespace: /r2"), "{topic}");
    assert!(
        topic.contains("Topic type: kohonav_msgs/msg/Move"),
        "{topic}"
    );
    assert!(topic.contains("Topic type hash: RIHS01_"), "{topic}");
    assert!(!topic.contains("_NODE_NAME_UNKNOWN_"), "{topic}");

    let describe = run_ok(
        t,
        Some(ws),
        d,
        "ros2 param describe /r2/simulator rate --no-daemon",
    );
    for want in [
        "Parameter name: rate",
        "Type: double",
        "Read only: true",
        "Max value: 100000.0",
    ] {
        assert!(describe.contains(want), "no {want:?} in\n{describe}");
    }
    let get = run_ok(
        t,
        Some(ws),
        d,
        "ros2 param get /r2/simulator seed --no-daemon",
    );
    assert_eq!(
        get.trim(),
        "Integer value is: 3",
        "the -p seed:=3 of ros2 run"
    );
    let set = run_ok(
        t,
        Some(ws),
        d,
        "ros2 param set /r2/simulator seed 4 --no-daemon",
    );
    assert!(
        set.contains("Setting parameter failed: seed is fixed for the run"),
        "{set}"
    );
    // /rosout is transient local: an echo started now still gets the nodes' start-up lines.
    let rosout = run_ok(
        t,
        Some(ws),
        d,
        "timeout -s INT 8 ros2 topic echo /rosout --no-daemon || true",
    );
    assert!(
        rosout.contains("name: r2.simulator"),
        "ros2 topic echo /rosout:\n{rosout}"
    );

    // The operator's halt. -w 3: publish once all three stack nodes' (volatile) beacon readers
    // match, not after the first (ros2 topic pub --once's default), so none misses it.
    // --keep-alive 5: -w counts the readers the publisher has matched, and a node that has not
    // yet matched the publisher drops its DATA; the sample is repaired when the node matches
    // it, at the publisher's next HEARTBEAT (Fast DDS: every 3 s), so the publisher must stay
    // that long, not the default 0.1 s (a CI run lost the halt so).
    run_ok(
        t,
        Some(ws),
        d,
        "ros2 topic pub --once -w 3 --keep-alive 5 /r2/robot/beacon kohonav_msgs/msg/Beacon '{reason: 3}'",
    );
    for (name, p) in [
        ("simulator", &mut simulator),
        ("controller", &mut controller),
        ("recorder", &mut recorder),
    ] {
        let status = p.wait_timeout(Duration::from_secs(20));
        assert!(
            status.is_some_and(|s| s.success()),
            "{name} after the OPERATOR_HALT: {status:?}\n{}",
            logs()
        );
    }
    let s = json(&dir.join("simulator.json"));
    assert_eq!(s["stop_reason"], "operator_halt", "{s}");
    // The replay (not a beacon listener) stops on Ctrl-C, to its process group.
    let kill = Command::new("kill")
        .args(["-s", "INT", "--", &format!("-{}", replay.pid())])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = replay.wait_timeout(Duration::from_secs(20));
    assert!(
        status.is_some_and(|s| s.success()),
        "replay after SIGINT: {status:?}\n{}",
        logs()
    );
}

/// The run the user watches: a `ros2 topic echo` in the caller's namespace, started first;
/// then `train.sh --here` on the same domain, which it joins with a notice.
#[test]
fn a_ros2_topic_echo_started_first_receives_the_moves_of_train_sh_here() {
    let Some(t) = tools() else { return };
    require_loopback_only();
    let d: u16 = 214;
    let dir = scratch_dir("ros2_echo_train_here");
    let mut c = sh(
        t,
        None,
        "exec ros2 topic echo /robot/cmd_move kohonav_msgs/msg/Move --no-daemon",
    );
    c.env("ROS_DOMAIN_ID", d.to_string())
        .stdout(std::fs::File::create(dir.join("echo.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("echo.log")).unwrap());
    let mut echo = Proc::spawn("echo", &mut c);
    // The echo's participant is up once its discovery port is bound (the check train.sh makes).
    let port = format!(":{:04X}", 7400 + 250 * u32::from(d));
    let end = Instant::now() + Duration::from_secs(30);
    while !["/proc/net/udp", "/proc/net/udp6"].iter().any(|f| {
        std::fs::read_to_string(f)
            .unwrap_or_default()
            .lines()
            .any(|l| {
                l.split_whitespace()
                    .nth(1)
                    .is_some_and(|a| a.ends_with(&port))
            })
    }) {
        assert!(
            Instant::now() < end,
            "ros2 topic echo did not join domain {d}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = Command::new(repo_root().join("launch_scripts/train.sh"))
        .args([
            "--here",
            "--no-build",
            "--domain",
            &d.to_string(),
            "--rate",
            "20",
            "--max-steps",
            "100",
        ])
        .arg("--bag-dir")
        .arg(&dir)
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::null())
        .output()
        .expect("running train.sh");
    let report = text(&out);
    assert!(
        out.status.success(),
        "train.sh --here: {}\n{report}",
        out.status
    );
    assert!(
        report.contains(&format!(
            "notice: ROS domain {d} is already in use here; joining it"
        )),
        "{report}"
    );
    // The echo prints as it receives; give it a moment after the run, then stop it.
    std::thread::sleep(Duration::from_secs(1));
    echo.interrupt(Duration::from_secs(10));
    let echoed = std::fs::read_to_string(dir.join("echo.out")).unwrap();
    // Reliable from the moment the echo's reader matched (some time into the run, as discovery
    // goes): every move the controller published after that, in order, up to the last. At
    // --rate a move that misses its tick is never sent, so the moves are the bag's, not 0..=99.
    let steps: Vec<u64> = echoed
        .lines()
        .filter_map(|l| l.strip_prefix("step: ")?.trim().parse().ok())
        .collect();
    let run = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("train-"))
        })
        .expect("train.sh's run directory");
    let bag = kohonav_bag::Bag::open(&run.join("bag")).expect("the run's bag");
    let recorded: Vec<u64> = bag
        .on(kohonav_protocol::topics::CMD_MOVE.path)
        .map(|r| {
            kohonav_msgs::decode::<kohonav_msgs::Move>(&r.data)
                .expect("a Move")
                .step
        })
        .collect();
    let first = steps.first().copied().unwrap_or(u64::MAX);
    let tail: Vec<u64> = recorded.iter().copied().filter(|&k| k >= first).collect();
    assert!(
        steps.len() >= 20 && steps == tail,
        "ros2 topic echo got the moves of steps {steps:?}; the bag's from there: {tail:?}\n{report}"
    );
}
