//! `kohonav robustness`: the experiment's paired runs under unreliable sensors, per cell of a
//! σ × miss × swap grid.

use std::path::PathBuf;

use clap::Args;
use kohonav::experiment::{DEFAULT_STEP_CAP, ExperimentConfig};
use kohonav_protocol::WorldArgs;

use super::args::{PolicyList, ReadingArgs, parse_policies};
use super::{progress_bar, write_file};

#[derive(Args)]
pub struct RobustnessArgs {
    /// Policies, comma-separated, as for `experiment` (default all).
    #[arg(long, value_parser = parse_policies, default_value = "all")]
    policy: PolicyList,
    /// Independent training runs per policy per cell.
    #[arg(long, default_value_t = 1000)]
    runs: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Steps after which a run stops and is counted as capped.
    #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
    step_cap: u64,
    /// Distance noise's standard deviations, in cells.
    #[arg(long, value_delimiter = ',', default_value = "0,1,3")]
    sigma: Vec<f32>,
    /// Probabilities of a missed detection.
    #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.3")]
    miss: Vec<f32>,
    /// Probabilities of a wall/target swap.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    swap: Vec<f32>,
    #[command(flatten)]
    reading: ReadingArgs,
    #[command(flatten)]
    world: WorldArgs,
    /// Print the result as JSON instead of the tables.
    #[arg(long)]
    json: bool,
    /// Also draw the two panels (all 40, target 40) to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn robustness(args: RobustnessArgs) -> anyhow::Result<()> {
    use kohonav::robustness::{self, Grid};
    let (kinds, rules) = args.policy.load()?;
    let mut base = ExperimentConfig::new(kinds, args.runs, args.seed);
    base.step_cap = args.step_cap;
    args.world.apply(&mut base.world);
    base.params.kohonen = args.reading.params();
    base.params.rules = rules;
    base.validate()?;
    let grid = Grid {
        sigma: args.sigma,
        miss: args.miss,
        swap: args.swap,
    };
    grid.validate()?;
    let total = u64::from(base.runs) * base.policies.len() as u64 * grid.cells().len() as u64;
    let bar = progress_bar(total, "runs");
    let started = std::time::Instant::now();
    let cells = robustness::run_robustness(&base, &grid, &|| bar.inc(1))?;
    bar.finish_and_clear();
    eprintln!(
        "{} cells x {} policies x {} runs in {:.1} s",
        cells.len(),
        base.policies.len(),
        base.runs,
        started.elapsed().as_secs_f64()
    );
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&robustness::json(&base, &grid, &cells))?
        );
    } else {
        print!("{}", robustness::table(&base, &cells));
    }
    if let Some(path) = args.plot {
        write_file(&path, &robustness::svg(&base, &grid, &cells))?;
        eprintln!("robustness drawn to {}", path.display());
    }
    Ok(())
}
