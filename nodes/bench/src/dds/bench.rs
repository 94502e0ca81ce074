//! The runner of the `dds` benchmark's runs: a domain per run, waiting for a quiet machine,
//! the processes of a run (supervised children with their logs in the work directory), their
//! `RESULT {json}` lines.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use kohonav_supervisor::{Child, Signal};
use serde_json::Value;

use super::DdsArgs;

/// `kid`'s exit status within `timeout`, else an error naming it.
pub(super) fn exited(kid: &mut Child, timeout: Duration) -> Result<ExitStatus> {
    kid.wait_timeout(timeout)
        .ok_or_else(|| anyhow!("{} did not finish within {timeout:?}", kid.name))
}

/// SIGINT (unless it has exited), then [`exited`].
pub(super) fn interrupted(kid: &mut Child, timeout: Duration) -> Result<ExitStatus> {
    kid.signal(Signal::Int);
    exited(kid, timeout)
}

pub(super) struct Bench {
    pub(super) args: DdsArgs,
    pub(super) work: PathBuf,
    pub(super) bins: PathBuf,
    pub(super) next_domain: u16,
    pub(super) run_no: usize,
    /// Runs that started while the machine was busy, and the highest busy fraction seen.
    pub(super) busy_runs: usize,
    pub(super) max_busy: f64,
    pub(super) quiet_calls: usize,
    /// The keystore of the secured runs (made once, by [`Bench::make_keystore`]).
    pub(super) keystore: Option<PathBuf>,
    /// The ping-pong runs that hung and were run again.
    pub(super) hung: Vec<String>,
}

impl Bench {
    pub(super) fn domain(&mut self) -> u16 {
        // Each run its own domain: a peer of the previous run still leaving cannot interfere.
        self.next_domain = if self.next_domain >= 230 {
            100
        } else {
            self.next_domain + 1
        };
        self.next_domain
    }

    /// Waits (up to --wait-idle) until the machine is quiet; the busy fraction it started at.
    pub(super) fn quiet(&mut self) -> f64 {
        self.quiet_calls += 1;
        let end = Instant::now() + Duration::from_secs_f64(self.args.wait_idle.max(0.0));
        loop {
            let b = cpu_busy(Duration::from_millis(300));
            if b <= self.args.busy_max || Instant::now() >= end {
                if b > self.args.busy_max {
                    self.busy_runs += 1;
                }
                self.max_busy = self.max_busy.max(b);
                return b;
            }
        }
    }

    /// How many runs (of any kind) were timed.
    pub(super) fn run_no_runs(&self) -> usize {
        self.quiet_calls
    }

    pub(super) fn spawn(&mut self, name: &str, mut cmd: Command, domain: u16) -> Result<Child> {
        self.run_no += 1;
        let base = self.work.join(format!("{:03}-{name}", self.run_no));
        cmd.env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .stdin(Stdio::null());
        let (err, out) = (base.with_extension("err"), base.with_extension("out"));
        kohonav_supervisor::log_to(&mut cmd, Some(&err), Some(&out))?;
        Child::spawn(&format!("{name} ({})", base.display()), &mut cmd)
            .with_context(|| name.to_string())
    }

    pub(super) fn own(&self, args: &[String]) -> Result<Command> {
        let mut c = Command::new(std::env::current_exe()?);
        c.args(args);
        Ok(c)
    }

    /// The stderr log of the run just spawned under `name`.
    pub(super) fn err_log(&self, name: &str) -> PathBuf {
        self.work.join(format!("{:03}-{name}.err", self.run_no))
    }
}

/// Machine-wide CPU busy fraction (0..1) over `interval`, from /proc/stat.
pub(super) fn cpu_busy(interval: Duration) -> f64 {
    fn sample() -> Option<(u64, u64)> {
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let v: Vec<u64> = stat
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|x| x.parse().ok())
            .collect();
        let idle = v.get(3)? + v.get(4).copied().unwrap_or(0);
        Some((v.iter().sum(), idle))
    }
    let (Some((t1, i1)), Some((t2, i2))) = (sample(), {
        std::thread::sleep(interval);
        sample()
    }) else {
        return f64::NAN;
    };
    let dt = t2.saturating_sub(t1).max(1) as f64;
    1.0 - i2.saturating_sub(i1) as f64 / dt
}

/// The `RESULT {json}` line of a run's stdout.
pub(super) fn result_line(work: &Path, run_no: usize, name: &str) -> Result<Value> {
    let path = work.join(format!("{run_no:03}-{name}.out"));
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let line = text
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("RESULT "))
        .ok_or_else(|| anyhow!("no RESULT line in {}", path.display()))?;
    Ok(serde_json::from_str(line)?)
}
