//! The topics of docs/protocol.md, before a namespace is applied, and the node names: the one
//! table the nodes, the recorder, the replay, the tools and `kohonav bag` read.

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::visualization_msgs::MarkerArray;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading};

pub const SENSOR_LEFT: &str = "/robot/sensors/left";
pub const SENSOR_AHEAD: &str = "/robot/sensors/ahead";
pub const SENSOR_RIGHT: &str = "/robot/sensors/right";
/// The three sensor topics in `sim_world::Readings` order (left, ahead, right); the readings on
/// topic `SENSORS[i]` carry frame_id `SensorReading::FRAME_IDS[i]`.
pub const SENSORS: [&str; 3] = [SENSOR_LEFT, SENSOR_AHEAD, SENSOR_RIGHT];
pub const OUTCOME: &str = "/robot/outcome";
pub const CMD_MOVE: &str = "/robot/cmd_move";
pub const BEACON: &str = "/robot/beacon";
pub const POSE: &str = "/robot/pose";
pub const MAP: &str = "/world/map";
pub const TARGETS: &str = "/world/targets";
/// Markers for viewers (RViz, Foxglove): the three lines of sight and the targets, once per
/// step after the pose.
pub const SENSOR_RAYS: &str = "/robot/sensor_rays";

/// Node names (in the namespace).
pub const NODE_SIMULATOR: &str = "simulator";
pub const NODE_CONTROLLER: &str = "controller";
pub const NODE_RECORDER: &str = "recorder";
pub const NODE_REPLAY: &str = "replay";

/// The two QoS profiles of the protocol (the nodes map them to DDS profiles).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosClass {
    /// Sensors, outcome, cmd_move, pose, sensor_rays: reliable, volatile, keep last
    /// [`STEP_DEPTH`].
    Step,
    /// Beacon, map, targets: reliable, transient local, keep last 1, so a late joiner gets
    /// the last sample.
    Latched,
}

/// History depth of the step topics.
pub const STEP_DEPTH: usize = 100;

/// One topic of the protocol.
#[derive(Debug, Clone, Copy)]
pub struct TopicSpec {
    /// The topic name without namespace, e.g. `/robot/pose`.
    pub path: &'static str,
    /// ROS package of the type, e.g. `kohonav_msgs`.
    pub package: &'static str,
    /// Message name in the package, e.g. `SensorReading`.
    pub name: &'static str,
    /// Full ROS type name, e.g. `kohonav_msgs/msg/SensorReading`.
    pub type_name: &'static str,
    pub qos: QosClass,
    /// REP-2011 type description hash (RIHS01) of the type as ROS 2 Kilted builds it
    /// ([`RosMessage::TYPE_HASH`]). The values are those of `share/<pkg>/msg/<Name>.json` in
    /// the ROS venv; tests/py/read_bag.py checks them against those files.
    pub type_hash: &'static str,
    /// The ros2msg schema text (rosbag2 style, dependencies appended).
    pub schema: fn() -> &'static str,
    /// Decodes a serialized message (encapsulation header included) completely and returns
    /// its `header.stamp` in nanoseconds (a MarkerArray: its first marker's; 0 if it has none).
    pub decode_stamp: fn(&[u8]) -> Result<i64, kohonav_msgs::Error>,
}

impl TopicSpec {
    const fn of<T: Stamped>(path: &'static str, qos: QosClass) -> Self {
        TopicSpec {
            path,
            package: T::PACKAGE,
            name: T::NAME,
            type_name: T::TYPE_NAME,
            qos,
            type_hash: T::TYPE_HASH,
            schema: T::schema_text,
            decode_stamp: decode_stamp::<T>,
        }
    }

    /// Reliable + transient local + keep last 1 ([`QosClass::Latched`]).
    pub const fn latched(&self) -> bool {
        matches!(self.qos, QosClass::Latched)
    }
}

trait Stamped: RosMessage {
    fn stamp(&self) -> Time;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn stamp(&self) -> Time {
                self.header.stamp
            }
        }
    )*};
}
stamped!(
    SensorReading,
    Outcome,
    Move,
    Beacon,
    OccupancyGrid,
    PoseArray,
    PoseStamped
);

/// A MarkerArray has no header of its own; the simulator stamps all its markers alike.
impl Stamped for MarkerArray {
    fn stamp(&self) -> Time {
        self.markers
            .first()
            .map_or(Time::default(), |m| m.header.stamp)
    }
}

fn decode_stamp<T: Stamped>(bytes: &[u8]) -> Result<i64, kohonav_msgs::Error> {
    kohonav_msgs::decode::<T>(bytes).map(|m| m.stamp().as_nanos())
}

use QosClass::{Latched, Step};

/// Every topic of the protocol, in the order the recorder lists them.
pub const ALL: [TopicSpec; 10] = [
    TopicSpec::of::<SensorReading>(SENSOR_LEFT, Step),
    TopicSpec::of::<SensorReading>(SENSOR_AHEAD, Step),
    TopicSpec::of::<SensorReading>(SENSOR_RIGHT, Step),
    TopicSpec::of::<Outcome>(OUTCOME, Step),
    TopicSpec::of::<Move>(CMD_MOVE, Step),
    TopicSpec::of::<Beacon>(BEACON, Latched),
    TopicSpec::of::<OccupancyGrid>(MAP, Latched),
    TopicSpec::of::<PoseArray>(TARGETS, Latched),
    TopicSpec::of::<PoseStamped>(POSE, Step),
    TopicSpec::of::<MarkerArray>(SENSOR_RAYS, Step),
];

/// The spec of a topic named without namespace (`/robot/pose` or `robot/pose`).
pub fn find(name: &str) -> Option<&'static TopicSpec> {
    let name = name.trim();
    ALL.iter()
        .find(|t| t.path == name || t.path.strip_prefix('/') == Some(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_resolves_and_names_match() {
        for t in &ALL {
            assert!(!(t.schema)().is_empty(), "{}", t.path);
            assert_eq!(t.type_name, format!("{}/msg/{}", t.package, t.name));
            assert!(t.type_hash.starts_with("RIHS01_") && t.type_hash.len() == 7 + 64);
        }
        assert!(find("robot/pose").is_some());
        assert!(find("/world/map").unwrap().latched());
        assert!(find("/robot/nope").is_none());
        let latched: Vec<&str> = ALL.iter().filter(|t| t.latched()).map(|t| t.path).collect();
        assert_eq!(latched, [BEACON, MAP, TARGETS]);
    }

    #[test]
    fn stamps_decode() {
        let mut m = Move::default();
        m.header.stamp = kohonav_msgs::builtin_interfaces::Time::new(3, 5);
        let bytes = kohonav_msgs::encode(&m);
        let t = find(CMD_MOVE).unwrap();
        assert_eq!((t.decode_stamp)(&bytes).unwrap(), 3_000_000_005);
        assert!((t.decode_stamp)(&bytes[..6]).is_err());

        let rays = find(SENSOR_RAYS).unwrap();
        let empty = kohonav_msgs::encode(&MarkerArray::default());
        assert_eq!((rays.decode_stamp)(&empty).unwrap(), 0);
        let mut a = MarkerArray {
            markers: vec![Default::default(); 2],
        };
        a.markers[0].header.stamp = kohonav_msgs::builtin_interfaces::Time::new(2, 1);
        let bytes = kohonav_msgs::encode(&a);
        assert_eq!((rays.decode_stamp)(&bytes).unwrap(), 2_000_000_001);
    }
}
