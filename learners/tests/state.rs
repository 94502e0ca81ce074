use learners::state::{from_bytes, to_bytes};
use learners::{AnyPolicy, Error, Policy, PolicyKind, PolicyParams};
use sim_world::rng::rng_from_seed;
use sim_world::{RunSeeds, World, WorldConfig};

/// Moves of `policy` over `steps` steps of `world`.
fn drive(world: &mut World, policy: &mut AnyPolicy, steps: usize) -> Vec<u8> {
    (0..steps)
        .map(|_| {
            let mv = policy.act(&world.sense());
            policy.outcome(world.apply(mv));
            mv as u8
        })
        .collect()
}

#[test]
fn a_saved_state_continues_exactly() {
    for kind in PolicyKind::ALL {
        let seeds = RunSeeds::new(3, 0);
        let mut world =
            World::generate(&WorldConfig::default(), &mut rng_from_seed(seeds.world)).unwrap();
        let mut policy = AnyPolicy::new(kind, &PolicyParams::default(), seeds.policy).unwrap();
        drive(&mut world, &mut policy, 700);
        let saved = to_bytes(&policy);
        let mut world2 = world.clone();
        let uninterrupted = drive(&mut world, &mut policy, 700);
        let mut resumed = from_bytes(&saved).unwrap();
        assert_eq!(resumed.kind(), kind);
        assert_eq!(
            drive(&mut world2, &mut resumed, 700),
            uninterrupted,
            "{kind}"
        );
        assert_eq!(to_bytes(&resumed), to_bytes(&policy), "{kind}");
    }
}

#[test]
fn corrupt_or_foreign_files_are_refused_whole() {
    let policy = AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), 1).unwrap();
    let good = to_bytes(&policy);
    assert!(matches!(
        from_bytes(b"hello world\n"),
        Err(Error::NotAStateFile { .. })
    ));
    assert!(matches!(from_bytes(b""), Err(Error::NotAStateFile { .. })));
    let future = String::from_utf8_lossy(&good).replacen("STATE 1", "STATE 9", 1);
    assert!(matches!(
        from_bytes(future.as_bytes()),
        Err(Error::StateVersion { found: 9, .. })
    ));
    assert!(matches!(
        from_bytes(&good[..good.len() / 2]),
        Err(Error::CorruptState(_))
    ));
    let mut flipped = good.clone();
    let last = flipped.len() - 10;
    flipped[last] ^= 0x01;
    assert!(matches!(from_bytes(&flipped), Err(Error::CorruptState(_))));
    // Every prefix fails cleanly, none panics.
    for cut in (0..good.len()).step_by(97) {
        assert!(from_bytes(&good[..cut]).is_err());
    }
}
