//! One training run: a fresh world and a fresh policy, stepped until every target is captured
//! or a step cap is reached.

use serde::{Deserialize, Serialize};
use sim_world::rng::rng_from_seed;
use sim_world::{Move, Outcome, Readings, RunSeeds, StepsPerTarget, World, WorldConfig};

use crate::{AnyPolicy, Policy, PolicyKind, PolicyParams, Result};

/// What one run did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunResult {
    /// Steps taken to capture each target, in capture order (fewer than the world's targets
    /// when the run was capped).
    pub steps_per_target: Vec<u64>,
    pub total_steps: u64,
    pub collisions: u64,
    /// The run hit the step cap before capturing every target.
    pub capped: bool,
}

/// Runs `kind` in the world of `seeds` until all targets are captured or `step_cap` steps.
pub fn train_run(
    world_config: &WorldConfig,
    kind: PolicyKind,
    params: &PolicyParams,
    seeds: RunSeeds,
    step_cap: u64,
) -> Result<RunResult> {
    let mut world = World::generate(world_config, &mut rng_from_seed(seeds.world))?;
    let mut policy = AnyPolicy::new(kind, params, seeds.policy)?;
    Ok(run_in(&mut world, &mut policy, step_cap))
}

/// Steps `policy` in `world` until it is empty or `step_cap` steps have been taken.
pub fn run_in(world: &mut World, policy: &mut impl Policy, step_cap: u64) -> RunResult {
    run_observed(world, policy, step_cap, |_, _| {})
}

/// One step as [`run_observed`] shows it to its observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Targets captured before this step: the step hunts target `captured + 1`.
    pub captured: usize,
    /// What the policy saw.
    pub readings: Readings,
    /// What it chose.
    pub mv: Move,
    /// What the move led to.
    pub outcome: Outcome,
}

/// [`run_in`] with an observer called after every step (after the policy has seen the
/// outcome) with the step and the policy. The run itself is exactly [`run_in`]'s: the observer
/// only reads.
pub fn run_observed<P: Policy>(
    world: &mut World,
    policy: &mut P,
    step_cap: u64,
    mut observer: impl FnMut(&Step, &P),
) -> RunResult {
    let mut result = RunResult {
        steps_per_target: Vec::new(),
        total_steps: 0,
        collisions: 0,
        capped: false,
    };
    let mut tally = StepsPerTarget::with_capacity(world.targets_remaining() as usize);
    while world.targets_remaining() > 0 {
        if result.total_steps >= step_cap {
            result.capped = true;
            break;
        }
        let readings = world.observe();
        let mv = policy.act(&readings);
        let outcome = world.apply(mv);
        policy.outcome(outcome);
        observer(
            &Step {
                captured: tally.captured(),
                readings,
                mv,
                outcome,
            },
            policy,
        );
        match outcome {
            Outcome::Capture => tally.capture(result.total_steps),
            Outcome::Collision => result.collisions += 1,
            Outcome::Nothing => {}
        }
        result.total_steps += 1;
    }
    result.steps_per_target = tally.into_vec();
    result
}
