//! rclpy's parameter client reads the Rust nodes' declared parameters, and their values are the
//! flags the nodes were started with (`ros2 param dump /simulator` would show the same).
//! `describe_parameters` describes every one (the option's help text, its type, read-only, the
//! option's range). The parameters are read-only: rclpy's `set_parameters` and
//! `set_parameters_atomically` with another value are refused with the reason, and the value
//! stays.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::process::Command;
use std::time::Duration;

use serde_json::{Value, json};
use support::Stack;

/// rcl_interfaces/msg/ParameterType codes.
const NOT_SET: u64 = 0;
const BOOL: u64 = 1;
const INTEGER: u64 = 2;
const DOUBLE: u64 = 3;
const STRING: u64 = 4;
const STRING_ARRAY: u64 = 9;

fn param<'a>(node: &'a Value, name: &str) -> &'a Value {
    let v = &node["values"][name];
    assert!(
        !v.is_null(),
        "parameter {name} not declared or not set; the node lists {}",
        node["names"]
    );
    v
}

/// The sets every probe asks for: another value, a name that is no parameter, `use_sim_time`
/// on, and the value a parameter has (accepted).
const SETS: [&str; 8] = [
    "--set",
    "seed=99",
    "--set",
    "no_such_parameter=1",
    "--set",
    "use_sim_time=true",
    "--set",
    "network=false",
];

fn probe(st: &mut Stack, nodes: &[&str]) -> Value {
    let mut args: Vec<&str> = Vec::new();
    for n in nodes {
        args.extend(["--node", n]);
    }
    args.extend(["--raw-get", "seed", "--timeout", "20"]);
    args.extend(SETS);
    let (status, r) = st.run_py(
        "param_probe",
        "param_probe.py",
        &args,
        Duration::from_secs(40),
    );
    assert!(
        status.success(),
        "param_probe failed: {status}\n{}",
        st.logs()
    );
    for n in nodes {
        assert!(
            r[n]["error"].is_null(),
            "{n}: {}\n{}",
            r[n]["error"],
            st.logs()
        );
    }
    r
}

/// Every listed parameter is described: a description, its type (the value's, when it has
/// one), read-only; `use_sim_time` is there and false.
fn assert_described(n: &str, v: &Value) {
    let names = v["names"].as_array().unwrap();
    assert!(names.contains(&json!("use_sim_time")), "{n}: {names:?}");
    assert_eq!(v["values"]["use_sim_time"], json!(false), "{n}");
    for name in names {
        let name = name.as_str().unwrap();
        let d = &v["descriptors"][name];
        assert!(
            d["description"]
                .as_str()
                .is_some_and(|s| !s.trim().is_empty()),
            "{n} {name}: no description: {d}"
        );
        assert_eq!(d["read_only"], json!(true), "{n} {name}: {d}");
        assert_ne!(d["type"], json!(NOT_SET), "{n} {name}: {d}");
        let value_type = &v["value_types"][name];
        assert!(
            *value_type == d["type"] || *value_type == json!(NOT_SET),
            "{n} {name}: value type {value_type}, declared {}",
            d["type"]
        );
    }
}

fn declared_type(v: &Value, name: &str) -> u64 {
    v["descriptors"][name]["type"]
        .as_u64()
        .unwrap_or_else(|| panic!("{name} not described: {}", v["descriptors"]))
}

/// The one integer range of `name`: (from, to).
fn int_range(v: &Value, name: &str) -> (i64, i64) {
    let r = &v["descriptors"][name]["integer_range"];
    assert_eq!(r.as_array().map(Vec::len), Some(1), "{name}: {r}");
    (r[0][0].as_i64().unwrap(), r[0][1].as_i64().unwrap())
}

/// The one floating-point range of `name`: (from, to).
fn float_range(v: &Value, name: &str) -> (f64, f64) {
    let r = &v["descriptors"][name]["floating_point_range"];
    assert_eq!(r.as_array().map(Vec::len), Some(1), "{name}: {r}");
    (r[0][0].as_f64().unwrap(), r[0][1].as_f64().unwrap())
}

/// `(0, to]`: ROS states the open bound as the next double above 0.
fn assert_above_zero(v: &Value, name: &str, to: f64) {
    let (from, upper) = float_range(v, name);
    assert!(from > 0.0 && from < 1e-300, "{name}: from {from}");
    assert_eq!(upper, to, "{name}");
    assert!(
        v["descriptors"][name]["additional_constraints"]
            .as_str()
            .is_some_and(|c| c.contains("more than 0")),
        "{name}: {}",
        v["descriptors"][name]
    );
}

/// The set requests of [`SETS`] and their reasons; `seed` is the node's seed, if it has one
/// (it keeps it).
fn assert_sets_refused(n: &str, v: &Value, node: &str, seed: Option<u64>) {
    let fixed = |p: &str| format!("{p} is fixed for the run; restart the {node} to change it");
    let not_one = |p: &str| format!("{p} is not a parameter of the {node}");
    let refused = |reason: String| json!({"successful": false, "reason": reason});
    let seed_reason = match seed {
        Some(_) => fixed("seed"),
        None => not_one("seed"),
    };
    assert_eq!(
        v["set"]["seed"],
        refused(seed_reason.clone()),
        "{n}: {}",
        v["set"]
    );
    assert_eq!(
        v["set"]["no_such_parameter"],
        refused(not_one("no_such_parameter")),
        "{n}"
    );
    assert_eq!(
        v["set"]["use_sim_time"],
        refused(fixed("use_sim_time")),
        "{n}"
    );
    assert_eq!(
        v["set"]["network"],
        json!({"successful": true, "reason": ""}),
        "{n}: the value it has is accepted"
    );
    // All at once: the first refusal, nothing set.
    assert_eq!(v["set_atomically"], refused(seed_reason), "{n}");
    assert_eq!(
        v["after_set"]["seed"],
        seed.map_or(Value::Null, |s| json!(s)),
        "{n}"
    );
    assert_eq!(v["after_set"]["use_sim_time"], json!(false), "{n}");
    assert_eq!(v["after_set"]["no_such_parameter"], Value::Null, "{n}");
}

#[test]
fn rclpy_parameter_client_reads_and_describes_the_flags_the_nodes_were_started_with() {
    let mut st = Stack::new("rclpy_params", 34);
    // A slow real-time clock keeps the nodes up and nearly idle. Each node gets its own seed,
    // so that a value read back can only be that node's.
    let mut plan = st.plan(
        &["recorder", "controller", "simulator"],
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
        .set_param("walls", "5")
        .set_param("resend_after", "0.3");
    plan.node_mut("controller")
        .unwrap()
        .set_param("seed", "23")
        .set_param("sensor_timeout", "3.5")
        .set_param("linger", "0.5");
    plan.node_mut("recorder")
        .unwrap()
        .set_param("queue_mib", "64")
        .set_param("zstd_level", "3");
    st.launch(&plan);
    let r = probe(&mut st, &["/simulator", "/controller", "/recorder"]);
    let sim = &r["/simulator"];
    let ctl = &r["/controller"];
    let rec = &r["/recorder"];
    for (n, v) in [
        ("/simulator", sim),
        ("/controller", ctl),
        ("/recorder", rec),
    ] {
        assert_described(n, v);
    }

    // The simulator: --seed 17 --rate 4 --max-steps 100000 --size 30 --targets 12 --walls 5
    // --sensor-noise miss=0.1,sigma=1.5 --resend-after 0.3.
    assert_eq!(param(sim, "seed"), &json!(17));
    assert_eq!(sim["types"]["seed"], json!(INTEGER));
    assert_eq!(int_range(sim, "seed"), (0, i64::MAX));
    assert_eq!(param(sim, "max_steps"), &json!(100000));
    assert_eq!(int_range(sim, "max_steps"), (1, i64::MAX));
    assert_eq!(param(sim, "rate").as_f64(), Some(4.0), "{}", sim["values"]);
    assert_eq!(sim["types"]["rate"], json!(DOUBLE));
    assert_above_zero(sim, "rate", 100_000.0);
    assert_eq!(
        param(sim, "lockstep"),
        &json!(false),
        "--rate is the real-time clock"
    );
    assert_eq!(sim["types"]["lockstep"], json!(BOOL));
    assert_eq!(param(sim, "size"), &json!(30));
    assert_eq!(int_range(sim, "size"), (3, 4096));
    assert_eq!(param(sim, "targets"), &json!(12));
    assert_eq!(param(sim, "walls"), &json!(5));
    assert_eq!(param(sim, "resend_after").as_f64(), Some(0.3));
    assert_eq!(float_range(sim, "resend_after"), (0.0, 1e6));
    for name in ["finish_timeout", "progress_every", "progress_interval"] {
        assert!(!param(sim, name).is_null(), "{name}");
    }
    // The noise in its written form, every key, as the summary JSON has it.
    assert_eq!(
        param(sim, "sensor_noise"),
        &json!("sigma=1.5,miss=0.1,swap=0")
    );
    assert_eq!(sim["types"]["sensor_noise"], json!(STRING));
    assert!(
        param(sim, "summary")
            .as_str()
            .is_some_and(|p| p.ends_with("simulator.json")),
        "{}",
        sim["values"]
    );
    assert_eq!(declared_type(sim, "summary"), STRING);
    assert!(
        sim["descriptors"]["seed"]["description"]
            .as_str()
            .unwrap()
            .contains("Seed of the run"),
        "{}",
        sim["descriptors"]["seed"]
    );
    // The same through a plain rcl_interfaces/srv/GetParameters call.
    assert_eq!(sim["raw"]["seed"], json!(17));

    // The controller: --seed 23 --policy lion --sensor-timeout 3.5 --stuck-steps 777
    // --linger 0.5.
    assert_eq!(param(ctl, "seed"), &json!(23));
    assert_eq!(param(ctl, "policy"), &json!("lion"));
    assert_eq!(ctl["types"]["policy"], json!(STRING));
    assert_eq!(param(ctl, "sensor_timeout").as_f64(), Some(3.5));
    assert_eq!(ctl["types"]["sensor_timeout"], json!(DOUBLE));
    assert_above_zero(ctl, "sensor_timeout", 1e6);
    assert_eq!(param(ctl, "stuck_steps"), &json!(777));
    assert_eq!(param(ctl, "linger").as_f64(), Some(0.5));
    assert_eq!(float_range(ctl, "linger"), (0.0, 1e6));
    assert_eq!(ctl["raw"]["seed"], json!(23));
    assert!(
        !ctl["names"]
            .as_array()
            .unwrap()
            .contains(&json!("test_pause_before_rename")),
        "test-only options are not parameters"
    );

    // The recorder: every tunable, --queue-mib 64 --zstd-level 3.
    assert_eq!(param(rec, "queue_mib"), &json!(64));
    assert_eq!(param(rec, "zstd_level"), &json!(3));
    assert_eq!(int_range(rec, "zstd_level"), (0, i64::from(u32::MAX)));
    assert_eq!(param(rec, "stop_on_halt"), &json!(true));
    assert_eq!(param(rec, "halt_drain").as_f64(), Some(0.5));
    assert_eq!(rec["types"]["halt_drain"], json!(DOUBLE));
    assert_eq!(param(rec, "chunk_size"), &json!(1 << 20));
    assert_eq!(param(rec, "flush_interval").as_f64(), Some(1.0));
    assert_eq!(param(rec, "queue_messages"), &json!(100_000));
    assert!(
        param(rec, "out")
            .as_str()
            .is_some_and(|o| o.ends_with("bag")),
        "{}",
        rec["values"]
    );
    assert_eq!(rec["types"]["out"], json!(STRING));
    // Every topic: --topics not given.
    assert_eq!(declared_type(rec, "topics"), STRING_ARRAY);
    assert_eq!(rec["value_types"]["topics"], json!(NOT_SET));
    assert_eq!(rec["raw"]["seed"], Value::Null, "the recorder has no seed");

    // Set requests are refused with their reasons, and the values stay.
    assert_sets_refused("/simulator", sim, "simulator", Some(17));
    assert_sets_refused("/controller", ctl, "controller", Some(23));
    assert_sets_refused("/recorder", rec, "recorder", None);
}

#[test]
fn rclpy_describes_the_replays_parameters() {
    let mut st = Stack::new("rclpy_params_replay", 130);
    // A slow, looping replay of one topic stays up for the probe.
    let bag = kohonav_tests::repo_root().join("bags/samples/fixed-seed1-rate100/bag");
    let mut cmd = Command::new(kohonav_tests::bin("kohonav_replay"));
    cmd.arg(&bag).args([
        "--domain",
        "130",
        "--loop",
        "--rate",
        "0.05",
        "--topics",
        "/robot/pose",
        "--start-offset",
        "0.25",
    ]);
    st.spawn("replay", cmd);
    let r = probe(&mut st, &["/replay"]);
    let rp = &r["/replay"];
    assert_described("/replay", rp);
    assert_eq!(param(rp, "bag"), &json!(bag.display().to_string()));
    assert_eq!(param(rp, "rate").as_f64(), Some(0.05));
    assert_above_zero(rp, "rate", f64::MAX);
    assert_eq!(param(rp, "fast"), &json!(false));
    assert_eq!(param(rp, "loop"), &json!(true));
    assert_eq!(param(rp, "topics"), &json!(["/robot/pose"]));
    assert_eq!(rp["types"]["topics"], json!(STRING_ARRAY));
    assert_eq!(param(rp, "start_offset").as_f64(), Some(0.25));
    assert_eq!(float_range(rp, "start_offset"), (0.0, 1e6));
    assert_above_zero(rp, "move_timeout", 1e6);
    assert_eq!(param(rp, "compare"), &json!(false));
    assert_eq!(param(rp, "domain"), &json!(130));
    assert_eq!(int_range(rp, "domain"), (0, 232));
    assert_sets_refused("/replay", rp, "replay", None);
}
