//! The topics of docs/protocol.md, before the namespace is applied (see
//! [`crate::Namespace::topic`]).

use kohonav_msgs::RosMessage;
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading};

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

/// Node names (in the namespace).
pub const NODE_SIMULATOR: &str = "simulator";
pub const NODE_CONTROLLER: &str = "controller";
pub const NODE_RECORDER: &str = "recorder";
pub const NODE_REPLAY: &str = "replay";

/// One topic of the protocol: its name (without namespace), ROS type and QoS class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    pub path: &'static str,
    /// ROS package of the type, e.g. `kohonav_msgs`.
    pub package: &'static str,
    /// Message name in the package, e.g. `SensorReading`.
    pub name: &'static str,
    /// Full ROS type name, e.g. `kohonav_msgs/msg/SensorReading`.
    pub type_name: &'static str,
    /// Reliable + transient local + keep last 1 ([`crate::qos::latched`]); otherwise
    /// [`crate::qos::step`].
    pub latched: bool,
}

impl TopicSpec {
    const fn of<T: RosMessage>(path: &'static str, latched: bool) -> TopicSpec {
        TopicSpec {
            path,
            package: T::PACKAGE,
            name: T::NAME,
            type_name: T::TYPE_NAME,
            latched,
        }
    }

    pub fn qos(&self) -> ros2_client::QosProfile {
        if self.latched {
            crate::qos::latched()
        } else {
            crate::qos::step()
        }
    }
}

/// Every topic of the protocol.
pub const ALL: [TopicSpec; 9] = [
    TopicSpec::of::<SensorReading>(SENSOR_LEFT, false),
    TopicSpec::of::<SensorReading>(SENSOR_AHEAD, false),
    TopicSpec::of::<SensorReading>(SENSOR_RIGHT, false),
    TopicSpec::of::<Outcome>(OUTCOME, false),
    TopicSpec::of::<Move>(CMD_MOVE, false),
    TopicSpec::of::<Beacon>(BEACON, true),
    TopicSpec::of::<PoseStamped>(POSE, false),
    TopicSpec::of::<OccupancyGrid>(MAP, true),
    TopicSpec::of::<PoseArray>(TARGETS, true),
];
