//! Across hosts: one robot's simulator, controller and recorder each on its own "host"
//! (launch_scripts/hosts.sh: three network namespaces on a bridge, no route out of the
//! machine), once with multicast (`ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`) and twice
//! unicast-only (no multicast on the hosts' interface; each node lists the other two hosts in
//! `ROS_STATIC_PEERS`, rustdds patch 13's initial peers): with SUBNET, and with the default
//! LOCALHOST range (every interface's address announced to the peers, multicast on 127.0.0.1
//! only: patch 15, as rmw_fastrtps). Seed 1's mission completes with the headless twin's
//! steps per target, and the bag on the third host holds every move.
//!
//! And a fleet across the hosts: the fleet simulator (`--robots 3`) on the first, its three
//! controllers (`/r1/controller` .. `/r3/controller`) on the second, the fleet recorder on the
//! third, with multicast and unicast-only: every robot takes the headless fleet's steps, and
//! the bag holds every robot's moves.

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Duration;

use kohonav_tests::{Proc, Run, bin, experiment_steps, headless_fleet, repo_root};

/// Set in the re-run beside the hosts.
const INNER: &str = "KOHONAV_TEST_THREE_HOSTS";

/// The hosts' addresses (launch_scripts/hosts.sh).
const ADDR: [&str; 3] = ["10.77.0.1", "10.77.0.2", "10.77.0.3"];

/// The pid of each host (KOHONAV_HOST_PIDS) if this is the re-run; otherwise re-runs `test`
/// of this binary beside three hosts, `multicast` or not, and asserts that it passed.
fn beside_three_hosts(test: &str, multicast: bool) -> Option<Vec<String>> {
    if std::env::var_os(INNER).is_some() {
        let pids: Vec<String> = std::env::var("KOHONAV_HOST_PIDS")
            .expect("KOHONAV_HOST_PIDS from hosts.sh")
            .split_whitespace()
            .map(String::from)
            .collect();
        assert_eq!(pids.len(), 3);
        return Some(pids);
    }
    kohonav_tests::require_loopback_only();
    let exe = std::env::current_exe().expect("test binary");
    let mut cmd = Command::new(repo_root().join("launch_scripts/hosts.sh"));
    cmd.arg("3")
        .arg(exe)
        .args(["--exact", test, "--nocapture", "--test-threads", "1"])
        .env("KOHONAV_HOSTS_MULTICAST", if multicast { "1" } else { "0" })
        .env(INNER, "1");
    let mut child = Proc::spawn(test, &mut cmd);
    let status = child
        .wait_timeout(Duration::from_secs(600))
        .unwrap_or_else(|| panic!("{test}: still running after 600 s"));
    assert!(status.success(), "{test} beside three hosts: {status}");
    None
}

/// How the nodes find each other across the hosts.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Reach {
    /// SUBNET, multicast on the hosts' interface.
    Multicast,
    /// SUBNET, no multicast; the other hosts in `ROS_STATIC_PEERS`.
    StaticPeers,
    /// LOCALHOST (the range unset), no multicast; the other hosts in `ROS_STATIC_PEERS`.
    LocalhostStaticPeers,
}

/// `binary args` on host `host` (0-based), reaching the others as `reach` says.
fn on_host(pids: &[String], host: usize, reach: Reach, binary: &str, args: &[&str]) -> Command {
    let mut cmd = Command::new("nsenter");
    cmd.args(["-t", &pids[host], "-n"])
        .arg(bin(binary))
        .args(["--domain", "0"])
        .args(args)
        .env("ROS_DISTRO", "kilted")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("ROS_STATIC_PEERS");
    if reach != Reach::LocalhostStaticPeers {
        cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET");
    }
    if reach != Reach::Multicast {
        let others: Vec<&str> = (0..3).filter(|&h| h != host).map(|h| ADDR[h]).collect();
        cmd.env("ROS_STATIC_PEERS", others.join(";"));
    }
    cmd
}

fn one_robot_on_three_hosts(name: &str, reach: Reach) {
    let pids = beside_three_hosts(name, reach == Reach::Multicast);
    let Some(pids) = pids else { return };
    // Each host has its own eth0; the run's files are on the shared file system.
    let mut run = Run::new_beside_hosts(name);
    let bag = run.path("bag");
    let sim_json = run.path("sim.json");
    let wait = ["--wait-for-subscribers", "2"];
    let rec = run.spawn_command(
        "recorder",
        &mut on_host(
            &pids,
            2,
            reach,
            "kohonav_recorder",
            &["--out", bag.to_str().unwrap()],
        ),
    );
    let ctl = run.spawn_command(
        "controller",
        &mut on_host(
            &pids,
            1,
            reach,
            "kohonav_controller",
            &[&["--seed", "1"][..], &wait].concat(),
        ),
    );
    let sim_args = [
        &["--seed", "1", "--summary", sim_json.to_str().unwrap()][..],
        &wait,
    ]
    .concat();
    let sim = run.spawn_command(
        "simulator",
        &mut on_host(&pids, 0, reach, "kohonav_simulator", &sim_args),
    );
    run.expect_exit_ok(sim, Duration::from_secs(240));
    run.expect_exit_ok(ctl, Duration::from_secs(30));
    // The recorder stops on MISSION_COMPLETE too.
    run.expect_exit_ok(rec, Duration::from_secs(30));

    let summary = run.json("sim.json");
    assert_eq!(summary["stop_reason"], "mission_complete", "{summary}");
    let twin = experiment_steps(1);
    assert_eq!(
        summary["steps_per_target"],
        serde_json::json!(twin),
        "{summary}"
    );
    let steps: u64 = twin.iter().sum();
    let bag = kohonav_bag::Bag::open(&bag).expect("the bag");
    let moves: BTreeSet<u64> = bag
        .on(kohonav_protocol::topics::CMD_MOVE.path)
        .map(|r| {
            kohonav_msgs::decode::<kohonav_msgs::Move>(&r.data)
                .expect("a Move")
                .step
        })
        .collect();
    let missing: Vec<u64> = (0..steps).filter(|k| !moves.contains(k)).collect();
    assert!(
        missing.is_empty(),
        "the bag lacks the moves of steps {missing:?}"
    );
    for (host, node) in ["simulator", "controller", "recorder"]
        .into_iter()
        .enumerate()
    {
        let log = run.log(node);
        if reach == Reach::LocalhostStaticPeers {
            let others: Vec<&str> = (0..3).filter(|&h| h != host).map(|h| ADDR[h]).collect();
            let says = format!(
                "ROS_STATIC_PEERS lists peers on other hosts ({}): every interface's address is announced to them",
                others.join(";")
            );
            assert!(log.contains(&says), "{node} did not say `{says}`:\n{log}");
            assert!(
                !log.contains("open to every network interface"),
                "{node}:\n{log}"
            );
        } else {
            assert!(
                log.contains("ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET"),
                "{node} did not say why it opened the network:\n{log}"
            );
        }
        assert!(!log.contains("panicked"), "{node}:\n{log}");
    }
}

#[test]
fn one_robot_on_three_hosts_with_multicast() {
    one_robot_on_three_hosts("one_robot_on_three_hosts_with_multicast", Reach::Multicast);
}

#[test]
fn one_robot_on_three_hosts_unicast_only_through_static_peers() {
    one_robot_on_three_hosts(
        "one_robot_on_three_hosts_unicast_only_through_static_peers",
        Reach::StaticPeers,
    );
}

/// The default range (LOCALHOST) with the other hosts as static peers, as Kilted's rmw allows.
#[test]
fn one_robot_on_three_hosts_localhost_with_static_peers() {
    one_robot_on_three_hosts(
        "one_robot_on_three_hosts_localhost_with_static_peers",
        Reach::LocalhostStaticPeers,
    );
}

/// Robots of the fleet runs across the hosts, and their seed (a run of a few hundred world
/// steps).
const FLEET: u32 = 3;
const FLEET_SEED: u64 = 2;

fn fleet_on_three_hosts(name: &str, reach: Reach) {
    let pids = beside_three_hosts(name, reach == Reach::Multicast);
    let Some(pids) = pids else { return };
    let want = headless_fleet(FLEET, FLEET_SEED, &[]);
    let mut run = Run::new_beside_hosts(name);
    let bag = run.path("bag");
    let sim_json = run.path("sim.json");
    let (robots, seed) = (FLEET.to_string(), FLEET_SEED.to_string());
    let wait = ["--wait-for-subscribers", "2"];
    let rec = run.spawn_command(
        "recorder",
        &mut on_host(
            &pids,
            2,
            reach,
            "kohonav_recorder",
            &["--robots", &robots, "--out", bag.to_str().unwrap()],
        ),
    );
    let mut controllers = Vec::new();
    for k in 1..=FLEET {
        let (robot, ns) = (k.to_string(), format!("__ns:=/r{k}"));
        let args = [
            &["--seed", &seed, "--robot", &robot][..],
            &wait,
            &["--ros-args", "-r", &ns],
        ]
        .concat();
        controllers.push(run.spawn_command(
            &format!("r{k}"),
            &mut on_host(&pids, 1, reach, "kohonav_controller", &args),
        ));
    }
    let sim_args = [
        &["--seed", &seed, "--robots", &robots][..],
        &["--summary", sim_json.to_str().unwrap()],
        &wait,
    ]
    .concat();
    let sim = run.spawn_command(
        "simulator",
        &mut on_host(&pids, 0, reach, "kohonav_simulator", &sim_args),
    );
    run.expect_exit_ok(sim, Duration::from_secs(240));
    for i in controllers {
        run.expect_exit_ok(i, Duration::from_secs(30));
    }
    // The fleet recorder stops on the controllers' MISSION_COMPLETE.
    run.expect_exit_ok(rec, Duration::from_secs(30));

    let s = run.json("sim.json");
    assert_eq!(s["stop_reason"], "mission_complete", "{s}");
    assert_eq!(s["steps"], want.world_steps, "world steps: {s}");
    assert_eq!(
        s["fleet_steps_per_target"],
        serde_json::json!(want.fleet),
        "{s}"
    );
    let info = kohonav::bag::info(&bag, None).expect("the bag");
    assert_eq!(info.captures, 40);
    assert_eq!(
        info.steps_per_target, want.fleet,
        "the fleet's, from the bag"
    );
    assert_eq!(info.undecodable, 0);
    for (k, (steps, collisions)) in want.robots.iter().enumerate() {
        let name = format!("r{}", k + 1);
        assert_eq!(
            s["per_robot"][k]["steps_per_target"],
            serde_json::json!(steps),
            "{name}: {s}"
        );
        assert_eq!(s["per_robot"][k]["collisions"], *collisions, "{name}");
        let r = &info.robots[k];
        assert_eq!(r.robot, format!("/{name}"));
        assert_eq!(
            r.steps as u64, want.world_steps,
            "{name}: every move in the bag"
        );
        assert_eq!(&r.steps_per_target, steps, "{name}: from the bag");
        let log = run.log(&name);
        assert!(log.contains(&format!("/{name}/controller")), "{log}");
        assert!(!log.contains("panicked"), "{name}:\n{log}");
    }
}

#[test]
fn a_fleet_on_three_hosts_with_multicast() {
    fleet_on_three_hosts("a_fleet_on_three_hosts_with_multicast", Reach::Multicast);
}

#[test]
fn a_fleet_on_three_hosts_unicast_only_through_static_peers() {
    fleet_on_three_hosts(
        "a_fleet_on_three_hosts_unicast_only_through_static_peers",
        Reach::StaticPeers,
    );
}
