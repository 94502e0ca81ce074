//! `kohonav run`: one training run offline (run 0 of the seed), optionally saving the state.

use std::path::PathBuf;

use anyhow::Context;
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
) -> anyhow::Result<()> {
    let (kind, rules) = policy.single()?;
    anyhow::ensure!(step_cap > 0, "--step-cap must be at least 1");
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
