//! `kohonav experiment`: Figure 5, N training runs per policy, as a table, JSON or SVG.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kohonav::experiment::{run_experiment, run_fleet_experiment};
use kohonav::{plot, report};

use super::args::RunsArgs;
use super::progress_bar;

#[derive(Args)]
pub struct ExperimentArgs {
    #[command(flatten)]
    runs: RunsArgs,
    /// Print the result as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Also draw Figure 5 to this SVG file (the fleet's, with --robots above 1).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Robots in each run's world, each with its own learner: above 1, Figure 5 for the fleet
    /// and for each robot (docs/algorithm.md, "Many robots in one world").
    #[arg(long, default_value_t = 1)]
    robots: u32,
}

pub fn experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    let mut config = args.runs.config()?;
    config.robots = args.robots;
    config.validate()?;
    let bar = progress_bar(
        u64::from(config.runs) * config.policies.len() as u64,
        "runs",
    );
    if config.robots > 1 {
        let outcomes = run_fleet_experiment(&config, &|| bar.inc(1))?;
        bar.finish_and_clear();
        if args.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&report::fleet_json(&config, &outcomes))?
            );
        } else {
            print!("{}", report::fleet_table(&config, &outcomes));
        }
        if let Some(path) = args.plot {
            let fleet: Vec<_> = outcomes.into_iter().map(|o| o.fleet).collect();
            std::fs::write(&path, plot::figure5_svg(&fleet, config.runs, config.seed))
                .with_context(|| format!("writing the plot to {}", path.display()))?;
            eprintln!("Figure 5 of the fleet drawn to {}", path.display());
        }
        return Ok(());
    }
    let outcomes = run_experiment(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::json(&config, &outcomes))?
        );
    } else {
        print!("{}", report::table(&config, &outcomes));
    }
    if let Some(path) = args.plot {
        std::fs::write(
            &path,
            plot::figure5_svg(&outcomes, config.runs, config.seed),
        )
        .with_context(|| format!("writing the plot to {}", path.display()))?;
        eprintln!("Figure 5 drawn to {}", path.display());
    }
    Ok(())
}
