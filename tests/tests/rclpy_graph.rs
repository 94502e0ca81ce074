//! rclpy sees the three Rust nodes in the ROS graph: by name, with every contract topic and its
//! type (docs/protocol.md, "Names"), per node as publisher or subscriber, and with their
//! parameter services. What `ros2 node list` / `ros2 node info` / `ros2 topic list -t` show.
//! And what `ros2 topic info -v` shows: every endpoint with the type hash rclpy gives its own
//! endpoint of that type, under its node's name, and no `/clock` reader.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::{Value, json};
use support::Stack;

const SENSOR: &str = "kohonav_msgs/msg/SensorReading";
const OUTCOME: &str = "kohonav_msgs/msg/Outcome";
const MOVE: &str = "kohonav_msgs/msg/Move";
const BEACON: &str = "kohonav_msgs/msg/Beacon";
const POSE: &str = "geometry_msgs/msg/PoseStamped";
const MAP: &str = "nav_msgs/msg/OccupancyGrid";
const TARGETS: &str = "geometry_msgs/msg/PoseArray";
const MARKERS: &str = "visualization_msgs/msg/MarkerArray";

fn sensors() -> Endpoints {
    vec![
        ("/robot/sensors/left", SENSOR),
        ("/robot/sensors/ahead", SENSOR),
        ("/robot/sensors/right", SENSOR),
    ]
}

/// Every topic of the contract with its type.
fn contract() -> Endpoints {
    let mut all = sensors();
    all.extend([
        ("/robot/outcome", OUTCOME),
        ("/robot/cmd_move", MOVE),
        ("/robot/beacon", BEACON),
        ("/robot/pose", POSE),
        ("/world/map", MAP),
        ("/world/targets", TARGETS),
        ("/robot/sensor_rays", MARKERS),
    ]);
    all
}

fn as_map(pairs: &[(&str, &str)]) -> Value {
    Value::Object(
        pairs
            .iter()
            .map(|(t, ty)| (t.to_string(), json!(ty)))
            .collect(),
    )
}

/// (node, publishes, subscribes) as the contract has it.
/// Topic and type pairs.
type Endpoints = Vec<(&'static str, &'static str)>;

fn expectations() -> Vec<(&'static str, Endpoints, Endpoints)> {
    let mut sim_pub = sensors();
    sim_pub.extend([
        ("/robot/outcome", OUTCOME),
        ("/robot/pose", POSE),
        ("/world/map", MAP),
        ("/world/targets", TARGETS),
        ("/robot/sensor_rays", MARKERS),
    ]);
    let sim_sub = vec![("/robot/cmd_move", MOVE), ("/robot/beacon", BEACON)];
    let ctl_pub = vec![("/robot/cmd_move", MOVE), ("/robot/beacon", BEACON)];
    let mut ctl_sub = sensors();
    ctl_sub.push(("/robot/outcome", OUTCOME));
    // The recorder records the whole contract.
    let rec_sub = contract();
    vec![
        ("/simulator", sim_pub, sim_sub),
        ("/controller", ctl_pub, ctl_sub),
        ("/recorder", vec![], rec_sub),
    ]
}

#[test]
fn rclpy_sees_the_three_nodes_their_topics_and_types() {
    let mut st = Stack::new("rclpy_graph", 31);
    // Real-time clock at a low rate, so the nodes stay up (and idle) while rclpy looks.
    let plan = st.plan(
        &["recorder", "controller", "simulator"],
        &[("seed", "3"), ("policy", "fixed"), ("rate", "20")],
    );
    st.launch(&plan);

    let expect: Value = Value::Object(
        expectations()
            .into_iter()
            .map(|(n, p, s)| {
                (
                    n.to_string(),
                    json!({"publishes": as_map(&p), "subscribes": as_map(&s)}),
                )
            })
            .collect(),
    );
    let (status, obs) = st.run_py(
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

    // 1. The nodes, by name (namespace "/").
    let nodes: Vec<&str> = obs["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for n in ["/simulator", "/controller", "/recorder"] {
        assert!(
            nodes.contains(&n),
            "rclpy's get_node_names_and_namespaces lacks {n}: {nodes:?}\n{}",
            st.logs()
        );
    }

    // 2. Every contract topic exists with exactly its contract type (one type per topic).
    let topics = &obs["topics"];
    for (t, ty) in contract() {
        let types = topics[t].as_array().unwrap_or_else(|| {
            panic!("topic {t} missing from get_topic_names_and_types: {topics}")
        });
        assert_eq!(types, &vec![json!(ty)], "types of {t}");
    }

    // 3. Per node: the contract's publishers and subscribers with their types.
    for (n, publishes, subscribes) in expectations() {
        let got = &obs["per_node"][n];
        assert_eq!(got["present"], json!(true), "{n}: {got}");
        for (kind, want) in [("publishes", &publishes), ("subscribes", &subscribes)] {
            for (t, ty) in want {
                let types = got[kind][*t]
                    .as_array()
                    .unwrap_or_else(|| panic!("{n} {kind} lacks {t}: {}", got[kind]));
                assert!(
                    types.contains(&json!(ty)),
                    "{n} {kind} {t} with {types:?}, want {ty}"
                );
            }
        }
        // Nothing of the contract where it does not belong: a node publishes only what the
        // table says it publishes (any node may raise a beacon, e.g. FAULT).
        for (t, _) in contract()
            .into_iter()
            .filter(|(t, _)| *t != "/robot/beacon")
        {
            let listed = got["publishes"].get(t).is_some();
            let allowed = publishes.iter().any(|(p, _)| *p == t);
            assert!(
                !listed || allowed,
                "{n} publishes {t}, which the contract does not give it"
            );
        }
        // The parameter services every node serves (kohonav_node::params).
        for svc in [
            "get_parameters",
            "get_parameter_types",
            "list_parameters",
            "set_parameters",
            "set_parameters_atomically",
            "describe_parameters",
        ] {
            let name = format!("{n}/{svc}");
            let types = got["services"][&name]
                .as_array()
                .unwrap_or_else(|| panic!("{n} lacks service {name}: {}", got["services"]));
            assert!(
                types[0]
                    .as_str()
                    .unwrap()
                    .starts_with("rcl_interfaces/srv/"),
                "{name}: {types:?}"
            );
        }
    }
    assert_eq!(obs["satisfied"], json!(true));

    check_type_hashes_and_owners(&mut st);

    // The nodes shut down cleanly on SIGINT (so they leave the graph at once).
    for n in ["controller", "simulator", "recorder"] {
        let status = st
            .interrupt(n, Duration::from_secs(5))
            .unwrap_or_else(|| panic!("{n} ignored SIGINT\n{}", st.logs()));
        assert!(
            status.success(),
            "{n} exited with {status} on SIGINT\n{}",
            st.logs()
        );
    }
}

/// `ros2 topic info -v`: rclpy's endpoint info gives every endpoint of the three nodes the
/// RIHS01 hash rclpy gives its own endpoint of the type (read from the discovery USER_DATA, as
/// rmw_fastrtps announces it), which is also the hash of kohonav's topic table (the bags'); the
/// ros2-client endpoints (/rosout, /parameter_events) carry theirs too. Every endpoint of the
/// graph belongs to a named node, and without use_sim_time nothing subscribes to /clock.
fn check_type_hashes_and_owners(st: &mut Stack) {
    let mut expected = Vec::new();
    for (node, publishes, subscribes) in expectations() {
        for (kind, endpoints) in [("publisher", publishes), ("subscription", subscribes)] {
            for (topic, ty) in endpoints {
                expected.push(json!({"topic": topic, "type": ty, "kind": kind, "node": node}));
            }
        }
    }
    let (status, obs) = st.run_py(
        "hash_probe",
        "hash_probe.py",
        &[
            "--expect",
            &Value::Array(expected).to_string(),
            "--timeout",
            "20",
        ],
        Duration::from_secs(40),
    );
    assert!(
        status.success(),
        "hash_probe failed: {status}\n{}",
        st.logs()
    );
    assert_eq!(obs["satisfied"], json!(true), "{obs}");

    let own = |ty: &str| -> String {
        let mine = &obs["own"][ty];
        let h = mine["publisher"].as_str().unwrap_or_default().to_string();
        assert!(h.starts_with("RIHS01_"), "rclpy's own {ty} hash: {mine}");
        if let Some(sub) = mine.get("subscription") {
            assert_eq!(sub.as_str(), Some(h.as_str()), "{ty}: {mine}");
        }
        h
    };
    let ours = ["/simulator", "/controller", "/recorder"];
    let endpoints_of = |topic: &str| -> Vec<Value> {
        obs["endpoints"][topic]
            .as_array()
            .cloned()
            .unwrap_or_default()
            .into_iter()
            .filter(|e| ours.contains(&e["node"].as_str().unwrap_or_default()))
            .collect()
    };

    let mut checked = 0;
    for spec in &kohonav_protocol::topics::ALL {
        let want = own(spec.type_name);
        assert_eq!(
            want, spec.type_hash,
            "rclpy and the topic table, {}",
            spec.type_name
        );
        let seen = endpoints_of(spec.path);
        assert!(
            !seen.is_empty(),
            "no kohonav endpoint on {}: {obs}",
            spec.path
        );
        for e in seen {
            assert_eq!(e["type"], json!(spec.type_name), "{}: {e}", spec.path);
            assert_eq!(e["hash"], json!(want), "type hash of {}: {e}", spec.path);
            checked += 1;
        }
    }
    // At least the contract's (satisfied above); a node may also raise a beacon.
    let wanted: usize = expectations()
        .iter()
        .map(|(_, p, s)| p.len() + s.len())
        .sum();
    assert!(
        checked >= wanted,
        "{checked} endpoints checked, want {wanted}"
    );

    // ros2-client's own topics: every node publishes /rosout and /parameter_events.
    for (topic, ty) in [
        ("/rosout", "rcl_interfaces/msg/Log"),
        ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
    ] {
        let want = own(ty);
        let publishers: Vec<Value> = endpoints_of(topic)
            .into_iter()
            .filter(|e| e["kind"] == "publisher")
            .collect();
        assert_eq!(publishers.len(), ours.len(), "{topic}: {publishers:?}");
        for e in publishers {
            assert_eq!(e["hash"], json!(want), "type hash on {topic}: {e}");
        }
    }

    // A clean graph: no nameless node, no endpoint without a node, no /clock reader.
    let nodes = obs["nodes"].as_array().unwrap();
    assert!(
        !nodes
            .iter()
            .any(|n| n.as_str().unwrap().contains("_NODE_NAME_UNKNOWN_")),
        "{nodes:?}"
    );
    for (topic, endpoints) in obs["endpoints"].as_object().unwrap() {
        for e in endpoints.as_array().unwrap() {
            let node = e["node"].as_str().unwrap();
            assert!(
                !node.contains("_NODE_NAME_UNKNOWN_"),
                "{topic}: an endpoint of no node: {e}"
            );
            assert!(
                !(topic == "/clock" || e["type"] == "builtin_interfaces/msg/Time"),
                "{topic}: {e}"
            );
        }
    }
}
