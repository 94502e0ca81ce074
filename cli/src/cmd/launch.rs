//! `kohonav launch`: the command line of the launcher (the launcher itself is
//! `kohonav::launch`).

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct LaunchArgs {
    /// The launch file.
    file: PathBuf,
    /// Launch arguments, as NAME:=VALUE.
    #[arg(value_name = "NAME:=VALUE")]
    args: Vec<String>,
    /// Each node's stderr to DIR/LABEL.log and stdout to DIR/LABEL.out (default: this
    /// terminal); LABEL is the node's name after its namespace, dotted: simulator,
    /// r3.controller.
    #[arg(long, value_name = "DIR")]
    log_dir: Option<PathBuf>,
    /// Where the node executables are. Without it, each node's package as `ros2 run` finds it
    /// in the ament index (AMENT_PREFIX_PATH: lib/PKG/EXEC), else this kohonav's own directory.
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// After the shutdown node's normal exit, seconds the others get to stop by themselves.
    #[arg(long, value_name = "SECS", default_value_t = 3.0)]
    linger: f64,
    /// Start only these nodes (comma-separated names or labels, r2.controller), in the file's
    /// order.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    nodes: Vec<String>,
    /// Print each node's command line and start nothing.
    #[arg(long)]
    dry_run: bool,
}

/// `kohonav launch`: exit status 0 when every node exited cleanly, 1 when one failed (or had
/// to be killed), 130 after Ctrl-C; 2 for a `param:` the node does not declare
/// ([`is_usage_error`]), before anything starts.
pub fn launch(a: LaunchArgs) -> anyhow::Result<()> {
    use kohonav::launch::{
        AmentIndex, Launch, LaunchFile, Options, catch_interrupts, parse_override,
    };
    if !(a.linger.is_finite() && a.linger >= 0.0) {
        anyhow::bail!(
            "--linger must be a number of seconds >= 0, got {}",
            a.linger
        );
    }
    let file = LaunchFile::read(&a.file)?;
    let overrides = a
        .args
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut plan = file
        .plan(&overrides)
        .with_context(|| format!("in {}", a.file.display()))?;
    if !a.nodes.is_empty() {
        let names: Vec<&str> = a.nodes.iter().map(String::as_str).collect();
        plan = plan.only(&names)?;
    }
    let bin_dir = match a.bin_dir {
        Some(d) => d,
        None => {
            plan.use_installed(&AmentIndex::from_env());
            std::env::current_exe()?
                .parent()
                .context("the directory of this kohonav")?
                .to_path_buf()
        }
    };
    if a.dry_run {
        plan.check_executables(&bin_dir)?;
        for n in &plan.nodes {
            println!("{}: {}", n.label(), n.display(&bin_dir));
        }
        return Ok(());
    }
    // Which build runs: an installed package's (colcon) or this kohonav's own directory's.
    for n in &plan.nodes {
        let from = if n.installed.is_some() {
            "ament index"
        } else {
            "binary directory"
        };
        eprintln!(
            "launch: {}: {} ({from})",
            n.label(),
            n.executable(&bin_dir).display()
        );
    }
    let mut options = Options::new(bin_dir);
    options.log_dir = a.log_dir;
    options.linger = std::time::Duration::from_secs_f64(a.linger);
    let interrupted = catch_interrupts();
    let launch = Launch::start(&plan, options)?;
    let report = launch.run(&interrupted);
    eprint!("{report}");
    if interrupted() {
        std::process::exit(130);
    }
    if !report.success() {
        std::process::exit(1);
    }
    Ok(())
}

/// A launch file mistake reported as a usage error, exit status 2 (a `param:` name the node
/// does not declare); any other error of the launcher is exit status 1.
pub fn is_usage_error(e: &anyhow::Error) -> bool {
    e.downcast_ref::<kohonav::launch::Error>()
        .is_some_and(kohonav::launch::Error::is_usage)
}

#[derive(Subcommand)]
pub enum LaunchFileCommand {
    /// The node graph of a fleet of N robots in one world: one recorder, N controllers
    /// (/rK/controller, each its own process) and the fleet simulator (`kohonav_simulator
    /// --robots N`), with launch/train.launch.yaml's arguments (lockstep only). ROS 2's YAML
    /// launch has no loops, so the file for N is written out; run it with `kohonav launch FILE
    /// domain:=D run_dir:=DIR` or `ros2 launch FILE domain:=D run_dir:=DIR`.
    #[command(allow_negative_numbers = true)]
    Fleet {
        /// Robots in the fleet (2 or more; one robot is launch/train.launch.yaml).
        #[arg(long, value_name = "N")]
        robots: u32,
        /// Write the file here (atomically) instead of to stdout.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
}

/// `kohonav launch-file`.
pub fn launch_file(what: LaunchFileCommand) -> anyhow::Result<()> {
    match what {
        LaunchFileCommand::Fleet { robots, out } => {
            let text = kohonav::launch::fleet_file(robots).map_err(anyhow::Error::msg)?;
            match out {
                Some(path) => kohonav_bag::atomic::atomic_write(&path, text.as_bytes())
                    .with_context(|| format!("writing {}", path.display()))?,
                None => print!("{text}"),
            }
            Ok(())
        }
    }
}
