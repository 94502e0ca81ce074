//! What every kohonav node does around its own loop, written once: the process's start and
//! end ([`main`]: logging, the tokio runtime, the SIGINT / SIGTERM handlers, the exit status),
//! why a run stopped ([`StopReason`]), the summary at the end ([`report`]) and the checks of
//! the options every node shares ([`secs`], [`check_seed`]; their ranges are the parameters'
//! ranges of [`crate::params`]).
//!
//! A node's `main.rs` parses its clap `Args` (whose `default_value`s are the only place the
//! defaults are written), builds its `Config` from them and hands both to [`main`]:
//!
//! ```text
//! fn main() -> std::process::ExitCode {
//!     let config = Config::from_args(Args::parse());
//!     kohonav_node::shell::main("kohonav_controller", config, kohonav_controller::run)
//! }
//! ```

use std::future::Future;
use std::path::Path;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use kohonav_protocol::beacon::Reason;
use serde::Serialize;

use crate::params::{COUNT, SECS};
use crate::shutdown::Shutdown;
use crate::{fsutil, logging};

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

/// `--seed` is declared as a ROS integer parameter, so it must fit an `i64`.
pub fn check_seed(seed: u64) -> anyhow::Result<()> {
    if !COUNT.contains(seed) {
        anyhow::bail!(
            "--seed {seed} is too large: it must fit a ROS integer parameter (at most {})",
            i64::MAX
        );
    }
    Ok(())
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
        assert!(check_seed(i64::MAX as u64).is_ok());
        let e = check_seed(u64::MAX).unwrap_err().to_string();
        assert!(
            e.contains("--seed 18446744073709551615 is too large"),
            "{e}"
        );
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
