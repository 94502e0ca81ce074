//! The Lion stand-in: state coding, parameter validation, what it learns, determinism.

use learners::training::run_in;
use learners::{Error, LionParams, LionStandIn, Policy};
use sim_world::rng::{KohonavRng, below, rng_from_seed};
use sim_world::{Move, Outcome, Reading, Readings, RunSeeds, World, WorldConfig};

const E: Reading = Reading::EMPTY;

fn t(d: u32) -> Reading {
    Reading::target(d)
}

fn w(d: u32) -> Reading {
    Reading::wall(d)
}

/// The first stand-in's parameters (343 states, greedy, Q = 0, ε-greedy).
fn legacy() -> LionParams {
    LionParams {
        learning_rate: 0.5,
        discount: 0.9,
        epsilon_start: 0.5,
        epsilon_floor: 0.05,
        epsilon_half_life: 200.0,
        temperature: 0.0,
        q_init: 0.0,
        wall_cuts: vec![1.0, 4.0],
        target_cuts: vec![1.0, 6.0],
    }
}

#[test]
fn default_coding_of_known_readings() {
    let p = LionParams::default();
    assert_eq!((p.codes(), p.states()), (4, 64));
    // Codes: 0 empty, 1 wall adjacent, 2 wall farther, 3 target (any distance).
    let s = |r: Readings| p.state(&r);
    assert_eq!(s([E, E, E]), 0);
    assert_eq!(s([E, t(0), E]), 3 * 4);
    assert_eq!(s([E, t(30), E]), 3 * 4);
    assert_eq!(s([t(7), E, E]), 3 * 16);
    assert_eq!(s([E, E, t(2)]), 3);
    assert_eq!(s([w(0), w(1), w(39)]), 16 + 2 * 4 + 2);
    // A visible target masks every wall.
    assert_eq!(s([w(0), t(5), w(0)]), 3 * 4);
    assert_eq!(s([w(3), E, t(9)]), 3);
    // A negative or NaN distance of a non-empty reading counts as 0.
    let nan_wall = Reading {
        distance: f32::NAN,
        ..w(0)
    };
    let negative_wall = Reading {
        distance: -3.0,
        ..w(0)
    };
    assert_eq!(s([nan_wall, negative_wall, E]), 16 + 4);
    // Every state index is in range.
    for a in [E, w(0), w(2), t(0), t(9)] {
        for b in [E, w(0), w(2), t(0), t(9)] {
            for c in [E, w(0), w(2), t(0), t(9)] {
                assert!(s([a, b, c]) < p.states());
            }
        }
    }
}

#[test]
fn legacy_coding_keeps_its_343_states() {
    let p = legacy();
    assert_eq!((p.codes(), p.states()), (7, 343));
    // Codes: 0 empty; walls 1 (d < 1), 2 (1–3), 3 (4+); targets 4 (d < 1), 5 (1–5), 6 (6+).
    let code = |r| p.code(r, false);
    let codes: Vec<usize> = [E, w(0), w(1), w(3), w(4), t(0), t(1), t(5), t(6), t(39)]
        .into_iter()
        .map(code)
        .collect();
    assert_eq!(codes, [0, 1, 2, 2, 3, 4, 5, 5, 6, 6]);
    assert_eq!(p.code(w(0), true), 0);
    assert_eq!(p.state(&[w(0), t(0), t(10)]), 4 * 7 + 6);
    assert_eq!(p.state(&[w(0), w(2), w(4)]), 49 + 2 * 7 + 3);
}

#[test]
fn validation_rejects_bad_params() {
    assert!(LionParams::default().validate().is_ok());
    assert!(legacy().validate().is_ok());
    type Spoil = fn(&mut LionParams);
    let bad: Vec<(&str, Spoil)> = vec![
        ("lion.learning_rate", |p| p.learning_rate = 1.5),
        ("lion.learning_rate", |p| p.learning_rate = -0.1),
        ("lion.discount", |p| p.discount = f32::NAN),
        ("lion.epsilon_start", |p| p.epsilon_start = 2.0),
        ("lion.epsilon_floor", |p| p.epsilon_floor = 0.5),
        ("lion.epsilon_half_life", |p| p.epsilon_half_life = 0.0),
        ("lion.temperature", |p| p.temperature = -0.01),
        ("lion.temperature", |p| p.temperature = f32::INFINITY),
        ("lion.q_init", |p| p.q_init = f32::NAN),
        ("lion.wall_cuts", |p| p.wall_cuts = vec![4.0, 1.0]),
        ("lion.wall_cuts", |p| p.wall_cuts = vec![1.0, 1.0]),
        ("lion.wall_cuts", |p| p.wall_cuts = vec![0.0]),
        ("lion.target_cuts", |p| {
            p.target_cuts = vec![1.0, 2.0, 3.0, 4.0, 5.0]
        }),
        ("lion.target_cuts", |p| p.target_cuts = vec![f32::NAN]),
    ];
    for (name, spoil) in bad {
        let mut p = LionParams::default();
        spoil(&mut p);
        match p.validate() {
            Err(Error::InvalidParam { name: n, .. }) => assert_eq!(n, name, "{p:?}"),
            other => panic!("{p:?} gave {other:?}, expected {name} rejected"),
        }
        assert!(LionStandIn::new(p, 1).is_err());
    }
}

/// A scripted stand-in for the world around one visible target: it is seen by the left, ahead
/// or right sensor (`bearing` −1, 0, +1) at `distance` free cells. Ahead toward it closes in and
/// captures it at distance 0; ahead while it is aside loses it; a turn moves it one sensor
/// across (turning left brings a left target ahead, an ahead target to the right) or out of
/// view. A captured target is replaced at once by a new one at a random bearing and distance;
/// a lost one only after `LOST_STEPS` steps with nothing in sight.
struct Scripted {
    rng: KohonavRng,
    bearing: i32,
    distance: u32,
    /// Steps left with nothing in sight.
    lost: u32,
}

const LOST_STEPS: u32 = 8;

impl Scripted {
    fn new(seed: u64) -> Scripted {
        let mut s = Scripted {
            rng: rng_from_seed(seed),
            bearing: 0,
            distance: 0,
            lost: 0,
        };
        s.respawn();
        s
    }

    fn respawn(&mut self) {
        self.bearing = below(&mut self.rng, 3) as i32 - 1;
        self.distance = below(&mut self.rng, 10);
    }

    fn readings(&self) -> Readings {
        let mut r = [E; 3];
        if self.lost > 0 {
            return r;
        }
        r[(self.bearing + 1) as usize] = t(self.distance);
        r
    }

    fn apply(&mut self, mv: Move) -> Outcome {
        if self.lost > 0 {
            self.lost -= 1;
            if self.lost == 0 {
                self.respawn();
            }
            return Outcome::Nothing;
        }
        match mv {
            Move::Ahead if self.bearing == 0 && self.distance == 0 => {
                self.respawn();
                return Outcome::Capture;
            }
            Move::Ahead if self.bearing == 0 => self.distance -= 1,
            Move::Ahead => self.lost = LOST_STEPS,
            Move::Left => self.bearing += 1,
            Move::Right => self.bearing -= 1,
        }
        if self.bearing.abs() > 1 {
            self.lost = LOST_STEPS;
        }
        Outcome::Nothing
    }
}

#[test]
fn scripted_training_learns_to_go_for_the_target() {
    let p = LionParams::default();
    let ahead = p.state(&[E, t(3), E]);
    let left = p.state(&[t(3), E, E]);
    let right = p.state(&[E, E, t(3)]);
    for seed in 1..=5 {
        let mut lion = LionStandIn::new(p.clone(), seed).unwrap();
        // Untrained: every move ties.
        assert_eq!(lion.greedy_move(ahead), None);
        let mut env = Scripted::new(seed + 100);
        let mut captures = 0;
        for _ in 0..3000 {
            let mv = lion.act(&env.readings());
            let o = env.apply(mv);
            captures += u32::from(o == Outcome::Capture);
            lion.outcome(o);
        }
        assert!(captures > 50, "seed {seed}: {captures} captures");
        assert_eq!(lion.greedy_move(ahead), Some(Move::Ahead), "seed {seed}");
        assert_eq!(lion.greedy_move(left), Some(Move::Left), "seed {seed}");
        assert_eq!(lion.greedy_move(right), Some(Move::Right), "seed {seed}");
        let q = lion.q_values(ahead);
        assert!(q[1] > q[0] + 0.1 && q[1] > q[2] + 0.1, "seed {seed}: {q:?}");
    }
}

#[test]
fn one_run_in_the_paper_world_learns_the_target_rules() {
    let p = LionParams::default();
    let rules = [
        (p.state(&[E, t(3), E]), Move::Ahead),
        (p.state(&[t(3), E, E]), Move::Left),
        (p.state(&[E, E, t(3)]), Move::Right),
    ];
    let (mut right, mut total) = (0, 0);
    let mut collisions = Vec::new();
    for run in 0..20 {
        let seeds = RunSeeds::new(1, run);
        let mut world =
            World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
        let mut lion = LionStandIn::new(p.clone(), seeds.policy).unwrap();
        let r = run_in(&mut world, &mut lion, 100_000);
        assert!(!r.capped);
        collisions.push(r.collisions);
        for (state, mv) in rules {
            total += 1;
            right += usize::from(lion.greedy_move(state) == Some(mv));
        }
        // A wall adjacent ahead (and no target seen): ahead is the worst move.
        let q = lion.q_values(p.state(&[E, w(0), E]));
        if q != [p.q_init; 3] {
            assert!(q[1] < q[0].min(q[2]), "run {run}: {q:?}");
        }
    }
    assert!(right * 10 >= total * 9, "{right} of {total} rules learned");
}

#[test]
fn unlearned_states_random_walk() {
    let mut lion = LionStandIn::new(LionParams::default(), 7).unwrap();
    let mut counts = [0; 3];
    // No outcome is reported, so nothing is learned and every move keeps Q = q_init.
    for _ in 0..3000 {
        counts[lion.act(&[w(5), E, w(5)]).index()] += 1;
    }
    assert!(
        counts.iter().all(|&c| (900..1100).contains(&c)),
        "{counts:?}"
    );
}

/// Moves of `lion` over one whole run in the world of `seeds`.
fn moves(lion: &mut LionStandIn, seeds: RunSeeds, steps: usize) -> Vec<Move> {
    let mut world =
        World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
    let mut out = Vec::with_capacity(steps);
    while out.len() < steps && world.targets_remaining() > 0 {
        let mv = lion.act(&world.sense());
        lion.outcome(world.apply(mv));
        out.push(mv);
    }
    out
}

#[test]
fn same_seed_same_moves_and_a_saved_learner_continues_identically() {
    let seeds = RunSeeds::new(3, 0);
    let p = LionParams::default();
    let mut a = LionStandIn::new(p.clone(), seeds.policy).unwrap();
    let mut b = LionStandIn::new(p.clone(), seeds.policy).unwrap();
    let ma = moves(&mut a, seeds, 2000);
    assert_eq!(ma, moves(&mut b, seeds, 2000));
    let mut c = LionStandIn::new(p.clone(), seeds.policy ^ 1).unwrap();
    assert_ne!(ma, moves(&mut c, seeds, 2000));
    // Through JSON and back, the learner (table, RNG, pending step) goes on as the original.
    let mut copy: LionStandIn = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
    copy.check_consistent().unwrap();
    let readings = [t(4), E, E];
    for _ in 0..200 {
        let (x, y) = (a.act(&readings), copy.act(&readings));
        assert_eq!(x, y);
        a.outcome(Outcome::Nothing);
        copy.outcome(Outcome::Nothing);
    }
}

#[test]
fn a_state_saved_before_the_new_fields_loads_as_the_first_stand_in() {
    let mut old = LionStandIn::new(legacy(), 5).unwrap();
    old.act(&[E, t(2), E]);
    let mut json: serde_json::Value = serde_json::to_value(&old).unwrap();
    let params = json["params"].as_object_mut().unwrap();
    for key in ["temperature", "q_init", "wall_cuts", "target_cuts"] {
        assert!(params.remove(key).is_some(), "{key}");
    }
    let loaded: LionStandIn = serde_json::from_value(json).unwrap();
    loaded.check_consistent().unwrap();
    assert_eq!(loaded.params(), &legacy());
    // A table that does not fit its parameters is refused.
    let mut json = serde_json::to_value(&old).unwrap();
    json["params"]["wall_cuts"] = serde_json::json!([1.0]);
    let wrong: LionStandIn = serde_json::from_value(json).unwrap();
    assert!(wrong.check_consistent().is_err());
}
