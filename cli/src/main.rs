//! `kohonav`: the command line (parsing and dispatch; each command is a module of `cmd/`).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use kohonav::experiment::DEFAULT_STEP_CAP;
use kohonav_protocol::WorldArgs;
use sim_world::SensorNoise;

mod cmd;

use cmd::args::{PolicyList, ReadingArgs, parse_policies};
use cmd::bag::BagCommand;
use cmd::diagnose::DiagnoseArgs;
use cmd::experiment::ExperimentArgs;
use cmd::launch::{LaunchArgs, LaunchFileCommand};
use cmd::network::NetworkCommand;
use cmd::robustness::RobustnessArgs;
use cmd::security::SecurityCommand;
use cmd::study::StudyCommand;
use cmd::sweep::SweepCommand;

/// Every subcommand that takes a number has `allow_negative_numbers` (clap's setting of a
/// command, for all its options and their flattened groups): without it `--linger -1` is
/// "unexpected argument '-1'" instead of the option's own range message.
#[derive(Parser)]
#[command(
    name = "kohonav",
    version,
    about = "A learning reactive robot after Dekker & Piggott (1995)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Figure 5: N training runs per policy, mean steps per target beside the paper's numbers.
    #[command(allow_negative_numbers = true)]
    Experiment(ExperimentArgs),
    /// The experiment's paired runs under unreliable sensors: all-40 and last-target steps per
    /// target for each policy in each cell of a σ × miss × swap grid.
    ///
    /// Run `r` of every policy in every cell sees the world of `RunSeeds::new(seed, r)` and
    /// draws its noise from that world seed's noise stream (the same numbers in every cell).
    #[command(allow_negative_numbers = true)]
    Robustness(RobustnessArgs),
    /// The experiment's paired runs, instrumented: why a policy needs the steps it needs.
    ///
    /// Per policy and per segment (a step belongs to the target hunted when it was taken; a run
    /// counts in a segment only if it captured all its targets; counts pooled over runs):
    /// 1 P(AHEAD | ahead sensor sees a target), per distance band d = 0, 1-5, 6-15, 16+ and
    /// overall, with the step counts. 2 Steps with no target ahead and a target on exactly one
    /// side: fractions that turned toward it, turned away, went AHEAD. 3 Steps with no target
    /// in sight, per target, and P(AHEAD) in them. 4 Collisions per target. 5 Dithers per target (a turn reversing
    /// the previous step's turn: L right after R or R right after L) and alternating runs per
    /// target (maximal runs of consecutive dithering turns L R L R..., of at least 4 turns,
    /// counted at their last turn). 6 Kohonen only: neurons that never won in the segment and
    /// in the run so far (mean over runs); per input class of x = scale_and_mask(readings)
    /// (target: a component > 0; wall: none > 0, one < 0; empty: all 0; and the left-only /
    /// right-only target states) the distinct winners (mean over runs with such a step) and
    /// the share of the class's steps won by each run's most used neuron (pooled).
    #[command(allow_negative_numbers = true)]
    Diagnose(DiagnoseArgs),
    /// The reproduction study: the Kohonen learner under the readings the paper admits.
    Study {
        #[command(subcommand)]
        what: StudyCommand,
    },
    /// Calibration sweeps for the values the paper leaves open.
    Sweep {
        #[command(subcommand)]
        what: SweepCommand,
    },
    /// One training run offline (run 0 of the seed), optionally saving the learned state.
    #[command(allow_negative_numbers = true)]
    Run {
        /// A policy name (kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed) or
        /// rules:FILE.
        #[arg(long, value_parser = parse_policies, default_value = "kohonen")]
        policy: PolicyList,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
        step_cap: u64,
        /// Write the learner's final state here (the controller's --state format).
        #[arg(long)]
        state_out: Option<PathBuf>,
        #[command(flatten)]
        reading: ReadingArgs,
        /// Unreliable sensors: `sigma=CELLS,miss=P,swap=Q` (any subset) or `off`; the run's
        /// readings are then those `kohonav_simulator --sensor-noise` publishes.
        #[arg(long, value_name = "SPEC", default_value = "off")]
        sensor_noise: SensorNoise,
        /// Robots in the one world, each with its own learner (robot rK's seeded with
        /// robot_seed(policy seed, K-1): docs/algorithm.md, "Many robots in one world"); the
        /// run of `kohonav_simulator --robots N`.
        #[arg(long, default_value_t = 1)]
        robots: u32,
    },
    /// Read recorded bags: what is in them, a learner over their sensor stream, a picture;
    /// recover the bag of a recorder that died.
    Bag {
        #[command(subcommand)]
        what: BagCommand,
    },
    /// Draw a saved Kohonen network like the paper's Figures 2-4.
    Network {
        #[command(subcommand)]
        what: NetworkCommand,
    },
    /// Draw the world of a seed (run 0) as text, or as SVG with --svg.
    #[command(allow_negative_numbers = true)]
    World {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        svg: Option<PathBuf>,
        #[command(flatten)]
        world: WorldArgs,
    },
    /// Start a node graph from a launch file in ROS 2's YAML format (launch/train.launch.yaml),
    /// wait for its end, stop the nodes in reverse order and report each node's exit.
    #[command(allow_negative_numbers = true)]
    Launch(LaunchArgs),
    /// Write a launch file in ROS 2's YAML format that `kohonav launch` and `ros2 launch` run
    /// (`fleet --robots N`: a fleet's node graph).
    LaunchFile {
        #[command(subcommand)]
        what: LaunchFileCommand,
    },
    /// DDS Security keystores (SROS2 layout) for the node stack: CA, governance, enclaves.
    Security {
        #[command(subcommand)]
        what: SecurityCommand,
    },
}

/// Rust starts with SIGPIPE ignored, so a write to a closed pipe (`kohonav … | head`) returns an
/// error and `println!` panics. A command-line tool should end quietly there, as the Unix tools
/// do: restore the default action, which ends the process on the signal.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> std::process::ExitCode {
    restore_sigpipe();
    match run(Cli::parse()) {
        Err(e) if cmd::launch::is_usage_error(&e) => kohonav_protocol::exit::bad_arguments(e),
        result => kohonav_protocol::exit::status(result),
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run {
            policy,
            seed,
            step_cap,
            state_out,
            reading,
            sensor_noise,
            robots,
        } => cmd::run::run_once(
            policy,
            seed,
            step_cap,
            state_out,
            &reading,
            sensor_noise,
            robots,
        ),
        Command::Bag { what } => cmd::bag::bag(what),
        Command::Network { what } => cmd::network::network(what),
        Command::Experiment(args) => cmd::experiment::experiment(args),
        Command::Diagnose(args) => cmd::diagnose::diagnose(args),
        Command::Robustness(args) => cmd::robustness::robustness(args),
        Command::Sweep { what } => cmd::sweep::sweep(what),
        Command::Study { what } => cmd::study::study(what),
        Command::Launch(args) => cmd::launch::launch(args),
        Command::LaunchFile { what } => cmd::launch::launch_file(what),
        Command::Security { what } => cmd::security::run(what),
        Command::World { seed, svg, world } => cmd::world::world(seed, svg, world),
    }
}

#[cfg(test)]
mod tests {
    use std::any::TypeId;

    use clap::CommandFactory;

    use super::Cli;

    /// Every option that takes a number reads `-1` as its value (its range check then refuses
    /// it with its own message), in every subcommand.
    #[test]
    fn numeric_options_take_negative_numbers() {
        let numeric = [
            TypeId::of::<u16>(),
            TypeId::of::<u32>(),
            TypeId::of::<u64>(),
            TypeId::of::<usize>(),
            TypeId::of::<f32>(),
            TypeId::of::<f64>(),
        ];
        let mut cmd = Cli::command();
        cmd.build();
        let mut todo = vec![cmd];
        let mut checked = 0;
        while let Some(c) = todo.pop() {
            for a in c.get_arguments() {
                let id = a.get_value_parser().type_id();
                if numeric.iter().any(|t| id == *t) {
                    assert!(
                        a.is_allow_negative_numbers_set(),
                        "kohonav {}: --{} would take -1 for a flag",
                        c.get_name(),
                        a.get_id()
                    );
                    checked += 1;
                }
            }
            todo.extend(c.get_subcommands().cloned());
        }
        assert!(checked > 30, "only {checked} numeric options found");
    }
}
