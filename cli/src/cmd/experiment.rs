//! `kohonav experiment`: Figure 5, N training runs per policy, as a table, JSON or SVG.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kohonav::experiment::run_experiment;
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
    /// Also draw Figure 5 to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    let config = args.runs.config()?;
    let bar = progress_bar(
        u64::from(config.runs) * config.policies.len() as u64,
        "runs",
    );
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
