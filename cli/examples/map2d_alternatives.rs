//! The 2-D map's alternatives on paired runs (docs/calibration/kohonen_2d.md): the chain, the
//! 16×16 map started across the diagonal plane or as the folded chain, r_a on the grid as the
//! same number of neurons (3), one step more (4), or the chain's distance (12).
//!
//!     cargo run --release -p kohonav --example map2d_alternatives -- SEED RUNS
//!
//! Per alternative: the Figure 5 segments (mean ± 95% interval over the runs that finished
//! them), capped runs, the median over runs of steps per target (a capped run counting as the
//! worst) and the mean steps per run (a capped run counting its cap).

use anyhow::Context;
use kohonav::experiment::{ExperimentConfig, Summary, paired_runs};
use learners::kohonen::{GridInit, GridRadii, KohonenParams, Topology};
use learners::training::run_in;
use learners::{KohonenLearner, PolicyKind};
use sim_world::World;
use sim_world::rng::rng_from_seed;

fn main() -> anyhow::Result<()> {
    let arg = |i: usize| std::env::args().nth(i).context("usage: SEED RUNS");
    let seed: u64 = arg(1)?.parse().context("SEED")?;
    let runs: u32 = arg(2)?.parse().context("RUNS")?;
    let base = KohonenParams::default();
    let grid = |init, radii| {
        base.with_topology(Topology::Grid {
            side: 16,
            init,
            radii,
        })
    };
    let mut ra4 = grid(GridInit::Plane, GridRadii::SameNeurons);
    // 23 chain units hold 45 neurons: the grid disc of radius 4.
    ra4.activity_radius = 23.0;
    let alternatives = [
        ("chain (kohonen)", base.clone()),
        (
            "plane, same neurons",
            grid(GridInit::Plane, GridRadii::SameNeurons),
        ),
        (
            "snake, same neurons (kohonen-2d)",
            grid(GridInit::Snake, GridRadii::SameNeurons),
        ),
        ("plane, same neurons, r_a -> 4", ra4),
        (
            "plane, same distance",
            grid(GridInit::Plane, GridRadii::SameDistance),
        ),
    ];
    let config = ExperimentConfig::new(vec![PolicyKind::Kohonen], runs, seed);
    println!(
        "{runs} runs, seed {seed}: targets 1-5 | 6-35 | 36-40 | 40 | all 40 | capped | median steps/target | mean steps/run"
    );
    for (name, params) in alternatives {
        let out = paired_runs(&config, &|| {}, |_, seeds| {
            let mut world = World::generate(&config.world, &mut rng_from_seed(seeds.world))?;
            let mut k = KohonenLearner::new(params.clone(), seeds.policy)?;
            Ok(run_in(&mut world, &mut k, config.step_cap))
        })?;
        let runs = &out[0].1;
        let s = Summary::of(runs, 40);
        let mut per_run: Vec<f64> = runs
            .iter()
            .map(|r| {
                if r.capped {
                    f64::INFINITY
                } else {
                    r.total_steps as f64 / 40.0
                }
            })
            .collect();
        per_run.sort_by(f64::total_cmp);
        let cells: Vec<String> = s
            .segments
            .iter()
            .map(|e| e.map_or("-".into(), |e| format!("{:.1} ± {:.1}", e.mean, e.ci95)))
            .collect();
        println!(
            "{name:34} | {} | {} | {:.2} | {:.0}",
            cells.join(" | "),
            s.capped_runs,
            per_run[per_run.len() / 2],
            s.total_steps as f64 / runs.len() as f64
        );
    }
    Ok(())
}
