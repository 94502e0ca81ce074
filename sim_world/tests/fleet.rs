//! Several robots in one world: obstacles to each other, shared targets, a world step's order.

use sim_world::rng::{below, rng_from_seed, robot_seed};
use sim_world::{
    Cell, Error, Heading, Kind, MAX_ROBOTS, Move, Outcome, Pose, Reading, SensorNoise, World,
    WorldConfig,
};

fn pose(x: u32, y: u32, heading: Heading) -> Pose {
    Pose { x, y, heading }
}

/// `text` (robot 0 in it) with robots 1.. added at `others`.
fn fleet(text: &str, others: &[Pose]) -> World {
    let mut w = World::from_text(text, 40).unwrap();
    for (k, &p) in others.iter().enumerate() {
        assert_eq!(w.add_robot(p).unwrap(), k + 1);
    }
    w
}

#[test]
fn another_robot_reads_as_a_wall_at_its_distance() {
    // Robot 0 at (0,2) facing east, robot 1 at (3,2): two free cells between them.
    let w = fleet(
        ".......\n.......\n>......\n.......\n.......\n",
        &[pose(3, 2, Heading::W)],
    );
    assert_eq!(w.look(Heading::E), Reading::wall(2));
    assert_eq!(w.look_from(0, Heading::E).unwrap(), Reading::wall(2));
    // And robot 0 on robot 1's ahead sensor, also at distance 2.
    assert_eq!(w.look_from(1, Heading::W).unwrap(), Reading::wall(2));
    let all = w.sense_all();
    assert_eq!(all.len(), 2);
    assert_eq!(all[0], w.sense());
    assert_eq!(all[1][1], Reading::wall(2));
    // The robot hides what lies behind it: a target beyond robot 1 is not seen.
    let w = fleet(
        ".......\n.......\n>.....o\n.......\n.......\n",
        &[pose(3, 2, Heading::N)],
    );
    assert_eq!(w.look(Heading::E), Reading::wall(2));
    // Without robot 1 the target is seen.
    let alone = World::from_text(".......\n.......\n>.....o\n.......\n.......\n", 40).unwrap();
    assert_eq!(alone.look(Heading::E), Reading::target(5));
    // Diagonally, and across the wrapping edge: robot 1 at (6,4) is robot 0's NW neighbour
    // on the torus from (0,0).
    let w = fleet(
        "↖......\n.......\n.......\n.......\n.......\n",
        &[pose(6, 4, Heading::N)],
    );
    assert_eq!(w.look(Heading::NW), Reading::wall(0));
    // A robot's own cell is never an obstacle to itself: a clear row reads EMPTY all round.
    let w = fleet(">....\n.....\n.....\n", &[pose(2, 2, Heading::N)]);
    assert_eq!(w.look(Heading::E).kind, Kind::Empty);
    assert!(
        w.look_from(2, Heading::E).is_err(),
        "robot 2 does not exist"
    );
}

#[test]
fn a_bump_is_a_collision_and_both_robots_stay() {
    let mut w = fleet(
        ".....\n.....\n.>...\n.....\n.....\n",
        &[pose(2, 2, Heading::E)],
    );
    let before = w.robots().to_vec();
    assert_eq!(w.apply(Move::Ahead), Outcome::Collision);
    assert_eq!(w.robots(), &before[..]);
    // Robot 1 moves away; robot 0's next AHEAD takes the cell it left.
    assert_eq!(
        w.apply_all(&[Move::Left, Move::Ahead]).unwrap(),
        [Outcome::Nothing, Outcome::Nothing]
    );
    assert_eq!((w.robots()[1].x, w.robots()[1].y), (3, 2));
    assert_eq!(w.robot().heading, Heading::NE);
    assert_eq!(w.apply_robot(0, Move::Right).unwrap(), Outcome::Nothing);
    assert_eq!(
        w.apply(Move::Ahead),
        Outcome::Nothing,
        "the cell robot 1 left"
    );
    assert_eq!((w.robot().x, w.robot().y), (2, 2));
    assert_eq!(
        w.apply(Move::Ahead),
        Outcome::Collision,
        "robot 1 is next again"
    );
    assert_eq!((w.robot().x, w.robot().y), (2, 2));
    // A diagonal bump, too.
    let mut w = fleet(
        ".....\n.....\n..↘..\n.....\n.....\n",
        &[pose(3, 3, Heading::N)],
    );
    assert_eq!(w.apply(Move::Ahead), Outcome::Collision);
    assert_eq!((w.robot().x, w.robot().y), (2, 2));
}

#[test]
fn a_target_is_captured_once_by_whichever_robot_enters_it() {
    // Robot 0 at (1,2) facing east, the target at (2,2), robot 1 at (3,2) facing west.
    let text = ".....\n.....\n.>o..\n.....\n.....\n";
    let mut w = fleet(text, &[pose(3, 2, Heading::W)]);
    assert_eq!(w.targets_remaining(), 1);
    assert_eq!(w.sense_all()[1][1], Reading::target(0));
    let outcomes = w.apply_all(&[Move::Ahead, Move::Ahead]).unwrap();
    // Robot 0 moves first: it captures and enters; robot 1 then bumps into it.
    assert_eq!(outcomes, [Outcome::Capture, Outcome::Collision]);
    assert_eq!(w.targets_remaining(), 0);
    assert_eq!(w.cell(2, 2), Cell::Free);
    assert_eq!((w.robots()[1].x, w.robots()[1].y), (3, 2));
    // The target is gone for robot 1: it now sees robot 0 as a wall there.
    assert_eq!(w.sense_all()[1][1], Reading::wall(0));
    // Robot 0 moves on, robot 1 enters the emptied cell: nothing to capture any more.
    w.apply_all(&[Move::Right, Move::Left]).unwrap();
    let mut w2 = fleet(text, &[pose(3, 2, Heading::W)]);
    assert_eq!(w2.apply_robot(1, Move::Ahead).unwrap(), Outcome::Capture);
    assert_eq!(w2.targets_remaining(), 0);
    assert_eq!(w2.look(Heading::E), Reading::wall(0), "robot 1 took it");
    assert_eq!(w2.apply(Move::Ahead), Outcome::Collision);
}

#[test]
fn the_move_order_decides_deterministically() {
    // Two robots facing the same free cell (2,2) from opposite sides, both moving AHEAD: the
    // lower index gets it, the other bumps into it.
    let text = ".....\n.....\n.>...\n.....\n.....\n";
    let run = || {
        let mut w = fleet(text, &[pose(3, 2, Heading::W)]);
        (w.apply_all(&[Move::Ahead, Move::Ahead]).unwrap(), w)
    };
    let (outcomes, w) = run();
    assert_eq!(outcomes, [Outcome::Nothing, Outcome::Collision]);
    assert_eq!((w.robot().x, w.robots()[1].x), (2, 3));
    assert_eq!(run().1, w, "the same step gives the same world");
    // The same two poses with the indices swapped: now the robot from the east gets it.
    let mut w = fleet(
        ".....\n.....\n...<.\n.....\n.....\n",
        &[pose(1, 2, Heading::E)],
    );
    assert_eq!(
        w.apply_all(&[Move::Ahead, Move::Ahead]).unwrap(),
        [Outcome::Nothing, Outcome::Collision]
    );
    assert_eq!((w.robot().x, w.robots()[1].x), (2, 1));
    // A robot may follow the one ahead of it into the cell just left, in the same step.
    let mut w = fleet(
        ".....\n.....\n.>...\n.....\n.....\n",
        &[pose(0, 2, Heading::E)],
    );
    assert_eq!(
        w.apply_all(&[Move::Ahead, Move::Ahead]).unwrap(),
        [Outcome::Nothing, Outcome::Nothing]
    );
    assert_eq!((w.robot().x, w.robots()[1].x), (2, 1));
    // ...but not when it moves first.
    let mut w = fleet(
        ".....\n.....\n>....\n.....\n.....\n",
        &[pose(1, 2, Heading::E)],
    );
    assert_eq!(
        w.apply_all(&[Move::Ahead, Move::Ahead]).unwrap(),
        [Outcome::Collision, Outcome::Nothing]
    );
}

#[test]
fn a_generated_fleet_keeps_robot_0s_world_and_places_the_others() {
    let cfg = WorldConfig::default();
    for seed in 0..30 {
        let one = World::generate(&cfg, &mut rng_from_seed(seed)).unwrap();
        let also_one = World::generate_fleet(&cfg, 1, &mut rng_from_seed(seed)).unwrap();
        assert_eq!(also_one, one, "seed {seed}");
        let five = World::generate_fleet(&cfg, 5, &mut rng_from_seed(seed)).unwrap();
        assert_eq!(five.robot_count(), 5);
        assert_eq!(five.robot(), one.robot(), "robot 0 where it always was");
        assert_eq!(five.cells(), one.cells(), "the same walls and targets");
        let start = (one.robot().y * 40 + one.robot().x) as usize;
        let reach = one.reachable_from(start);
        for (k, r) in five.robots().iter().enumerate() {
            assert_eq!(five.cell(r.x, r.y), Cell::Free, "seed {seed} robot {k}");
            assert!(reach.contains(&((r.y * 40 + r.x) as usize)), "reachable");
            for (j, q) in five.robots().iter().enumerate().skip(k + 1) {
                assert_ne!((r.x, r.y), (q.x, q.y), "robots {k} and {j} share a cell");
            }
        }
        assert_eq!(
            World::generate_fleet(&cfg, 5, &mut rng_from_seed(seed)).unwrap(),
            five,
            "a seed reproduces a fleet"
        );
        // The first robots of a larger fleet are the smaller fleet's.
        let six = World::generate_fleet(&cfg, 6, &mut rng_from_seed(seed)).unwrap();
        assert_eq!(&six.robots()[..5], five.robots());
    }
    let text = World::generate_fleet(&cfg, 3, &mut rng_from_seed(2))
        .unwrap()
        .render_text();
    let arrows = text.chars().filter(|c| "↑↗→↘↓↙←↖".contains(*c)).count();
    assert_eq!(arrows, 3, "{text}");
    let svg = World::generate_fleet(&cfg, 3, &mut rng_from_seed(2))
        .unwrap()
        .render_svg();
    assert_eq!(svg.matches(r#"class="robot""#).count(), 3);
    assert_eq!(svg.matches(r#"class="sight""#).count(), 9);
}

#[test]
fn each_robot_has_its_own_noise_stream_and_robot_0_keeps_the_worlds() {
    let cfg = WorldConfig::default();
    let noise: SensorNoise = "sigma=2,miss=0.2,swap=0.1".parse().unwrap();
    let mut one = World::generate(&cfg, &mut rng_from_seed(9)).unwrap();
    one.set_sensor_noise(noise, 9).unwrap();
    let mut three = World::generate_fleet(&cfg, 3, &mut rng_from_seed(9)).unwrap();
    three.set_sensor_noise(noise, 9).unwrap();
    // Robot 1's stream is that of a lone robot in a world of seed robot_seed(9, 1).
    let mut lone = World::generate(&cfg, &mut rng_from_seed(9)).unwrap();
    let mut solo = World::generate(&cfg, &mut rng_from_seed(9)).unwrap();
    lone.set_sensor_noise(noise, robot_seed(9, 1)).unwrap();
    solo.set_sensor_noise(SensorNoise::NONE, 9).unwrap();
    let mut differs = 0;
    for _ in 0..100 {
        let all = three.observe_all();
        assert_eq!(
            format!("{:?}", all[0]),
            format!("{:?}", one.observe()),
            "robot 0 draws what a lone robot draws"
        );
        if format!("{:?}", all[1]) != format!("{:?}", all[0]) {
            differs += 1;
        }
        lone.observe();
    }
    assert!(differs > 10, "robots 0 and 1 draw apart ({differs})");
    assert!(solo.observe_all().len() == 1);
    // Noise goes to robots already placed: a robot added afterwards would have no stream.
    let mut w = World::from_text("....\n.^..\n....\n", 40).unwrap();
    w.set_sensor_noise(noise, 1).unwrap();
    let e = w.add_robot(pose(3, 2, Heading::N)).unwrap_err();
    assert!(
        e.to_string().contains("before giving the sensors noise"),
        "{e}"
    );
}

#[test]
fn bad_fleets_are_refused_with_a_reason() {
    let cfg = WorldConfig::default();
    let e = World::generate_fleet(&cfg, 0, &mut rng_from_seed(1)).unwrap_err();
    assert!(
        e.to_string().contains("robots must be 1..=1024, got 0"),
        "{e}"
    );
    let e = World::generate_fleet(&cfg, MAX_ROBOTS + 1, &mut rng_from_seed(1)).unwrap_err();
    assert!(matches!(e, Error::InvalidConfig(_)), "{e}");
    let mut small = cfg;
    small.width = 5;
    small.height = 5;
    small.targets = 20;
    small.walls.count = 0;
    let e = World::generate_fleet(&small, 6, &mut rng_from_seed(1)).unwrap_err();
    assert!(e.to_string().contains("20 targets and 6 robots"), "{e}");
    assert!(World::generate_fleet(&small, 5, &mut rng_from_seed(1)).is_ok());
    // Walls that leave too few reachable cells for targets and robots.
    let mut walled = small;
    walled.walls.count = 1;
    walled.walls.min_len = 5;
    walled.walls.max_len = 5;
    walled.walls.orientations.diagonal = false;
    walled.max_layout_attempts = 2;
    let e = World::generate_fleet(&walled, 5, &mut rng_from_seed(1)).unwrap_err();
    assert!(
        matches!(e, Error::TooFewReachableCells { robots: 4, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("and 4 more robots"), "{e}");

    let mut w = World::from_text("#o..\n.^..\n....\n", 40).unwrap();
    for (p, needle) in [
        (pose(0, 0, Heading::N), "Wall cell"),
        (pose(1, 0, Heading::N), "Target cell"),
        (pose(1, 1, Heading::N), "robot 0's cell"),
        (pose(4, 1, Heading::N), "outside the 4x3 grid"),
    ] {
        let e = w.add_robot(p).unwrap_err().to_string();
        assert!(e.contains(needle), "{p:?}: {e}");
    }
    assert_eq!(w.robot_count(), 1);
    let e = w.apply_all(&[Move::Ahead, Move::Left]).unwrap_err();
    assert!(e.to_string().contains("2 moves for 1 robots"), "{e}");
    assert!(w.apply_robot(1, Move::Ahead).is_err());
}

/// The one-robot world as it always was, written out independently from the public cell map:
/// the reference the `robots` list must not have changed.
struct Reference {
    cells: Vec<Cell>,
    w: u32,
    h: u32,
    range: u32,
    at: Pose,
}

impl Reference {
    fn step(&self, x: u32, y: u32, h: Heading, k: u32) -> (u32, u32) {
        let (dx, dy) = h.delta();
        let nx = (i64::from(x) + i64::from(dx) * i64::from(k)).rem_euclid(i64::from(self.w));
        let ny = (i64::from(y) + i64::from(dy) * i64::from(k)).rem_euclid(i64::from(self.h));
        (nx as u32, ny as u32)
    }

    fn look(&self, h: Heading) -> Reading {
        for k in 1..=self.range {
            let (x, y) = self.step(self.at.x, self.at.y, h, k);
            match self.cells[(y * self.w + x) as usize] {
                Cell::Free => {}
                Cell::Wall => return Reading::wall(k - 1),
                Cell::Target => return Reading::target(k - 1),
            }
        }
        Reading::EMPTY
    }

    fn apply(&mut self, mv: Move) -> Outcome {
        match mv {
            Move::Left => self.at.heading = self.at.heading.left(),
            Move::Right => self.at.heading = self.at.heading.right(),
            Move::Ahead => {
                let (x, y) = self.step(self.at.x, self.at.y, self.at.heading, 1);
                let i = (y * self.w + x) as usize;
                match self.cells[i] {
                    Cell::Wall => return Outcome::Collision,
                    Cell::Target => {
                        self.cells[i] = Cell::Free;
                        (self.at.x, self.at.y) = (x, y);
                        return Outcome::Capture;
                    }
                    Cell::Free => (self.at.x, self.at.y) = (x, y),
                }
            }
        }
        Outcome::Nothing
    }
}

#[test]
fn one_robot_is_the_old_world_over_a_long_scripted_run() {
    let cfg = WorldConfig::default();
    for seed in [1, 2, 3] {
        let mut world = World::generate_fleet(&cfg, 1, &mut rng_from_seed(seed)).unwrap();
        let mut reference = Reference {
            cells: world.cells().to_vec(),
            w: world.width(),
            h: world.height(),
            range: world.sensor_range(),
            at: world.robot(),
        };
        // Moves from a stream of their own, biased to AHEAD so the robot roams and captures.
        let mut script = rng_from_seed(seed ^ 0xabc);
        let mut captures = 0;
        let mut collisions = 0;
        for step in 0..20_000 {
            let h = reference.at.heading;
            let want = [h.left(), h, h.right()].map(|d| reference.look(d));
            assert_eq!(
                format!("{:?}", world.observe_all()),
                format!("{:?}", [want]),
                "seed {seed} step {step}"
            );
            let mv = [
                Move::Left,
                Move::Ahead,
                Move::Ahead,
                Move::Ahead,
                Move::Right,
            ][below(&mut script, 5) as usize];
            let got = world.apply_all(&[mv]).unwrap();
            let expected = reference.apply(mv);
            assert_eq!(got, [expected], "seed {seed} step {step}");
            assert_eq!(world.robot(), reference.at);
            captures += usize::from(expected == Outcome::Capture);
            collisions += usize::from(expected == Outcome::Collision);
        }
        assert_eq!(world.cells(), &reference.cells[..]);
        assert_eq!(world.targets_remaining() as usize, 40 - captures);
        assert!(captures > 5 && collisions > 100, "{captures} {collisions}");
    }
}
