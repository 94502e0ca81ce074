//! Golden behaviour: whole training runs from fixed seeds, compared with committed results.
//! A change to any number here is a change of behaviour (or of portability) and must be
//! deliberate: regenerate with `KOHONAV_BLESS=1 cargo test --release -p learners --test golden`
//! and say why in the commit.

use learners::kohonen::{KohonenParams, ReadingPreset};
use learners::training::train_run;
use learners::{PolicyKind, PolicyParams};
use sim_world::rng::{below, rng_from_seed};
use sim_world::{RunSeeds, World, WorldConfig};

fn golden(name: &str, actual: String) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("KOHONAV_BLESS").is_some() {
        std::fs::write(&path, &actual).unwrap();
        // A blessing run compares nothing: it must not pass as a check.
        panic!("{name} blessed; rerun without KOHONAV_BLESS");
    }
    let expected =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(actual, expected, "{name} changed; see the module docs");
}

#[test]
fn training_runs_match_the_golden_file() {
    let mut out = String::new();
    // The paper's three; the variants beyond the paper are not part of this file.
    for kind in PolicyKind::ALL {
        for seed in [1, 2] {
            let r = train_run(
                &WorldConfig::default(),
                kind,
                &PolicyParams::default(),
                RunSeeds::new(seed, 0),
                100_000,
            )
            .unwrap();
            out += &format!(
                "{kind} seed {seed}: capped {} collisions {} steps {:?}\n",
                r.capped, r.collisions, r.steps_per_target
            );
        }
    }
    // The first restoration (`--reading spec`), kohonav's Kohonen learner before the reading
    // study: these lines are the `kohonen` lines of the golden file before that change.
    let spec = PolicyParams {
        kohonen: KohonenParams::preset(ReadingPreset::Spec),
        ..PolicyParams::default()
    };
    for seed in [1, 2] {
        let r = train_run(
            &WorldConfig::default(),
            PolicyKind::Kohonen,
            &spec,
            RunSeeds::new(seed, 0),
            100_000,
        )
        .unwrap();
        out += &format!(
            "kohonen --reading spec seed {seed}: capped {} collisions {} steps {:?}\n",
            r.capped, r.collisions, r.steps_per_target
        );
    }
    golden("training_runs.txt", out);
}

#[test]
fn worlds_and_random_streams_match_the_golden_file() {
    let mut out = String::new();
    let mut rng = rng_from_seed(1);
    let draws: Vec<u32> = (0..16).map(|_| below(&mut rng, 1000)).collect();
    out += &format!("rng_from_seed(1), below(1000) x16: {draws:?}\n");
    out += &format!("RunSeeds::new(1, 0) = {:?}\n", RunSeeds::new(1, 0));
    let world = World::generate(
        &WorldConfig::default(),
        &mut rng_from_seed(RunSeeds::new(1, 0).world),
    )
    .unwrap();
    out += &world.render_text();
    golden("world_and_rng.txt", out);
}
