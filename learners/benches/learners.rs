//! One Kohonen controller step (winner, weights, activities, values, move) on recorded inputs,
//! on the paper's chain, with the dithering penalty, with learned masking and on the 16×16 map,
//! beside the fixed behaviour, the Lion stand-in and the rules read from a network
//! (docs/rules/seed3.rules) on the same inputs.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use learners::kohonen::{KOHONEN_2D, ReadingPreset};
use learners::{
    FixedBehaviour, KohonenLearner, KohonenParams, LionParams, LionStandIn, Policy, PolicyKind,
};
use sim_world::rng::rng_from_seed;
use sim_world::{Outcome, Readings, RunSeeds, World, WorldConfig};

/// Readings and outcomes of a fixed-behaviour run in the default world: realistic inputs.
fn recorded_inputs() -> Vec<(Readings, Outcome)> {
    let seeds = RunSeeds::new(1, 0);
    let mut world =
        World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
    let mut policy = FixedBehaviour::new(seeds.policy);
    let mut out = Vec::new();
    while world.targets_remaining() > 0 && out.len() < 4096 {
        let r = world.sense();
        let o = world.apply(policy.act(&r));
        out.push((r, o));
    }
    out
}

fn bench_step(
    c: &mut Criterion,
    name: &str,
    mut policy: impl Policy,
    inputs: &[(Readings, Outcome)],
) {
    // Warm the learner past its early phase so the measured steps are typical ones.
    for (r, o) in inputs.iter().cycle().take(20_000) {
        policy.act(r);
        policy.outcome(*o);
    }
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (r, o) = &inputs[k % inputs.len()];
            k += 1;
            let mv = policy.act(black_box(r));
            policy.outcome(*o);
            black_box(mv)
        })
    });
}

fn steps(c: &mut Criterion) {
    let inputs = recorded_inputs();
    bench_step(
        c,
        "kohonen_step",
        KohonenLearner::new(KohonenParams::default(), 1).unwrap(),
        &inputs,
    );
    for (name, kind) in [
        ("kohonen_dither_step", PolicyKind::KohonenDither),
        ("kohonen_gate_step", PolicyKind::KohonenGate),
    ] {
        let params = kind.kohonen_params(&KohonenParams::default());
        bench_step(c, name, KohonenLearner::new(params, 1).unwrap(), &inputs);
    }
    bench_step(
        c,
        "kohonen_2d_step",
        KohonenLearner::new(KohonenParams::default().with_topology(KOHONEN_2D), 1).unwrap(),
        &inputs,
    );
    bench_step(
        c,
        "kohonen_step_spec",
        KohonenLearner::new(KohonenParams::preset(ReadingPreset::Spec), 1).unwrap(),
        &inputs,
    );
    bench_step(
        c,
        "lion_step",
        LionStandIn::new(LionParams::default(), 1).unwrap(),
        &inputs,
    );
    bench_step(c, "fixed_step", FixedBehaviour::new(1), &inputs);
    let rules = learners::RuleSet::parse(include_str!("../../docs/rules/seed3.rules"))
        .expect("the committed rules parse");
    bench_step(
        c,
        "rules_step",
        learners::RulesPolicy::new(rules, 1).unwrap(),
        &inputs,
    );
}

criterion_group!(benches, steps);
criterion_main!(benches);
