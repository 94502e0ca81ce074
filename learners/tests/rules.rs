//! Rules read from a trained network (learners::rules): extraction is deterministic and
//! consistent with the network, the file format round-trips and names the line of any error,
//! and the rules policy is a seeded, history-independent function of the readings.

use learners::rules::{
    Cond, ExtractOptions, Rule, RuleSet, RulesPolicy, Term, U_FAINTEST, U_FAR, U_MID, best_term,
    extract, memberships,
};
use learners::{AnyPolicy, Error, KohonenLearner, Policy, PolicyKind, PolicyParams, PolicySpec};
use sim_world::rng::rng_from_seed;
use sim_world::{Move, Reading, Readings, RunSeeds, World, WorldConfig, scale_and_mask};

/// The network of a whole training run (run 0 of `seed`, as `kohonav run --seed S`).
fn trained(seed: u64) -> KohonenLearner {
    let seeds = RunSeeds::new(seed, 0);
    let mut world =
        World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
    let mut policy =
        AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), seeds.policy).unwrap();
    let run = learners::training::run_in(&mut world, &mut policy, 100_000);
    assert!(!run.capped);
    let AnyPolicy::Kohonen(net) = policy else {
        unreachable!()
    };
    *net
}

#[test]
fn extraction_from_a_saved_state_is_deterministic_and_round_trips() {
    let net = trained(11);
    // Through a state file, as `kohonav network rules STATE` reads it.
    let bytes = learners::state::to_bytes(&AnyPolicy::Kohonen(Box::new(net.clone())));
    let AnyPolicy::Kohonen(loaded) = learners::state::from_bytes(&bytes).unwrap() else {
        panic!("a Kohonen state")
    };
    let options = ExtractOptions::default();
    let a = extract(&net, &options, "seed 11").unwrap();
    let b = extract(&loaded, &options, "seed 11").unwrap();
    let text = a.to_text();
    assert_eq!(
        text,
        b.to_text(),
        "the same network twice gives the same bytes"
    );
    assert_eq!(a, b);
    let parsed = RuleSet::parse(&text).unwrap();
    assert_eq!(parsed, a, "parse(write(rules)) == rules");
    assert_eq!(
        parsed.to_text(),
        text,
        "write(parse(write(rules))) is the same bytes"
    );
    assert!(
        (5..=40).contains(&a.rules.len()),
        "a short list: {} rules\n{text}",
        a.rules.len()
    );
    assert!(text.starts_with("kohonav-rules 1\n"));
    assert!(
        text.contains("\nfrom: seed 11; min support 1% of wins or neurons, merge tolerance 0.15\n")
    );
    assert!(
        text.trim_end()
            .lines()
            .last()
            .unwrap()
            .starts_with("otherwise -> ")
    );
}

/// Recomputes each rule's support and probabilities from the network directly: every neuron
/// counts in the one rule that covers its best-matching terms (rules never overlap), or in the
/// otherwise rule if none does; a rule's probabilities are its neurons' move probabilities under
/// the learner's own rule, weighted by their win frequencies.
#[test]
fn rules_say_what_their_neurons_do() {
    for seed in [11, 12] {
        let net = trained(seed);
        let set = extract(&net, &ExtractOptions::default(), "").unwrap();
        for (i, a) in set.rules.iter().enumerate() {
            for b in &set.rules[i + 1..] {
                let meet = a.when.iter().zip(&b.when).all(|(x, y)| {
                    (0..7).any(|t| covers(*x, Term::ALL[t]) && covers(*y, Term::ALL[t]))
                });
                assert!(!meet, "{} and {} overlap", a.text(), b.text());
            }
        }
        let n = set.rules.len();
        let (mut neurons, mut support, mut mass) =
            (vec![0u32; n + 1], vec![0f64; n + 1], vec![[0f64; 3]; n + 1]);
        let total: f64 = net.frequencies().iter().map(|&f| f64::from(f)).sum();
        for i in 0..net.neurons() {
            let terms = net.weight(i).map(best_term);
            let k = set
                .rules
                .iter()
                .position(|r| (0..3).all(|s| covers(r.when[s], terms[s])))
                .unwrap_or(n);
            let p =
                learners::kohonen::move_probabilities(net.move_values(i), net.params().move_offset);
            let f = f64::from(net.frequencies()[i]);
            neurons[k] += 1;
            support[k] += f;
            for j in 0..3 {
                mass[k][j] += f * f64::from(p[j]);
            }
        }
        for (k, r) in set.rules.iter().chain([&set.otherwise]).enumerate() {
            assert_eq!(r.neurons, neurons[k], "seed {seed}: {}", r.text());
            let share = 1000.0 * support[k] / total;
            assert!(
                (f64::from(r.wins_permille) - share).abs() <= 0.5 + 1e-9,
                "seed {seed}: {} has {share} per mille of wins",
                r.text()
            );
            if k < n {
                assert!(
                    share >= 10.0 - 1e-9 || f64::from(r.neurons) >= 2.56,
                    "below the 1% support: {}",
                    r.text()
                );
            }
            for (j, m) in mass[k].iter().enumerate() {
                let p = 1000.0 * m / support[k];
                assert!(
                    (f64::from(r.permille[j]) - p).abs() <= 1.0,
                    "seed {seed}: {} move {j}: {p}",
                    r.text()
                );
            }
        }
    }
}

fn covers(c: Cond, t: Term) -> bool {
    match c {
        Cond::Any => true,
        Cond::Is(u) => u == t,
        Cond::Wall => matches!(t, Term::WallNear | Term::WallMid | Term::WallFar),
        Cond::Target => matches!(t, Term::TargetNear | Term::TargetMid | Term::TargetFar),
    }
}

#[test]
fn memberships_are_a_partition_with_the_documented_peaks() {
    let u = |d: u32| sim_world::scale_reading(Reading::target(d));
    assert_eq!((U_MID, U_FAR, U_FAINTEST), (u(5), u(15), u(38)));
    for k in -2000..=2000 {
        let s = k as f32 / 2000.0;
        let m = memberships(s);
        let sum: f32 = m.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6, "s = {s}: {m:?}");
        assert!(
            m.iter().all(|&x| (0.0..=1.0).contains(&x)),
            "s = {s}: {m:?}"
        );
        // A wall reading is never a target, and the other way round.
        if s < 0.0 {
            assert_eq!(&m[4..], &[0.0; 3], "s = {s}");
        } else {
            assert_eq!(&m[1..4], &[0.0; 3], "s = {s}");
        }
    }
    let of = |r: Reading| memberships(sim_world::scale_reading(r));
    let one = |t: Term| {
        let mut m = [0.0; 7];
        m[t.index()] = 1.0;
        m
    };
    assert_eq!(of(Reading::EMPTY), one(Term::Empty));
    assert_eq!(of(Reading::wall(0)), one(Term::WallNear));
    assert_eq!(of(Reading::target(0)), one(Term::TargetNear));
    assert_eq!(of(Reading::target(5)), one(Term::TargetMid));
    for d in [15, 20, 30, 38] {
        assert_eq!(of(Reading::wall(d)), one(Term::WallFar), "d = {d}");
    }
    // Between the knots, two neighbours share the reading.
    let m = of(Reading::target(2));
    assert!(m[Term::TargetNear.index()] > 0.5 && m[Term::TargetMid.index()] > 0.0);
    let m = of(Reading::wall(10));
    assert!(m[Term::WallMid.index()] > 0.0 && m[Term::WallFar.index()] > 0.5);
    // A neuron's weight between the classes is partly empty.
    let m = memberships(-0.5 * U_FAINTEST);
    assert_eq!((m[0], m[Term::WallFar.index()]), (0.5, 0.5));
    assert_eq!(best_term(0.0), Term::Empty);
    assert_eq!(best_term(-0.99), Term::WallNear);
    assert_eq!(best_term(0.4), Term::TargetFar);
}

const SMALL: &str = "kohonav-rules 1
# a comment
from: hand-written
target ahead mid -> AHEAD (1.000, 4 neurons, 30.0% of wins; LEFT 0.000, RIGHT 0.000)
target ahead far -> AHEAD (0.500, 2 neurons, 10.0% of wins; LEFT 0.250, RIGHT 0.250)
wall left near and wall ahead -> RIGHT (0.800, 1 neuron, 5.5% of wins; LEFT 0.100, AHEAD 0.100)
otherwise -> LEFT (0.400, 0 neurons, 0.0% of wins; AHEAD 0.300, RIGHT 0.300)
";

fn readings(l: Reading, a: Reading, r: Reading) -> Readings {
    [l, a, r]
}

#[test]
fn rules_fire_by_membership_and_otherwise_takes_the_rest() {
    let set = RuleSet::parse(SMALL).unwrap();
    assert_eq!(set.rules.len(), 3);
    assert_eq!(
        set.rules[2].when,
        [Cond::Is(Term::WallNear), Cond::Wall, Cond::Any]
    );
    assert_eq!(set.rules[2].prefers, Move::Right);
    assert_eq!(set.source, "hand-written");
    let policy = RulesPolicy::new(set.clone(), 1).unwrap();
    let e = Reading::EMPTY;
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6);
    // Target ahead at d = 5: mid alone, all of it.
    let p = policy.probabilities(&readings(e, Reading::target(5), e));
    assert!(close(p, [0.0, 1.0, 0.0]), "{p:?}");
    // At d = 10 mid and far share the reading: the two rules mix by their memberships.
    let m = memberships(sim_world::scale_reading(Reading::target(10)));
    let (mid, far) = (m[Term::TargetMid.index()], m[Term::TargetFar.index()]);
    let p = policy.probabilities(&readings(e, Reading::target(10), e));
    let want = [0.25 * far, mid + 0.5 * far, 0.25 * far];
    assert!(close(p, want), "{p:?} vs {want:?}");
    // Target ahead at d = 2: near has no rule, so otherwise takes the near share.
    let m = memberships(sim_world::scale_reading(Reading::target(2)));
    let (near, mid) = (m[Term::TargetNear.index()], m[Term::TargetMid.index()]);
    let p = policy.probabilities(&readings(e, Reading::target(2), e));
    let want = [0.4 * near, mid + 0.3 * near, 0.3 * near];
    assert!(close(p, want), "{p:?} vs {want:?}");
    // A wall at any distance ahead meets "wall ahead"; the right sensor may read anything.
    for d in [0, 7, 30] {
        let p = policy.probabilities(&readings(
            Reading::wall(0),
            Reading::wall(d),
            Reading::wall(3),
        ));
        assert!(close(p, [0.1, 0.1, 0.8]), "d = {d}: {p:?}");
    }
    // Nothing fires: otherwise alone.
    let p = policy.probabilities(&readings(e, e, e));
    assert!(close(p, [0.4, 0.3, 0.3]), "{p:?}");
    // Masking: with a target in sight the walls read empty, as the learner sees them.
    let p = policy.probabilities(&readings(
        Reading::wall(0),
        Reading::target(5),
        Reading::wall(0),
    ));
    assert!(close(p, [0.0, 1.0, 0.0]), "{p:?}");
    assert_eq!(
        policy
            .probabilities_of(scale_and_mask(&readings(e, e, e)))
            .1,
        policy.probabilities_of([0.3, -0.9, 0.0]).1
    );
}

/// The step is a function of the readings and one draw: the same reading after any history
/// gives the same move from the same stream position, the work per step is the same for every
/// input and history, and the seed alone fixes the moves.
#[test]
fn rules_policy_step_is_history_independent_and_seeded() {
    let set = extract(&trained(12), &ExtractOptions::default(), "").unwrap();
    let mut world = World::generate(
        &WorldConfig::default(),
        &mut rng_from_seed(RunSeeds::new(5, 0).world),
    )
    .unwrap();
    let mut inputs = Vec::new();
    let mut fixed = learners::FixedBehaviour::new(5);
    for _ in 0..3000 {
        let r = world.sense();
        inputs.push(r);
        world.apply(fixed.act(&r));
    }
    let (mut a, mut b) = (
        RulesPolicy::new(set.clone(), 9).unwrap(),
        RulesPolicy::new(set.clone(), 9).unwrap(),
    );
    // A reading on which no move is near certain, so any drift in the probabilities shows.
    let probe = *inputs
        .iter()
        .find(|r| a.probabilities(r).iter().all(|&p| p < 0.6))
        .expect("an undecided reading");
    let reference = a.probabilities(&probe);
    let mut work = None;
    // Two different histories of the same length (so the same stream position).
    for (ra, rb) in inputs.iter().zip(inputs.iter().rev()) {
        a.act(ra);
        a.outcome(sim_world::Outcome::Collision);
        b.act(rb);
        b.outcome(sim_world::Outcome::Capture);
        for p in [&a, &b] {
            assert_eq!(*work.get_or_insert(p.last_step_work()), p.last_step_work());
        }
        assert_eq!(a.probabilities(&probe), reference);
        assert_eq!(b.probabilities(&probe), reference);
        // And the move it draws next: the same from the same stream position.
        let (mut a2, mut b2) = (a.clone(), b.clone());
        for _ in 0..3 {
            assert_eq!(a2.act(&probe), b2.act(&probe));
        }
    }
    assert_eq!(work, Some(3 * 10 + 3 * (set.rules.len() + 1)));
    for _ in 0..200 {
        assert_eq!(a.act(&probe), b.act(&probe));
    }
    // Seeded: the same seed repeats the moves, another seed does not.
    let moves = |seed: u64| {
        let mut p = RulesPolicy::new(set.clone(), seed).unwrap();
        inputs.iter().map(|r| p.act(r)).collect::<Vec<Move>>()
    };
    assert_eq!(moves(3), moves(3));
    assert_ne!(moves(3), moves(4));
    // The draws follow the probabilities: the sampler the learner uses.
    let mut p = RulesPolicy::new(set, 21).unwrap();
    let q = p.probabilities(&probe);
    let mut counts = [0u32; 3];
    for _ in 0..30_000 {
        counts[p.act(&probe).index()] += 1;
    }
    for k in 0..3 {
        let expect = 30_000.0 * f64::from(q[k]);
        let sd = (30_000.0 * f64::from(q[k]) * (1.0 - f64::from(q[k]))).sqrt();
        assert!(
            (f64::from(counts[k]) - expect).abs() <= 5.0 * sd + 1.0,
            "{counts:?} vs {q:?}"
        );
    }
}

#[test]
fn a_rules_policy_saves_and_resumes_with_its_rules() {
    let rules = RuleSet::parse(SMALL).unwrap();
    let params = PolicyParams {
        rules: Some(rules.clone()),
        ..PolicyParams::default()
    };
    let mut p = AnyPolicy::new(PolicyKind::Rules, &params, 4).unwrap();
    assert_eq!(p.kind(), PolicyKind::Rules);
    let e = Reading::EMPTY;
    let r = readings(e, Reading::target(12), e);
    for _ in 0..10 {
        p.act(&r);
    }
    let mut q = learners::state::from_bytes(&learners::state::to_bytes(&p)).unwrap();
    let AnyPolicy::Rules(inner) = &q else {
        panic!("a rules policy")
    };
    assert_eq!(inner.rules(), &rules);
    for _ in 0..100 {
        assert_eq!(p.act(&r), q.act(&r));
    }
}

#[test]
fn the_rules_policy_needs_its_rules() {
    assert_eq!(
        AnyPolicy::new(PolicyKind::Rules, &PolicyParams::default(), 1).unwrap_err(),
        Error::RulesNeedFile
    );
    for s in ["rules", "rules:"] {
        assert_eq!(s.parse::<PolicySpec>().unwrap_err(), Error::RulesNeedFile);
    }
    assert_eq!(
        "rules:docs/x.rules".parse::<PolicySpec>().unwrap(),
        PolicySpec::Rules("docs/x.rules".into())
    );
    assert_eq!(
        "lion".parse::<PolicySpec>().unwrap(),
        PolicySpec::Kind(PolicyKind::Lion)
    );
    assert_eq!(PolicySpec::Rules("a b".into()).to_string(), "rules:a b");
    assert!(matches!(
        "rules".parse::<PolicyKind>(),
        Err(Error::UnknownPolicy(_))
    ));
    assert!(!PolicyKind::ALL.contains(&PolicyKind::Rules));
}

/// Each malformed file is refused with the number of its offending line.
#[test]
fn malformed_rules_files_name_their_line() {
    let ok = "target ahead mid -> AHEAD (1.000, 4 neurons, 30.0% of wins; LEFT 0.000, RIGHT 0.000)";
    let end = "otherwise -> LEFT (0.400, 0 neurons, 0.0% of wins; AHEAD 0.300, RIGHT 0.300)";
    let file = |lines: &[&str]| format!("kohonav-rules 1\n{}\n", lines.join("\n"));
    let cases: Vec<(String, usize, &str)> = vec![
        ("kohonav rules\n".into(), 1, "not a kohonav rules file"),
        ("".into(), 1, "not a kohonav rules file"),
        ("kohonav-rules 2\n".into(), 1, "unsupported version"),
        (
            file(&[
                "# c",
                "target ahaed mid -> AHEAD (1.000, 1 neuron, 1.0% of wins; LEFT 0.000, RIGHT 0.000)",
                end,
            ]),
            3,
            "unknown sensor 'ahaed'",
        ),
        (
            file(&[
                ok,
                "target ahead close -> AHEAD (1.000, 1 neuron, 1.0% of wins; LEFT 0.000, RIGHT 0.000)",
                end,
            ]),
            3,
            "unknown distance 'close'",
        ),
        (
            file(&[
                "robot ahead -> AHEAD (1.000, 1 neuron, 1.0% of wins; LEFT 0.000, RIGHT 0.000)",
                end,
            ]),
            2,
            "unknown term 'robot'",
        ),
        (
            file(&[
                "empty ahead far -> AHEAD (1.000, 1 neuron, 1.0% of wins; LEFT 0.000, RIGHT 0.000)",
                end,
            ]),
            2,
            "empty takes no distance",
        ),
        (
            file(&[
                "wall left near and wall left far -> AHEAD (1.000, 1 neuron, 1.0% of wins; LEFT 0.000, RIGHT 0.000)",
                end,
            ]),
            2,
            "named twice",
        ),
        (
            file(&[
                "",
                ok,
                "target ahead mid -> AHEAD (0.900, 1 neuron, 1.0% of wins; LEFT 0.050, RIGHT 0.050)",
                end,
            ]),
            4,
            "again (first on line 3)",
        ),
        (
            file(&[
                ok,
                "target ahead far -> AHEAD (0.900, 1 neuron, 1.0% of wins; LEFT 0.050, RIGHT 0.060)",
                end,
            ]),
            3,
            "sum to 1.010, not 1",
        ),
        (
            file(&[
                ok,
                "target ahead far -> LEFT (0.200, 1 neuron, 1.0% of wins; AHEAD 0.700, RIGHT 0.100)",
                end,
            ]),
            3,
            "LEFT is not the most probable move",
        ),
        (
            file(&[
                ok,
                "target ahead far -> AHEAD (0.9, 1 neuron, 1.0% of wins; LEFT 0.05)",
                end,
            ]),
            3,
            "every move needs a probability",
        ),
        (
            file(&[
                ok,
                "target ahead far -> AHEAD (0.9000, 1 neuron, 1.0% of wins; LEFT 0.05, RIGHT 0.05)",
                end,
            ]),
            3,
            "at most 3 decimals",
        ),
        (
            file(&[
                ok,
                "target ahead far -> UP (0.9, 1 neuron, 1.0% of wins; LEFT 0.05, RIGHT 0.05)",
                end,
            ]),
            3,
            "unknown move 'UP'",
        ),
        (
            file(&[
                ok,
                "target ahead far -> AHEAD (0.9, many neurons, 1.0% of wins; LEFT 0.05, RIGHT 0.05)",
                end,
            ]),
            3,
            "not a neuron count",
        ),
        (
            file(&[
                ok,
                "target ahead far -> AHEAD (0.9, 1 neuron, 1.0%; LEFT 0.05, RIGHT 0.05)",
                end,
            ]),
            3,
            "not a share of wins",
        ),
        (
            file(&[ok, "target ahead far -> AHEAD 0.9, 1 neuron", end]),
            3,
            "expected 'MOVE (P, N neurons",
        ),
        (
            file(&[ok, "target ahead far AHEAD", end]),
            3,
            "expected 'TERMS -> MOVE",
        ),
        (
            file(&["from: a", "from: b", end]),
            3,
            "a second 'from:' line",
        ),
        (
            file(&[end, ok, end]),
            4,
            "a second otherwise rule (first on line 2)",
        ),
        (file(&[ok, "", "# no otherwise"]), 4, "no otherwise rule"),
    ];
    for (text, line, fragment) in cases {
        match RuleSet::parse(&text) {
            Err(Error::RulesFile { line: l, message }) => {
                assert_eq!(l, line, "{text:?}: {message}");
                assert!(
                    message.contains(fragment),
                    "{text:?}: {message:?} lacks {fragment:?}"
                );
                let shown = Error::RulesFile { line: l, message }.to_string();
                assert!(
                    shown.starts_with(&format!("rules file, line {line}: ")),
                    "{shown}"
                );
            }
            other => panic!("{text:?} gave {other:?}"),
        }
    }
    // A rule set from elsewhere (a state file) is checked the same way.
    let mut set = RuleSet::parse(SMALL).unwrap();
    set.rules[0].permille = [0, 999, 0];
    assert!(matches!(set.validate(), Err(Error::InvalidRules(_))));
    assert!(RulesPolicy::new(set, 1).is_err());
    let bad = Rule {
        when: [Cond::Any; 3],
        prefers: Move::Ahead,
        permille: [0, 1000, 0],
        neurons: 0,
        wins_permille: 0,
    };
    let mut set = RuleSet::parse(SMALL).unwrap();
    set.otherwise.when[1] = Cond::Wall;
    assert!(set.validate().is_err());
    set.otherwise = bad;
    assert!(set.validate().is_ok());
}
