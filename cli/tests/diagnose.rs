//! `kohonav diagnose`: the counters on hand-made worlds and scripted steps, against the
//! experiment, and through the command line.

use std::process::Command;

use kohonav::diagnose::{
    PolicyDiagnosis, SegmentStats, SubCube, Tally, diagnose_run, json, run_diagnosis, sub_cube,
};
use kohonav::experiment::{ExperimentConfig, run_experiment};
use learners::training::Step;
use learners::{AnyPolicy, PolicyKind, PolicyParams};
use sim_world::{Move, Outcome, Reading, World, scale_and_mask};

const ALL_40: usize = 4;

fn fixed_on(text: &str, range: u32, step_cap: u64) -> SegmentStats {
    let world = World::from_text(text, range).unwrap();
    let policy = AnyPolicy::new(PolicyKind::Fixed, &PolicyParams::default(), 7).unwrap();
    let d = PolicyDiagnosis::pool(PolicyKind::Fixed, &[diagnose_run(world, policy, step_cap)]);
    d.segments[ALL_40]
        .as_ref()
        .expect("the run finished")
        .stats()
}

#[test]
fn fixed_behaviour_straight_at_a_target_has_known_counts() {
    // Target two cells ahead: AHEAD at d = 1, AHEAD at d = 0 (the capture).
    let s = fixed_on(
        ".....\n\
         .....\n\
         .>.o.\n\
         .....\n\
         .....",
        3,
        100,
    );
    assert_eq!(s.steps_per_target, Some(2.0));
    let a = &s.ahead_given_target_ahead;
    assert_eq!((a.d0.steps, a.d0.p), (1, Some(1.0)));
    assert_eq!((a.d1_5.steps, a.d1_5.p), (1, Some(1.0)));
    assert_eq!((a.d6_15.steps, a.d6_15.p), (0, None));
    assert_eq!((a.all.steps, a.all.p), (2, Some(1.0)));
    assert_eq!(s.one_side.steps, 0);
    assert_eq!(s.one_side.toward, None);
    assert_eq!(s.no_target_in_sight_per_target, Some(0.0));
    assert_eq!(s.ahead_given_no_target_in_sight, None);
    assert_eq!(s.collisions_per_target, Some(0.0));
    assert_eq!(s.dithers_per_target, Some(0.0));
    // Not a Kohonen network: statistic 6 does not apply.
    assert_eq!(s.kohonen.never_won_in_segment, None);
    assert_eq!(s.kohonen.distinct_winners.target, None);
}

#[test]
fn fixed_behaviour_turns_toward_a_target_on_the_left() {
    // Left sensor (north-east) sees the target at d = 1: LEFT, then AHEAD twice.
    let s = fixed_on(
        "...o.\n\
         .....\n\
         .>...\n\
         .....\n\
         .....",
        3,
        100,
    );
    assert_eq!(s.steps_per_target, Some(3.0));
    assert_eq!(s.one_side.steps, 1);
    assert_eq!(s.one_side.toward, Some(1.0));
    assert_eq!(s.one_side.away, Some(0.0));
    assert_eq!(s.one_side.ahead, Some(0.0));
    assert_eq!(s.ahead_given_target_ahead.all.steps, 2);
    assert_eq!(s.ahead_given_target_ahead.all.p, Some(1.0));
}

const WALLED: &str = "\
    ..........#.....\n\
    .o........#...o.\n\
    ..........#.....\n\
    ....o...........\n\
    ........####....\n\
    ...>............\n\
    ..............o.\n\
    .#####..........\n\
    ..........o.....\n\
    ...o............\n\
    ........#.......\n\
    ........#...o...";

#[test]
fn fixed_behaviour_always_takes_a_visible_target_in_a_walled_world() {
    // Random moves between targets, but whenever a target is ahead the fixed behaviour goes
    // AHEAD, and whenever only one side sees one it turns toward it: both exactly 1.
    let s = fixed_on(WALLED, 16, 100_000);
    assert_eq!(s.targets, 7);
    let a = &s.ahead_given_target_ahead;
    assert!(a.all.steps >= 7, "{a:?}");
    assert_eq!(a.all.p, Some(1.0));
    for f in [a.d0, a.d1_5, a.d6_15, a.d16_plus] {
        assert!(f.p.is_none_or(|p| p == 1.0), "{f:?}");
    }
    assert!(s.one_side.steps > 0);
    assert_eq!(s.one_side.toward, Some(1.0));
    assert!(s.no_target_in_sight_per_target.unwrap() > 0.0);
}

fn step(captured: usize, readings: [Reading; 3], mv: Move, outcome: Outcome) -> Step {
    Step {
        captured,
        readings,
        mv,
        outcome,
    }
}

/// The dither counts of a scripted move sequence (all steps hunting target 1 of 1).
fn dithers(moves: &str, capture_at_end: bool) -> (u64, u64) {
    let e = Reading::EMPTY;
    let mut t = Tally::new(1, None);
    let n = moves.len();
    for (i, c) in moves.chars().enumerate() {
        let mv = match c {
            'L' => Move::Left,
            'R' => Move::Right,
            _ => Move::Ahead,
        };
        let outcome = if capture_at_end && i + 1 == n {
            Outcome::Capture
        } else {
            Outcome::Nothing
        };
        t.record(&step(0, [e; 3], mv, outcome), None);
    }
    let d = t.finish(usize::from(capture_at_end), !capture_at_end);
    let seg = d.segments[ALL_40].as_ref().expect("counted");
    (seg.counts.dithers, seg.counts.alternating_runs)
}

#[test]
fn scripted_moves_give_the_defined_dither_counts() {
    assert_eq!(dithers("LRLRA", true), (3, 1));
    assert_eq!(dithers("LRLA", true), (2, 0));
    assert_eq!(dithers("LLRLA", true), (2, 0));
    // One alternating run of 6 turns after the first L, then a repeated R starts anew.
    assert_eq!(dithers("LLRLRLRRA", true), (5, 1));
    // Two runs separated by AHEAD; AHEAD breaks a reversal (L A R is no dither).
    assert_eq!(dithers("LRLRALARLRLA", true), (6, 2));
    // Turning the same way is no dither.
    assert_eq!(dithers("LLLLA", true), (0, 0));
}

#[test]
fn an_alternating_run_at_the_step_cap_counts_for_the_target_hunted() {
    let e = Reading::EMPTY;
    // Two targets: the first captured, the second hunted with L R L R when the cap hits.
    let mut t = Tally::new(2, None);
    t.record(&step(0, [e; 3], Move::Ahead, Outcome::Capture), None);
    for mv in [Move::Left, Move::Right, Move::Left, Move::Right] {
        t.record(&step(1, [e; 3], mv, Outcome::Nothing), None);
    }
    let d = t.finish(1, true);
    // The run did not capture target 2, so it counts in no segment that holds target 2.
    assert!(d.segments[ALL_40].is_none());
    let mut t = Tally::new(2, None);
    t.record(&step(0, [e; 3], Move::Ahead, Outcome::Capture), None);
    for mv in [Move::Left, Move::Right, Move::Left, Move::Right] {
        t.record(&step(1, [e; 3], mv, Outcome::Nothing), None);
    }
    t.record(&step(1, [e; 3], Move::Ahead, Outcome::Capture), None);
    let d = t.finish(2, false);
    let all = &d.segments[ALL_40].as_ref().unwrap().counts;
    assert_eq!((all.steps, all.targets), (6, 2));
    assert_eq!((all.dithers, all.alternating_runs), (3, 1));
}

#[test]
fn sub_cubes_of_known_inputs() {
    assert_eq!(sub_cube([0.0, 0.0, 0.0]), SubCube::Empty);
    assert_eq!(sub_cube([-0.3, 0.0, 0.0]), SubCube::Wall);
    assert_eq!(sub_cube([-0.3, -1.0, -0.1]), SubCube::Wall);
    assert_eq!(sub_cube([0.5, 0.0, 0.0]), SubCube::Target);
    assert_eq!(sub_cube([0.0, 0.0, 1.0]), SubCube::Target);
    let (t, w, e) = (Reading::target(3), Reading::wall(2), Reading::EMPTY);
    // Walls are masked to 0 when a target is in sight.
    assert_eq!(sub_cube(scale_and_mask(&[w, t, w])), SubCube::Target);
    assert_eq!(scale_and_mask(&[w, e, t])[0], 0.0);
    assert_eq!(sub_cube(scale_and_mask(&[w, e, w])), SubCube::Wall);
    assert_eq!(sub_cube(scale_and_mask(&[e, e, e])), SubCube::Empty);
}

#[test]
fn scripted_winners_give_known_neuron_counts() {
    let (t, w, e) = (Reading::target(2), Reading::wall(1), Reading::EMPTY);
    let mut tally = Tally::new(1, Some(4));
    let nothing = Outcome::Nothing;
    tally.record(&step(0, [t, w, e], Move::Ahead, nothing), Some(2)); // left only
    tally.record(&step(0, [t, e, w], Move::Left, nothing), Some(2)); // left only
    tally.record(&step(0, [e, w, t], Move::Right, nothing), Some(3)); // right only
    tally.record(&step(0, [w, e, w], Move::Right, nothing), Some(1)); // wall
    tally.record(&step(0, [e, e, e], Move::Right, nothing), Some(1)); // empty
    tally.record(&step(0, [e, e, e], Move::Right, nothing), Some(99)); // out of range: ignored
    tally.record(&step(0, [e, t, e], Move::Ahead, Outcome::Capture), Some(3)); // target ahead
    let d = tally.finish(1, false);
    let s = PolicyDiagnosis::pool(PolicyKind::Kohonen, &[d]).segments[ALL_40]
        .as_ref()
        .unwrap()
        .stats();
    let k = &s.kohonen;
    assert_eq!(k.neurons, Some(4));
    assert_eq!(k.never_won_in_segment, Some(1.0)); // neuron 0
    assert_eq!(k.never_won_so_far, Some(1.0));
    assert_eq!(k.distinct_winners.target, Some(2.0)); // 2 and 3
    assert_eq!(k.distinct_winners.wall, Some(1.0));
    assert_eq!(k.distinct_winners.empty, Some(1.0));
    assert_eq!(k.distinct_winners.left_only, Some(1.0));
    assert_eq!(k.distinct_winners.right_only, Some(1.0));
    assert_eq!(k.top_neuron_share.target, Some(0.5)); // 2 of 4 target steps
    assert_eq!(k.top_neuron_share.left_only, Some(1.0)); // one neuron for every left-only state
    assert_eq!(k.class_steps.target, Some(4));
    assert_eq!(k.class_steps.left_only, Some(2));
    // The other counters see all 7 steps.
    assert_eq!(s.steps_per_target, Some(7.0));
    assert_eq!(s.one_side.steps, 3);
    assert_eq!(s.one_side.toward, Some(2.0 / 3.0));
    assert_eq!(s.one_side.away, Some(0.0));
    assert_eq!(s.one_side.ahead, Some(1.0 / 3.0));
    assert_eq!(s.no_target_in_sight_per_target, Some(3.0));
    assert_eq!(s.ahead_given_no_target_in_sight, Some(0.0));
}

fn config(policies: Vec<PolicyKind>, runs: u32, seed: u64) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(policies, runs, seed);
    c.step_cap = 30_000;
    c
}

#[test]
fn kohonen_neuron_counts_are_in_range_and_consistent() {
    let c = config(vec![PolicyKind::Kohonen], 3, 5);
    let d = run_diagnosis(&c, &|| {}).unwrap();
    let mut seen = 0;
    for s in d[0].segments.iter().flatten() {
        seen += 1;
        let st = s.stats();
        let k = &st.kohonen;
        assert_eq!(k.neurons, Some(256));
        for v in [k.never_won_in_segment, k.never_won_so_far] {
            assert!(v.is_some_and(|v| (0.0..=256.0).contains(&v)), "{k:?}");
        }
        assert!(k.never_won_so_far.unwrap() <= k.never_won_in_segment.unwrap());
        let n = s.neurons.as_ref().unwrap();
        for c in 0..5 {
            assert!(n.distinct[c] <= 256 * n.runs);
            assert!(n.top[c] <= n.wins[c]);
            assert!(n.distinct[c] <= n.wins[c]);
        }
        for share in [
            k.top_neuron_share.target,
            k.top_neuron_share.wall,
            k.top_neuron_share.left_only,
        ]
        .into_iter()
        .flatten()
        {
            assert!((0.0..=1.0).contains(&share));
        }
        // Every step has a winner in exactly one sub-cube; the one-side steps of statistic 2
        // are exactly the left-only and right-only target states.
        assert_eq!(n.wins[0] + n.wins[1] + n.wins[2], s.counts.steps);
        assert_eq!(n.wins[3] + n.wins[4], s.counts.side_seen);
        let ahead_seen: u64 = s.counts.ahead_seen.iter().sum();
        assert!(ahead_seen + s.counts.side_seen <= n.wins[0]);
    }
    assert!(seen > 0);
}

#[test]
fn steps_per_target_is_the_experiments_segment_mean() {
    let c = config(PolicyKind::ALL.to_vec(), 6, 3);
    let diag = run_diagnosis(&c, &|| {}).unwrap();
    let exp = run_experiment(&c, &|| {}).unwrap();
    for (d, e) in diag.iter().zip(&exp) {
        assert_eq!(d.kind, e.kind);
        assert_eq!(d.capped_runs, e.summary.capped_runs);
        for (s, est) in d.segments.iter().zip(&e.summary.segments) {
            match (s, est) {
                (Some(s), Some(est)) => {
                    let ours = s.stats().steps_per_target.unwrap();
                    assert!((ours - est.mean).abs() <= 1e-9 * est.mean, "{ours} {est:?}");
                    assert_eq!(s.runs as usize, est.n);
                }
                (None, None) => {}
                other => panic!("{:?}: {other:?}", d.kind),
            }
        }
        // Collisions of the uncapped runs, all 40 targets.
        let collisions: u64 = e
            .runs
            .iter()
            .filter(|r| !r.capped)
            .map(|r| r.collisions)
            .sum();
        let all = d.segments[ALL_40].as_ref().unwrap();
        assert_eq!(all.counts.collisions, collisions);
        if d.kind == PolicyKind::Fixed {
            let st = all.stats();
            assert_eq!(st.ahead_given_target_ahead.all.p, Some(1.0));
            assert_eq!(st.one_side.toward, Some(1.0));
        }
    }
}

#[test]
fn same_seed_same_json() {
    let c = config(PolicyKind::ALL.to_vec(), 4, 9);
    let a = serde_json::to_string(&json(&c, &run_diagnosis(&c, &|| {}).unwrap())).unwrap();
    let b = serde_json::to_string(&json(&c, &run_diagnosis(&c, &|| {}).unwrap())).unwrap();
    assert_eq!(a, b);
    let c2 = config(PolicyKind::ALL.to_vec(), 4, 10);
    let other = serde_json::to_string(&json(&c2, &run_diagnosis(&c2, &|| {}).unwrap())).unwrap();
    assert_ne!(a, other);
}

#[test]
fn bad_configurations_are_refused_before_work() {
    assert!(run_diagnosis(&config(vec![PolicyKind::Fixed], 0, 1), &|| {}).is_err());
    let mut c = config(vec![PolicyKind::Fixed], 1, 1);
    c.step_cap = 0;
    assert!(run_diagnosis(&c, &|| {}).is_err());
    assert!(run_diagnosis(&config(vec![], 1, 1), &|| {}).is_err());
}

fn kohonav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("kohonav runs")
}

#[test]
fn command_line_refuses_bad_arguments_without_panicking() {
    for args in [
        &["diagnose", "--runs", "0"][..],
        &["diagnose", "--runs", "-2"],
        &["diagnose", "--step-cap", "0"],
        &["diagnose", "--policy", "nope"],
        &["diagnose", "--size", "0"],
        &["diagnose", "--alpha-half-life", "-1"],
    ] {
        let out = kohonav(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    let out = kohonav(&["diagnose", "--runs", "0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--runs must be at least 1"));
}

#[test]
fn command_line_json_has_every_segment_and_nulls_where_a_statistic_does_not_apply() {
    let out = kohonav(&[
        "diagnose", "--policy", "all", "--runs", "3", "--seed", "2", "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["runs"], 3);
    for name in ["kohonen", "lion", "fixed"] {
        for seg in ["first_5", "middle_30", "last_5", "final", "all_40"] {
            let s = &doc["policies"][name]["segments"][seg];
            assert!(
                s["steps_per_target"].as_f64().is_some(),
                "{name} {seg}: {s}"
            );
            let never = &s["kohonen"]["never_won_in_segment"];
            assert_eq!(never.is_null(), name != "kohonen", "{name} {seg}");
        }
    }
    assert_eq!(
        doc["policies"]["fixed"]["segments"]["all_40"]["ahead_given_target_ahead"]["all"]["p"],
        1.0
    );
    let table = kohonav(&["diagnose", "--policy", "fixed", "--runs", "2"]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(text.contains("P(AHEAD | target ahead)"), "{text}");
    assert!(text.contains("targets 36-40"), "{text}");
}
