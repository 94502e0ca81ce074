//! `kohonav diagnose`: the experiment's paired runs, instrumented.

use clap::Args;

use super::args::RunsArgs;
use super::progress_bar;

#[derive(Args)]
pub struct DiagnoseArgs {
    #[command(flatten)]
    runs: RunsArgs,
    /// Print the result as JSON instead of the tables.
    #[arg(long)]
    json: bool,
}

pub fn diagnose(args: DiagnoseArgs) -> anyhow::Result<()> {
    use kohonav::diagnose;
    let config = args.runs.config()?;
    let bar = progress_bar(
        u64::from(config.runs) * config.policies.len() as u64,
        "runs",
    );
    let diagnoses = diagnose::run_diagnosis(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&diagnose::json(&config, &diagnoses))?
        );
    } else {
        print!("{}", diagnose::table(&config, &diagnoses));
    }
    Ok(())
}
