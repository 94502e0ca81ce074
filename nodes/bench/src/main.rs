//! `kohonav_bench dds`: how fast the node stack runs over DDS on this machine.
//!
//!   cargo run --release -p kohonav_bench -- dds [--reps 5] [--steps 4000] [--rclpy-steps 2000]
//!
//! One invocation measures, with medians over `--reps` repetitions:
//! 1. the Rust↔Rust ping-pong of one small message (two processes, set up as the nodes are):
//!    the floor of one exchange; a step's exchange with no work in it (outcome, three readings
//!    and the pose out on the protocol's topics, one move back): the floor of a step; and the
//!    exchange with 2..5 replies per request, so the slope is what each extra message costs;
//! 2. lockstep steps/s of `kohonav_simulator` + `kohonav_controller` (fixed and kohonen);
//! 3. the same loop with the rclpy controller `tests/py/fixed_controller.py`;
//! 4. the recorder recording the lockstep run: recorded vs published per topic;
//! 5. the cost of DDS Security: the ping-pong, the step exchange and the Rust lockstep loop
//!    (fixed) again with every participant secured (a keystore made with `kohonav security`
//!    in the work directory), in the same repetitions, and the secured/unsecured ratios.
//!
//! `kohonav_bench fleet` (see `fleet.rs`) is the scale curve: 1 to 64 robots, one fleet
//! simulator or a stack per robot, the cost per robot.
//!
//! `kohonav_bench soak --minutes M` (see `soak.rs`) runs the stack for M minutes and checks
//! the nodes' resident memory, the step-rate trend and the recorder's loss.
//!
//! It opens DDS only inside a loopback-only network namespace: started anywhere else it
//! re-executes itself through `launch_scripts/netns.sh`, and refuses to run if that is not
//! possible. The other subcommands are the benchmark's own peer processes.

mod dds;
mod fleet;
mod pingpong;
mod probe;
mod soak;
mod stats;

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "kohonav_bench",
    about = "Benchmarks of the kohonav node stack over DDS"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Steps/s over DDS (Rust and rclpy controllers), the ping-pong floor, recorder loss.
    #[command(allow_negative_numbers = true)]
    Dds(dds::DdsArgs),
    /// A long lockstep run (simulator + controller + recorder): RSS, step-rate trend, loss.
    #[command(allow_negative_numbers = true)]
    Soak(soak::SoakArgs),
    /// The scale curve: N robots (one fleet simulator, or a stack each), cost per robot.
    #[command(allow_negative_numbers = true)]
    Fleet(fleet::FleetArgs),
    /// Peer process: answers /bench/cmd with `fan` replies, or with `--step` a Move on
    /// /robot/cmd_move with a step's messages (started by `dds`).
    #[command(hide = true, allow_negative_numbers = true)]
    PongServer {
        #[arg(long)]
        domain: u16,
        #[arg(long, default_value_t = 1)]
        fan: usize,
        #[arg(long)]
        step: bool,
        /// Secured from the environment, as a node (see pingpong.rs).
        #[arg(long)]
        secure: bool,
    },
    /// Peer process: an instrumented Rust controller (fixed behaviour) for the lockstep loop,
    /// prints `RESULT {json}` with where a step's time goes.
    #[command(hide = true, allow_negative_numbers = true)]
    ProbeController {
        #[arg(long)]
        domain: u16,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Stop after this many seconds without input.
        #[arg(long, default_value_t = 2.0)]
        idle: f64,
    },
    /// Peer process: times round trips against `pong-server`, prints `RESULT {json}`.
    #[command(hide = true, allow_negative_numbers = true)]
    PingClient {
        #[arg(long)]
        domain: u16,
        #[arg(long, default_value_t = 1)]
        fan: usize,
        #[arg(long)]
        step: bool,
        /// Secured from the environment, as a node (see pingpong.rs).
        #[arg(long)]
        secure: bool,
        #[arg(long, default_value_t = 300)]
        warmup: usize,
        #[arg(long, default_value_t = 2000)]
        n: usize,
    },
}

/// Whether this process's network namespace has no interface but `lo`.
pub fn loopback_only() -> bool {
    std::fs::read_to_string("/proc/net/dev")
        .map(|dev| {
            dev.lines()
                .skip(2)
                .filter_map(|l| l.split(':').next())
                .all(|n| n.trim() == "lo")
        })
        .unwrap_or(false)
}

/// The repository root (for launch_scripts/, tests/py/ and the venv).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap_or_else(|_| PathBuf::from("."))
}

/// A fresh work directory (`work_dir`, else `target/<default>`) and the directory of the node
/// binaries (`bin_dir`, else this binary's own).
pub fn work_and_bins(
    work_dir: &Option<PathBuf>,
    default: &str,
    bin_dir: &Option<PathBuf>,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    use anyhow::Context;
    let work = work_dir
        .clone()
        .unwrap_or_else(|| repo_root().join("target").join(default));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let bins = match bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("binary directory")?
            .to_path_buf(),
    };
    Ok((work, bins))
}

/// `--bin-dir`, when given, must be a directory (checked before the namespace: a mistake in
/// the arguments is reported as it is, without a re-execution).
pub fn check_bin_dir(bin_dir: &Option<PathBuf>) -> Result<()> {
    if let Some(d) = bin_dir
        && !d.is_dir()
    {
        bail!("--bin-dir {}: no such directory", d.display());
    }
    Ok(())
}

/// Re-executes this command inside `launch_scripts/netns.sh` unless already loopback-only.
fn ensure_loopback_namespace() -> Result<()> {
    if loopback_only() {
        return Ok(());
    }
    if std::env::var("KOHONAV_NETNS").as_deref() == Ok("1") {
        bail!(
            "refusing to run: KOHONAV_NETNS=1 but this network namespace has interfaces besides lo"
        );
    }
    let netns = repo_root().join("launch_scripts/netns.sh");
    if !netns.exists() {
        bail!(
            "refusing to run outside a loopback-only network namespace, and {} is missing",
            netns.display()
        );
    }
    eprintln!(
        "kohonav_bench: not in a loopback-only network namespace; re-running inside {}",
        netns.display()
    );
    let exe = std::env::current_exe()?;
    let status = std::process::Command::new(&netns)
        .arg(exe)
        .args(std::env::args_os().skip(1))
        .status()?;
    std::process::exit(status.code().unwrap_or(1));
}

/// The peers run on the nodes' runtime, so they pay what a node pays.
fn runtime() -> Result<tokio::runtime::Runtime> {
    Ok(kohonav_node::runtime()?)
}

fn main() -> std::process::ExitCode {
    kohonav_protocol::exit::status(run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    match &cli.command {
        Cmd::Dds(args) => args.check()?,
        Cmd::Soak(args) => args.check()?,
        Cmd::Fleet(args) => args.check()?,
        Cmd::PongServer { .. } | Cmd::ProbeController { .. } | Cmd::PingClient { .. } => {}
    }
    // Every subcommand opens DDS.
    ensure_loopback_namespace()?;
    if let Cmd::PongServer { .. } | Cmd::PingClient { .. } = cli.command {
        // As a node: DDS's errors (a failed handshake, a dropped message) in the peer's log.
        kohonav_node::logging::init("kohonav_bench");
    }
    match cli.command {
        Cmd::Dds(args) => dds::run(args),
        Cmd::Soak(args) => soak::run(args),
        Cmd::Fleet(args) => fleet::run(args),
        Cmd::PongServer {
            domain,
            fan,
            step,
            secure,
        } => runtime()?.block_on(pingpong::server(
            domain,
            pingpong::Shape::new(fan, step)?,
            secure,
        )),
        Cmd::ProbeController { domain, seed, idle } => {
            let r = runtime()?.block_on(probe::controller(
                domain,
                seed,
                std::time::Duration::from_secs_f64(idle),
            ))?;
            println!("RESULT {r}");
            Ok(())
        }
        Cmd::PingClient {
            domain,
            fan,
            step,
            secure,
            warmup,
            n,
        } => {
            let shape = pingpong::Shape::new(fan, step)?;
            let (rtts, enclave) =
                runtime()?.block_on(pingpong::client(domain, shape, secure, warmup, n))?;
            let s = stats::Summary::of(&rtts);
            println!(
                "RESULT {}",
                serde_json::json!({"shape": shape.name(), "n": rtts.len(), "median_us": s.median, "p90_us": s.p90, "p99_us": s.p99, "min_us": s.min, "max_us": s.max, "mean_us": s.mean, "enclave": enclave})
            );
            Ok(())
        }
    }
}
