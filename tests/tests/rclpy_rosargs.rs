//! `--ros-args` as a ROS 2 user gives them (docs/protocol.md, "Node options and `--ros-args`"),
//! seen through rclpy's graph and parameter client: a controller started with
//! `-r __ns:=/r1 -r __node:=ctl -p seed:=3 --params-file F` appears as `/r1/ctl` with those
//! parameters and its topics under `/r1`; a topic remap given to it and to the simulator moves
//! their move topic, and the two still run together over it; `--log-level` sets a node's level. And the refusals: an unknown ROS
//! argument or parameter is exit status 2 with a message naming it, before any DDS traffic.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use kohonav_tests::bin;
use serde_json::{Value, json};
use support::Stack;

const SENSOR: &str = "kohonav_msgs/msg/SensorReading";
const OUTCOME: &str = "kohonav_msgs/msg/Outcome";
const MOVE: &str = "kohonav_msgs/msg/Move";
const POSE: &str = "geometry_msgs/msg/PoseStamped";

/// The remapped move topic.
const MOVES: &str = "/r1/robot/move_cmd";

#[test]
fn a_node_renamed_namespaced_and_remapped_by_ros_args_is_seen_so_by_rclpy() {
    let mut st = Stack::new("rclpy_rosargs", 120);
    // `/**` is for every node (the simulator has no sensor_timeout: a wildcard entry a node
    // does not have is skipped); `/r1/ctl` for the renamed controller only.
    let params = st.dir.join("params.yaml");
    std::fs::write(
        &params,
        "/**:\n  ros__parameters:\n    sensor_timeout: 3.5\n    use_sim_time: false\n\
         /r1/ctl:\n  ros__parameters:\n    stuck_steps: 777\n\
         /controller:\n  ros__parameters:\n    stuck_steps: 1\n",
    )
    .unwrap();
    let params = params.to_str().unwrap().to_string();
    // A slow real-time clock keeps both nodes up and nearly idle.
    let mut plan = st.plan(
        &["controller", "simulator"],
        &[("rate", "4"), ("max_steps", "100000")],
    );
    let remap = "robot/cmd_move:=robot/move_cmd";
    plan.node_mut("controller")
        .unwrap()
        .remove_param("seed")
        .args(&[
            "--ros-args",
            "-r",
            "__ns:=/r1",
            "-r",
            "__node:=ctl",
            "-p",
            "seed:=3",
            "--params-file",
            &params,
            "-r",
            remap,
            "--",
        ]);
    plan.node_mut("simulator").unwrap().args(&[
        "--ros-args",
        "-r",
        "__ns:=/r1",
        "--params-file",
        &params,
        "-r",
        remap,
        "--log-level",
        "WARN",
    ]);
    st.launch(&plan);

    let expect = json!({
        "/r1/ctl": {
            "publishes": {MOVES: MOVE},
            "subscribes": {
                "/r1/robot/sensors/left": SENSOR,
                "/r1/robot/sensors/ahead": SENSOR,
                "/r1/robot/sensors/right": SENSOR,
                "/r1/robot/outcome": OUTCOME,
            },
        },
        "/r1/simulator": {
            "publishes": {"/r1/robot/pose": POSE, "/r1/robot/outcome": OUTCOME},
            "subscribes": {MOVES: MOVE},
        },
    });
    let (status, graph) = st.run_py(
        "graph_probe",
        "graph_probe.py",
        &["--expect", &expect.to_string(), "--timeout", "20"],
        Duration::from_secs(40),
    );
    assert!(
        status.success(),
        "graph_probe failed: {status}\n{}",
        st.logs()
    );
    let nodes: Vec<&str> = graph["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(nodes.contains(&"/r1/ctl"), "{nodes:?}\n{}", st.logs());
    assert!(nodes.contains(&"/r1/simulator"), "{nodes:?}");
    assert!(
        !nodes.contains(&"/controller") && !nodes.contains(&"/r1/controller"),
        "{nodes:?}"
    );
    for (fq, want) in expect.as_object().unwrap() {
        let got = &graph["per_node"][fq];
        for kind in ["publishes", "subscribes"] {
            for (topic, ty) in want[kind].as_object().unwrap() {
                assert!(
                    got[kind][topic].as_array().is_some_and(|t| t.contains(ty)),
                    "{fq} {kind} {topic} {ty}: {}",
                    got[kind]
                );
            }
        }
    }
    // Every kohonav topic is under /r1, and the remapped name replaced /r1/robot/cmd_move.
    let topics: BTreeMap<String, Value> = serde_json::from_value(graph["topics"].clone()).unwrap();
    let ours: Vec<&String> = topics
        .keys()
        .filter(|t| t.contains("/robot/") || t.contains("/world/"))
        .collect();
    assert!(!ours.is_empty());
    for t in &ours {
        assert!(t.starts_with("/r1/"), "{t} is not under /r1: {ours:?}");
    }
    assert!(topics.contains_key(MOVES), "{ours:?}");
    assert!(!topics.contains_key("/r1/robot/cmd_move"), "{ours:?}");

    // The parameters: seed from -p, sensor_timeout from `/**`, stuck_steps from `/r1/ctl`
    // (the `/controller` entry names the node before __node, so it does not apply).
    let (status, r) = st.run_py(
        "param_probe",
        "param_probe.py",
        &["--node", "/r1/ctl", "--timeout", "20"],
        Duration::from_secs(40),
    );
    assert!(
        status.success(),
        "param_probe failed: {status}\n{}",
        st.logs()
    );
    let ctl = &r["/r1/ctl"];
    assert!(ctl["error"].is_null(), "{}\n{}", ctl["error"], st.logs());
    assert_eq!(ctl["values"]["seed"], json!(3), "{}", ctl["values"]);
    assert_eq!(
        ctl["values"]["sensor_timeout"],
        json!(3.5),
        "{}",
        ctl["values"]
    );
    assert_eq!(
        ctl["values"]["stuck_steps"],
        json!(777),
        "{}",
        ctl["values"]
    );
    assert_eq!(
        ctl["values"]["policy"],
        json!("kohonen"),
        "the launch file's -p"
    );

    // The two nodes ran together over the remapped topic: the controller acted, and the
    // simulator executed moves (a step without one is a stand-still).
    let sim_exit = st.interrupt("simulator", Duration::from_secs(15));
    let ctl_exit = st.interrupt("controller", Duration::from_secs(15));
    assert!(
        sim_exit.is_some_and(|s| s.success()) && ctl_exit.is_some_and(|s| s.success()),
        "{sim_exit:?} {ctl_exit:?}\n{}",
        st.logs()
    );
    let summary = |name: &str| -> Value {
        let text = std::fs::read_to_string(st.dir.join(name)).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let (sim, ctl) = (summary("simulator.json"), summary("controller.json"));
    assert_eq!(ctl["seed"], json!(3));
    assert!(ctl["acts"].as_u64().unwrap() > 0, "{ctl}");
    let steps = sim["steps"].as_u64().unwrap();
    let stand_stills = sim["stand_stills"].as_u64().unwrap();
    assert!(steps > 2 && stand_stills < steps, "{sim}");

    // --log-level WARN silenced the simulator's info lines; the controller kept its own.
    let log = |name: &str| std::fs::read_to_string(st.dir.join(format!("{name}.err"))).unwrap();
    let (sim_log, ctl_log) = (log("simulator"), log("controller"));
    assert!(ctl_log.contains(" info: "), "{ctl_log}");
    assert!(!sim_log.contains(" info: "), "{sim_log}");
}

/// Runs `binary args`, which must be refused before any DDS traffic with status 2.
fn refused(binary: &str, args: &[&str]) -> String {
    let out = Command::new(bin(binary))
        .args(args)
        .env("ROS_DOMAIN_ID", "121")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{binary} {args:?}: {stderr}");
    assert!(
        out.stdout.is_empty(),
        "{binary}: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    stderr
}

#[test]
fn unknown_ros_arguments_and_parameters_are_usage_errors() {
    kohonav_tests::require_loopback_only();
    for binary in [
        "kohonav_simulator",
        "kohonav_controller",
        "kohonav_recorder",
        "kohonav_replay",
    ] {
        let e = refused(binary, &["--ros-args", "--no-such-flag"]);
        assert!(
            e.contains("unknown ROS argument '--no-such-flag'"),
            "{binary}: {e}"
        );
        assert!(
            e.starts_with("error: ") && e.lines().count() == 1,
            "{binary}: {e}"
        );
        let e = refused(binary, &["--ros-args", "-p", "no_such_param:=1"]);
        assert!(
            e.contains("'no_such_param' is not a parameter of /"),
            "{binary}: {e}"
        );
        assert!(
            e.contains("its parameters: ") && e.contains("use_sim_time"),
            "{binary}: {e}"
        );
        let e = refused(binary, &["--ros-args", "-r", "__ns:=relative"]);
        assert!(e.contains("must be absolute"), "{binary}: {e}");
        let e = refused(binary, &["--ros-args", "-p", "use_sim_time:=true"]);
        assert!(
            e.contains("use_sim_time:=true is not supported"),
            "{binary}: {e}"
        );
        let help = Command::new(bin(binary)).arg("--help").output().unwrap();
        assert!(help.status.success());
        assert!(
            String::from_utf8_lossy(&help.stdout).contains("--ros-args"),
            "{binary}"
        );
    }
    // A parameter file entry for this node with a parameter it lacks is refused too.
    let dir = kohonav_tests::scratch_dir("rosargs_refusals");
    let f = dir.join("p.yaml");
    std::fs::write(&f, "/controller:\n  ros__parameters:\n    sede: 3\n").unwrap();
    let e = refused(
        "kohonav_controller",
        &["--ros-args", "--params-file", f.to_str().unwrap()],
    );
    assert!(
        e.contains("'sede' is not a parameter of /controller"),
        "{e}"
    );
    assert!(e.contains("seed"), "{e}");
}
