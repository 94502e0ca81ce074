//! `kohonav launch`: a small launcher for node graphs written in ROS 2's YAML launch format
//! (`launch/train.launch.yaml`), so that the stack can be started without a ROS 2 install.
//!
//! What it reads (and nothing else; an unknown key is an error):
//! - `- arg: {name, default?, description?}`: an argument, set on the command line as
//!   `name:=value`; one without `default` must be set.
//! - `- set_env: {name, value}`: an environment variable of every node after it.
//! - `- node: {pkg, exec, name, namespace?, param?, remap?, on_exit?, sigterm_timeout?,
//!   sigkill_timeout?}`. `kohonav launch` runs `exec` from package `pkg` as `ros2 run` finds it
//!   (`lib/PKG/EXEC` of the ament index, after `colcon build` and `source install/setup.bash`),
//!   else from its binary directory (the cargo target dir of the running `kohonav`); `pkg` is
//!   also the cargo package that builds it.
//! - `$(var NAME)` and `$(find-pkg-share PKG)` substitutions in any value (the package's
//!   share directory in the ament index of `AMENT_PREFIX_PATH`, as in ROS 2 launch).
//!
//! A node is configured as `ros2 launch` configures a ROS 2 node, through its `--ros-args`
//! (nodes/kohonav_node/src/ros_args.rs reads them): `name` is `-r __node:=NAME`, `namespace`
//! `-r __ns:=/NS`, each `param:` entry `{name: max_steps, value: 500}` is `-p max_steps:=500`
//! (a YAML boolean `-p name:=true|false`), each `remap:` entry `{from, to}` is `-r from:=to`.
//! A parameter whose value is empty after substitution is left out, so the node keeps its own
//! default (`ros2 launch` passes it as '', which the nodes take the same way). Flags a caller adds ([`NodePlan::args`]) come before `--ros-args`. Each `param:`
//! name of a kohonav node must be one it declares (`kohonav_protocol::graph`, generated from the
//! nodes' options), checked when the plan is made, before anything starts; an `exec` that is not
//! a kohonav node (a user's driver) is not checked.
//!
//! The rules of a run ([`Launch`]): the nodes start in the file's order. The launch ends when a
//! node marked `on_exit: shutdown` exits (as in ROS launch), when any node fails (exits non-zero
//! or by a signal: train.sh did the same), when every node has exited, or when the caller says it
//! was interrupted. After a normal end the nodes still running get [`Options::linger`] to stop by
//! themselves (the controller and the recorder do on a halting beacon); then the rest are stopped
//! one by one in the reverse of the start order (the driver first, the recorder last, so it
//! records everything): SIGINT, after `sigterm_timeout` SIGTERM, after `sigkill_timeout` SIGKILL.
//! A node is reported as failed unless it exited with status 0 without needing SIGTERM or SIGKILL.

mod ament;
mod fleet;
mod parse;
mod plan;
mod supervise;

use std::path::PathBuf;

pub use ament::AmentIndex;
pub use fleet::fleet_file;
pub use parse::{ArgDecl, LaunchFile, parse_override};
pub use plan::{NodePlan, ParamValue, Plan};
pub use supervise::{End, Launch, NodeExit, Options, Report, catch_interrupts};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("reading {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("not a launch file: {0}")]
    Yaml(String),
    #[error("{0}")]
    Invalid(String),
    #[error("unknown launch argument '{name}' (the file declares: {known})")]
    UnknownArg { name: String, known: String },
    #[error("launch argument '{0}' has no default and must be given as {0}:=VALUE")]
    MissingArg(String),
    #[error("'{0}' is not NAME:=VALUE")]
    BadOverride(String),
    #[error("node {node}: {exec} has no parameter '{param}' (its parameters: {known})")]
    UnknownParam {
        node: String,
        exec: String,
        param: String,
        known: String,
    },
    #[error("no node named '{name}' in the launch file (it has: {known})")]
    UnknownNode { name: String, known: String },
    #[error("node {node}: {path} is missing (cargo build --release -p {pkg})")]
    MissingExecutable {
        node: String,
        path: PathBuf,
        pkg: String,
    },
    #[error("node {node}: {source}")]
    Spawn {
        node: String,
        source: kohonav_supervisor::Error,
    },
    #[error("node {node}: {what}: {source}")]
    Io {
        node: String,
        what: String,
        source: std::io::Error,
    },
}

impl Error {
    /// A mistake in what the user wrote that the launcher reports as a usage error (exit 2).
    pub fn is_usage(&self) -> bool {
        matches!(self, Error::UnknownParam { .. })
    }
}

pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::time::Duration;

    use super::*;

    const TRAIN: &str = include_str!("../../../launch/train.launch.yaml");

    fn over(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    }

    fn train_plan(pairs: &[(&str, &str)]) -> Plan {
        LaunchFile::parse(TRAIN)
            .unwrap()
            .plan(&over(pairs))
            .unwrap()
    }

    #[test]
    fn a_node_in_a_namespace_is_labelled_after_it() {
        let plain = train_plan(&[("domain", "1"), ("run_dir", "/r")]);
        assert_eq!(plain.node("simulator").unwrap().label(), "simulator");
        let ns = train_plan(&[("domain", "1"), ("run_dir", "/r"), ("namespace", "/r2/a")]);
        let sim = ns.node("simulator").unwrap();
        assert_eq!(sim.label(), "r2.a.simulator");
        assert!(std::ptr::eq(sim, ns.node("r2.a.simulator").unwrap()));
        let e = ns.clone().only(&["r3.simulator"]).unwrap_err();
        assert!(e.to_string().contains("r2.a.recorder"), "{e}");
    }

    #[test]
    fn the_train_file_shares_seed_and_domain() {
        let plan = train_plan(&[("domain", "42"), ("run_dir", "/r"), ("seed", "7")]);
        let names: Vec<&str> = plan.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["recorder", "controller", "simulator"]);
        let sim = plan.node("simulator").unwrap();
        assert_eq!(
            sim.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=simulator",
                "-p",
                "seed:=7",
                "-p",
                "summary:=/r/simulator.json"
            ],
            "empty args leave the node's defaults"
        );
        assert!(sim.shutdown_on_exit);
        let ctl = plan.node("controller").unwrap();
        assert_eq!(
            ctl.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=controller",
                "-p",
                "seed:=7",
                "-p",
                "policy:=kohonen",
                "-p",
                "state:=/r/learner.state",
                "-p",
                "summary:=/r/controller.json"
            ]
        );
        assert_eq!(
            plan.node("recorder").unwrap().argv(),
            ["--ros-args", "-r", "__node:=recorder", "-p", "out:=/r/bag"]
        );
        assert_eq!(plan.node("recorder").unwrap().sigterm_timeout.as_secs(), 20);
        for n in &plan.nodes {
            assert_eq!(n.env, [("ROS_DOMAIN_ID".to_string(), "42".to_string())]);
        }
    }

    #[test]
    fn overrides_reach_the_flags() {
        let plan = train_plan(&[
            ("domain", "3"),
            ("run_dir", "r"),
            ("rate", "50"),
            ("max_steps", "500"),
            ("namespace", "robot1"),
        ]);
        let sim = plan.node("simulator").unwrap();
        assert_eq!(
            sim.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=simulator",
                "-r",
                "__ns:=/robot1",
                "-p",
                "seed:=1",
                "-p",
                "rate:=50",
                "-p",
                "max_steps:=500",
                "-p",
                "summary:=r/simulator.json"
            ]
        );
    }

    #[test]
    fn bad_arguments_are_refused_before_anything_starts() {
        let file = LaunchFile::parse(TRAIN).unwrap();
        let e = file.plan(&over(&[("run_dir", "r")])).unwrap_err();
        assert!(matches!(&e, Error::MissingArg(a) if a == "domain"), "{e}");
        let e = file
            .plan(&over(&[("domain", "1"), ("run_dir", "r"), ("sed", "2")]))
            .unwrap_err();
        assert!(
            e.to_string().contains("unknown launch argument 'sed'"),
            "{e}"
        );
        assert!(e.to_string().contains("seed"), "lists the known ones: {e}");
        assert!(parse_override("seed=3").is_err());
        assert_eq!(
            parse_override("policy:=rules:a.rules").unwrap(),
            ("policy".into(), "rules:a.rules".into())
        );
    }

    #[test]
    fn unknown_keys_empty_remaps_and_substitutions_are_refused() {
        let node =
            |extra: &str| format!("launch:\n  - node: {{pkg: p, exec: e, name: n{extra}}}\n");
        let e = LaunchFile::parse(&node(", respawn: true")).unwrap_err();
        assert!(e.to_string().contains("unknown field `respawn`"), "{e}");
        let e = LaunchFile::parse(&node(", remap: [{from: a, to: ''}]")).unwrap_err();
        assert!(e.to_string().contains("both names"), "{e}");
        let e = LaunchFile::parse(&node(", on_exit: restart")).unwrap_err();
        assert!(e.to_string().contains("on_exit"), "{e}");
        let e = LaunchFile::parse(&node(", param: [{name: x, value: $(env HOME)}]")).unwrap_err();
        assert!(e.to_string().contains("only $(var NAME)"), "{e}");
        let e = LaunchFile::parse(&node(", param: [{name: x, value: $(var y)}]")).unwrap_err();
        assert!(e.to_string().contains("no such launch argument"), "{e}");
        let e = LaunchFile::parse("launch:\n  - group: {}\n").unwrap_err();
        assert!(e.to_string().contains("unknown action 'group'"), "{e}");
        let e = LaunchFile::parse("nodes: []\n").unwrap_err();
        assert!(e.to_string().contains("not a launch file"), "{e}");
    }

    #[test]
    fn packages_are_found_in_the_ament_index_as_ros2_run_and_launch_find_them() {
        let root =
            std::env::temp_dir().join(format!("kohonav_launch_ament_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        // An install prefix as colcon leaves it: kohonav_simulator with its executable, and
        // kohonav with a share directory.
        let prefix = root.join("install");
        let index_dir = prefix.join("share/ament_index/resource_index/packages");
        std::fs::create_dir_all(&index_dir).unwrap();
        std::fs::create_dir_all(prefix.join("lib/kohonav_simulator")).unwrap();
        std::fs::write(prefix.join("lib/kohonav_simulator/kohonav_simulator"), "").unwrap();
        for pkg in ["kohonav", "kohonav_simulator"] {
            std::fs::write(index_dir.join(pkg), "").unwrap();
        }
        let index = AmentIndex::from_path_list(prefix.as_os_str());
        let text = "launch:\n  - arg: {name: f}\n  - node: {pkg: kohonav_simulator, exec: kohonav_simulator, name: simulator, param: [{name: summary, value: $(find-pkg-share kohonav)/$(var f)}]}\n  - node: {pkg: kohonav_controller, exec: kohonav_controller, name: controller}\n";
        let file = LaunchFile::parse(text).unwrap();
        let mut plan = file.plan_with(&over(&[("f", "s.json")]), &index).unwrap();
        let share = prefix.join("share/kohonav");
        assert_eq!(
            plan.node("simulator").unwrap().params,
            [(
                "summary".to_string(),
                ParamValue::Text(format!("{}/s.json", share.display()))
            )]
        );
        // The installed executable wins; a package not installed runs from the binary directory.
        plan.use_installed(&index);
        let bins = Path::new("/bins");
        assert_eq!(
            plan.node("simulator").unwrap().executable(bins),
            prefix.join("lib/kohonav_simulator/kohonav_simulator")
        );
        assert_eq!(
            plan.node("controller").unwrap().executable(bins),
            bins.join("kohonav_controller")
        );
        // A package the index does not have: named, with the prefixes looked in.
        let e = file
            .plan_with(&over(&[("f", "s")]), &AmentIndex::default())
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("package 'kohonav' is not in the ament index (AMENT_PREFIX_PATH: unset"),
            "{e}"
        );
        let e = LaunchFile::parse(&text.replace("find-pkg-share kohonav", "find-pkg-share"))
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("only $(var NAME) and $(find-pkg-share PKG)"),
            "{e}"
        );
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn switches_numbers_and_per_node_changes() {
        let text = "launch:\n  - node:\n      {pkg: p, exec: e, name: n, namespace: /a/b, param: \
                    [{name: lockstep, value: true}, {name: quiet, value: false}, \
                    {name: rate_hz, value: 2.5}, {name: n, value: 3}], \
                    remap: [{from: robot/cmd_move, to: /cmd}]}\n";
        let mut plan = LaunchFile::parse(text).unwrap().plan(&[]).unwrap();
        let ros = |rest: &[&'static str]| {
            let mut v = vec!["--ros-args", "-r", "__node:=n", "-r", "__ns:=/a/b"];
            v.extend(rest);
            v.push("-r");
            v.push("robot/cmd_move:=/cmd");
            v
        };
        assert_eq!(
            plan.node("n").unwrap().argv(),
            ros(&[
                "-p",
                "lockstep:=true",
                "-p",
                "quiet:=false",
                "-p",
                "rate_hz:=2.5",
                "-p",
                "n:=3"
            ])
        );
        plan.node_mut("n")
            .unwrap()
            .set_param("n", "4")
            .remove_param("lockstep")
            .args(&["--extra"]);
        let mut want = vec!["--extra"];
        want.extend(ros(&[
            "-p",
            "quiet:=false",
            "-p",
            "rate_hz:=2.5",
            "-p",
            "n:=4",
        ]));
        assert_eq!(plan.node("n").unwrap().argv(), want);
        assert!(plan.clone().only(&["nope"]).is_err());
        let e = plan
            .check_executables(Path::new("/nonexistent"))
            .unwrap_err();
        assert!(e.to_string().contains("/nonexistent/e is missing"), "{e}");
    }

    #[test]
    fn a_param_a_kohonav_node_does_not_declare_is_refused_naming_it() {
        let bad = TRAIN.replace(
            "{name: stuck_steps, value: $(var stuck_steps)}",
            "{name: no_such_param, value: 1}",
        );
        assert_ne!(bad, TRAIN);
        let e = LaunchFile::parse(&bad)
            .unwrap()
            .plan(&over(&[("domain", "1"), ("run_dir", "r")]))
            .unwrap_err();
        assert!(e.is_usage(), "{e}");
        let text = e.to_string();
        assert!(
            text.starts_with(
                "node controller: kohonav_controller has no parameter 'no_such_param' (its parameters: "
            ),
            "{text}"
        );
        for declared in ["seed", "policy", "stuck_steps", "use_sim_time"] {
            assert!(text.contains(declared), "lists {declared}: {text}");
        }
        // Not a kohonav node: a user's driver takes whatever parameters it likes.
        let driver = "launch:\n  - node: {pkg: p, exec: my_driver, name: d, \
                      param: [{name: anything, value: 1}]}\n";
        let plan = LaunchFile::parse(driver).unwrap().plan(&[]).unwrap();
        assert_eq!(plan.node("d").unwrap().argv()[3..], ["-p", "anything:=1"]);
    }

    /// A directory of shell scripts standing in for nodes.
    fn script_dir(name: &str, scripts: &[(&str, &str)]) -> PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let dir =
            std::env::temp_dir().join(format!("kohonav-launch-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (file, body) in scripts {
            let p = dir.join(file);
            std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        dir
    }

    fn run_scripts(name: &str, nodes: &str, scripts: &[(&str, &str)]) -> Report {
        let dir = script_dir(name, scripts);
        let plan = LaunchFile::parse(&format!("launch:\n{nodes}"))
            .unwrap()
            .plan(&[])
            .unwrap();
        let mut opts = Options::new(dir.clone());
        opts.linger = Duration::from_millis(200);
        opts.poll = Duration::from_millis(10);
        opts.log_dir = Some(dir.join("logs"));
        let report = Launch::start(&plan, opts).unwrap().run(&|| false);
        let _ = std::fs::remove_dir_all(&dir);
        report
    }

    /// Sets its trap, then says so (`server.ready` beside the scripts), then waits.
    const WAITS_FOR_SIGINT: &str =
        "trap 'exit 0' INT\n: > \"$(dirname \"$0\")/server.ready\"\nwhile :; do sleep 0.02; done";

    /// `body` once the node that waits for SIGINT has set its trap: the launch's stop must not
    /// reach a shell still starting (under load that took more than the 0.1 s once slept).
    fn after_ready(body: &str) -> String {
        format!("until [ -e \"$(dirname \"$0\")/server.ready\" ]; do sleep 0.01; done\n{body}")
    }

    #[test]
    fn the_shutdown_node_ends_the_launch_and_the_rest_stop_in_reverse_order() {
        let nodes = "  - node: {pkg: p, exec: server, name: server}\n  \
                     - node: {pkg: p, exec: quick, name: driver, on_exit: shutdown}\n";
        let report = run_scripts(
            "shutdown",
            nodes,
            &[
                ("server", WAITS_FOR_SIGINT),
                ("quick", &after_ready("sleep 0.1")),
            ],
        );
        assert_eq!(report.end, End::Shutdown("driver".into()));
        assert!(report.success(), "{report}");
        assert_eq!(report.node("server").unwrap().sent, ["SIGINT"]);
        assert!(report.node("driver").unwrap().sent.is_empty());
    }

    #[test]
    fn nodes_of_one_name_in_two_namespaces_log_to_two_files() {
        let dir = script_dir("labels", &[("talk", "echo \"$@\" >&2")]);
        let plan = LaunchFile::parse(
            "launch:\n  - node: {pkg: p, exec: talk, name: talker, namespace: /r1}\n  \
             - node: {pkg: p, exec: talk, name: talker, namespace: r2}\n",
        )
        .unwrap()
        .plan(&[])
        .unwrap();
        let mut opts = Options::new(dir.clone());
        opts.poll = Duration::from_millis(10);
        opts.log_dir = Some(dir.join("logs"));
        let report = Launch::start(&plan, opts).unwrap().run(&|| false);
        assert_eq!(report.end, End::AllExited);
        assert!(report.node("r2.talker").is_some(), "{report}");
        for k in [1, 2] {
            let log = std::fs::read_to_string(dir.join(format!("logs/r{k}.talker.log"))).unwrap();
            assert!(log.contains(&format!("__ns:=/r{k}")), "{log}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failing_node_ends_the_launch_and_fails_it() {
        let nodes = "  - node: {pkg: p, exec: server, name: server}\n  \
                     - node: {pkg: p, exec: bad, name: bad}\n";
        let report = run_scripts(
            "failing",
            nodes,
            &[
                ("server", WAITS_FOR_SIGINT),
                ("bad", &after_ready("sleep 0.2\nexit 3")),
            ],
        );
        assert_eq!(report.end, End::Failed("bad".into()));
        assert!(!report.success());
        assert_eq!(report.node("bad").unwrap().code, Some(3));
        assert!(report.node("server").unwrap().ok(), "{report}");
        assert!(
            report.to_string().contains("bad: FAILED: exit status 3"),
            "{report}"
        );
    }

    #[test]
    fn a_node_deaf_to_sigint_gets_sigterm_and_counts_as_failed() {
        let nodes = "  - node: {pkg: p, exec: deaf, name: deaf, sigterm_timeout: 0.2}\n  \
                     - node: {pkg: p, exec: quick, name: driver, on_exit: shutdown}\n";
        let report = run_scripts(
            "deaf",
            nodes,
            &[
                (
                    "deaf",
                    "trap '' INT\n: > \"$(dirname \"$0\")/server.ready\"\nwhile :; do sleep 0.02; done",
                ),
                ("quick", &after_ready("sleep 0.2")),
            ],
        );
        let deaf = report.node("deaf").unwrap();
        assert_eq!(deaf.sent, ["SIGINT", "SIGTERM"], "{report}");
        assert_eq!(deaf.signal, Some(libc::SIGTERM));
        assert!(!report.success());
    }
}
