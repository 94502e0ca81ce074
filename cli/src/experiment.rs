//! N independent training runs per policy, in parallel, summarised as the paper's Figure 5.

use learners::training::{FleetResult, RunResult, run_fleet, run_in};
use learners::{AnyPolicy, PolicyKind, PolicyParams};
use rayon::prelude::*;
use serde::Serialize;
use sim_world::rng::{rng_from_seed, robot_seed};
use sim_world::{RunSeeds, SensorNoise, World, WorldConfig};

use crate::paper::{SEGMENTS, paper_segments};
use crate::stats::{Estimate, Plausibility, plausibility};

/// Steps after which a run is stopped and counted as capped.
pub const DEFAULT_STEP_CAP: u64 = 100_000;

/// The paper averaged 10 training runs; plausibility draws subsets of that size...
pub const PAPER_RUNS: usize = 10;
/// ...this many times.
pub const PLAUSIBILITY_DRAWS: u32 = 20_000;

#[derive(Debug, Clone)]
pub struct ExperimentConfig {
    pub policies: Vec<PolicyKind>,
    pub runs: u32,
    pub seed: u64,
    pub step_cap: u64,
    pub world: WorldConfig,
    /// Noise on what the robot's sensors report (none by default).
    pub sensor_noise: SensorNoise,
    pub params: PolicyParams,
    /// Robots in each run's world, each with its own learner (1: the paper's one robot).
    pub robots: u32,
}

impl ExperimentConfig {
    pub fn new(policies: Vec<PolicyKind>, runs: u32, seed: u64) -> ExperimentConfig {
        ExperimentConfig {
            policies,
            runs,
            seed,
            step_cap: DEFAULT_STEP_CAP,
            world: WorldConfig::default(),
            sensor_noise: SensorNoise::NONE,
            params: PolicyParams::default(),
            robots: 1,
        }
    }

    /// Every check that can fail, before any run starts.
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.runs > 0, "--runs must be at least 1");
        anyhow::ensure!(!self.policies.is_empty(), "no policy chosen");
        anyhow::ensure!(self.step_cap > 0, "--step-cap must be at least 1");
        anyhow::ensure!(
            (1..=sim_world::MAX_ROBOTS).contains(&self.robots),
            "--robots must be 1..={}, got {}",
            sim_world::MAX_ROBOTS,
            self.robots
        );
        self.world.validate()?;
        self.sensor_noise.validate()?;
        self.params.validate()?;
        Ok(())
    }
}

/// All runs of one policy, in run order, and their summary.
#[derive(Debug, Clone)]
pub struct PolicyOutcome {
    pub kind: PolicyKind,
    pub runs: Vec<RunResult>,
    pub summary: Summary,
    /// How often 10 of these runs average at or below the paper's figure for this policy.
    pub plausibility: Option<Plausibility>,
}

/// One run's mean steps per target in each of [`SEGMENTS`]; `None` for a segment it did not
/// finish (a capped run) or that the world's target count does not reach.
pub fn segment_means(run: &RunResult, targets: usize) -> [Option<f64>; 5] {
    SEGMENTS.map(|seg| {
        let (lo, hi) = seg.range(targets)?;
        (run.steps_per_target.len() >= hi)
            .then(|| run.steps_per_target[lo..hi].iter().sum::<u64>() as f64 / (hi - lo) as f64)
    })
}

/// The plausibility of the paper's Figure 5 column for `kind` under `runs`: subsets of
/// [`PAPER_RUNS`] runs, [`PLAUSIBILITY_DRAWS`] draws from a stream of its own derived from
/// `seed`. `None` below 10 runs, or when the world has fewer targets than the paper's 40.
pub fn paper_plausibility(
    kind: PolicyKind,
    runs: &[RunResult],
    targets: usize,
    seed: u64,
) -> Option<Plausibility> {
    let paper = paper_segments(kind);
    if targets < 40 {
        return None;
    }
    let per_run: Vec<[Option<f64>; 5]> = runs.iter().map(|r| segment_means(r, targets)).collect();
    // "plausibl" in ASCII: the draws' stream, apart from every run's.
    let stream = seed ^ 0x706c_6175_7369_626c;
    plausibility(&per_run, &paper, PAPER_RUNS, PLAUSIBILITY_DRAWS, stream)
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Mean steps for the k-th target over the runs that captured it.
    pub mean_steps_per_target: Vec<f64>,
    /// Per segment of [`SEGMENTS`]: the mean over runs of each run's own segment mean.
    pub segments: Vec<Option<Estimate>>,
    pub capped_runs: usize,
    pub total_steps: u64,
}

impl Summary {
    pub fn of(runs: &[RunResult], targets: usize) -> Summary {
        let mean_steps_per_target = (0..targets)
            .map(|k| {
                let xs: Vec<f64> = runs
                    .iter()
                    .filter_map(|r| r.steps_per_target.get(k))
                    .map(|&s| s as f64)
                    .collect();
                if xs.is_empty() {
                    f64::NAN
                } else {
                    xs.iter().sum::<f64>() / xs.len() as f64
                }
            })
            .collect();
        // A run counts in a segment only if it captured every target of the segment.
        let per_run: Vec<[Option<f64>; 5]> =
            runs.iter().map(|r| segment_means(r, targets)).collect();
        let segments = (0..SEGMENTS.len())
            .map(|k| Estimate::of(&per_run.iter().filter_map(|r| r[k]).collect::<Vec<f64>>()))
            .collect();
        Summary {
            mean_steps_per_target,
            segments,
            capped_runs: runs.iter().filter(|r| r.capped).count(),
            total_steps: runs.iter().map(|r| r.total_steps).sum(),
        }
    }

    /// The mean of each segment, NaN where no run finished it.
    pub fn segment_means(&self) -> Vec<f64> {
        self.segments
            .iter()
            .map(|e| e.map_or(f64::NAN, |e| e.mean))
            .collect()
    }

    /// The segment estimate by key (`first_5`, `all_40`, ...).
    pub fn segment(&self, key: &str) -> Option<Estimate> {
        SEGMENTS
            .iter()
            .position(|s| s.key == key)
            .and_then(|i| self.segments[i])
    }
}

/// The line that says a table was measured with noisy sensors; `None` without noise.
pub fn noise_note(config: &ExperimentConfig) -> Option<String> {
    (!config.sensor_noise.is_off()).then(|| {
        format!(
            "Sensor noise: {} (distance σ in cells, missed detections, wall/target swapped; on what the robot is told, never on the world)",
            config.sensor_noise
        )
    })
}

/// The world of `seeds` as `config` sets it up: drawn from the world seed, its sensors given
/// `config.sensor_noise` from that seed's noise stream (so the simulator node with the same
/// seed and noise reports the same readings).
pub fn world_of(config: &ExperimentConfig, seeds: RunSeeds) -> anyhow::Result<World> {
    let mut world = World::generate(&config.world, &mut rng_from_seed(seeds.world))?;
    world.set_sensor_noise(config.sensor_noise, seeds.world)?;
    Ok(world)
}

/// One training run of `kind` in the world of `seeds`: `learners::training::train_run` with
/// the sensors' noise of `config`, and exactly it when there is none.
pub fn training_run(
    config: &ExperimentConfig,
    kind: PolicyKind,
    seeds: RunSeeds,
) -> anyhow::Result<RunResult> {
    let mut world = world_of(config, seeds)?;
    let mut policy = AnyPolicy::new(kind, &config.params, seeds.policy)?;
    Ok(run_in(&mut world, &mut policy, config.step_cap))
}

/// Runs `run` for every (policy, run) pair of `config` on all cores, after validating it. Run
/// `r` of every policy gets `RunSeeds::new(seed, r)`, so the policies are compared on paired
/// worlds. `tick` is called once per finished run (for a progress bar). The results come back
/// per policy, in `config.policies` order, each in run order.
pub fn paired_runs<T: Send>(
    config: &ExperimentConfig,
    tick: &(dyn Fn() + Sync),
    run: impl Fn(PolicyKind, RunSeeds) -> anyhow::Result<T> + Sync,
) -> anyhow::Result<Vec<(PolicyKind, Vec<T>)>> {
    config.validate()?;
    let jobs: Vec<(PolicyKind, u32)> = config
        .policies
        .iter()
        .flat_map(|&k| (0..config.runs).map(move |r| (k, r)))
        .collect();
    let mut results: Vec<T> = jobs
        .par_iter()
        .map(|&(kind, r)| {
            let out = run(kind, RunSeeds::new(config.seed, u64::from(r)));
            tick();
            out
        })
        .collect::<anyhow::Result<_>>()?;
    let mut grouped = Vec::with_capacity(config.policies.len());
    for &kind in config.policies.iter().rev() {
        let runs = results.split_off(results.len() - config.runs as usize);
        grouped.push((kind, runs));
    }
    grouped.reverse();
    Ok(grouped)
}

/// Every (policy, run) pair of `config` as a training run ([`paired_runs`]), summarised.
pub fn run_experiment(
    config: &ExperimentConfig,
    tick: &(dyn Fn() + Sync),
) -> anyhow::Result<Vec<PolicyOutcome>> {
    let per_policy = paired_runs(config, tick, |kind, seeds| {
        training_run(config, kind, seeds)
    })?;
    let targets = config.world.targets as usize;
    Ok(per_policy
        .into_iter()
        .map(|(kind, runs)| PolicyOutcome {
            kind,
            summary: Summary::of(&runs, targets),
            plausibility: paper_plausibility(kind, &runs, targets, config.seed),
            runs,
        })
        .collect())
}

/// The world of `seeds` with `config.robots` robots ([`World::generate_fleet`]), its sensors
/// given `config.sensor_noise` (robot k from the noise stream of `robot_seed(world, k)`). One
/// robot: [`world_of`]'s world.
pub fn fleet_world_of(config: &ExperimentConfig, seeds: RunSeeds) -> anyhow::Result<World> {
    let mut world = World::generate_fleet(
        &config.world,
        config.robots,
        &mut rng_from_seed(seeds.world),
    )?;
    world.set_sensor_noise(config.sensor_noise, seeds.world)?;
    Ok(world)
}

/// The learners of a fleet: robot k's is seeded with `robot_seed(seeds.policy, k)` (robot 0's
/// with the run's own policy seed), as the controller of robot `r{k+1}` seeds its learner.
pub fn fleet_policies(
    config: &ExperimentConfig,
    kind: PolicyKind,
    seeds: RunSeeds,
) -> anyhow::Result<Vec<AnyPolicy>> {
    (0..config.robots as usize)
        .map(|k| {
            Ok(AnyPolicy::new(
                kind,
                &config.params,
                robot_seed(seeds.policy, k),
            )?)
        })
        .collect()
}

/// One training run of a fleet of `config.robots` robots of `kind` in the world of `seeds`
/// ([`run_fleet`]): with one robot, [`training_run`]'s run as its robot 0 and its fleet.
pub fn fleet_run(
    config: &ExperimentConfig,
    kind: PolicyKind,
    seeds: RunSeeds,
) -> anyhow::Result<FleetResult> {
    let mut world = fleet_world_of(config, seeds)?;
    let mut policies = fleet_policies(config, kind, seeds)?;
    Ok(run_fleet(&mut world, &mut policies, config.step_cap)?)
}

/// A policy's fleet runs summarised: the fleet as one learner, and each robot on its own.
#[derive(Debug, Clone)]
pub struct FleetOutcome {
    /// The fleet's runs ([`FleetResult::fleet`]), counted in robot steps.
    pub fleet: PolicyOutcome,
    /// Robot k's runs at index k, in its own steps; no plausibility (a robot of a fleet does
    /// not hunt the paper's 40 targets alone).
    pub robots: Vec<PolicyOutcome>,
}

/// Every (policy, run) pair of `config` as a fleet run ([`fleet_run`]), summarised for the
/// fleet and for each robot.
pub fn run_fleet_experiment(
    config: &ExperimentConfig,
    tick: &(dyn Fn() + Sync),
) -> anyhow::Result<Vec<FleetOutcome>> {
    let per_policy = paired_runs(config, tick, |kind, seeds| fleet_run(config, kind, seeds))?;
    let targets = config.world.targets as usize;
    Ok(per_policy
        .into_iter()
        .map(|(kind, runs)| {
            let fleet: Vec<RunResult> = runs.iter().map(|r| r.fleet.clone()).collect();
            let robots = (0..config.robots as usize)
                .map(|k| {
                    let own: Vec<RunResult> = runs.iter().map(|r| r.robots[k].clone()).collect();
                    PolicyOutcome {
                        kind,
                        summary: Summary::of(&own, targets),
                        plausibility: None,
                        runs: own,
                    }
                })
                .collect();
            FleetOutcome {
                fleet: PolicyOutcome {
                    kind,
                    summary: Summary::of(&fleet, targets),
                    plausibility: paper_plausibility(kind, &fleet, targets, config.seed),
                    runs: fleet,
                },
                robots,
            }
        })
        .collect())
}
