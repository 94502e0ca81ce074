//! The two-dimensional map (`Topology::Grid`, policy `kohonen-2d`): its neighbourhood, its
//! constant work per step, its starting weights and its saved state.

use learners::kohonen::{
    GridInit, GridRadii, KOHONEN_2D, RhoShape, StepWork, Topology, grid_disc_size,
};
use learners::state::{checksum, from_bytes, to_bytes};
use learners::{AnyPolicy, KohonenLearner, KohonenParams, Policy, PolicyKind, PolicyParams};
use sim_world::rng::{rng_from_seed, unit_f64};
use sim_world::{Outcome, Reading, RunSeeds, World, WorldConfig};

fn grid_learner(seed: u64) -> KohonenLearner {
    KohonenLearner::new(KohonenParams::default().with_topology(KOHONEN_2D), seed).unwrap()
}

/// The 16×16 map started across the plane, whose middle wins an empty input.
const PLANE: Topology = Topology::Grid {
    side: 16,
    init: GridInit::Plane,
    radii: GridRadii::SameNeurons,
};

fn plane_learner(seed: u64) -> KohonenLearner {
    KohonenLearner::new(KohonenParams::default().with_topology(PLANE), seed).unwrap()
}

#[test]
fn grid_radii_hold_as_many_neurons_as_the_chains() {
    // The chain's r = 32, its floor 6 and r_a = 12 hold 63, 11 and 23 neurons; the grid discs
    // nearest in size are those of radius 5, 2 and 3.
    assert_eq!(
        [1, 2, 3, 4, 5, 6].map(grid_disc_size),
        [1, 9, 25, 45, 69, 109]
    );
    assert_eq!(
        [32.0, 6.0, 12.0].map(|r| KOHONEN_2D.map_radius(r)),
        [5, 2, 3]
    );
    // Between the chain's floor and start, the grid radius never grows as r shrinks.
    let radii: Vec<usize> = (1..=32)
        .rev()
        .map(|r| KOHONEN_2D.map_radius(r as f32))
        .collect();
    assert!(radii.windows(2).all(|w| w[0] >= w[1]), "{radii:?}");
    let literal = Topology::Grid {
        side: 16,
        init: GridInit::Plane,
        radii: GridRadii::SameDistance,
    };
    assert_eq!(
        [32.5, 6.0, 12.0].map(|r| literal.map_radius(r)),
        [32, 6, 12]
    );
    assert_eq!(Topology::Chain.map_radius(31.9), 31);
}

#[test]
fn grid_neighbourhood_rho_is_one_at_the_winner_and_zero_at_the_radius() {
    for shape in RhoShape::ALL {
        for rr in 1..8 {
            assert_eq!(shape.rho_at(0.0, rr), 1.0, "{shape:?} {rr}");
            assert_eq!(shape.rho_at(rr as f32, rr), 0.0, "{shape:?} {rr}");
            assert_eq!(shape.rho_at(rr as f32 + 0.5, rr), 0.0, "{shape:?} {rr}");
            // Whole distances as on the chain; strictly decreasing in between.
            for d in 0..rr {
                assert_eq!(shape.rho_at(d as f32, rr), shape.rho(d, rr));
                assert!(shape.rho_at(d as f32 + 0.5, rr) < shape.rho(d, rr));
            }
        }
    }

    // The first step of a fresh 16×16 map: α = 1, weight radius ⌊32⌋ → 5, r_a 12 → 3.
    let mut k = plane_learner(1);
    let before: Vec<[f32; 3]> = (0..256).map(|i| k.weight(i)).collect();
    let p = k.params().clone();
    let (rr, ra) = (PLANE.map_radius(32.0), PLANE.map_radius(12.0));
    assert_eq!((rr, ra), (5, 3));
    // Nothing in sight: x = (0, 0, 0), won in the middle of the plane.
    let mv = k.act(&[Reading::EMPTY; 3]);
    let w = k.last_winner().unwrap();
    let (wx, wy) = (w % 16, w / 16);
    assert!(
        (5..=10).contains(&wx) && (5..=10).contains(&wy),
        "winner {w}"
    );
    assert_eq!(
        k.weight(w),
        [0.0; 3],
        "ρ = 1 at the winner: its weight is x"
    );
    let acts = k.activities();
    let block = (1 + mv.index()) * 256;
    let mut moved = 0;
    for j in 0..256 {
        let d = PLANE.distance(w, j);
        // Every weight as the pull with ρ(d, 5) leaves it, exactly (x = 0).
        let ar = p.rho_weight.rho_at(d, rr);
        let want = before[j].map(|b| {
            let v = (1.0 - ar) * b;
            if v.abs() < 1e-30 { 0.0 } else { v }
        });
        assert_eq!(k.weight(j), want, "neuron {j} at distance {d}");
        moved += usize::from(k.weight(j) != before[j]);
        // Both activities raised by ρ(d, 3), none outside the disc.
        let a = p.rho_activity.rho_at(d, ra);
        assert_eq!(acts[j], a, "state activity of neuron {j} at distance {d}");
        assert_eq!(acts[block + j], a, "move activity of neuron {j}");
    }
    // Exactly at the radius: offsets (3, 4) and (5, 0) for the weights (d = 5, unchanged),
    // (0, 3) for the activities (d = 3, zero), against neighbours just inside.
    let at = |dx: i64, dy: i64| ((wy as i64 + dy) * 16 + wx as i64 + dx) as usize;
    for j in [at(3, 4), at(-4, -3), at(-5, 0), at(0, 5)] {
        assert_eq!(PLANE.distance(w, j), 5.0);
        assert_eq!(
            k.weight(j),
            before[j],
            "neuron {j} at the weight radius moved"
        );
    }
    assert_ne!(
        k.weight(at(3, 3)),
        before[at(3, 3)],
        "d = 4.24 < 5 must move"
    );
    assert_eq!((acts[at(0, 3)], acts[at(-3, 0)]), (0.0, 0.0));
    assert!(acts[at(2, 2)] > 0.0 && acts[at(2, 2)] < acts[at(1, 0)]);
    assert_eq!(acts[w], 1.0);
    // The disc of radius 5, cut by nothing here: 69 weights moved at most (a weight already
    // equal to x does not change) and 2 × 25 activities raised.
    let work = k.last_step_work();
    assert_eq!(work.weight_updates, grid_disc_size(5));
    assert!(moved <= 69);
    assert_eq!(work.activity_updates, 2 * grid_disc_size(3));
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
fn grid_step_work_does_not_grow_with_history() {
    let mut k = grid_learner(4);
    let mut rng = rng_from_seed(5);
    let n = k.neurons();
    // The most any step may touch: winner scan, frequencies, 4N values (+4N for the mean),
    // the weight disc at the start radius (69) and 2 activities per neuron of the r_a disc (25).
    let bound = n + n + 8 * n + grid_disc_size(5) + 2 * grid_disc_size(3);
    let mut early = Vec::new();
    let mut late = Vec::new();
    for step in 0..30_000 {
        k.act(&random_readings(&mut rng));
        let u = unit_f64(&mut rng);
        k.outcome(if u < 0.03 {
            Outcome::Collision
        } else if u < 0.06 {
            Outcome::Capture
        } else {
            Outcome::Nothing
        });
        let work: StepWork = k.last_step_work();
        assert!(work.total() <= bound, "step {step}: {work:?}");
        assert_eq!(work.winner_scan, n);
        assert!(work.value_updates >= 4 * n);
        // The neighbourhoods are discs cut at the grid's edges, never more.
        assert!((1..=grid_disc_size(5)).contains(&work.weight_updates));
        assert!(work.activity_updates <= 2 * grid_disc_size(3));
        if step < 1000 {
            early.push(work.total());
        } else if step >= 29_000 {
            late.push(work.total());
        }
    }
    let (e, l) = (*early.iter().max().unwrap(), *late.iter().max().unwrap());
    assert!(l <= e, "late steps touched {l} entries, early ones {e}");
    // At the floor (⌊6⌋ → 2) a step touches at most the 9-neuron disc's weights.
    assert_eq!(k.radius(), 6.0);
    assert!(late.iter().all(|&t| t <= n + n + 8 * n + 9 + 2 * 25));
}

#[test]
fn grid_starts_across_the_diagonal_plane_or_as_the_folded_chain() {
    let k = plane_learner(1);
    let at = |x: usize, y: usize| k.weight(y * 16 + x);
    assert_eq!(at(0, 0), [-1.0; 3]);
    assert_eq!(at(15, 15), [1.0; 3]);
    assert_eq!(at(15, 0), [1.0, 0.0, -1.0], "column sets L, row sets R");
    assert_eq!(at(0, 15), [-1.0, 0.0, 1.0]);
    for i in 0..16 {
        let [l, a, r] = at(i, i);
        assert!(
            l == r && (a - l).abs() < 1e-6,
            "the grid's diagonal is the chain's"
        );
        for j in 0..16 {
            let [l, a, r] = at(i, j);
            assert!((a - 0.5 * (l + r)).abs() < 1e-6, "({i}, {j}) off the plane");
        }
    }

    let s = grid_learner(1);
    let chain = KohonenLearner::new(KohonenParams::default(), 1).unwrap();
    // Row 0 left to right, row 1 right to left, ...: grid neighbours along a row are chain
    // neighbours, and every weight is the chain's.
    for i in 0..256 {
        let (x, y) = (i % 16, i / 16);
        let along = if y % 2 == 0 { x } else { 15 - x };
        assert_eq!(s.weight(i), chain.weight(y * 16 + along), "neuron {i}");
        // A column neighbour is inside the chain's starting neighbourhood |i − j| < 32.
        if y < 15 {
            let below = if y % 2 == 0 { 15 - x } else { x };
            assert!((y + 1) * 16 + below - (y * 16 + along) < 32);
        }
    }
}

#[test]
fn a_kohonen_2d_state_round_trips_and_a_chain_state_is_unchanged() {
    let seeds = RunSeeds::new(3, 0);
    let mut world =
        World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
    let mut policy = AnyPolicy::new(
        PolicyKind::Kohonen2d,
        &PolicyParams::default(),
        seeds.policy,
    )
    .unwrap();
    assert_eq!(policy.kind(), PolicyKind::Kohonen2d);
    let drive = |world: &mut World, p: &mut AnyPolicy| -> Vec<u8> {
        (0..900)
            .map(|_| {
                let mv = p.act(&world.sense());
                p.outcome(world.apply(mv));
                mv as u8
            })
            .collect()
    };
    drive(&mut world, &mut policy);
    let saved = to_bytes(&policy);
    let mut world2 = world.clone();
    let uninterrupted = drive(&mut world, &mut policy);
    let mut resumed = from_bytes(&saved).unwrap();
    assert_eq!(resumed.kind(), PolicyKind::Kohonen2d);
    let AnyPolicy::Kohonen(net) = &resumed else {
        panic!("not a Kohonen learner")
    };
    assert_eq!(net.params().topology, KOHONEN_2D);
    assert_eq!(net.params().preset_name(), Some("corrected"));
    assert_eq!(drive(&mut world2, &mut resumed), uninterrupted);
    assert_eq!(to_bytes(&resumed), to_bytes(&policy));

    // A grid whose side does not match the neurons is refused whole, not half-used.
    let text = String::from_utf8(saved.clone()).unwrap();
    let payload = text.splitn(3, '\n').nth(2).unwrap();
    assert!(
        payload.contains(r#""topology":{"grid":{"side":16,"#),
        "{}",
        &payload[..800]
    );
    let bad = payload.replacen(r#""side":16"#, r#""side":15"#, 1);
    let file = format!(
        "KOHONAV-LEARNER-STATE 1\n{:016x}\n{bad}",
        checksum(bad.as_bytes())
    );
    let err = from_bytes(file.as_bytes()).unwrap_err().to_string();
    assert!(err.contains("side × side must equal neurons"), "{err}");
    // So is a radius beyond its start (r only shrinks).
    let radius = payload.split(r#""radius":"#).nth(1).unwrap();
    let radius = &radius[..radius.find(',').unwrap()];
    let bad = payload.replacen(&format!(r#""radius":{radius},"#), r#""radius":1e9,"#, 1);
    assert_ne!(bad, payload);
    let file = format!(
        "KOHONAV-LEARNER-STATE 1\n{:016x}\n{bad}",
        checksum(bad.as_bytes())
    );
    assert!(matches!(
        from_bytes(file.as_bytes()),
        Err(learners::Error::CorruptState(_))
    ));

    // The chain writes no topology: its state file is byte for byte what it was before the
    // grid existed, and the committed sample (written before it) loads as the chain.
    let chain = AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), 1).unwrap();
    assert!(
        !String::from_utf8(to_bytes(&chain))
            .unwrap()
            .contains("topology")
    );
    let sample = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../bags/samples/kohonen-seed1-targets10/learner.state");
    let bytes = std::fs::read(sample).unwrap();
    let old = from_bytes(&bytes).unwrap();
    assert_eq!(old.kind(), PolicyKind::Kohonen);
    assert_eq!(to_bytes(&old), bytes);
}

#[test]
fn the_grid_is_validated_and_named() {
    let mut p = KohonenParams::default().with_topology(Topology::Grid {
        side: 15,
        init: GridInit::Plane,
        radii: GridRadii::SameNeurons,
    });
    let err = KohonenLearner::new(p.clone(), 1).unwrap_err().to_string();
    assert!(
        err.contains("topology.side") && err.contains("side × side must equal neurons"),
        "{err}"
    );
    p.neurons = 225;
    assert!(KohonenLearner::new(p.clone(), 1).is_ok());
    // A radius far beyond the grid is refused, not turned into a table of 10^18 entries.
    let mut wide = p.clone();
    wide.radius_start = 1e9;
    let err = KohonenLearner::new(wide, 1).unwrap_err().to_string();
    assert!(err.contains("radius_start"), "{err}");
    p.topology = Topology::Grid {
        side: 1,
        init: GridInit::Plane,
        radii: GridRadii::SameNeurons,
    };
    p.neurons = 1;
    assert!(KohonenLearner::new(p, 1).is_err());

    assert_eq!(
        "kohonen-2d".parse::<PolicyKind>().unwrap(),
        PolicyKind::Kohonen2d
    );
    assert_eq!(PolicyKind::Kohonen2d.label(), "Kohonen network, 16×16 map");
    assert!(PolicyKind::ALL.contains(&PolicyKind::Kohonen2d));
    assert!(!PolicyKind::PAPER.contains(&PolicyKind::Kohonen2d));
    let err = "kohonen2d".parse::<PolicyKind>().unwrap_err().to_string();
    assert!(err.contains(&PolicyKind::names()), "{err}");
    assert!(PolicyKind::names().contains("kohonen-2d"));
    // The chain kind stays the chain even if its parameters name the grid.
    let params = PolicyParams {
        kohonen: KohonenParams::default().with_topology(KOHONEN_2D),
        ..PolicyParams::default()
    };
    let chain = AnyPolicy::new(PolicyKind::Kohonen, &params, 1).unwrap();
    assert_eq!(chain.kind(), PolicyKind::Kohonen);
}
