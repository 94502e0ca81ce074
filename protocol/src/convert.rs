//! sim_world values ⇄ kohonav_msgs messages, with the frame conventions of docs/protocol.md:
//! frame `map`, one cell = 1 m, origin at the grid's lower-left corner; grid row `y` (0 at the
//! top of the text rendering) is map row `height - 1 - y`; a pose is the centre of the robot's
//! cell with the heading as yaw.

use std::fmt;

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{Point, Pose, PoseArray, PoseStamped, Quaternion};
use kohonav_msgs::nav_msgs::{MapMetaData, OccupancyGrid};
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Move as MoveMsg, Outcome as OutcomeMsg, SensorReading, ValidationError};
use sim_world::{Cell, Kind, Move, Outcome, Reading, World};

/// Frame of the map, the targets and the pose.
pub const MAP_FRAME: &str = "map";
/// Occupancy of a wall cell (free cells and targets are 0).
pub const OCCUPIED: i8 = 100;

/// Why an incoming message was dropped.
#[derive(Debug, Clone, PartialEq)]
pub enum Invalid {
    Contract(ValidationError),
    /// A reading on the topic of sensor `expected` that names another frame.
    WrongFrame {
        expected: &'static str,
        found: String,
    },
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Invalid::Contract(e) => e.fmt(f),
            Invalid::WrongFrame { expected, found } => write!(
                f,
                "reading on the {expected} sensor topic has frame_id {found:?}"
            ),
        }
    }
}

impl From<ValidationError> for Invalid {
    fn from(e: ValidationError) -> Self {
        Invalid::Contract(e)
    }
}

/// The message of sensor `sensor` (0 left, 1 ahead, 2 right) for one reading.
pub fn reading_msg(
    reading: Reading,
    sensor: usize,
    step: u64,
    max_range: f32,
    stamp: Time,
) -> SensorReading {
    let frame = SensorReading::FRAME_IDS[sensor];
    match reading.kind {
        Kind::Empty => SensorReading::empty(stamp, frame, step, max_range),
        kind => SensorReading::seen(stamp, frame, step, kind as u8, reading.distance, max_range),
    }
}

/// A reading received on the topic of sensor `sensor`, checked against the contract.
pub fn reading_from_msg(msg: &SensorReading, sensor: usize) -> Result<Reading, Invalid> {
    msg.validate()?;
    let expected = SensorReading::FRAME_IDS[sensor];
    if msg.header.frame_id != expected {
        return Err(Invalid::WrongFrame {
            expected,
            found: msg.header.frame_id.clone(),
        });
    }
    let kind = Kind::from_code(msg.kind).expect("validated");
    Ok(Reading {
        kind,
        distance: if kind == Kind::Empty {
            f32::NAN
        } else {
            msg.distance
        },
    })
}

pub fn move_msg(mv: Move, step: u64, stamp: Time) -> MoveMsg {
    MoveMsg {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        step,
        r#move: mv as u8,
    }
}

pub fn move_from_msg(msg: &MoveMsg) -> Result<Move, Invalid> {
    msg.validate()?;
    Ok(Move::from_code(msg.r#move).expect("validated"))
}

pub fn outcome_msg(outcome: Outcome, step: u64, targets_remaining: i32, stamp: Time) -> OutcomeMsg {
    OutcomeMsg {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        step,
        result: outcome as u8,
        targets_remaining,
    }
}

pub fn outcome_from_msg(msg: &OutcomeMsg) -> Result<Outcome, Invalid> {
    msg.validate()?;
    Ok(Outcome::from_code(msg.result).expect("validated"))
}

/// The centre of grid cell `(x, y)` in the map frame.
pub fn cell_centre(x: u32, y: u32, height: u32) -> Point {
    Point {
        x: f64::from(x) + 0.5,
        y: f64::from(height - 1 - y) + 0.5,
        z: 0.0,
    }
}

/// The walls as an occupancy grid (100 wall, 0 free; targets are not obstacles).
pub fn map_msg(world: &World, stamp: Time) -> OccupancyGrid {
    let (w, h) = (world.width(), world.height());
    let mut data = vec![0i8; world.cells().len()];
    for (i, cell) in world.cells().iter().enumerate() {
        if *cell == Cell::Wall {
            let (x, y) = (i as u32 % w, i as u32 / w);
            let row = h - 1 - y;
            data[(row * w + x) as usize] = OCCUPIED;
        }
    }
    OccupancyGrid {
        header: Header::new(stamp, MAP_FRAME),
        info: MapMetaData {
            map_load_time: stamp,
            resolution: 1.0,
            width: w,
            height: h,
            origin: Pose::default(),
        },
        data,
    }
}

/// The targets not yet captured, one pose per target at its cell's centre.
pub fn targets_msg(world: &World, stamp: Time) -> PoseArray {
    PoseArray {
        header: Header::new(stamp, MAP_FRAME),
        poses: world
            .targets()
            .map(|(x, y)| Pose {
                position: cell_centre(x, y, world.height()),
                orientation: Quaternion::IDENTITY,
            })
            .collect(),
    }
}

/// The robot's pose: its cell's centre, heading as yaw.
pub fn pose_msg(world: &World, stamp: Time) -> PoseStamped {
    robot_pose_msg(world, world.robot(), stamp)
}

/// The pose `r` of one robot of `world` (a fleet's robot), as [`pose_msg`] writes robot 0's.
pub fn robot_pose_msg(world: &World, r: sim_world::Pose, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header::new(stamp, MAP_FRAME),
        pose: Pose {
            position: cell_centre(r.x, r.y, world.height()),
            orientation: Quaternion::from_yaw(r.heading.yaw()),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_round_trip() {
        for (r, s) in [
            (Reading::EMPTY, 0),
            (Reading::wall(3), 1),
            (Reading::target(0), 2),
        ] {
            let m = reading_msg(r, s, 7, 40.0, Time::default());
            assert_eq!(m.step, 7);
            assert_eq!(m.header.frame_id, SensorReading::FRAME_IDS[s]);
            let back = reading_from_msg(&m, s).unwrap();
            assert_eq!(back.kind, r.kind);
            assert!(back.distance == r.distance || (back.distance.is_nan() && r.distance.is_nan()));
        }
        let m = reading_msg(Reading::wall(3), 0, 7, 40.0, Time::default());
        assert!(matches!(
            reading_from_msg(&m, 1),
            Err(Invalid::WrongFrame { .. })
        ));
        let mut bad = m.clone();
        bad.kind = 9;
        assert!(reading_from_msg(&bad, 0).is_err());
    }

    #[test]
    fn map_rows_are_flipped() {
        let world = World::from_text("#..\n.^.\n..o\n", 40).unwrap();
        let map = map_msg(&world, Time::default());
        // Wall at grid (0, 0) = top-left = map row 2.
        assert_eq!(map.data[6], OCCUPIED);
        assert_eq!(map.data.iter().filter(|&&v| v != 0).count(), 1);
        let t = targets_msg(&world, Time::default());
        assert_eq!(t.poses.len(), 1);
        assert_eq!(
            t.poses[0].position,
            Point {
                x: 2.5,
                y: 0.5,
                z: 0.0
            }
        );
        let p = pose_msg(&world, Time::default());
        assert_eq!(
            p.pose.position,
            Point {
                x: 1.5,
                y: 1.5,
                z: 0.0
            }
        );
        assert!((p.pose.orientation.z - std::f64::consts::FRAC_PI_4.sin()).abs() < 1e-12);
    }

    #[test]
    fn moves_and_outcomes() {
        let m = move_msg(Move::Right, 3, Time::default());
        assert_eq!(move_from_msg(&m).unwrap(), Move::Right);
        let mut bad = m;
        bad.r#move = 3;
        assert!(move_from_msg(&bad).is_err());
        let o = outcome_msg(Outcome::Capture, 4, 39, Time::default());
        assert_eq!(outcome_from_msg(&o).unwrap(), Outcome::Capture);
    }
}
