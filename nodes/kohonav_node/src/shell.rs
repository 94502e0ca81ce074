//! What every kohonav node does around its own loop, written once: its command line with the
//! `--ros-args` ([`parse`]), the process's start and end ([`main`]: logging, the tokio runtime,
//! the SIGINT / SIGTERM handlers, the exit status), why a run stopped ([`StopReason`]), the
//! summary at the end ([`report`]) and the checks of the options: every option with a range
//! (the parameters' ranges of [`crate::params`]) is checked against it as clap checks a value.
//!
//! A node's `main.rs` parses its clap `Args` (whose `default_value`s are the only place the
//! defaults are written) with [`parse`], builds its `Config` from them and hands both to
//! [`main`]:
//!
//! ```text
//! fn main() -> std::process::ExitCode {
//!     let config = Config::from_args(kohonav_node::shell::parse::<Args>("controller"));
//!     kohonav_node::shell::main("kohonav_controller", config, kohonav_controller::run)
//! }
//! ```

use std::ffi::OsString;
use std::future::Future;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::error::ErrorKind;
use clap::parser::ValueSource;
use clap::{ArgAction, Command};
use kohonav_protocol::beacon::Reason;
use serde::Serialize;

use crate::params::{self, Parameters, SECS};
use crate::ros_args::{self, ParamValue, RosArgs, RosSettings};
use crate::shutdown::Shutdown;
use crate::{DdsArgs, Namespace, fsutil, logging};

/// A node's clap arguments, as [`parse`] needs them: where its [`DdsArgs`] are.
pub trait NodeArgs: clap::Parser {
    fn dds_mut(&mut self) -> &mut DdsArgs;
}

/// What `--help` says of the ROS arguments.
const ROS_ARGS_HELP: &str = "\
ROS arguments (as rcl reads them; docs/protocol.md):
  --ros-args [-r [node:]from:=to] [-r __ns:=/NS] [-r __node:=NAME] [-p name:=value]
             [--params-file FILE] [--log-level [logger:=]LEVEL] [-e ENCLAVE] [--]
  Parameter `x_y` is option `--x-y` (a ROS value wins over the same option on the command
  line); `use_sim_time:=false` is accepted.";

/// Why [`try_parse_from`] refused a command line.
#[derive(Debug, thiserror::Error)]
pub enum ParseError {
    /// clap's own: a usage error, or `--help` / `--version` (printed by [`clap::Error::exit`]).
    #[error(transparent)]
    Clap(#[from] clap::Error),
    #[error(transparent)]
    Ros(#[from] ros_args::Error),
    #[error("{0}")]
    Param(String),
}

/// The node's arguments from the process's command line, `--ros-args` included (see
/// [`try_parse_from`]); `node` is the node's own ROS name. On a bad command line it prints
/// the error (or the help) and exits: status 2 for a usage error, as clap does, before any
/// DDS traffic. `--log-level` takes effect here (before [`main`] installs the logger).
pub fn parse<A: NodeArgs>(node: &str) -> A {
    match try_parse_from::<A>(node, std::env::args_os()) {
        Ok(mut args) => {
            if let Some(level) = args.dds_mut().ros.log_level {
                logging::set_level(level);
            }
            args
        }
        Err(ParseError::Clap(e)) => e.exit(),
        Err(e) => {
            // The one error line of every binary (`error: ...`), status 2 as clap's.
            bad_arguments(e);
            std::process::exit(2)
        }
    }
}

/// The node's arguments from `argv` (program name first). The ROS arguments are split off
/// ([`ros_args::split`]) and parsed; the parameters for this node (parameter files, then
/// `-p`, matched against its name after `__ns` / `__node`) become its options (a parameter
/// the node does not have is an error, unless it comes from a wildcard key like `/**`): parameter
/// `x_y` is `--x-y=VALUE`, for a switch `true` is `--x-y` and `false` turns off a `--x-y` of
/// the command line. A ROS value wins over the command line's (`args_override_self`), except
/// for a list option given both ways (refused). `use_sim_time:=false` is accepted (the nodes
/// run on the system clock). Every value is checked against its option's range
/// ([`params::check_ranges`]; refused as a clap usage error). Name, namespace, remaps, enclave
/// and log level go to [`DdsArgs::ros`], the options as ROS parameters to
/// [`DdsArgs::parameters`].
pub fn try_parse_from<A: NodeArgs>(
    node: &str,
    argv: impl IntoIterator<Item = impl Into<OsString>>,
) -> Result<A, ParseError> {
    let mut argv = argv.into_iter().map(Into::into);
    let program = argv.next().unwrap_or_else(|| node.into());
    let (own, ros) = ros_args::split(argv)?;
    let ros = RosArgs::parse(&ros)?;

    let mut cmd = A::command().args_override_self(true);
    let help = match cmd.get_after_help() {
        Some(h) => format!("{h}\n\n{ROS_ARGS_HELP}"),
        None => ROS_ARGS_HELP.to_string(),
    };
    cmd = cmd.after_help(help);
    let with_program = |rest: &[OsString]| std::iter::once(program.clone()).chain(rest.to_vec());
    // The command line read leniently (a required option may come from a parameter): which
    // options it gives, and its --namespace for matching the parameter files.
    let given = cmd
        .clone()
        .ignore_errors(true)
        .try_get_matches_from(with_program(&own))
        .ok();
    let on_command_line = |id: &str| {
        given
            .as_ref()
            .is_some_and(|m| m.value_source(id) == Some(ValueSource::CommandLine))
    };

    let name = ros.node_name(node);
    let namespace = ros.namespace(node).or_else(|| {
        given
            .as_ref()
            .and_then(|m| m.try_get_one::<Namespace>("namespace").ok().flatten())
            .cloned()
    });
    let fqn = format!(
        "{}/{name}",
        namespace.as_ref().map_or("", Namespace::as_str)
    );

    let mut extra: Vec<OsString> = Vec::new();
    let mut switched_off = Vec::new();
    for ros_args::Param {
        name: param,
        value,
        text,
        shared,
    } in ros.parameters(&fqn)?
    {
        if param == "use_sim_time" {
            match value {
                ParamValue::Bool(false) => continue,
                ParamValue::Bool(true) => {
                    return Err(ParseError::Param(
                        "use_sim_time:=true is not supported: kohonav nodes run on the system clock"
                            .into(),
                    ));
                }
                v => {
                    return Err(ParseError::Param(format!(
                        "use_sim_time must be true or false, not {}",
                        v.text()
                    )));
                }
            }
        }
        let Some(arg) = parameter_arg(&cmd, &param) else {
            if shared {
                continue;
            }
            return Err(ParseError::Param(format!(
                "'{param}' is not a parameter of {fqn} (its parameters: {})",
                parameter_names(&cmd).join(", ")
            )));
        };
        // An empty string leaves the option at its default: it is what a launch argument left
        // empty (`rate:=''`) gives, as `ros2 launch` writes it to the parameter file.
        if matches!(&value, ParamValue::String(s) if s.is_empty()) {
            continue;
        }
        let long = arg.get_long().unwrap_or_default();
        let id = arg.get_id().as_str().to_string();
        let bad = |why: &str| ParseError::Param(format!("parameter {param}:={text}: {why}"));
        match arg.get_action() {
            ArgAction::SetTrue => match value {
                ParamValue::Bool(true) => extra.push(format!("--{long}").into()),
                ParamValue::Bool(false) if on_command_line(&id) => {
                    extra.push(format!("--{long}=false").into());
                    switched_off.push(id);
                }
                ParamValue::Bool(false) => {}
                _ => return Err(bad("it is a switch: true or false")),
            },
            ArgAction::Set => match value {
                ParamValue::Array(_) => return Err(bad("it takes one value, not a list")),
                _ => extra.push(format!("--{long}={text}").into()),
            },
            ArgAction::Append => {
                if on_command_line(&id) {
                    return Err(bad(&format!(
                        "--{long} is on the command line too; give the list once"
                    )));
                }
                let items = match value {
                    ParamValue::Array(items) => items.iter().map(ParamValue::text).collect(),
                    _ => vec![text.clone()],
                };
                for item in items {
                    extra.push(format!("--{long}={item}").into());
                }
            }
            _ => return Err(bad("this option cannot be set as a parameter")),
        }
    }
    // A switch the command line gives and a parameter turns off takes `--x=false`.
    for id in switched_off {
        cmd = cmd.mut_arg(id, |a| {
            a.num_args(0..=1)
                .require_equals(true)
                .default_missing_value("true")
        });
    }
    let mut full = own;
    full.extend(extra);
    let mut matches = cmd.clone().try_get_matches_from(with_program(&full))?;
    params::check_ranges(&cmd, &matches).map_err(|m| cmd.error(ErrorKind::ValueValidation, m))?;
    let parameters = Parameters::from_matches(node, &cmd, &matches);
    let mut args = A::from_arg_matches_mut(&mut matches).map_err(|e| e.format(&mut cmd))?;
    args.dds_mut().ros = RosSettings {
        node_name: (name != node).then(|| name.clone()),
        namespace: ros.namespace(node),
        remaps: ros.topic_remaps(),
        enclave: ros.enclave.clone(),
        log_level: ros.log_level_for(&ros_args::logger_name(&fqn)),
    };
    args.dds_mut().parameters = parameters;
    Ok(args)
}

/// The option parameter `param` names: `--x-y` for `x_y` (not positionals, hidden options,
/// help, version or `--namespace`, which is `-r __ns:=`).
fn parameter_arg<'a>(cmd: &'a Command, param: &str) -> Option<&'a clap::Arg> {
    let long = param.replace('_', "-");
    cmd.get_arguments()
        .filter(|a| is_parameter(a))
        .find(|a| a.get_long() == Some(long.as_str()))
}

/// A declared parameter ([`params::is_option`]) that `-p` can set: it has a long name, and it
/// is not `--namespace` (`-r __ns:=` sets that).
fn is_parameter(a: &clap::Arg) -> bool {
    params::is_option(a) && a.get_long().is_some() && a.get_id() != "namespace"
}

/// Every parameter the node takes, for the refusal of an unknown one.
fn parameter_names(cmd: &Command) -> Vec<String> {
    let mut names: Vec<String> = cmd
        .get_arguments()
        .filter(|a| is_parameter(a))
        .map(params::parameter_name)
        .collect();
    names.push("use_sim_time".into());
    names
}

/// Runs a node: installs the logger (every line starts with `name`), starts the tokio runtime,
/// installs the SIGINT / SIGTERM handlers (before `run` starts, so a signal during start-up is
/// not lost) and runs `run(config, shutdown)` to its end.
///
/// Exit status: 0 when `run` returns `Ok`; 1 when `config` or `run` is an error, printed as
/// `error: ...` with its causes (see [`failed`]).
pub fn main<C, T, F>(
    name: &'static str,
    config: anyhow::Result<C>,
    run: impl FnOnce(C, Shutdown) -> F,
) -> ExitCode
where
    F: Future<Output = anyhow::Result<T>>,
{
    logging::init(name);
    match start(config, run) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => failed(e),
    }
}

fn start<C, T, F>(
    config: anyhow::Result<C>,
    run: impl FnOnce(C, Shutdown) -> F,
) -> anyhow::Result<T>
where
    F: Future<Output = anyhow::Result<T>>,
{
    let config = config?;
    let rt = crate::runtime().context("starting the tokio runtime")?;
    rt.block_on(async move {
        let shutdown = Shutdown::install()?;
        run(config, shutdown).await
    })
}

/// The error line of every kohonav binary, `error: msg: cause` on stderr, never a backtrace:
/// [`failed`] gives exit status 1, [`bad_arguments`] (a command line that does not parse) 2.
pub use kohonav_protocol::exit::{bad_arguments, failed};

/// Why a node's run ended, as its summary names it (`stop_reason`, snake case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// MISSION_COMPLETE: raised by the controller, obeyed by the driver.
    MissionComplete,
    /// STUCK: raised by the controller, obeyed by the driver.
    Stuck,
    /// OPERATOR_HALT, from whoever published it.
    OperatorHalt,
    /// FAULT (the driver stops on it).
    Fault,
    Sigint,
    Sigterm,
    /// The simulator's `--max-steps` was reached.
    MaxSteps,
    /// Every target captured, but no MISSION_COMPLETE within the simulator's finish timeout.
    WorldEmpty,
}

impl StopReason {
    /// The name in summaries and on stderr (`mission_complete`, `sigint`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::MissionComplete => Reason::MissionComplete.key(),
            StopReason::Stuck => Reason::Stuck.key(),
            StopReason::OperatorHalt => Reason::OperatorHalt.key(),
            StopReason::Fault => Reason::Fault.key(),
            StopReason::Sigint => "sigint",
            StopReason::Sigterm => "sigterm",
            StopReason::MaxSteps => "max_steps",
            StopReason::WorldEmpty => "world_empty",
        }
    }

    /// The stop a beacon asks of the driver: every reason but SENSOR_TIMEOUT (and unknown
    /// codes) halts it.
    pub fn from_beacon(code: u8) -> Option<StopReason> {
        match Reason::from_code(code)? {
            Reason::MissionComplete => Some(StopReason::MissionComplete),
            Reason::Stuck => Some(StopReason::Stuck),
            Reason::OperatorHalt => Some(StopReason::OperatorHalt),
            Reason::Fault => Some(StopReason::Fault),
            Reason::SensorTimeout => None,
        }
    }

    /// The stop a signal from [`Shutdown::recv`] (`"SIGINT"` or `"SIGTERM"`) causes.
    pub fn from_signal(signal: &str) -> StopReason {
        if signal == "SIGINT" {
            StopReason::Sigint
        } else {
            StopReason::Sigterm
        }
    }
}

/// A node's summary of its run: printed to stderr, and written as JSON by `--summary FILE`.
pub trait Summary: Serialize {
    /// What the node prints to stderr when it stops (no final newline).
    fn text(&self) -> String;
}

/// The end of a run: the summary's text on stderr and, with `json` (`--summary FILE`), the
/// summary as pretty JSON written atomically there.
pub fn report(summary: &impl Summary, json: Option<&Path>) -> anyhow::Result<()> {
    eprintln!("{}", summary.text());
    if let Some(path) = json {
        let bytes = serde_json::to_vec_pretty(summary).context("serialising the summary")?;
        fsutil::atomic_write(path, &bytes).context("writing the summary")?;
    }
    Ok(())
}

/// A `--NAME SECS` option as a duration: finite and in `0..=1e6`, else a clear message naming
/// the option (`name` without the dashes).
pub fn secs(name: &str, v: f64) -> anyhow::Result<Duration> {
    if !SECS.contains(v) {
        anyhow::bail!("--{name} must be a number of seconds in 0..=1e6, got {v}");
    }
    Ok(Duration::from_secs_f64(v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_msgs::Beacon;

    #[test]
    fn stop_reasons_are_named_as_serde_names_them() {
        for r in [
            StopReason::MissionComplete,
            StopReason::Stuck,
            StopReason::OperatorHalt,
            StopReason::Fault,
            StopReason::Sigint,
            StopReason::Sigterm,
            StopReason::MaxSteps,
            StopReason::WorldEmpty,
        ] {
            assert_eq!(
                serde_json::to_value(r).unwrap(),
                serde_json::json!(r.as_str())
            );
        }
        assert_eq!(
            StopReason::from_beacon(Beacon::MISSION_COMPLETE),
            Some(StopReason::MissionComplete)
        );
        assert_eq!(
            StopReason::from_beacon(Beacon::FAULT),
            Some(StopReason::Fault)
        );
        assert_eq!(StopReason::from_beacon(Beacon::SENSOR_TIMEOUT), None);
        assert_eq!(StopReason::from_beacon(200), None);
        assert_eq!(StopReason::from_signal("SIGINT"), StopReason::Sigint);
        assert_eq!(StopReason::from_signal("SIGTERM"), StopReason::Sigterm);
    }

    #[test]
    fn option_checks() {
        assert_eq!(secs("linger", 1.5).unwrap(), Duration::from_millis(1500));
        let e = secs("linger", -1.0).unwrap_err().to_string();
        assert!(e.starts_with("--linger must be a number of seconds"), "{e}");
        assert!(secs("linger", f64::NAN).is_err());
    }

    #[derive(Debug, clap::Parser)]
    #[command(name = "kohonav_test_node")]
    struct TestArgs {
        #[command(flatten)]
        dds: DdsArgs,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        lockstep: bool,
        #[arg(long)]
        out: std::path::PathBuf,
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        #[arg(long, default_value_t = 2.0, add = crate::params::POSITIVE_SECS)]
        sensor_timeout: f64,
        #[arg(long, hide = true)]
        secret: Option<u32>,
    }

    impl NodeArgs for TestArgs {
        fn dds_mut(&mut self) -> &mut DdsArgs {
            &mut self.dds
        }
    }

    fn parse_args(argv: &[&str]) -> Result<TestArgs, ParseError> {
        try_parse_from::<TestArgs>(
            "ctl",
            std::iter::once("kohonav_test_node").chain(argv.iter().copied()),
        )
    }

    #[test]
    fn ros_parameters_become_the_options_and_win() {
        let a = parse_args(&[
            "--seed",
            "5",
            "--out",
            "o",
            "--ros-args",
            "-p",
            "seed:=3",
            "-p",
            "sensor_timeout:=0.5",
        ])
        .unwrap();
        assert_eq!((a.seed, a.sensor_timeout), (3, 0.5), "the ROS value wins");
        // A required option from a parameter; a list; switches on and off.
        let a = parse_args(&[
            "--ros-args",
            "-p",
            "out:=/b",
            "-p",
            "topics:=[/robot/pose, /world/map]",
            "-p",
            "lockstep:=true",
        ])
        .unwrap();
        assert_eq!(a.out, std::path::PathBuf::from("/b"));
        assert_eq!(a.topics, ["/robot/pose", "/world/map"]);
        assert!(a.lockstep);
        let a = parse_args(&[
            "--lockstep",
            "--out",
            "o",
            "--ros-args",
            "-p",
            "lockstep:=false",
            "-p",
            "use_sim_time:=false",
        ])
        .unwrap();
        assert!(!a.lockstep, "false turns off the command line's switch");
        let a = parse_args(&["--out", "o", "--ros-args", "-p", "lockstep:=off"]).unwrap();
        assert!(!a.lockstep);
        // A value option gets a boolean word as written, a number as rcl reads it.
        let a = parse_args(&["--ros-args", "-p", "out:=off", "-p", "seed:=0x10"]).unwrap();
        assert_eq!((a.out.to_str(), a.seed), (Some("off"), 16));
        assert_eq!(a.dds.ros, RosSettings::default());
    }

    #[test]
    fn an_empty_string_parameter_keeps_the_default() {
        // As `ros2 launch` passes a launch argument left empty: in a parameter file, as ''.
        let dir = std::env::temp_dir().join(format!("kohonav_shell_empty_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    sensor_timeout: ''\n    topics: ''\n    lockstep: ''\n",
        )
        .unwrap();
        let f = f.to_str().unwrap();
        let a = parse_args(&["--out", "o", "--ros-args", "--params-file", f]).unwrap();
        let d = parse_args(&["--out", "o"]).unwrap();
        assert_eq!(
            (a.sensor_timeout, a.topics.clone(), a.lockstep),
            (d.sensor_timeout, d.topics, d.lockstep)
        );
        let a = parse_args(&["--out", "o", "--ros-args", "-p", "seed:=''"]).unwrap();
        assert_eq!(a.seed, d.seed);
        // Still a name the node must have.
        let e = parse_args(&["--out", "o", "--ros-args", "-p", "sed:=''"]).unwrap_err();
        assert!(e.to_string().contains("'sed' is not a parameter"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn parameter_files_match_the_name_after_ns_and_node() {
        let dir = std::env::temp_dir().join(format!("kohonav_shell_params_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(&f, "/**:\n  ros__parameters:\n    sensor_timeout: 3.5\n    not_mine: 1\n/r1/ctl2:\n  ros__parameters:\n    seed: 8\n/r2/ctl2:\n  ros__parameters:\n    seed: 9\n").unwrap();
        let f = f.to_str().unwrap();
        let a = parse_args(&[
            "--out",
            "o",
            "--ros-args",
            "-r",
            "__ns:=/r1",
            "-r",
            "__node:=ctl2",
            "--params-file",
            f,
            "-r",
            "robot/cmd_move:=cmd",
            "--log-level",
            "r1.ctl2:=debug",
            "-e",
            "/e",
        ])
        .unwrap();
        assert_eq!((a.seed, a.sensor_timeout), (8, 3.5));
        let ros = &a.dds.ros;
        assert_eq!(ros.node_name.as_deref(), Some("ctl2"));
        assert_eq!(ros.namespace.as_ref().unwrap().as_str(), "/r1");
        assert_eq!(ros.remaps.len(), 1);
        assert_eq!(ros.log_level, Some(log::LevelFilter::Debug));
        assert_eq!(ros.enclave.as_deref(), Some("/e"));
        let config = a.dds.resolve().unwrap();
        assert_eq!(config.namespace.as_str(), "/r1");
        assert_eq!(config.node_name("ctl"), "ctl2");
        assert_eq!(
            config.topic_name("ctl2", crate::topics::CMD_MOVE.path),
            "/r1/cmd"
        );
        // --namespace counts when no __ns is given; __ns wins over it.
        let a = parse_args(&[
            "--namespace",
            "r2",
            "--out",
            "o",
            "--ros-args",
            "-r",
            "__node:=ctl2",
            "--params-file",
            f,
        ])
        .unwrap();
        assert_eq!(a.seed, 9);
        let a = parse_args(&[
            "--namespace",
            "r2",
            "--out",
            "o",
            "--ros-args",
            "-r",
            "__ns:=/r1",
            "-r",
            "__node:=ctl2",
            "--params-file",
            f,
        ])
        .unwrap();
        assert_eq!(a.seed, 8);
        assert_eq!(a.dds.resolve().unwrap().namespace.as_str(), "/r1");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_parameters_are_refused_with_the_list() {
        let e = |argv: &[&str]| parse_args(argv).unwrap_err().to_string();
        let m = e(&["--out", "o", "--ros-args", "-p", "sede:=3"]);
        assert!(m.contains("'sede' is not a parameter of /ctl"), "{m}");
        assert!(
            m.contains("seed, lockstep, out, topics, sensor_timeout, use_sim_time"),
            "{m}"
        );
        assert!(!m.contains("secret") && !m.contains("namespace"), "{m}");
        let m = e(&["--out", "o", "--ros-args", "-p", "use_sim_time:=true"]);
        assert!(m.contains("use_sim_time:=true is not supported"), "{m}");
        let m = e(&["--out", "o", "--ros-args", "-p", "lockstep:=3"]);
        assert!(m.contains("it is a switch"), "{m}");
        let m = e(&["--out", "o", "--ros-args", "-p", "seed:=[1, 2]"]);
        assert!(m.contains("not a list"), "{m}");
        let m = e(&[
            "--out",
            "o",
            "--topics",
            "a",
            "--ros-args",
            "-p",
            "topics:=b",
        ]);
        assert!(m.contains("give the list once"), "{m}");
        let m = e(&["--out", "o", "--ros-args", "--frobnicate"]);
        assert!(m.contains("unknown ROS argument '--frobnicate'"), "{m}");
        let m = e(&["--out", "o", "--ros-args", "-p", "seed:=abc"]);
        assert!(
            m.contains("invalid value 'abc'"),
            "clap checks the value: {m}"
        );
        assert!(
            matches!(
                parse_args(&["--ros-args", "-p", "seed:=2"]),
                Err(ParseError::Clap(_))
            ),
            "--out is still required"
        );
        let help = parse_args(&["--help"]).unwrap_err().to_string();
        assert!(help.contains("--ros-args"), "{help}");
    }

    #[test]
    fn values_are_checked_against_their_ranges_and_kept_as_parameters() {
        let refused = |argv: &[&str]| match parse_args(argv) {
            Err(ParseError::Clap(e)) => {
                assert_eq!(e.kind(), ErrorKind::ValueValidation, "{e}");
                e.to_string()
            }
            other => panic!("{argv:?}: {other:?}"),
        };
        let m = refused(&["--out", "o", "--sensor-timeout", "0"]);
        assert!(
            m.contains(
                "invalid value '0' for '--sensor-timeout <SENSOR_TIMEOUT>': must be in (0, 1000000]"
            ),
            "{m}"
        );
        let m = refused(&["--out", "o", "--ros-args", "-p", "sensor_timeout:=-1"]);
        assert!(m.contains("invalid value '-1'"), "a ROS value too: {m}");
        let m = refused(&["--out", "o", "--seed", "18446744073709551615"]);
        assert!(m.contains("must be in 0..=9223372036854775807"), "{m}");
        let a = parse_args(&["--out", "o", "--ros-args", "-p", "seed:=3"]).unwrap();
        let p = &a.dds.parameters;
        assert_eq!(p.node(), "ctl");
        assert_eq!(p.value("seed"), Some(&params::Value::Integer(3)));
        assert_eq!(p.value("out"), Some(&params::Value::String("o".into())));
        assert_eq!(p.value("sensor_timeout"), Some(&params::Value::Double(2.0)));
        assert_eq!(p.value("topics"), Some(&params::Value::NotSet));
        assert_eq!(p.value("secret"), None, "hidden: no parameter");
    }

    #[derive(Serialize)]
    struct Done {
        steps: u64,
    }

    impl Summary for Done {
        fn text(&self) -> String {
            format!("done after {} steps", self.steps)
        }
    }

    #[test]
    fn report_writes_the_json() {
        let dir = std::env::temp_dir().join(format!("kohonav_node_shell_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("summary.json");
        report(&Done { steps: 7 }, Some(&path)).unwrap();
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(json, serde_json::json!({"steps": 7}));
        assert!(report(&Done { steps: 7 }, Some(&dir.join("no/such/dir/x.json"))).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
