//! How closely rules read from a network follow it (docs/rules/README.md, "Measured").
//!
//!     cargo run --release -p learners --example rules_fidelity -- STATE RULES TRAIN_SEED [RUNS SEED]
//!
//! STATE is the network of `kohonav run --seed TRAIN_SEED --state-out STATE` and RULES the
//! rules read from it. On every input of that training run (replayed: the run is seeded),
//! compares the frozen network's move probabilities (its conscience winner with the final
//! frequencies, the learner's own move rule) with the rules': mean total variation distance,
//! how often they prefer the same move, and the chance that a move drawn from each is the same
//! (beside the network drawn against itself). With RUNS and SEED, also runs the frozen network,
//! which does not learn, as a policy on the experiment's worlds (`RunSeeds::new(SEED, r)`) and
//! prints its Figure 5 segment means, the reference the rules policy approximates.

use learners::kohonen::{move_probabilities, pick_move};
use learners::training::run_observed;
use learners::{AnyPolicy, KohonenLearner, Policy, PolicyKind, PolicyParams, RuleSet, RulesPolicy};
use sim_world::rng::{KohonavRng, rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Readings, RunSeeds, World, WorldConfig, scale_and_mask};

/// The trained network without learning: winner, move probabilities, one draw.
struct Frozen {
    net: KohonenLearner,
    rng: KohonavRng,
}

impl Frozen {
    fn probabilities(&mut self, readings: &Readings) -> [f32; 3] {
        let (_, winner) = self.net.winners(scale_and_mask(readings));
        move_probabilities(self.net.move_values(winner), self.net.params().move_offset)
    }
}

impl Policy for Frozen {
    fn act(&mut self, readings: &Readings) -> Move {
        let p = self.probabilities(readings);
        pick_move(p, unit_f64(&mut self.rng) as f32)
    }
    fn outcome(&mut self, _: Outcome) {}
}

fn argmax(p: [f32; 3]) -> usize {
    (0..3).fold(0, |b, k| if p[k] > p[b] { k } else { b })
}

/// Prints how the network's and the rules' move probabilities compare over `inputs`.
fn compare(frozen: &mut Frozen, policy: &RulesPolicy, inputs: &[Readings], what: &str) {
    let (mut tv, mut same, mut cross, mut own) = (0.0f64, 0usize, 0.0f64, 0.0f64);
    for r in inputs {
        let p = frozen.probabilities(r);
        let q = policy.probabilities(r);
        tv += 0.5 * (0..3).map(|k| f64::from((p[k] - q[k]).abs())).sum::<f64>();
        same += usize::from(argmax(p) == argmax(q));
        cross += (0..3).map(|k| f64::from(p[k] * q[k])).sum::<f64>();
        own += (0..3).map(|k| f64::from(p[k] * p[k])).sum::<f64>();
    }
    let n = inputs.len() as f64;
    println!(
        "{what}: mean total variation {:.3}, same preferred move {:.3}, P(same draw) rules vs network {:.3} (network vs itself {:.3})",
        tv / n,
        same as f64 / n,
        cross / n,
        own / n
    );
}

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn number(s: &str, what: &str) -> Result<u64> {
    s.parse().map_err(|e| format!("{what} {s:?}: {e}").into())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 3 && args.len() != 5 {
        return Err("usage: rules_fidelity STATE RULES TRAIN_SEED [RUNS SEED]".into());
    }
    let bytes = std::fs::read(&args[0]).map_err(|e| format!("reading {}: {e}", args[0]))?;
    let AnyPolicy::Kohonen(net) = learners::state::from_bytes(&bytes)? else {
        return Err(format!("{} is not a Kohonen network", args[0]).into());
    };
    let text =
        std::fs::read_to_string(&args[1]).map_err(|e| format!("reading {}: {e}", args[1]))?;
    let rules = RuleSet::parse(&text).map_err(|e| format!("{}: {e}", args[1]))?;
    let train_seed = number(&args[2], "TRAIN_SEED")?;

    // The training run's inputs, replayed.
    let seeds = RunSeeds::new(train_seed, 0);
    let mut world = World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world))?;
    let mut learner = AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), seeds.policy)?;
    let mut inputs = Vec::new();
    run_observed(&mut world, &mut learner, 100_000, |s, _| {
        inputs.push(s.readings)
    });
    let mut frozen = Frozen {
        net: (*net).clone(),
        rng: rng_from_seed(0),
    };
    let policy = RulesPolicy::new(rules.clone(), 0)?;
    compare(
        &mut frozen,
        &policy,
        &inputs,
        &format!(
            "{} rules on the {} inputs of seed {train_seed}'s training run",
            rules.rules.len(),
            inputs.len()
        ),
    );
    // Where the rules themselves go: the same world, the rules as the policy.
    let mut world = World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world))?;
    let mut own_run = RulesPolicy::new(rules.clone(), seeds.policy)?;
    let mut inputs = Vec::new();
    let result = run_observed(&mut world, &mut own_run, 100_000, |s, _| {
        inputs.push(s.readings)
    });
    compare(
        &mut frozen,
        &policy,
        &inputs,
        &format!(
            "on the {} inputs of the rules' own run in that world ({} collisions)",
            inputs.len(),
            result.collisions
        ),
    );

    if args.len() == 5 {
        let runs = number(&args[3], "RUNS")?;
        let seed = number(&args[4], "SEED")?;
        let mut per_run = Vec::new();
        for r in 0..runs {
            let seeds = RunSeeds::new(seed, r);
            let mut world =
                World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world))?;
            let mut policy = Frozen {
                net: (*net).clone(),
                rng: rng_from_seed(seeds.policy),
            };
            per_run.push(learners::training::run_in(&mut world, &mut policy, 100_000));
        }
        let segment = |lo: usize, hi: usize| {
            let means: Vec<f64> = per_run
                .iter()
                .filter(|r| r.steps_per_target.len() >= hi)
                .map(|r| r.steps_per_target[lo..hi].iter().sum::<u64>() as f64 / (hi - lo) as f64)
                .collect();
            means.iter().sum::<f64>() / means.len() as f64
        };
        println!(
            "frozen network, {runs} runs of seed {seed}: targets 1-5 {:.1}, 6-35 {:.1}, 36-40 {:.1}, 40 {:.1}, all 40 {:.1}; capped {}",
            segment(0, 5),
            segment(5, 35),
            segment(35, 40),
            segment(39, 40),
            segment(0, 40),
            per_run.iter().filter(|r| r.capped).count()
        );
    }
    Ok(())
}
