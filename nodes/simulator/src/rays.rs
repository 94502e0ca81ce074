//! The markers of `/robot/sensor_rays` (`visualization_msgs/msg/MarkerArray`), for RViz and
//! Foxglove: the three lines of sight of one step and the targets not yet captured, in the
//! frame of the map and the pose (`map`, one cell = 1 m, see docs/protocol.md).
//!
//! Always the same four markers, action ADD, so a viewer replaces them in place each step:
//!
//! * ns [`RAYS_NS`], ids 0, 1, 2 (left, ahead, right): a LINE_LIST from the centre of the
//!   robot's cell to the centre of the cell of the first object seen, or `sensor_range` cells
//!   out when it sees nothing, coloured by the reading's class ([`ray_color`]). The world wraps
//!   on every edge, so a line of sight that leaves the grid goes on from the opposite edge: one
//!   segment per piece.
//! * ns [`TARGETS_NS`], id 0: a SPHERE_LIST of the remaining targets' cell centres (no points
//!   once all are captured).
//!
//! The lines follow the readings the simulator published for the step (with `--sensor-noise`,
//! the noisy ones), so a viewer shows what the controller was told.

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{Point, Pose, Vector3};
use kohonav_msgs::std_msgs::{ColorRGBA, Header};
use kohonav_msgs::visualization_msgs::{Marker, MarkerArray};
use kohonav_protocol::convert::{MAP_FRAME, cell_centre};
use sim_world::{Kind, Readings, World};

/// Namespace of the three line-of-sight markers (ids 0 left, 1 ahead, 2 right).
pub const RAYS_NS: &str = "sensor_rays";
/// Namespace of the targets marker (id 0).
pub const TARGETS_NS: &str = "targets";

/// Sees nothing: grey.
pub const EMPTY_COLOR: ColorRGBA = ColorRGBA::new(0.6, 0.6, 0.6, 0.8);
/// Sees a wall: red.
pub const WALL_COLOR: ColorRGBA = ColorRGBA::new(0.9, 0.15, 0.1, 1.0);
/// Sees a target: green.
pub const TARGET_COLOR: ColorRGBA = ColorRGBA::new(0.1, 0.8, 0.2, 1.0);
/// The targets: gold.
pub const TARGETS_COLOR: ColorRGBA = ColorRGBA::new(1.0, 0.75, 0.0, 1.0);

/// Line width of the rays, metres.
const RAY_WIDTH: f64 = 0.15;
/// Diameter of a target sphere, metres.
const TARGET_SIZE: f64 = 0.6;
/// Heights above the map plane, so the markers draw over the occupancy grid.
const RAY_Z: f64 = 0.1;
const TARGET_Z: f64 = 0.3;

/// The colour of a line of sight that sees `kind`.
pub fn ray_color(kind: Kind) -> ColorRGBA {
    match kind {
        Kind::Empty => EMPTY_COLOR,
        Kind::Wall => WALL_COLOR,
        Kind::Target => TARGET_COLOR,
    }
}

/// The four markers of one step: `readings` are the step's published readings (left, ahead,
/// right) in `world` as it is at that step.
pub fn sensor_rays(world: &World, readings: &Readings, stamp: Time) -> MarkerArray {
    let robot = world.robot();
    let start = cell_centre(robot.x, robot.y, world.height());
    let range = f64::from(world.sensor_range());
    let headings = [robot.heading.left(), robot.heading, robot.heading.right()];
    let mut markers = Vec::with_capacity(4);
    for (id, (reading, heading)) in readings.iter().zip(headings).enumerate() {
        let (dx, dy) = heading.delta();
        // Grid y grows downwards, map y upwards.
        let dir = (f64::from(dx), -f64::from(dy));
        let mut marker = marker(RAYS_NS, id as i32, Marker::LINE_LIST, stamp);
        marker.scale.x = RAY_WIDTH;
        marker.color = ray_color(reading.kind);
        marker.points = segments(
            world,
            start,
            dir,
            ray_length(reading.kind, reading.distance, range),
        );
        markers.push(marker);
    }
    let mut targets = marker(TARGETS_NS, 0, Marker::SPHERE_LIST, stamp);
    targets.scale = Vector3 {
        x: TARGET_SIZE,
        y: TARGET_SIZE,
        z: TARGET_SIZE,
    };
    targets.color = TARGETS_COLOR;
    targets.points = Vec::with_capacity(world.targets_remaining() as usize);
    targets.points.extend(world.targets().map(|(x, y)| Point {
        z: TARGET_Z,
        ..cell_centre(x, y, world.height())
    }));
    markers.push(targets);
    MarkerArray { markers }
}

fn marker(ns: &str, id: i32, r#type: i32, stamp: Time) -> Marker {
    Marker {
        header: Header::new(stamp, MAP_FRAME),
        ns: ns.to_owned(),
        id,
        r#type,
        action: Marker::ADD,
        pose: Pose::default(),
        ..Marker::default()
    }
}

/// Cell steps from the robot's cell centre to the end of the line: to the centre of the object
/// `distance` free cells away, or `range` cells when it sees nothing. A noisy distance is kept
/// within the range; one that is not a number counts as nothing seen.
fn ray_length(kind: Kind, distance: f32, range: f64) -> f64 {
    let distance = f64::from(distance);
    if kind == Kind::Empty || !distance.is_finite() {
        range
    } else {
        (distance + 1.0).clamp(0.0, range)
    }
}

/// LINE_LIST points (pairs) of the line from `start` along `dir` (each component -1, 0 or 1,
/// one unit per cell step) for `length` steps, cut where it wraps over an edge of the grid.
fn segments(world: &World, start: Point, dir: (f64, f64), length: f64) -> Vec<Point> {
    let (w, h) = (f64::from(world.width()), f64::from(world.height()));
    // Steps until the next edge along one axis (infinite when not moving along it).
    let to_edge = |p: f64, d: f64, size: f64| {
        if d > 0.0 {
            (size - p) / d
        } else if d < 0.0 {
            p / -d
        } else {
            f64::INFINITY
        }
    };
    let (mut x, mut y, mut left) = (start.x, start.y, length);
    let at = |x: f64, y: f64| Point { x, y, z: RAY_Z };
    // A line of `length` steps crosses at most `length / w + 1` vertical and `length / h + 1`
    // horizontal edges; one piece more than crossings.
    let max_pieces = 2 * (length / w.min(h)).ceil() as usize + 3;
    // Enough for a ray that wraps twice (a 40-cell range on a small grid).
    let mut points = Vec::with_capacity(6);
    for _ in 0..max_pieces {
        let step = to_edge(x, dir.0, w).min(to_edge(y, dir.1, h));
        if left <= step {
            points.extend([at(x, y), at(x + dir.0 * left, y + dir.1 * left)]);
            break;
        }
        let (nx, ny) = (x + dir.0 * step, y + dir.1 * step);
        points.extend([at(x, y), at(nx, ny)]);
        left -= step;
        x = wrap(nx, dir.0, w);
        y = wrap(ny, dir.1, h);
    }
    points
}

/// A coordinate that reached an edge while moving along `d`, moved to the opposite edge.
fn wrap(p: f64, d: f64, size: f64) -> f64 {
    if d > 0.0 && p >= size {
        p - size
    } else if d < 0.0 && p <= 0.0 {
        p + size
    } else {
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::Reading;

    fn pt(x: f64, y: f64) -> Point {
        Point { x, y, z: RAY_Z }
    }

    fn xy(points: &[Point]) -> Vec<(f64, f64)> {
        points.iter().map(|p| (p.x, p.y)).collect()
    }

    #[test]
    fn one_ray_per_sensor_coloured_by_what_it_sees() {
        // Robot at grid (2, 4) facing north: left is NW, right is NE. A wall two free cells
        // ahead, a target right next to it on the NE diagonal, nothing to the NW.
        let world = World::from_text(
            ".....\n\
             ..#..\n\
             .....\n\
             ...o.\n\
             ..^..\n",
            3,
        )
        .unwrap();
        // The map's row 0 is the bottom row: the robot's cell centre is (2.5, 0.5).
        let readings = world.sense();
        assert_eq!(readings[1], Reading::wall(2));
        let a = sensor_rays(&world, &readings, Time::new(4, 5));
        assert_eq!(a.markers.len(), 4);
        for (i, m) in a.markers.iter().enumerate() {
            assert_eq!(m.header, Header::new(Time::new(4, 5), "map"));
            assert_eq!(m.action, Marker::ADD);
            assert_eq!(
                (m.ns.as_str(), m.id),
                [(RAYS_NS, 0), (RAYS_NS, 1), (RAYS_NS, 2), (TARGETS_NS, 0)][i]
            );
        }
        let [left, ahead, right, targets] = &a.markers[..] else {
            unreachable!()
        };
        assert_eq!(ahead.r#type, Marker::LINE_LIST);
        assert_eq!(ahead.color, WALL_COLOR);
        assert_eq!(xy(&ahead.points), [(2.5, 0.5), (2.5, 3.5)]);
        assert_eq!(right.color, TARGET_COLOR);
        assert_eq!(xy(&right.points), [(2.5, 0.5), (3.5, 1.5)]);
        // NW for 3 cells: (1.5, 1.5), (0.5, 2.5), then over the west edge to (4.5, 3.5).
        assert_eq!(left.color, EMPTY_COLOR);
        assert_eq!(
            xy(&left.points),
            [(2.5, 0.5), (0.0, 3.0), (5.0, 3.0), (4.5, 3.5)]
        );
        assert_eq!(targets.r#type, Marker::SPHERE_LIST);
        assert_eq!(targets.color, TARGETS_COLOR);
        assert_eq!(
            targets.points,
            [Point {
                x: 3.5,
                y: 1.5,
                z: TARGET_Z
            }]
        );
        assert!(a.markers.iter().all(|m| m.pose == Pose::default()));
    }

    #[test]
    fn a_ray_wraps_over_edges_and_corners() {
        let world = World::from_text("...\n...\n.>.\n", 7).unwrap();
        // East from (1.5, 0.5), 7 steps on a 3-wide torus: three pieces.
        let p = segments(&world, pt(1.5, 0.5), (1.0, 0.0), 7.0);
        assert_eq!(
            xy(&p),
            [
                (1.5, 0.5),
                (3.0, 0.5),
                (0.0, 0.5),
                (3.0, 0.5),
                (0.0, 0.5),
                (2.5, 0.5)
            ]
        );
        // Diagonally through the corner (3, 3) of the grid: both coordinates wrap at once.
        let p = segments(&world, pt(2.5, 2.5), (1.0, 1.0), 1.0);
        assert_eq!(xy(&p), [(2.5, 2.5), (3.0, 3.0), (0.0, 0.0), (0.5, 0.5)]);
        // Every piece is a pair.
        let p = segments(&world, pt(0.5, 0.5), (-1.0, 1.0), 40.0);
        assert_eq!(p.len() % 2, 0);
        let along: f64 = p.chunks(2).map(|s| (s[1].x - s[0].x).abs()).sum();
        assert_eq!(along, 40.0);
    }

    #[test]
    fn noisy_distances_stay_in_range() {
        assert_eq!(ray_length(Kind::Empty, f32::NAN, 40.0), 40.0);
        assert_eq!(ray_length(Kind::Wall, 0.0, 40.0), 1.0);
        assert_eq!(ray_length(Kind::Target, 2.5, 40.0), 3.5);
        assert_eq!(ray_length(Kind::Wall, 90.0, 40.0), 40.0);
        assert_eq!(ray_length(Kind::Wall, -3.0, 40.0), 0.0);
        assert_eq!(ray_length(Kind::Wall, f32::INFINITY, 40.0), 40.0);
        let world = World::from_text("...\n...\n.>.\n", 7).unwrap();
        assert!(segments(&world, pt(1.5, 0.5), (1.0, 0.0), 0.0).len() == 2);
    }

    #[test]
    fn no_targets_left_is_an_empty_list() {
        let world = World::from_text("...\n...\n.>.\n", 2).unwrap();
        let a = sensor_rays(&world, &world.sense(), Time::default());
        assert_eq!(a.markers.len(), 4);
        assert!(a.markers[3].points.is_empty());
        assert_eq!(a.markers[3].ns, TARGETS_NS);
    }
}
