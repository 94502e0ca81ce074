//! rclpy's parameter client reads the Rust nodes' declared parameters, and their values are the
//! flags the nodes were started with (`ros2 param dump /simulator` would show the same). The
//! parameters are read-only: rclpy's `set_parameters` is refused with the reason, and the value
//! stays.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::time::Duration;

use serde_json::{Value, json};
use support::Stack;

/// rcl_interfaces/msg/ParameterType codes.
const BOOL: u64 = 1;
const INTEGER: u64 = 2;
const DOUBLE: u64 = 3;
const STRING: u64 = 4;

fn param<'a>(node: &'a Value, name: &str) -> &'a Value {
    let v = &node["values"][name];
    assert!(
        !v.is_null(),
        "parameter {name} not declared; the node lists {}",
        node["names"]
    );
    v
}

#[test]
fn rclpy_parameter_client_reads_the_flags_the_nodes_were_started_with() {
    let mut st = Stack::new("rclpy_params", 34);
    // A slow real-time clock keeps both nodes up and nearly idle. Each node gets its own seed,
    // so that a value read back can only be that node's.
    let mut plan = st.plan(
        &["controller", "simulator"],
        &[
            ("rate", "4"),
            ("max_steps", "100000"),
            ("size", "30"),
            ("targets", "12"),
            ("sensor_noise", "miss=0.1,sigma=1.5"),
            ("policy", "lion"),
            ("stuck_steps", "777"),
        ],
    );
    plan.node_mut("simulator")
        .unwrap()
        .set_param("seed", "17")
        .set_param("walls", "5");
    plan.node_mut("controller")
        .unwrap()
        .set_param("seed", "23")
        .set_param("sensor_timeout", "3.5");
    st.launch(&plan);
    let (status, r) = st.run_py(
        "param_probe",
        "param_probe.py",
        &[
            "--node",
            "/simulator",
            "--node",
            "/controller",
            "--raw-get",
            "seed",
            "--set",
            "seed=99",
            "--set",
            "no_such_parameter=1",
            "--timeout",
            "20",
        ],
        Duration::from_secs(40),
    );
    assert!(
        status.success(),
        "param_probe failed: {status}\n{}",
        st.logs()
    );

    let sim = &r["/simulator"];
    let ctl = &r["/controller"];
    for (n, v) in [("/simulator", sim), ("/controller", ctl)] {
        assert!(v["error"].is_null(), "{n}: {}\n{}", v["error"], st.logs());
        assert!(
            v["names"]
                .as_array()
                .unwrap()
                .contains(&json!("use_sim_time")),
            "{n}: {}",
            v["names"]
        );
    }

    // The simulator: --seed 17 --rate 4 --max-steps 100000 --size 30 --targets 12 --walls 5
    // --sensor-noise miss=0.1,sigma=1.5.
    assert_eq!(param(sim, "seed"), &json!(17));
    assert_eq!(sim["types"]["seed"], json!(INTEGER));
    assert_eq!(param(sim, "max_steps"), &json!(100000));
    assert_eq!(
        param(sim, "rate_hz").as_f64(),
        Some(4.0),
        "{}",
        sim["values"]
    );
    assert_eq!(sim["types"]["rate_hz"], json!(DOUBLE));
    assert_eq!(
        param(sim, "lockstep"),
        &json!(false),
        "--rate is the real-time clock"
    );
    assert_eq!(sim["types"]["lockstep"], json!(BOOL));
    assert_eq!(param(sim, "width"), &json!(30));
    assert_eq!(param(sim, "height"), &json!(30));
    assert_eq!(param(sim, "targets"), &json!(12));
    assert_eq!(param(sim, "walls"), &json!(5));
    // The noise in its written form, every key, as the summary JSON has it.
    assert_eq!(
        param(sim, "sensor_noise"),
        &json!("sigma=1.5,miss=0.1,swap=0")
    );
    assert_eq!(sim["types"]["sensor_noise"], json!(STRING));
    // The same through a plain rcl_interfaces/srv/GetParameters call.
    assert_eq!(sim["raw"]["seed"], json!(17));

    // The controller: --seed 23 --policy lion --sensor-timeout 3.5 --stuck-steps 777.
    assert_eq!(param(ctl, "seed"), &json!(23));
    assert_eq!(param(ctl, "policy"), &json!("lion"));
    assert_eq!(ctl["types"]["policy"], json!(STRING));
    assert_eq!(param(ctl, "sensor_timeout").as_f64(), Some(3.5));
    assert_eq!(ctl["types"]["sensor_timeout"], json!(DOUBLE));
    assert_eq!(param(ctl, "stuck_steps"), &json!(777));
    assert_eq!(ctl["raw"]["seed"], json!(23));

    // A set request is refused with its reason, and the value stays.
    for (n, v, node, seed) in [
        ("/simulator", sim, "simulator", 17),
        ("/controller", ctl, "controller", 23),
    ] {
        assert_eq!(
            v["set"]["seed"],
            json!({
                "successful": false,
                "reason": format!("seed is fixed for the run; restart the {node} to change it")
            }),
            "{n}: {}",
            v["set"]
        );
        assert_eq!(
            v["after_set"]["seed"],
            json!(seed),
            "{n}: {}",
            v["after_set"]
        );
        let undeclared = &v["set"]["no_such_parameter"];
        assert_eq!(undeclared["successful"], json!(false), "{n}: {undeclared}");
        assert!(
            undeclared["reason"]
                .as_str()
                .is_some_and(|r| r.contains("no_such_parameter") && r.contains("undeclared")),
            "{n}: {undeclared}"
        );
        assert_eq!(v["after_set"]["no_such_parameter"], Value::Null, "{n}");
    }
}
