//! `kohonav bag info|evaluate|plot|recover`: reading recorded bags.

use std::path::PathBuf;

use clap::Subcommand;
use sim_world::RunSeeds;

use super::args::{PolicyList, ReadingArgs, parse_policies};
use super::write_file;

#[derive(Subcommand)]
pub enum BagCommand {
    /// Topics, types, counts, duration, steps, captures, collisions, per-target steps, beacons.
    Info {
        /// A bag directory (metadata.yaml + .mcap) or a bare .mcap file.
        bag: PathBuf,
        #[arg(long)]
        json: bool,
        /// Only this robot of a fleet bag (`r3` or `/r3`); default: the fleet's totals and
        /// each robot's.
        #[arg(long)]
        robot: Option<String>,
    },
    /// Run a learner over the bag's sensor and outcome stream, without DDS, and compare its
    /// moves with the recorded ones.
    #[command(allow_negative_numbers = true)]
    Evaluate {
        bag: PathBuf,
        /// A policy name (kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed) or
        /// rules:FILE.
        #[arg(long, value_parser = parse_policies, default_value = "kohonen")]
        policy: PolicyList,
        /// The seed the recorded controller ran with (its policy seed is run 0's).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Start from this saved learner state instead of a fresh learner.
        #[arg(long)]
        state: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        /// One robot of a fleet bag: its namespace (`r3` or `/r3`). A bag of one robot needs
        /// none.
        #[arg(long)]
        robot: Option<String>,
        #[command(flatten)]
        reading: ReadingArgs,
    },
    /// The world map with the trajectory, captures and collisions, and steps per target.
    Plot {
        bag: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// One robot of a fleet bag: its namespace (`r3` or `/r3`). A bag of one robot needs
        /// none.
        #[arg(long)]
        robot: Option<String>,
    },
    /// Complete the bag of a recorder that died (kill -9, power loss): keep every message of
    /// every complete chunk, drop the incomplete trailing one, write summary, index and
    /// metadata.yaml. A complete bag is left as it is.
    Recover {
        /// The bag directory (metadata.yaml, if any, and one .mcap file).
        bag: PathBuf,
        /// Also print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

pub fn bag(what: BagCommand) -> anyhow::Result<()> {
    use kohonav::bag;
    match what {
        BagCommand::Info {
            bag: path,
            json,
            robot,
        } => {
            let info = bag::info(&path, robot.as_deref())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print!("{}", bag::info_text(&info));
            }
        }
        BagCommand::Evaluate {
            bag: path,
            policy,
            seed,
            state,
            json,
            robot,
            reading,
        } => {
            let (kind, rules) = policy.single()?;
            let learner = match state {
                Some(file) => learners::state::load(&file, Some(kind))?,
                None => learners::AnyPolicy::new(
                    kind,
                    &reading.policy_params(rules),
                    RunSeeds::new(seed, 0).policy,
                )?,
            };
            let bag = bag::open_robot(&path, robot.as_deref())?;
            let e = bag::evaluate(&bag, learner)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&e)?);
            } else {
                println!(
                    "{}: {} steps, agreement with the recorded moves {}/{} = {:.4}",
                    e.policy, e.steps, e.agreed, e.compared, e.agreement
                );
                if let Some(step) = e.first_disagreement {
                    println!("first disagreement at step {step}");
                }
                if let (Some(all), Some(seen), Some(none)) = (
                    e.mean_winner_value,
                    e.mean_winner_value_target_seen,
                    e.mean_winner_value_no_target,
                ) {
                    println!(
                        "mean state value of the winner: {all:.3} (target seen {seen:.3}, none seen {none:.3})"
                    );
                }
            }
        }
        BagCommand::Plot {
            bag: path,
            out,
            robot,
        } => {
            let bag = bag::open_robot(&path, robot.as_deref())?;
            let title = match &robot {
                Some(r) => format!("{} ({r})", path.display()),
                None => format!("{}", path.display()),
            };
            write_file(&out, &kohonav::bag_plot::bag_svg(&bag, &title)?)?;
            eprintln!("run drawn to {}", out.display());
        }
        BagCommand::Recover { bag: path, json } => {
            let r = kohonav_bag::recover::recover(&path)?;
            eprint!("{}", r.text());
            if json {
                println!("{}", r.json());
            }
        }
    }
    Ok(())
}
