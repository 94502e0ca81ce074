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

/// What a fleet run did ([`run_fleet`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetResult {
    /// Robot `k`'s own run, at index `k`: its steps (the world's: every robot moves once per
    /// world step) from the start or its own previous capture up to and including each of its
    /// captures, its collisions, and whether the fleet's run was capped.
    pub robots: Vec<RunResult>,
    /// The whole fleet as one run counted in robot steps (moves): move `k` of world step `s`
    /// is robot step `s·N + k`, and a target's count runs from the robot step after the
    /// previous capture by any robot up to and including its own. `total_steps` is every
    /// robot's moves, `collisions` everyone's. With one robot this is robot 0's run.
    pub fleet: RunResult,
    /// World steps played.
    pub world_steps: u64,
}

/// The fleet's world steps (docs/algorithm.md, "Many robots in one world"): every robot
/// observes, `policies[k]` chooses robot `k`'s move, the moves are applied in robot order and
/// each policy learns its own outcome; until no target remains or `step_cap` world steps.
/// With one robot and one policy this is exactly [`run_in`]. One policy per robot, or an error.
pub fn run_fleet<P: Policy>(
    world: &mut World,
    policies: &mut [P],
    step_cap: u64,
) -> Result<FleetResult> {
    let n = world.robot_count();
    if policies.len() != n {
        return Err(sim_world::Error::InvalidRobot(format!(
            "{} policies for {n} robots: every robot needs its own",
            policies.len()
        ))
        .into());
    }
    let targets = world.targets_remaining() as usize;
    let mut tallies = vec![StepsPerTarget::with_capacity(targets); n];
    let mut fleet_tally = StepsPerTarget::with_capacity(targets);
    let mut collisions = vec![0u64; n];
    let mut steps = 0u64;
    let mut capped = false;
    while world.targets_remaining() > 0 {
        if steps >= step_cap {
            capped = true;
            break;
        }
        let readings = world.observe_all();
        let moves: Vec<Move> = policies
            .iter_mut()
            .zip(&readings)
            .map(|(p, r)| p.act(r))
            .collect();
        let outcomes = world.apply_all(&moves)?;
        for (k, (policy, &outcome)) in policies.iter_mut().zip(&outcomes).enumerate() {
            policy.outcome(outcome);
            match outcome {
                Outcome::Capture => {
                    tallies[k].capture(steps);
                    fleet_tally.capture(steps * n as u64 + k as u64);
                }
                Outcome::Collision => collisions[k] += 1,
                Outcome::Nothing => {}
            }
        }
        steps += 1;
    }
    let robots: Vec<RunResult> = tallies
        .into_iter()
        .zip(&collisions)
        .map(|(tally, &collisions)| RunResult {
            steps_per_target: tally.into_vec(),
            total_steps: steps,
            collisions,
            capped,
        })
        .collect();
    Ok(FleetResult {
        robots,
        fleet: RunResult {
            steps_per_target: fleet_tally.into_vec(),
            total_steps: steps * n as u64,
            collisions: collisions.iter().sum(),
            capped,
        },
        world_steps: steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FixedBehaviour;

    #[test]
    fn a_fleet_needs_one_policy_per_robot_and_its_tallies_add_up() {
        let config = WorldConfig::default();
        let mut world = World::generate_fleet(&config, 2, &mut rng_from_seed(3)).unwrap();
        let mut one = [FixedBehaviour::new(7)];
        let e = run_fleet(&mut world.clone(), &mut one, 10).unwrap_err();
        assert!(e.to_string().contains("1 policies for 2 robots"), "{e}");
        let mut two = [FixedBehaviour::new(7), FixedBehaviour::new(7)];
        let r = run_fleet(&mut world, &mut two, 100_000).unwrap();
        assert_eq!(world.targets_remaining(), 0);
        let captured: usize = r.robots.iter().map(|r| r.steps_per_target.len()).sum();
        assert_eq!((captured, r.fleet.steps_per_target.len()), (40, 40));
        assert_eq!(r.fleet.total_steps, 2 * r.world_steps);
        assert_eq!(
            r.fleet.collisions,
            r.robots.iter().map(|r| r.collisions).sum::<u64>()
        );
        assert!(r.robots.iter().all(|x| x.total_steps == r.world_steps));
        // Capped: every robot's run says so, and no more world steps than the cap.
        let mut world = World::generate_fleet(&config, 2, &mut rng_from_seed(3)).unwrap();
        let r = run_fleet(&mut world, &mut two, 5).unwrap();
        assert!(r.fleet.capped && r.robots.iter().all(|x| x.capped));
        assert_eq!(r.world_steps, 5);
    }
}
