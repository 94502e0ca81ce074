#![allow(clippy::field_reassign_with_default)] // tests tweak one field of a default

use sim_world::rng::rng_from_seed;
use sim_world::{Cell, Error, Heading, Kind, Move, Outcome, Reading, World, WorldConfig};

/// A 5×5 world with the robot in the middle and the given cells set.
fn world_with(
    robot: (u32, u32, Heading),
    walls: &[(u32, u32)],
    targets: &[(u32, u32)],
    size: u32,
) -> World {
    let mut rows = vec![vec!['.'; size as usize]; size as usize];
    for &(x, y) in walls {
        rows[y as usize][x as usize] = '#';
    }
    for &(x, y) in targets {
        rows[y as usize][x as usize] = 'o';
    }
    rows[robot.1 as usize][robot.0 as usize] = robot.2.arrow();
    let text: String = rows
        .iter()
        .map(|r| r.iter().collect::<String>() + "\n")
        .collect();
    World::from_text(&text, 40).unwrap()
}

#[test]
fn moving_ahead_wraps_on_every_edge_and_both_diagonals() {
    // (start, heading, expected cell after one move) on a 5×5 torus.
    let cases = [
        ((2, 0), Heading::N, (2, 4)),
        ((2, 4), Heading::S, (2, 0)),
        ((0, 2), Heading::W, (4, 2)),
        ((4, 2), Heading::E, (0, 2)),
        // Main diagonal through the corners.
        ((4, 4), Heading::SE, (0, 0)),
        ((0, 0), Heading::NW, (4, 4)),
        // Anti-diagonal through the corners.
        ((4, 0), Heading::NE, (0, 4)),
        ((0, 4), Heading::SW, (4, 0)),
        // A diagonal crossing one edge only.
        ((4, 2), Heading::NE, (0, 1)),
        ((2, 0), Heading::NW, (1, 4)),
    ];
    for ((x, y), h, want) in cases {
        let mut w = world_with((x, y, h), &[], &[], 5);
        assert_eq!(w.apply(Move::Ahead), Outcome::Nothing);
        assert_eq!(
            (w.robot().x, w.robot().y),
            want,
            "from ({x},{y}) heading {h:?}"
        );
    }
}

#[test]
fn line_of_sight_wraps_and_stops_at_the_first_object() {
    // Robot at (1,1) facing east; target at (3,1) (1 free cell between), wall beyond it.
    let w = world_with((1, 1, Heading::E), &[(4, 1)], &[(3, 1)], 6);
    assert_eq!(w.look(Heading::E), Reading::target(1));
    // Facing west: wraps around the left edge and meets the wall at x=4 first (cells 0, 5 free).
    assert_eq!(w.look(Heading::W), Reading::wall(2));
    // Along the diagonal through the edge: from (1,1) NW is (0,0), then (5,5), (4,4)...
    let w = world_with((1, 1, Heading::NW), &[(4, 4)], &[], 6);
    assert_eq!(w.look(Heading::NW), Reading::wall(2));
}

#[test]
fn the_three_sensors_look_left_ahead_right() {
    let w = world_with((2, 2, Heading::N), &[(1, 1)], &[(2, 0), (3, 1)], 5);
    let [l, a, r] = w.sense();
    assert_eq!(l, Reading::wall(0));
    assert_eq!(a, Reading::target(1));
    assert_eq!(r, Reading::target(0));
}

#[test]
fn empty_beyond_the_sensor_range() {
    // 100×100 world: a wall 40 free cells ahead is out of range, 39 is the farthest seen.
    let robot = (0, 50, Heading::E);
    let w = world_with(robot, &[(41, 50)], &[], 100);
    assert_eq!(w.look(Heading::E).kind, Kind::Empty);
    assert!(w.look(Heading::E).distance.is_nan());
    let w = world_with(robot, &[(40, 50)], &[], 100);
    assert_eq!(w.look(Heading::E), Reading::wall(39));
    // On the paper's 40-wide torus a clear row sees all the way round to itself: empty.
    let w = world_with((0, 0, Heading::E), &[], &[], 40);
    assert_eq!(w.look(Heading::E).kind, Kind::Empty);
}

#[test]
fn capture_at_distance_zero_and_the_robot_enters_the_cell() {
    let mut w = world_with((2, 2, Heading::E), &[], &[(3, 2)], 5);
    assert_eq!(w.look(Heading::E), Reading::target(0));
    assert_eq!(w.targets_remaining(), 1);
    assert_eq!(w.apply(Move::Ahead), Outcome::Capture);
    assert_eq!(w.targets_remaining(), 0);
    assert_eq!((w.robot().x, w.robot().y), (3, 2));
    assert_eq!(w.cell(3, 2), Cell::Free);
    // Distance 1 is not a capture: the robot just moves.
    let mut w = world_with((1, 2, Heading::E), &[], &[(3, 2)], 5);
    assert_eq!(w.apply(Move::Ahead), Outcome::Nothing);
    assert_eq!(w.apply(Move::Ahead), Outcome::Capture);
}

#[test]
fn collision_leaves_the_robot_in_place() {
    let mut w = world_with((2, 2, Heading::SE), &[(3, 3)], &[], 5);
    let before = w.robot();
    assert_eq!(w.apply(Move::Ahead), Outcome::Collision);
    assert_eq!(w.robot(), before);
    assert_eq!(w.apply(Move::Ahead), Outcome::Collision);
    assert_eq!(w.robot(), before);
}

#[test]
fn turns_are_45_degrees_in_place() {
    let mut w = world_with((2, 2, Heading::N), &[], &[], 5);
    assert_eq!(w.apply(Move::Right), Outcome::Nothing);
    assert_eq!(w.robot().heading, Heading::NE);
    for _ in 0..3 {
        w.apply(Move::Left);
    }
    assert_eq!(w.robot().heading, Heading::W);
    assert_eq!((w.robot().x, w.robot().y), (2, 2));
}

#[test]
fn generated_worlds_follow_the_config() {
    let cfg = WorldConfig::default();
    for seed in 0..50 {
        let w = World::generate(&cfg, &mut rng_from_seed(seed)).unwrap();
        assert_eq!((w.width(), w.height()), (40, 40));
        assert_eq!(w.targets().count(), 40);
        assert_eq!(w.targets_remaining(), 40);
        let r = w.robot();
        assert_eq!(w.cell(r.x, r.y), Cell::Free);
        assert!(w.all_targets_reachable(), "seed {seed}");
        assert!(w.cells().contains(&Cell::Wall), "seed {seed} has no walls");
    }
}

#[test]
fn a_seed_reproduces_a_world() {
    let cfg = WorldConfig::default();
    let a = World::generate(&cfg, &mut rng_from_seed(42)).unwrap();
    let b = World::generate(&cfg, &mut rng_from_seed(42)).unwrap();
    let c = World::generate(&cfg, &mut rng_from_seed(43)).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.render_text(), b.render_text());
    assert_ne!(a, c);
}

#[test]
fn text_rendering_round_trips() {
    let w = World::generate(&WorldConfig::default(), &mut rng_from_seed(5)).unwrap();
    let text = w.render_text();
    assert_eq!(text.lines().count(), 40);
    let back = World::from_text(&text, 40).unwrap();
    assert_eq!(back, w);
}

#[test]
fn svg_rendering_has_the_world_in_it() {
    let w = World::generate(&WorldConfig::default(), &mut rng_from_seed(5)).unwrap();
    let svg = w.render_svg();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches(r#"class="target""#).count(), 40);
    let walls = w.cells().iter().filter(|&&c| c == Cell::Wall).count();
    assert_eq!(svg.matches(r#"class="wall""#).count(), walls);
    assert_eq!(svg.matches(r#"class="robot""#).count(), 1);
    assert_eq!(svg.matches(r#"class="sight""#).count(), 3);
}

#[test]
fn bad_configs_are_refused_with_a_reason() {
    let mut tiny = WorldConfig::default();
    tiny.width = 5;
    tiny.height = 5;
    let err = World::generate(&tiny, &mut rng_from_seed(1)).unwrap_err();
    assert!(matches!(err, Error::InvalidConfig(_)), "{err}");
    assert!(
        err.to_string().contains("too small for its targets"),
        "{err}"
    );

    // Fits on paper but walls leave too few reachable cells.
    let mut walled = WorldConfig::default();
    walled.walls.count = 400;
    walled.walls.min_len = 40;
    walled.walls.max_len = 40;
    walled.max_layout_attempts = 3;
    let err = World::generate(&walled, &mut rng_from_seed(1)).unwrap_err();
    assert!(
        matches!(err, Error::TooFewReachableCells { attempts: 3, .. }),
        "{err}"
    );

    let mut lens = WorldConfig::default();
    lens.walls.min_len = 9;
    lens.walls.max_len = 3;
    assert!(lens.validate().is_err());
    let mut none = WorldConfig::default();
    none.targets = 0;
    assert!(none.validate().is_err());
}

#[test]
fn from_text_rejects_malformed_worlds() {
    assert!(World::from_text("...\n.x.\n...\n", 40).is_err());
    assert!(World::from_text("...\n...\n...\n", 40).is_err(), "no robot");
    assert!(
        World::from_text("^..\n.>.\n...\n", 40).is_err(),
        "two robots"
    );
    assert!(World::from_text("^..\n..\n...\n", 40).is_err(), "ragged");
}
