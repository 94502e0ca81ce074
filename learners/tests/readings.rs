//! The reading switches of the Kohonen learner (docs/algorithm.md, "Readings"): each formula
//! on known inputs, and the presets.

use learners::kohonen::{
    ActivityRule, ConscienceTiming, DecayClock, KohonenParams, MeanValue, ReadingPreset, RhoShape,
    ShiftTiming,
};
use learners::{KohonenLearner, Policy};
use sim_world::{Outcome, Reading};

#[test]
fn rho_shapes_at_the_winner_half_the_radius_and_the_radius() {
    // ⌊r⌋ = 8: d = 0, 4 (= r/2), 8 (= r), and one inside.
    let r = 8;
    assert_eq!(RhoShape::OneMinusSquare.rho(0, r), 1.0);
    assert_eq!(RhoShape::OneMinusSquare.rho(4, r), 0.75); // 1 − (1/2)²
    assert_eq!(RhoShape::OneMinusSquare.rho(8, r), 0.0);
    assert_eq!(RhoShape::OneMinusSquare.rho(2, r), 1.0 - 0.0625);
    assert_eq!(RhoShape::SquareOfOneMinus.rho(0, r), 1.0);
    assert_eq!(RhoShape::SquareOfOneMinus.rho(4, r), 0.25); // (1 − 1/2)²
    assert_eq!(RhoShape::SquareOfOneMinus.rho(8, r), 0.0);
    assert_eq!(RhoShape::SquareOfOneMinus.rho(2, r), 0.5625); // (3/4)²
    // Beyond the radius, nothing.
    for shape in RhoShape::ALL {
        assert_eq!(shape.rho(9, r), 0.0);
        assert_eq!(shape.rho(0, 1), 1.0);
    }
}

#[test]
fn activity_rules_on_known_inputs() {
    assert_eq!(ActivityRule::AddCapped.apply(0.25, 0.5), 0.75);
    assert_eq!(ActivityRule::AddCapped.apply(0.75, 0.5), 1.0);
    assert_eq!(ActivityRule::Max.apply(0.25, 0.5), 0.5);
    assert_eq!(ActivityRule::Max.apply(0.75, 0.5), 0.75);
    assert_eq!(ActivityRule::Max.apply(0.0, 1.0), 1.0);
}

/// A learner of `params` after one step on a target two cells ahead.
fn one_step(params: KohonenParams) -> (KohonenLearner, usize, usize) {
    let mut k = KohonenLearner::new(params, 5).unwrap();
    let mv = k.act(&[Reading::EMPTY, Reading::target(2), Reading::EMPTY]);
    let w = k.last_winner().unwrap();
    (k, w, mv.index())
}

#[test]
fn the_learner_raises_activities_with_its_rho_and_rule() {
    let n = 256;
    for rho in RhoShape::ALL {
        for rule in ActivityRule::ALL {
            let mut p = KohonenParams::preset(ReadingPreset::Spec);
            p.rho_activity = rho;
            p.activity_rule = rule;
            let (mut k, w, m) = one_step(p);
            // From zero activities both rules give ρ: 1 at the winner, ρ(6, 12) six away.
            let a = k.activities();
            assert_eq!(a[w], 1.0);
            assert_eq!(a[(1 + m) * n + w], 1.0);
            assert_eq!(a[w + 6], rho.rho(6, 12), "{rho:?} {rule:?}");
            assert_eq!(a[w + 12], 0.0);
            // A second step on the same input: decayed by 3/4, then raised by the rule.
            let before = k.activities()[w + 6];
            k.outcome(Outcome::Nothing);
            k.act(&[Reading::EMPTY, Reading::target(2), Reading::EMPTY]);
            if k.last_winner() == Some(w) {
                let want = rule.apply(before * 0.75, rho.rho(6, 12));
                assert_eq!(k.activities()[w + 6], want, "{rho:?} {rule:?}");
            }
        }
    }
}

#[test]
fn the_weight_update_uses_its_rho() {
    for rho in RhoShape::ALL {
        let mut p = KohonenParams::preset(ReadingPreset::Spec);
        p.rho_weight = rho;
        let fresh = KohonenLearner::new(p.clone(), 5).unwrap();
        let (k, w, _) = one_step(p);
        let x = sim_world::scale_and_mask(&[Reading::EMPTY, Reading::target(2), Reading::EMPTY]);
        // α = 1, ⌊r⌋ = 32: neuron w + 16 moves by ρ(16, 32) of the way to x.
        let j = if w + 16 < 256 { w + 16 } else { w - 16 };
        let r = rho.rho(16, 32);
        for (s, &xs) in x.iter().enumerate() {
            let want = r * xs + (1.0 - r) * fresh.weight(j)[s];
            assert!((k.weight(j)[s] - want).abs() < 1e-6, "{rho:?}");
        }
    }
}

#[test]
fn the_shift_runs_before_or_after_the_move() {
    // A: a target ahead (winner near the chain's middle); B: walls all round (winner 0), far
    // from A's neighbourhood. No conscience, so the same input finds the same winner.
    let a = [Reading::EMPTY, Reading::target(2), Reading::EMPTY];
    let b = [Reading::wall(0); 3];
    for timing in ShiftTiming::ALL {
        let mut p = KohonenParams::preset(ReadingPreset::Spec);
        p.shift_timing = timing;
        p.conscience_gamma = 0.0;
        let mut k = KohonenLearner::new(p, 5).unwrap();
        k.act(&a);
        let wa = k.last_winner().unwrap();
        k.outcome(Outcome::Collision); // V(wa) = −1, activities cleared
        k.act(&b);
        let wb = k.last_winner().unwrap();
        k.outcome(Outcome::Nothing); // V(wb) = 0: no shift; wb's activities raised
        assert!(wa.abs_diff(wb) > 32, "{wa} {wb}");
        assert_eq!(k.state_values()[wb], 0.0);
        k.act(&a);
        assert_eq!(k.last_winner(), Some(wa));
        let after_act = k.state_values()[wb];
        k.outcome(Outcome::Nothing);
        let after_outcome = k.state_values()[wb];
        match timing {
            // The step judges the states that led to it as soon as it starts.
            ShiftTiming::BeforeMove => {
                assert!(after_act < 0.0);
                assert_eq!(after_outcome, after_act);
            }
            // Only once the move is made and came to nothing: carried out in the next step's
            // pass over the values, before that step's own decay.
            _ => {
                assert_eq!(after_act, 0.0, "{timing:?}");
                assert_eq!(after_outcome, 0.0, "{timing:?}");
                k.act(&a);
                assert!(k.state_values()[wb] < 0.0, "{timing:?}");
            }
        }
    }
}

#[test]
fn a_terminal_step_shifts_only_when_asked_to() {
    let readings = [Reading::EMPTY, Reading::target(2), Reading::EMPTY];
    let run = |timing| {
        let mut p = KohonenParams::preset(ReadingPreset::Spec);
        p.shift_timing = timing;
        p.conscience_gamma = 0.0;
        let mut k = KohonenLearner::new(p, 5).unwrap();
        // First a state value of +1 for this input's winner, then a collision from it.
        k.act(&readings);
        k.outcome(Outcome::Capture);
        k.act(&readings);
        k.outcome(Outcome::Collision);
        k.values().to_vec()
    };
    let skip = run(ShiftTiming::AfterMove);
    let shift = run(ShiftTiming::AfterMoveAndTerminal);
    assert_ne!(
        skip, shift,
        "the positive shift ran before the collision credit"
    );
}

#[test]
fn mean_value_and_conscience_switches_change_the_run() {
    use learners::training::train_run;
    use learners::{PolicyKind, PolicyParams};
    use sim_world::{RunSeeds, WorldConfig};
    let run = |f: &dyn Fn(&mut KohonenParams)| {
        let mut params = PolicyParams {
            kohonen: KohonenParams::preset(ReadingPreset::Spec),
            ..PolicyParams::default()
        };
        f(&mut params.kohonen);
        train_run(
            &WorldConfig::default(),
            PolicyKind::Kohonen,
            &params,
            RunSeeds::new(1, 0),
            100_000,
        )
        .unwrap()
    };
    let spec = run(&|_| {});
    assert_ne!(spec, run(&|p| p.mean_value = MeanValue::AllValues));
    assert_ne!(
        spec,
        run(&|p| p.conscience = ConscienceTiming::NewFrequencies)
    );
    assert_ne!(spec, run(&|p| p.decay_clock = DecayClock::Captures));
}

#[test]
fn the_decay_clock_ticks_on_steps_or_on_captures() {
    let readings = [Reading::EMPTY, Reading::target(2), Reading::EMPTY];
    for clock in DecayClock::ALL {
        let mut p = KohonenParams::preset(ReadingPreset::Spec);
        p.decay_clock = clock;
        p.alpha_half_life = 1.0; // one tick halves α
        let mut k = KohonenLearner::new(p, 5).unwrap();
        k.act(&readings);
        k.outcome(Outcome::Nothing);
        let after_step = k.alpha();
        k.act(&readings);
        k.outcome(Outcome::Capture);
        let after_capture = k.alpha();
        match clock {
            DecayClock::Steps => assert_eq!((after_step, after_capture), (0.5, 0.25)),
            DecayClock::Captures => assert_eq!((after_step, after_capture), (1.0, 0.5)),
        }
    }
}

#[test]
fn presets_and_names() {
    let spec = KohonenParams::preset(ReadingPreset::Spec);
    // The first calibration's reading, exactly.
    assert_eq!(spec.rho_weight, RhoShape::OneMinusSquare);
    assert_eq!(spec.rho_activity, RhoShape::OneMinusSquare);
    assert_eq!(spec.activity_rule, ActivityRule::AddCapped);
    assert_eq!(spec.shift_timing, ShiftTiming::BeforeMove);
    assert_eq!(spec.mean_value, MeanValue::StateValues);
    assert_eq!(spec.conscience, ConscienceTiming::OldFrequencies);
    assert_eq!(spec.decay_clock, DecayClock::Steps);
    assert_eq!(
        (spec.alpha_half_life, spec.radius_half_life),
        (1600.0, 400.0)
    );
    assert!(
        !spec.flush_weights,
        "spec keeps the arithmetic it was measured with"
    );
    assert!(KohonenParams::default().flush_weights);
    assert_eq!(spec.preset_name(), Some("spec"));
    assert_eq!(
        KohonenParams::default(),
        KohonenParams::preset(ReadingPreset::Corrected)
    );
    assert_eq!(KohonenParams::default().preset_name(), Some("corrected"));
    // The paper's printed constants are the same in every preset.
    let c = KohonenParams::default();
    assert_eq!(
        (c.neurons, c.alpha_start, c.alpha_floor),
        (256, 1.0, 1.0 / 32.0)
    );
    assert_eq!(
        (c.radius_start, c.radius_floor, c.activity_radius),
        (32.0, 6.0, 12.0)
    );
    assert_eq!(
        (c.activity_decay, c.conscience_beta, c.conscience_gamma),
        (0.75, 1.0 / 1024.0, 8.0)
    );
    assert_eq!(
        (
            c.move_offset,
            c.negative_decay_divisor,
            c.initial_ahead_value
        ),
        (0.03, 30.0, 0.5)
    );
    // Names parse, with - or _.
    assert_eq!(
        "square-of-one-minus".parse::<RhoShape>().unwrap(),
        RhoShape::SquareOfOneMinus
    );
    assert_eq!(
        "spec".parse::<ReadingPreset>().unwrap(),
        ReadingPreset::Spec
    );
    let err = "round".parse::<ActivityRule>().unwrap_err().to_string();
    assert!(err.contains("add_capped") && err.contains("max"), "{err}");
}

#[test]
fn a_state_saved_before_the_switches_loads_as_the_spec_reading() {
    let k = KohonenLearner::new(KohonenParams::preset(ReadingPreset::Corrected), 1).unwrap();
    let mut json: serde_json::Value = serde_json::to_value(&k).unwrap();
    let params = json["params"].as_object_mut().unwrap();
    for f in [
        "rho_weight",
        "rho_activity",
        "activity_rule",
        "shift_timing",
        "mean_value",
        "conscience",
        "decay_clock",
        "flush_weights",
    ] {
        params.remove(f).unwrap();
    }
    json.as_object_mut().unwrap().remove("pending_shift");
    let old: KohonenLearner = serde_json::from_value(json).unwrap();
    let spec = KohonenParams::preset(ReadingPreset::Spec);
    assert_eq!(old.params().rho_weight, spec.rho_weight);
    assert_eq!(old.params().shift_timing, spec.shift_timing);
    assert_eq!(old.params().decay_clock, spec.decay_clock);
    assert_eq!(old.params().flush_weights, spec.flush_weights);
}

#[test]
fn flushed_weights_never_reach_the_subnormals() {
    // A sensor masked to 0 for many steps pulls the weights' other components toward 0; with
    // flush_weights they stop at exactly 0 instead of passing through the subnormal floats.
    let readings = [Reading::EMPTY, Reading::target(2), Reading::EMPTY];
    for flush in [false, true] {
        let p = KohonenParams {
            flush_weights: flush,
            ..KohonenParams::default()
        };
        let mut k = KohonenLearner::new(p, 5).unwrap();
        for _ in 0..3000 {
            k.act(&readings);
            k.outcome(Outcome::Nothing);
        }
        let w = k.weight(k.last_winner().unwrap());
        let subnormal = (0..256)
            .flat_map(|i| k.weight(i))
            .filter(|x| *x != 0.0 && x.abs() < f32::MIN_POSITIVE)
            .count();
        if flush {
            assert_eq!(subnormal, 0);
            assert_eq!(
                (w[0], w[2]),
                (0.0, 0.0),
                "the masked components are exactly 0"
            );
        } else {
            assert!(
                subnormal > 0,
                "without the flush the pulls reach the subnormals"
            );
        }
    }
}

#[test]
fn the_mean_value_averages_the_states_or_every_value() {
    // A fresh network: state values 0, move values (0, 0.5, 0) for each of the 256 neurons.
    let mut p = KohonenParams::preset(ReadingPreset::Spec);
    p.mean_value = MeanValue::StateValues;
    assert_eq!(KohonenLearner::new(p.clone(), 1).unwrap().mean_value(), 0.0);
    p.mean_value = MeanValue::AllValues;
    // 256 × 0.5 over 1024 values.
    assert_eq!(KohonenLearner::new(p, 1).unwrap().mean_value(), 0.125);
}

#[test]
fn the_conscience_uses_the_old_or_the_updated_frequencies() {
    // An input exactly on neuron 128's weight. With the old frequencies every bias is 0 and
    // 128 wins. With the updated ones, 128 has just been counted closest: its bias is
    // −γβ(1 − 1/N), which at γ = 100 (0.097) outweighs a neighbour's distance (3 · 2/255 =
    // 0.024), so a neighbour wins.
    for timing in ConscienceTiming::ALL {
        let mut p = KohonenParams::preset(ReadingPreset::Spec);
        p.conscience = timing;
        p.conscience_gamma = 100.0;
        let mut k = KohonenLearner::new(p, 1).unwrap();
        let x = k.weight(128);
        k.act_on(x);
        let w = k.last_winner().unwrap();
        match timing {
            ConscienceTiming::OldFrequencies => assert_eq!(w, 128),
            ConscienceTiming::NewFrequencies => assert!(w == 127 || w == 129, "winner {w}"),
        }
    }
}
