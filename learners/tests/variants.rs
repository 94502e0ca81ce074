//! The further-work variants of the Kohonen learner (docs/algorithm.md, "Variants"): the
//! dithering detector and penalty, and the learned masking gates.

use learners::kohonen::{DitherPenalty, HeadingMemory, Masking};
use learners::{KohonenLearner, KohonenParams, Policy, PolicyKind};
use sim_world::rng::{rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Reading};

fn moves(s: &str) -> Vec<Move> {
    s.chars()
        .map(|c| match c {
            'L' => Move::Left,
            'A' => Move::Ahead,
            'R' => Move::Right,
            _ => panic!("{c}"),
        })
        .collect()
}

/// Which moves of a scripted sequence the detector calls dithers.
fn dithers(script: &str) -> String {
    let mut m = HeadingMemory::default();
    moves(script)
        .into_iter()
        .map(|mv| if m.record(mv) { 'd' } else { '.' })
        .collect()
}

#[test]
fn detector_flags_turns_back_to_a_heading_already_faced() {
    // L R: the R faces the start heading again.
    assert_eq!(dithers("LR"), ".d");
    assert_eq!(dithers("LRLR"), ".ddd");
    // A full spin comes back on its eighth turn, and every later turn is a revisit.
    assert_eq!(dithers("LLLLLLLLL"), ".......dd");
    // AHEAD (a new cell, or a collision) starts afresh.
    assert_eq!(dithers("LARL"), "...d");
    assert_eq!(dithers("LALR"), "...d");
    // Turning on in one direction is exploring, not dithering.
    assert_eq!(dithers("RRRAL"), ".....");
}

#[test]
fn penalty_ramps_in_over_its_warmup() {
    let d = DitherPenalty {
        strength: 0.4,
        warmup_steps: 1000.0,
    };
    assert_eq!(d.strength_at(0), 0.0);
    assert!((d.strength_at(500) - 0.2).abs() < 1e-6);
    assert_eq!(d.strength_at(1000), 0.4);
    assert_eq!(d.strength_at(1_000_000), 0.4);
    let bad = DitherPenalty { strength: 1.0, ..d };
    assert!(
        KohonenParams {
            dither: Some(bad),
            ..KohonenParams::default()
        }
        .validate()
        .is_err()
    );
}

fn readings(rng: &mut sim_world::KohonavRng) -> [Reading; 3] {
    [0, 1, 2].map(|_| {
        let u = unit_f64(rng);
        let d = (unit_f64(rng) * 39.0).floor() as u32;
        if u < 0.3 {
            Reading::EMPTY
        } else if u < 0.8 {
            Reading::wall(d)
        } else {
            Reading::target(d)
        }
    })
}

/// The penalty runs exactly on the dithers an independent detector sees in the learner's own
/// moves, and moves only the LEFT and RIGHT values, each toward −1 by `s·a`.
#[test]
fn penalty_moves_only_turn_values_by_their_activity() {
    let s = 0.3;
    let params = KohonenParams {
        dither: Some(DitherPenalty {
            strength: s,
            warmup_steps: 0.0,
        }),
        ..KohonenParams::default()
    };
    let mut k = KohonenLearner::new(params, 5).unwrap();
    let n = k.neurons();
    let mut rng = rng_from_seed(6);
    let mut detector = HeadingMemory::default();
    let mut seen = 0;
    for _ in 0..5000 {
        let mv = k.act(&readings(&mut rng));
        if mv == Move::Ahead {
            // As in the world: AHEAD may collide; a turn always comes to nothing.
            let collided = unit_f64(&mut rng) < 0.5;
            k.outcome(if collided {
                Outcome::Collision
            } else {
                Outcome::Nothing
            });
            assert!(!detector.record(mv));
            continue;
        }
        let before = k.values().to_vec();
        let act = k.activities().to_vec();
        k.outcome(Outcome::Nothing);
        let after = k.values();
        if detector.record(mv) {
            seen += 1;
            for (i, ((&b, &a), &v)) in before.iter().zip(&act).zip(after).enumerate() {
                let turn = (n..2 * n).contains(&i) || (3 * n..4 * n).contains(&i);
                let want = if turn {
                    let k = s * a;
                    (-k + (1.0 - k) * b).clamp(-1.0, 1.0)
                } else {
                    b
                };
                assert_eq!(v, want, "value {i}");
            }
            assert_eq!(k.last_step_work().penalty_updates, 2 * n);
        } else {
            assert_eq!(before, after, "no dither, no change");
            assert_eq!(k.last_step_work().penalty_updates, 0);
        }
    }
    assert_eq!(k.dither_penalties(), seen);
    assert!(seen > 200, "only {seen} dithers in 5000 random steps");
}

#[test]
fn learned_gates_close_on_captures_and_open_on_collisions() {
    let rate = 0.1;
    let params = KohonenParams {
        masking: Masking::Learned { rate },
        ..KohonenParams::default()
    };
    let mut k = KohonenLearner::new(params, 1).unwrap();
    assert_eq!(k.gates(), [1.0; 3], "gates start open: unmasked");
    // Walls left and right beside a target ahead: both side gates are eligible.
    let beside = [Reading::wall(3), Reading::target(5), Reading::wall(9)];
    k.act(&beside);
    k.outcome(Outcome::Capture);
    let g = k.gates();
    assert_eq!(g, [1.0 - rate, 1.0, 1.0 - rate]);
    // The trace decays by the activity decay (3/4) per step: one step later it is 0.75.
    k.act(&beside);
    k.outcome(Outcome::Nothing);
    k.act(&[Reading::EMPTY, Reading::wall(0), Reading::EMPTY]);
    k.outcome(Outcome::Collision);
    let e = 0.75f32;
    let want = g[0] + rate * e * (1.0 - g[0]);
    assert!((k.gates()[0] - want).abs() < 1e-6, "{:?}", k.gates());
    assert_eq!(k.gates()[1], 1.0);
    // A wall with no target in sight is never gated, so it earns no trace.
    let mut k2 = KohonenLearner::new(k.params().clone(), 1).unwrap();
    k2.act(&[Reading::wall(2), Reading::EMPTY, Reading::wall(4)]);
    k2.outcome(Outcome::Capture);
    assert_eq!(k2.gates(), [1.0; 3]);
}

/// Imposed masking is the default; unmasked, the network learns wall readings beside targets:
/// its weights leave the two octants `[−1,0]³` and `[0,1]³` the paper's masking keeps them in.
#[test]
fn masking_modes_shape_what_the_network_learns() {
    assert_eq!(KohonenParams::default().masking, Masking::Imposed);
    let mixed_octant = |masking| {
        let mut k = KohonenLearner::new(
            KohonenParams {
                masking,
                ..KohonenParams::default()
            },
            3,
        )
        .unwrap();
        let mut rng = rng_from_seed(4);
        for _ in 0..3000 {
            k.act(&readings(&mut rng));
            k.outcome(Outcome::Nothing);
        }
        (0..k.neurons())
            .filter(|&i| {
                let w = k.weight(i);
                w.iter().any(|&c| c > 0.05) && w.iter().any(|&c| c < -0.05)
            })
            .count()
    };
    // Imposed, only the few neurons the chain stretches between the two octants.
    let (imposed, unmasked) = (
        mixed_octant(Masking::Imposed),
        mixed_octant(Masking::Unmasked),
    );
    assert!(
        unmasked > 4 * imposed.max(5),
        "neurons in mixed octants: {imposed} imposed, {unmasked} unmasked"
    );
}

/// Every Kohonen variant's step touches a bounded amount of work that never grows with the
/// steps taken (the paper's requirement of its learner).
#[test]
fn variants_step_work_does_not_grow_with_history() {
    for kind in PolicyKind::ALL.into_iter().filter(|k| k.is_kohonen()) {
        let params = kind.kohonen_params(&KohonenParams::default());
        let mut k = KohonenLearner::new(params, 4).unwrap();
        let n = k.neurons();
        // As for the base learner (learners/tests/kohonen.rs), plus the penalty's 2N.
        let bound = n + n + 8 * n + 63 + 2 * 23 + 2 * n;
        let mut rng = rng_from_seed(5);
        let (mut early, mut late) = (0, 0);
        for step in 0..30_000 {
            k.act(&readings(&mut rng));
            let u = unit_f64(&mut rng);
            k.outcome(if u < 0.02 {
                Outcome::Capture
            } else if u < 0.04 {
                Outcome::Collision
            } else {
                Outcome::Nothing
            });
            let w = k.last_step_work().total();
            assert!(w <= bound, "{kind} step {step}: {w}");
            if step < 1000 {
                early = early.max(w);
            } else if step >= 29_000 {
                late = late.max(w);
            }
        }
        assert!(late <= early, "{kind}: late {late}, early {early}");
    }
}
