//! ROS 2's environment variables, honoured by the kohonav nodes as rcl honours them
//! (nodes/kohonav_node/src/discovery.rs): `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`,
//! `ROS_STATIC_PEERS`. Each case is a kohonav node (`kohonav_replay`, which only starts once
//! it has a subscriber, `--wait-for-subscribers 1`) and an rclpy listener started with the
//! same variables, in the loopback-only namespace; discovery worked when the replay started
//! and the listener got every pose. Domains 162..=169.

#[path = "rclpy_support/mod.rs"]
mod support;

use std::path::PathBuf;
use std::process::{Command, ExitStatus};
use std::time::Duration;

use kohonav_tests::{bin, repo_root, require_loopback_only, scratch_dir};
use serde_json::Value;
use support::Stack;

fn sample() -> PathBuf {
    repo_root().join("bags/samples/fixed-seed1-rate100/bag")
}

fn poses_in_sample() -> u64 {
    kohonav::bag::Bag::open(&sample())
        .unwrap()
        .on("/robot/pose")
        .count() as u64
}

/// Sets `env` on `cmd`; a `None` value removes the variable (the tests run under netns.sh,
/// which exports ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
fn with_env(cmd: &mut Command, env: &[(&str, Option<&str>)]) {
    cmd.env_remove("ROS_STATIC_PEERS");
    for (k, v) in env {
        match v {
            Some(v) => cmd.env(k, v),
            None => cmd.env_remove(k),
        };
    }
}

/// What one kohonav node and one rclpy listener saw of each other.
struct Pair {
    replay: ExitStatus,
    replay_err: String,
    listened: Value,
}

/// A replay of the sample's poses with the `kohonav` variables (no `--domain`: the domain is
/// `ROS_DOMAIN_ID`'s) and an rclpy listener with the `rclpy` ones.
fn pair(
    test: &str,
    kohonav: &[(&str, Option<&str>)],
    rclpy: &[(&str, Option<&str>)],
    domain_for_stack: u16,
) -> Pair {
    let mut st = Stack::new(test, domain_for_stack);
    let mut listener = st.py_cmd("replay_listen.py", &["--idle", "2", "--timeout", "8"]);
    with_env(&mut listener, rclpy);
    st.spawn("listener", listener);
    let mut replay = Command::new(bin("kohonav_replay"));
    replay.arg(sample()).args([
        "--topics",
        "/robot/pose",
        "--rate",
        "5",
        "--wait-for-subscribers",
        "1",
        "--wait-timeout",
        "4",
    ]);
    with_env(&mut replay, kohonav);
    st.spawn("replay", replay);
    let replay = st.wait("replay", Duration::from_secs(40));
    let listener = st.wait("listener", Duration::from_secs(40));
    assert!(listener.success(), "listener: {listener}\n{}", st.logs());
    Pair {
        replay,
        replay_err: std::fs::read_to_string(st.dir.join("replay.err")).unwrap_or_default(),
        listened: st.result("listener"),
    }
}

impl Pair {
    /// The replay found the listener and the listener got every pose.
    fn assert_discovered(&self, case: &str) {
        assert!(
            self.replay.success(),
            "{case}: the replay found no subscriber: {}\n{}",
            self.replay,
            self.replay_err
        );
        assert_eq!(
            self.listened["counts"]["pose"],
            poses_in_sample(),
            "{case}: {}",
            self.listened
        );
    }

    /// Neither saw the other: the replay gave up waiting, the listener got nothing.
    fn assert_apart(&self, case: &str) {
        assert_eq!(self.replay.code(), Some(1), "{case}: {}", self.replay_err);
        assert!(
            self.replay_err
                .contains("--wait-for-subscribers 1: after 4.0 s /robot/pose has 0"),
            "{case}: {}",
            self.replay_err
        );
        assert_eq!(
            self.listened["counts"],
            serde_json::json!({}),
            "{case}: {}",
            self.listened
        );
    }
}

fn id(d: u16) -> String {
    d.to_string()
}

#[test]
fn ros_domain_id_chooses_the_domain() {
    let same = pair(
        "ros_env_domain_same",
        &[("ROS_DOMAIN_ID", Some(&id(162)))],
        &[("ROS_DOMAIN_ID", Some(&id(162)))],
        162,
    );
    same.assert_discovered("both on ROS_DOMAIN_ID=162");
    assert!(
        same.replay_err.contains("domain 162"),
        "{}",
        same.replay_err
    );
    let apart = pair(
        "ros_env_domain_apart",
        &[("ROS_DOMAIN_ID", Some(&id(163)))],
        &[("ROS_DOMAIN_ID", Some(&id(164)))],
        163,
    );
    apart.assert_apart("ROS_DOMAIN_ID 163 against 164");
}

#[test]
fn localhost_and_unset_ranges_discover_on_this_host_with_static_peers_here() {
    let env = [
        ("ROS_DOMAIN_ID", Some("165")),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", Some("LOCALHOST")),
        ("ROS_STATIC_PEERS", Some("127.0.0.1;localhost")),
    ];
    pair("ros_env_localhost", &env, &env, 165).assert_discovered("LOCALHOST, static peers");
    // Unset is LOCALHOST, for rcl and for kohonav.
    let unset = [
        ("ROS_DOMAIN_ID", Some("165")),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", None),
    ];
    let p = pair("ros_env_unset", &unset, &unset, 165);
    p.assert_discovered("range unset");
    assert!(p.replay_err.contains("loopback only"), "{}", p.replay_err);
}

#[test]
fn off_discovers_nothing_and_ignores_static_peers_as_rcl_does() {
    let off = [
        ("ROS_DOMAIN_ID", Some("166")),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", Some("OFF")),
    ];
    pair("ros_env_off", &off, &off, 166).assert_apart("OFF");
    // rcl: "ROS_AUTOMATIC_DISCOVERY_RANGE is set to OFF, but found static peers in
    // ROS_STATIC_PEERS. ROS_STATIC_PEERS will be ignored."
    let off_peers = [
        ("ROS_DOMAIN_ID", Some("167")),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", Some("OFF")),
        ("ROS_STATIC_PEERS", Some("127.0.0.1")),
    ];
    let p = pair("ros_env_off_peers", &off_peers, &off_peers, 167);
    p.assert_apart("OFF with ROS_STATIC_PEERS=127.0.0.1");
    assert!(
        p.replay_err
            .contains("ROS_STATIC_PEERS is ignored with ROS_AUTOMATIC_DISCOVERY_RANGE=OFF"),
        "{}",
        p.replay_err
    );
}

#[test]
fn subnet_opens_the_network_like_the_network_flag() {
    let env = [
        ("ROS_DOMAIN_ID", Some("168")),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", Some("SUBNET")),
    ];
    let p = pair("ros_env_subnet", &env, &env, 168);
    p.assert_discovered("SUBNET");
    assert!(p.replay_err.contains("all interfaces"), "{}", p.replay_err);
}

/// Bad values stop every node before it opens DDS (the recorder before it creates its bag),
/// with a message naming the variable. (rcl warns and assumes LOCALHOST for a bad range;
/// kohonav refuses it.)
#[test]
fn invalid_values_are_refused() {
    require_loopback_only();
    let dir = scratch_dir("ros_env_invalid");
    let bag = dir.join("bag");
    for (var, value, needle) in [
        (
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            "NEARBY",
            "ROS_AUTOMATIC_DISCOVERY_RANGE=\"NEARBY\" is not a discovery range",
        ),
        (
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            "localhost",
            "use SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT",
        ),
        (
            "ROS_STATIC_PEERS",
            "::1",
            "ROS_STATIC_PEERS: \"::1\" has no IPv4 address",
        ),
        (
            "ROS_STATIC_PEERS",
            "127.0.0.1;no such host",
            "ROS_STATIC_PEERS: \"no such host\" contains white space",
        ),
        (
            "ROS_DOMAIN_ID",
            "300",
            "ROS_DOMAIN_ID=\"300\" is not a valid",
        ),
    ] {
        for (binary, args) in [
            ("kohonav_replay", vec![sample().display().to_string()]),
            ("kohonav_controller", vec![]),
            (
                "kohonav_recorder",
                vec!["--out".into(), bag.display().to_string()],
            ),
        ] {
            let out = Command::new(bin(binary))
                .args(&args)
                .env(var, value)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            // Exit status: not pinned here (the recorder's own error path still says 2).
            assert!(!out.status.success(), "{binary} {var}={value}: {err}");
            assert!(err.contains(needle), "{binary} {var}={value}: {err}");
            assert!(
                !bag.exists(),
                "the recorder created its bag before the check"
            );
        }
    }
}

/// `launch_scripts/setup_ros.sh` writes `.venv-ros/ros_env.sh`; sourced in an otherwise empty
/// environment it gives what ROS 2's tools look up: the ament index with kohonav_msgs in the
/// venv (`ros2 pkg list`, `ros2 interface show`), rclpy and the messages, the distro, the
/// RMW and the tests' Fast DDS profile. No DDS.
#[test]
fn the_env_file_gives_ros_tools_their_environment() {
    let venv = repo_root().join(".venv-ros");
    let env_file = venv.join("ros_env.sh");
    assert!(
        env_file.exists(),
        "{} missing: run launch_scripts/setup_ros.sh",
        env_file.display()
    );
    let check = r#"
import os
from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes, get_resource
import rclpy
from kohonav_msgs.msg import SensorReading
assert "kohonav_msgs" in get_packages_with_prefixes()
share = get_package_share_directory("kohonav_msgs")
text = open(os.path.join(share, "msg", "SensorReading.msg")).read()
assert "uint8 TARGET=2" in text, text
interfaces = get_resource("rosidl_interfaces", "kohonav_msgs")[0].split()
assert "msg/SensorReading.msg" in interfaces, interfaces
print(share)
print(os.environ["ROS_DISTRO"], os.environ["RMW_IMPLEMENTATION"])
print(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"])
"#;
    let out = Command::new("env")
        .args(["-i", "HOME=/tmp", "PATH=/usr/bin:/bin", "bash", "-c"])
        .arg(r#"source "$1" && cd / && python -c "$2""#)
        .arg("_")
        .arg(&env_file)
        .arg(check)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines[0],
        venv.join("share/kohonav_msgs").display().to_string()
    );
    assert_eq!(lines[1], "kilted rmw_fastrtps_cpp");
    assert_eq!(lines[2], support::fastdds_profile().display().to_string());
}
