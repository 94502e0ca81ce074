//! Running a plan: its nodes started in order as `kohonav_supervisor` children, the end of
//! the launch (the module's rules), the stop in reverse order and the report.

use std::fmt;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use kohonav_supervisor::{Child, Grace};

use super::{Error, NodePlan, Plan, Result};

/// How a [`Launch`] runs its nodes.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where the executables are.
    pub bin_dir: PathBuf,
    /// Each node's stderr to `DIR/LABEL.log` and stdout to `DIR/LABEL.out` ([`NodePlan::label`]:
    /// `simulator.log`, a fleet's `r3.controller.log`); else inherited.
    pub log_dir: Option<PathBuf>,
    /// After a normal end, how long the other nodes get to stop by themselves.
    pub linger: Duration,
    /// How often the processes are looked at.
    pub poll: Duration,
}

impl Options {
    pub fn new(bin_dir: PathBuf) -> Options {
        Options {
            bin_dir,
            log_dir: None,
            linger: Duration::from_secs(3),
            poll: Duration::from_millis(50),
        }
    }
}

/// How a node ended.
pub use kohonav_supervisor::Exit as NodeExit;
/// Catches SIGINT and SIGTERM for the rest of the process (for the `kohonav launch` command).
pub use kohonav_supervisor::catch_interrupts;

/// Why a launch ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The named `on_exit: shutdown` node exited successfully.
    Shutdown(String),
    /// The named node failed.
    Failed(String),
    /// Every node exited.
    AllExited,
    Interrupted,
}

impl fmt::Display for End {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            End::Shutdown(n) => write!(f, "{n} exited"),
            End::Failed(n) => write!(f, "{n} failed"),
            End::AllExited => write!(f, "every node exited"),
            End::Interrupted => write!(f, "interrupted"),
        }
    }
}

/// The end of a launch and every node's exit, in start order.
#[derive(Debug, Clone)]
pub struct Report {
    pub end: End,
    pub nodes: Vec<NodeExit>,
}

impl Report {
    pub fn success(&self) -> bool {
        self.nodes.iter().all(NodeExit::ok)
    }

    pub fn node(&self, name: &str) -> Option<&NodeExit> {
        self.nodes.iter().find(|n| n.name == name)
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "launch: ended: {}", self.end)?;
        for n in &self.nodes {
            writeln!(f, "launch: {n}")?;
        }
        Ok(())
    }
}

/// The nodes of a plan, running. Dropping it kills whatever still runs (each [`Child`] does).
#[derive(Debug)]
pub struct Launch {
    processes: Vec<Child>,
    /// Per process, whether its exit ends the launch (`on_exit: shutdown`).
    shutdown_on_exit: Vec<bool>,
    options: Options,
}

impl Launch {
    /// Checks every executable and the log directory, then starts the nodes in order, each in
    /// its own process group (a Ctrl-C on the terminal reaches the launcher alone, which then
    /// stops them in order). If one cannot start, those already started are stopped.
    pub fn start(plan: &Plan, options: Options) -> Result<Launch> {
        plan.check_executables(&options.bin_dir)?;
        if let Some(dir) = &options.log_dir {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                node: "(all)".into(),
                what: format!("creating the log directory {}", dir.display()),
                source,
            })?;
        }
        let mut launch = Launch {
            processes: Vec::new(),
            shutdown_on_exit: Vec::new(),
            options,
        };
        for n in &plan.nodes {
            let p = launch.spawn(n)?;
            launch.processes.push(p);
            launch.shutdown_on_exit.push(n.shutdown_on_exit);
        }
        Ok(launch)
    }

    fn spawn(&self, n: &NodePlan) -> Result<Child> {
        use std::os::unix::process::CommandExt;
        let label = n.label();
        let spawn_error = |source| Error::Spawn {
            node: label.clone(),
            source,
        };
        let mut cmd = n.command(&self.options.bin_dir);
        cmd.process_group(0);
        if let Some(dir) = &self.options.log_dir {
            let (log, out) = (
                dir.join(format!("{label}.log")),
                dir.join(format!("{label}.out")),
            );
            kohonav_supervisor::log_to(&mut cmd, Some(&log), Some(&out)).map_err(spawn_error)?;
        }
        let grace = Grace {
            sigterm_after: n.sigterm_timeout,
            sigkill_after: n.sigkill_timeout,
        };
        Ok(Child::spawn(&label, &mut cmd)
            .map_err(spawn_error)?
            .with_grace(grace))
    }

    pub fn processes(&mut self) -> &mut [Child] {
        &mut self.processes
    }

    pub fn process(&mut self, name: &str) -> Option<&mut Child> {
        self.processes.iter_mut().find(|p| p.name == name)
    }

    /// Waits for the end of the launch (see the module's rules); `interrupted` is asked on
    /// every look.
    pub fn wait(&mut self, interrupted: &dyn Fn() -> bool) -> End {
        loop {
            if interrupted() {
                return End::Interrupted;
            }
            for (p, &shutdown) in self.processes.iter_mut().zip(&self.shutdown_on_exit) {
                let Some(status) = p.poll() else { continue };
                if !status.success() {
                    return End::Failed(p.name.clone());
                }
                if shutdown {
                    return End::Shutdown(p.name.clone());
                }
            }
            if self.processes.iter_mut().all(|p| p.poll().is_some()) {
                return End::AllExited;
            }
            std::thread::sleep(self.options.poll);
        }
    }

    /// Stops what still runs (after [`Options::linger`] if `end` is normal), last started first.
    pub fn shutdown(mut self, end: End) -> Report {
        if let End::Shutdown(_) = end {
            let until = Instant::now() + self.options.linger;
            while Instant::now() < until && self.processes.iter_mut().any(|p| p.poll().is_none()) {
                std::thread::sleep(self.options.poll);
            }
        }
        kohonav_supervisor::stop_in_order(self.processes.iter_mut().rev());
        Report {
            end,
            nodes: self.processes.iter().map(Child::exit).collect(),
        }
    }

    /// [`Launch::wait`], then [`Launch::shutdown`].
    pub fn run(mut self, interrupted: &dyn Fn() -> bool) -> Report {
        let end = self.wait(interrupted);
        self.shutdown(end)
    }
}
