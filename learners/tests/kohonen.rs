#![allow(clippy::field_reassign_with_default)] // tests tweak one field of a default

use learners::kohonen::{StepWork, move_probabilities, pick_move};
use learners::training::{run_in, train_run};
use learners::{KohonenLearner, KohonenParams, Policy, PolicyKind, PolicyParams};
use sim_world::rng::{rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Reading, RunSeeds, World, WorldConfig};

#[test]
fn table1_move_probabilities() {
    // Every row of the paper's Table 1 (figure5.json, table1_probabilities), within 0.005.
    let rows = [
        ([0.07, -0.71, -0.18], [0.674, 0.001, 0.325]),
        ([-0.03, 0.60, 0.90], [0.001, 0.320, 0.679]),
        ([0.0, 0.96, 0.0], [0.001, 0.998, 0.001]),
        ([0.0, 1.00, 0.0], [0.001, 0.998, 0.001]),
    ];
    for (values, want) in rows {
        let p = move_probabilities(values, 0.03);
        for k in 0..3 {
            assert!(
                (p[k] - want[k]).abs() <= 0.005,
                "{values:?} -> {p:?}, want {want:?}"
            );
        }
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }
}

#[test]
fn initial_network_follows_the_paper() {
    let k = KohonenLearner::new(KohonenParams::default(), 1).unwrap();
    assert_eq!(k.neurons(), 256);
    assert_eq!(k.weight(0), [-1.0; 3]);
    assert_eq!(k.weight(255), [1.0; 3]);
    assert!((k.weight(128)[0] - (-1.0 + 256.0 / 255.0)).abs() < 1e-6);
    assert!(k.state_values().iter().all(|&v| v == 0.0));
    assert_eq!(k.move_values(17), [0.0, 0.5, 0.0]);
    assert!(k.activities().iter().all(|&a| a == 0.0));
    assert!(k.frequencies().iter().all(|&f| f == 1.0 / 256.0));
    assert_eq!((k.alpha(), k.radius()), (1.0, 32.0));
}

#[test]
fn first_step_moves_the_winner_onto_the_input_and_activates_it() {
    let mut k = KohonenLearner::new(KohonenParams::default(), 1).unwrap();
    // Target 2 cells ahead only: x = (0, 0.875, 0).
    let readings = [Reading::EMPTY, Reading::target(2), Reading::EMPTY];
    let mv = k.act(&readings);
    let w = k.last_winner().unwrap();
    let x = sim_world::scale_and_mask(&readings);
    // α = 1 and ρ = 1 at the winner: its weight is the input exactly.
    assert_eq!(k.weight(w), x);
    let n = k.neurons();
    assert_eq!(k.activities()[w], 1.0, "state activity of the winner");
    assert_eq!(
        k.activities()[(1 + mv.index()) * n + w],
        1.0,
        "activity of the move taken"
    );
    // Neighbours get lesser activity (ρ of the activity update at r_a = 12), 12 and more
    // away none.
    let rho = k.params().rho_activity;
    assert_eq!(k.activities()[w + 1], rho.rho(1, 12));
    assert!(k.activities()[w + 1] < 1.0 && k.activities()[w + 6] > 0.0);
    assert_eq!(k.activities()[w + 12], 0.0);
}

#[test]
fn capture_credits_the_move_just_taken_and_clears_activities() {
    let mut k = KohonenLearner::new(KohonenParams::default(), 3).unwrap();
    let readings = [Reading::EMPTY, Reading::target(0), Reading::EMPTY];
    let mv = k.act(&readings);
    let w = k.last_winner().unwrap();
    k.outcome(Outcome::Capture);
    assert_eq!(
        k.state_values()[w],
        1.0,
        "a = 1 moves the value all the way to +1"
    );
    assert_eq!(k.move_values(w)[mv.index()], 1.0);
    assert!(k.activities().iter().all(|&a| a == 0.0));

    let mut k = KohonenLearner::new(KohonenParams::default(), 3).unwrap();
    let readings = [Reading::wall(0), Reading::wall(0), Reading::wall(0)];
    let mv = k.act(&readings);
    let w = k.last_winner().unwrap();
    k.outcome(Outcome::Collision);
    assert_eq!(k.state_values()[w], -1.0);
    assert_eq!(k.move_values(w)[mv.index()], -1.0);
    assert!(k.activities().iter().all(|&a| a == 0.0));
}

fn random_readings(rng: &mut sim_world::KohonavRng) -> [Reading; 3] {
    [0, 1, 2].map(|_| {
        let u = unit_f64(rng);
        let d = (unit_f64(rng) * 39.0).floor() as u32;
        if u < 0.2 {
            Reading::EMPTY
        } else if u < 0.7 {
            Reading::wall(d)
        } else {
            Reading::target(d)
        }
    })
}

#[test]
fn values_stay_in_range_and_activities_in_unit_interval() {
    let mut k = KohonenLearner::new(KohonenParams::default(), 9).unwrap();
    let mut rng = rng_from_seed(99);
    for step in 0..20_000 {
        k.act(&random_readings(&mut rng));
        let u = unit_f64(&mut rng);
        k.outcome(if u < 0.05 {
            Outcome::Collision
        } else if u < 0.1 {
            Outcome::Capture
        } else {
            Outcome::Nothing
        });
        if step % 97 == 0 {
            assert!(
                k.values().iter().all(|v| (-1.0..=1.0).contains(v)),
                "step {step}"
            );
            assert!(
                k.activities().iter().all(|a| (0.0..=1.0).contains(a)),
                "step {step}"
            );
            assert!(k.frequencies().iter().all(|f| f.is_finite() && *f >= 0.0));
        }
    }
    // Something was learned in both directions.
    assert!(k.values().iter().any(|&v| v > 0.5) && k.values().iter().any(|&v| v < -0.5));
}

#[test]
fn step_work_does_not_grow_with_history() {
    let mut k = KohonenLearner::new(KohonenParams::default(), 4).unwrap();
    let mut rng = rng_from_seed(5);
    let n = k.neurons();
    // The most any step may touch: winner scan, frequencies, 4N values (+4N for the mean),
    // the weight neighbourhood (2⌊r⌋−1 ≤ 63) and 2 activities per activity neighbour (≤ 23).
    let bound = n + n + 8 * n + 63 + 2 * 23;
    let mut early = Vec::new();
    let mut late = Vec::new();
    for step in 0..30_000 {
        k.act(&random_readings(&mut rng));
        k.outcome(Outcome::Nothing);
        let work: StepWork = k.last_step_work();
        assert!(work.total() <= bound, "step {step}: {work:?}");
        assert_eq!(work.winner_scan, n);
        assert!(work.value_updates >= 4 * n);
        if step < 1000 {
            early.push(work.total());
        } else if step >= 29_000 {
            late.push(work.total());
        }
    }
    let (e, l) = (*early.iter().max().unwrap(), *late.iter().max().unwrap());
    // Work only shrinks as the radius shrinks; it never grows with the steps taken.
    assert!(l <= e, "late steps touched {l} entries, early ones {e}");
}

/// Wins per neuron over the second half of `steps` uniform inputs in the cube `[−1, 1]³`.
fn wins_under_uniform_input(params: KohonenParams, steps: usize) -> Vec<u32> {
    let mut k = KohonenLearner::new(params, 11).unwrap();
    let mut rng = rng_from_seed(12);
    let mut wins = vec![0u32; k.neurons()];
    for step in 0..steps {
        let x = [0, 1, 2].map(|_| (2.0 * unit_f64(&mut rng) - 1.0) as f32);
        k.act_on(x);
        if step >= steps / 2 {
            wins[k.last_winner().unwrap()] += 1;
        }
    }
    wins
}

#[test]
fn conscience_spreads_wins_under_uniform_input() {
    let steps = 400_000;
    let share = (steps / 2) as f64 / 256.0;
    // Mean absolute deviation from an equal share, as a fraction of the share.
    let deviation = |w: &[u32]| {
        w.iter().map(|&c| (c as f64 - share).abs()).sum::<f64>() / w.len() as f64 / share
    };

    let wins = wins_under_uniform_input(KohonenParams::default(), steps);
    // A one-dimensional chain in a three-dimensional cube has a border effect: the two neurons
    // at each end of the chain own the cube's far corners. Every other neuron wins close to
    // its share.
    for (i, &w) in wins.iter().enumerate().take(254).skip(2) {
        let ratio = w as f64 / share;
        assert!(
            (0.5..1.5).contains(&ratio),
            "neuron {i} won {w} times, share {share:.0}"
        );
    }
    // Without the conscience (γ = 0) the same inputs are shared out less evenly.
    let mut plain = KohonenParams::default();
    plain.conscience_gamma = 0.0;
    let wins0 = wins_under_uniform_input(plain, steps);
    let (with, without) = (deviation(&wins), deviation(&wins0));
    assert!(
        with < 0.85 * without,
        "deviation with conscience {with:.3}, without {without:.3}"
    );
}

#[test]
fn a_seed_reproduces_a_whole_run_bit_for_bit() {
    let cfg = WorldConfig::default();
    let params = PolicyParams::default();
    for kind in PolicyKind::ALL {
        let a = train_run(&cfg, kind, &params, RunSeeds::new(7, 0), 200_000).unwrap();
        let b = train_run(&cfg, kind, &params, RunSeeds::new(7, 0), 200_000).unwrap();
        assert_eq!(a, b, "{kind}");
        assert_eq!(a.steps_per_target.len(), 40, "{kind} did not finish");
        let c = train_run(&cfg, kind, &params, RunSeeds::new(8, 0), 200_000).unwrap();
        assert_ne!(a, c, "{kind}");
    }
    // And the learned network itself, bit for bit.
    let learn = |seed| {
        let mut world = World::generate(&cfg, &mut rng_from_seed(seed)).unwrap();
        let mut k = KohonenLearner::new(KohonenParams::default(), seed).unwrap();
        run_in(&mut world, &mut k, 200_000);
        k.values().iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
    };
    assert_eq!(learn(3), learn(3));
}

#[test]
fn a_capped_run_is_reported_as_capped() {
    let cfg = WorldConfig::default();
    let r = train_run(
        &cfg,
        PolicyKind::Fixed,
        &PolicyParams::default(),
        RunSeeds::new(1, 0),
        50,
    )
    .unwrap();
    assert!(r.capped);
    assert_eq!(r.total_steps, 50);
    assert!(r.steps_per_target.len() < 40);
}

#[test]
fn bad_parameters_are_refused() {
    let mut p = KohonenParams::default();
    p.alpha_half_life = -3.0;
    let err = KohonenLearner::new(p, 1).unwrap_err().to_string();
    assert!(
        err.contains("alpha_half_life") && err.contains("negative"),
        "{err}"
    );
    let mut p = KohonenParams::default();
    p.conscience_beta = f32::NAN;
    assert!(KohonenLearner::new(p, 1).is_err());
    let mut p = KohonenParams::default();
    p.neurons = 1;
    assert!(KohonenLearner::new(p, 1).is_err());
    assert!("tiger".parse::<PolicyKind>().is_err());
    assert_eq!("lion".parse::<PolicyKind>().unwrap(), PolicyKind::Lion);
}

#[test]
fn moves_follow_the_probabilities() {
    // The sampler on a spread distribution, Table 1 row 1's move values (0.07, −0.71, −0.18):
    // each move's count within 4σ of its binomial expectation over 100,000 seeded draws.
    let p = move_probabilities([0.07, -0.71, -0.18], 0.03);
    let mut rng = rng_from_seed(41);
    let n = 100_000;
    let mut counts = [0u32; 3];
    for _ in 0..n {
        counts[pick_move(p, unit_f64(&mut rng) as f32).index()] += 1;
    }
    for k in 0..3 {
        let (pk, c) = (f64::from(p[k]), f64::from(counts[k]));
        let sigma = (f64::from(n) * pk * (1.0 - pk)).sqrt();
        assert!(
            (c - f64::from(n) * pk).abs() <= 4.0 * sigma.max(1.0),
            "move {k}: {c} of {n}, p = {pk}"
        );
    }
    // And the learner draws its move with exactly that sampler and its own seeded stream: a
    // fresh network's winner has move values (0, 0.5, 0), so the first move of the learner of
    // seed s is the sampler's pick for the first draw of rng_from_seed(s). An argmax learner
    // fails the seeds whose draw picks a turn.
    let fresh = move_probabilities([0.0, 0.5, 0.0], 0.03);
    let mut turns = 0;
    for seed in 0..3000 {
        let mut k = KohonenLearner::new(KohonenParams::default(), seed).unwrap();
        let want = pick_move(fresh, unit_f64(&mut rng_from_seed(seed)) as f32);
        assert_eq!(k.act(&[Reading::EMPTY; 3]), want, "seed {seed}");
        turns += usize::from(want != Move::Ahead);
    }
    assert!(
        turns > 0,
        "no seed drew a turn; the check above proved nothing"
    );
}
