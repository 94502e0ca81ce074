//! Discovery that scales, on one host whose loopback has no multicast (a default Linux host,
//! with the project's default LOCALHOST discovery): 32 independent robot stacks (simulator +
//! controller, `--ros-args -r __ns:=/rK`, one domain, lockstep, `--max-steps 300`) all run
//! their 300 steps. Before rustdds patch 12 (vendor/PATCHES.md) only the participants with
//! the 12 lowest ids met: 8 of 32 robots ran, the others stood at step 0 and said nothing.
//!
//! And no silent stall: a simulator without a controller, and a controller without a driver,
//! each say so within 5 s (by their own clock), naming the topics, the domain and the
//! discovery range, and say so again once the peer is found.
//!
//! Each test re-runs itself in a fresh network namespace without loopback multicast
//! (`KOHONAV_NETNS_MULTICAST=0 launch_scripts/netns.sh`), nested in the suite's one.

use std::process::Command;
use std::time::{Duration, Instant};

use kohonav_tests::{Proc, Run, repo_root};

/// Set in the re-run inside the namespace without multicast.
const INNER: &str = "KOHONAV_TEST_NO_MULTICAST";

/// Whether this is the re-run (go on with the test); otherwise re-runs `test` of this binary
/// in a fresh loopback-only namespace without multicast and asserts that it passed.
fn in_namespace_without_multicast(test: &str) -> bool {
    if std::env::var_os(INNER).is_some() {
        let link = Command::new("ip")
            .args(["-o", "link", "show", "lo"])
            .output()
            .expect("ip link");
        let link = String::from_utf8_lossy(&link.stdout);
        assert!(
            !link.contains("MULTICAST"),
            "loopback still has multicast: {link}"
        );
        return true;
    }
    kohonav_tests::require_loopback_only();
    let exe = std::env::current_exe().expect("test binary");
    let mut cmd = Command::new(repo_root().join("launch_scripts/netns.sh"));
    cmd.arg(exe)
        .args(["--exact", test, "--nocapture", "--test-threads", "1"])
        // Unset, netns.sh makes a fresh namespace instead of reusing the suite's.
        .env_remove("KOHONAV_NETNS")
        .env("KOHONAV_NETNS_MULTICAST", "0")
        .env(INNER, "1");
    let mut child = Proc::spawn(test, &mut cmd);
    let status = child
        .wait_timeout(Duration::from_secs(600))
        .unwrap_or_else(|| panic!("{test}: still running after 600 s"));
    assert!(
        status.success(),
        "{test} in the namespace without multicast: {status}"
    );
    false
}

/// The seconds since its start at which `log` (a node's stderr) printed the first line at
/// `level` containing each of `parts`: the node's own clock (`kohonav_simulator  3.164 warn:`).
fn logged_at(log: &str, level: &str, parts: &[&str]) -> Option<f64> {
    let line = log
        .lines()
        .find(|l| l.contains(&format!(" {level}: ")) && parts.iter().all(|p| l.contains(p)))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The lines of `log` at level error of the node itself (`... 3.164 error: ...`), and rustdds's
/// `leave_multicast_group` errors, which every stop on a loopback without multicast logged
/// before rustdds patch 19. (rustdds's other error lines are not counted: a stop can still log
/// `Participant was updated, but DB does not have it`, a race in its event loop, not fixed.)
fn error_lines(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| {
            let own = l.split_whitespace().nth(2) == Some("error:");
            own || l.contains("leave_multicast_group")
        })
        .collect()
}

/// Waits until `name` logged a line at `level` with all of `parts`: when, by its clock.
fn wait_logged(run: &Run, name: &str, level: &str, parts: &[&str]) -> f64 {
    run.wait_for(
        &format!("{parts:?} in {name}.log"),
        Duration::from_secs(60),
        |r| logged_at(&r.log(name), level, parts),
    )
}

#[test]
fn thirty_two_stacks_on_one_domain_all_run_without_loopback_multicast() {
    if !in_namespace_without_multicast(
        "thirty_two_stacks_on_one_domain_all_run_without_loopback_multicast",
    ) {
        return;
    }
    const ROBOTS: usize = 32;
    let mut run = Run::new("fleet_32_stacks", 41);
    let mut sims = Vec::new();
    let start = Instant::now();
    for k in 1..=ROBOTS {
        let ns = format!("__ns:=/r{k}");
        run.spawn(
            &format!("ctl{k}"),
            "kohonav_controller",
            &["--ros-args", "-r", &ns],
        );
        let summary = run.path(&format!("sim{k}.json"));
        let summary = summary.to_str().expect("utf-8 path");
        let args = [
            "--max-steps",
            "300",
            "--summary",
            summary,
            "--ros-args",
            "-r",
            &ns,
        ];
        sims.push(run.spawn(&format!("sim{k}"), "kohonav_simulator", &args));
    }
    // Measured with patches 12-14: all 32 done 14-16 s after start on the 2-core machine.
    for &i in &sims {
        let left = Duration::from_secs(240).saturating_sub(start.elapsed());
        run.expect_exit_ok(i, left);
    }
    eprintln!(
        "{ROBOTS} robots ran 300 steps in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    for k in 1..=ROBOTS {
        let s = run.json(&format!("sim{k}.json"));
        assert_eq!(s["stop_reason"], "max_steps", "robot {k}: {s}");
        assert_eq!(s["steps"], 300, "robot {k}: {s}");
    }
    for k in 1..=ROBOTS {
        let i = run.node(&format!("ctl{k}"));
        run.interrupt_ok(i);
        let log = run.log(&format!("ctl{k}"));
        assert!(
            log.contains(&format!("/r{k}/controller")),
            "robot {k}'s controller log does not name its node:\n{log}"
        );
    }
    // Nothing logged an error, stopping included (a multicast group that was never joined on
    // this loopback was left by route, an error at every stop, before rustdds patch 19).
    for k in 1..=ROBOTS {
        for name in [format!("sim{k}"), format!("ctl{k}")] {
            let log = run.log(&name);
            assert!(error_lines(&log).is_empty(), "{name}:\n{log}");
        }
    }
}

#[test]
fn a_node_without_its_peer_says_so_within_five_seconds() {
    if !in_namespace_without_multicast("a_node_without_its_peer_says_so_within_five_seconds") {
        return;
    }
    let mut run = Run::new("fleet_no_peer", 42);
    let r7 = ["--ros-args", "-r", "__ns:=/r7"];
    let r8 = ["--ros-args", "-r", "__ns:=/r8"];
    // Robot 7's simulator without a controller, robot 8's controller without a driver. Robot
    // 7's run, once its controller comes, is 10 000 lockstep steps in a big world (at most
    // 4000 steps/s here: 2.5 s or more), so that its once-a-second check of the peers runs
    // while the controller is there; a 50-step run was over before the next check.
    let sim7 = [
        &["--size", "300", "--targets", "300", "--max-steps", "10000"][..],
        &r7,
    ]
    .concat();
    let sim = run.spawn("sim7", "kohonav_simulator", &sim7);
    run.spawn("ctl8", "kohonav_controller", &r8);
    // The seconds in the line are when it was checked (once a second): not matched here.
    let no_moves = [
        "/r7/simulator: no publisher on /r7/robot/cmd_move after ",
        " s (domain 42, discovery LOCALHOST (127.0.0.1 only), no static peers): waiting for a controller's moves",
    ];
    let no_driver = [
        "/r8/controller: no publisher on /r8/robot/sensors/left, /r8/robot/sensors/ahead, \
         /r8/robot/sensors/right, /r8/robot/outcome after ",
        " s (domain 42, discovery LOCALHOST (127.0.0.1 only), no static peers): waiting for a driver",
    ];
    for (name, parts) in [("sim7", &no_moves), ("ctl8", &no_driver)] {
        let at = wait_logged(&run, name, "warn", parts);
        assert!(
            at <= 5.0,
            "{name} said it only at {at} s:\n{}",
            run.log(name)
        );
    }

    // Robot 7's controller comes: its simulator says so, and the run completes.
    run.spawn("ctl7", "kohonav_controller", &r7);
    let found = ["/r7/simulator: found a publisher on /r7/robot/cmd_move after "];
    wait_logged(&run, "sim7", "info", &found);
    run.expect_exit_ok(sim, Duration::from_secs(60));

    // Then robot 7's controller has lost its driver: said, and warned within 5 s of it.
    let gone = ["/r7/controller: the last publisher on /r7/robot/sensors/left"];
    let gone = wait_logged(&run, "ctl7", "info", &gone);
    let missing = [
        "/r7/controller: no publisher on /r7/robot/sensors/left, ",
        " (domain 42",
    ];
    let at = wait_logged(&run, "ctl7", "warn", &missing);
    assert!(
        at - gone <= 5.0,
        "ctl7 warned {} s after its driver went:\n{}",
        at - gone,
        run.log("ctl7")
    );
    // Robot 8's controller still has no driver: it waits (no stop of its own); nothing logged
    // an error.
    for name in ["ctl7", "ctl8"] {
        let i = run.node(name);
        run.interrupt_ok(i);
    }
    for name in ["sim7", "ctl7", "ctl8"] {
        let log = run.log(name);
        assert!(error_lines(&log).is_empty(), "{name}:\n{log}");
    }
}
