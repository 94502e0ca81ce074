//! `kohonav run`: one training run offline (run 0 of the seed), optionally saving the state;
//! with `--robots N` a fleet's run in one world.

use std::path::PathBuf;

use anyhow::Context;
use learners::{PolicyKind, RuleSet};
use sim_world::rng::rng_from_seed;
use sim_world::{RunSeeds, SensorNoise, World};

use super::args::{PolicyList, ReadingArgs};

pub fn run_once(
    policy: PolicyList,
    seed: u64,
    step_cap: u64,
    state_out: Option<PathBuf>,
    reading: &ReadingArgs,
    sensor_noise: SensorNoise,
    robots: u32,
) -> anyhow::Result<()> {
    let (kind, rules) = policy.single()?;
    anyhow::ensure!(step_cap > 0, "--step-cap must be at least 1");
    if robots != 1 {
        anyhow::ensure!(
            state_out.is_none(),
            "--state-out saves one learner; it is for --robots 1"
        );
        return run_fleet_once(kind, rules, seed, step_cap, reading, sensor_noise, robots);
    }
    let seeds = RunSeeds::new(seed, 0);
    let mut world = World::generate(
        &sim_world::WorldConfig::default(),
        &mut rng_from_seed(seeds.world),
    )?;
    world.set_sensor_noise(sensor_noise, seeds.world)?;
    let mut learner = learners::AnyPolicy::new(kind, &reading.policy_params(rules), seeds.policy)?;
    let result = learners::training::run_in(&mut world, &mut learner, step_cap);
    println!(
        "{kind} seed {seed}: {} steps, {} targets, {} collisions{}{}",
        result.total_steps,
        result.steps_per_target.len(),
        result.collisions,
        if result.capped { " (capped)" } else { "" },
        if sensor_noise.is_off() {
            String::new()
        } else {
            format!(", sensor noise {sensor_noise}")
        }
    );
    println!("steps per target: {:?}", result.steps_per_target);
    if let Some(path) = state_out {
        std::fs::write(&path, learners::state::to_bytes(&learner))
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("learner state written to {}", path.display());
    }
    Ok(())
}

/// `kohonav run --robots N` (N > 1): run 0 of the seed as a fleet (`kohonav::experiment::
/// fleet_run`, the run `kohonav_simulator --robots N` serves), each robot's tally and the
/// fleet's.
fn run_fleet_once(
    kind: PolicyKind,
    rules: Option<RuleSet>,
    seed: u64,
    step_cap: u64,
    reading: &ReadingArgs,
    sensor_noise: SensorNoise,
    robots: u32,
) -> anyhow::Result<()> {
    let mut config = kohonav::experiment::ExperimentConfig::new(vec![kind], 1, seed);
    config.step_cap = step_cap;
    config.sensor_noise = sensor_noise;
    config.params = reading.policy_params(rules);
    config.robots = robots;
    config.validate()?;
    let result = kohonav::experiment::fleet_run(&config, kind, RunSeeds::new(seed, 0))?;
    let fleet = &result.fleet;
    println!(
        "{kind} seed {seed}, {robots} robots: {} world steps, {} targets, {} collisions{}{}",
        result.world_steps,
        fleet.steps_per_target.len(),
        fleet.collisions,
        if fleet.capped { " (capped)" } else { "" },
        if sensor_noise.is_off() {
            String::new()
        } else {
            format!(", sensor noise {sensor_noise}")
        }
    );
    for (k, r) in result.robots.iter().enumerate() {
        println!(
            "r{}: {} steps, {} targets, {} collisions; steps per target: {:?}",
            k + 1,
            r.total_steps,
            r.steps_per_target.len(),
            r.collisions,
            r.steps_per_target
        );
    }
    println!(
        "fleet: {} robot steps; robot steps per target (since the previous capture by any robot): {:?}",
        fleet.total_steps, fleet.steps_per_target
    );
    Ok(())
}
