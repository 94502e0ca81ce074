//! The topics the recorder knows (docs/protocol.md): name, type, QoS, MCAP schema, type hash,
//! and how to find a message's header stamp.

use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading};

/// Depth of the recorder's readers on the volatile step topics. Far above the publishers'
/// keep-last 100 so that a burst waiting in the DDS reader cache is not overwritten before the
/// receive task takes it (history depth does not take part in QoS matching).
pub const VOLATILE_READER_DEPTH: usize = 10_000;

/// Depth of the readers on the latched topics: 1, the ROS convention (a rustdds writer may hold
/// more than its depth and would replay all of it to a deeper late joiner).
pub const LATCHED_READER_DEPTH: usize = 1;

/// One recorded topic.
#[derive(Clone, Copy, Debug)]
pub struct TopicSpec {
    /// The topic name without namespace, e.g. `/robot/pose`.
    pub name: &'static str,
    /// ROS type name, `pkg/msg/Name`.
    pub type_name: &'static str,
    pub package: &'static str,
    pub msg_name: &'static str,
    /// Reliable + transient local + keep last 1 (else reliable + volatile + keep last 100).
    pub latched: bool,
    /// REP-2011 type description hash (RIHS01) of the type as ROS 2 Kilted builds it. The
    /// values are those of `share/<pkg>/msg/<Name>.json` in the ROS venv; tests/py/read_bag.py
    /// checks them against those files.
    pub type_hash: &'static str,
    /// The ros2msg schema text (rosbag2 style, dependencies appended).
    pub schema: fn() -> &'static str,
    /// Decodes a serialized message (encapsulation header included) completely and returns
    /// its `header.stamp` in nanoseconds.
    pub decode_stamp: fn(&[u8]) -> Result<i64, kohonav_msgs::Error>,
}

trait Stamped: RosMessage {
    fn header(&self) -> &Header;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn header(&self) -> &Header {
                &self.header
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

fn decode_stamp<T: Stamped>(bytes: &[u8]) -> Result<i64, kohonav_msgs::Error> {
    kohonav_msgs::decode::<T>(bytes).map(|m| m.header().stamp.as_nanos())
}

const fn spec<T: Stamped>(name: &'static str, latched: bool, type_hash: &'static str) -> TopicSpec {
    TopicSpec {
        name,
        type_name: T::TYPE_NAME,
        package: T::PACKAGE,
        msg_name: T::NAME,
        latched,
        type_hash,
        schema: T::schema_text,
        decode_stamp: decode_stamp::<T>,
    }
}

const H_SENSOR: &str = "RIHS01_6faeb5ad90d18a93fe59cae2017c6060d4836276825392badf9c12e5e3e06d5a";
const H_OUTCOME: &str = "RIHS01_415ce19fa645bc6bfa8ab8f4f164486068679071d5ad270365cccd5d04c2f652";
const H_MOVE: &str = "RIHS01_7173af349d702328d7fe2fc31e05e4cfa94e9a42a48f8647f44e5768008d8ea5";
const H_BEACON: &str = "RIHS01_80d24ba68ba47a7b70bb9d7d50b463ef780edaa098d040927ed3b1932f8bdc81";
const H_GRID: &str = "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7";
const H_POSE_ARRAY: &str =
    "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0";
const H_POSE_STAMPED: &str =
    "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8";

/// Every topic of docs/protocol.md, in the order the recorder lists them.
pub const ALL: [TopicSpec; 9] = [
    spec::<SensorReading>("/robot/sensors/left", false, H_SENSOR),
    spec::<SensorReading>("/robot/sensors/ahead", false, H_SENSOR),
    spec::<SensorReading>("/robot/sensors/right", false, H_SENSOR),
    spec::<Outcome>("/robot/outcome", false, H_OUTCOME),
    spec::<Move>("/robot/cmd_move", false, H_MOVE),
    spec::<Beacon>("/robot/beacon", true, H_BEACON),
    spec::<OccupancyGrid>("/world/map", true, H_GRID),
    spec::<PoseArray>("/world/targets", true, H_POSE_ARRAY),
    spec::<PoseStamped>("/robot/pose", false, H_POSE_STAMPED),
];

/// The beacon topic (stop-on-halt watches it).
pub const BEACON: &str = "/robot/beacon";

/// Beacon reasons after which the robot does not go on (the simulator stops on these).
pub fn is_halting(reason: u8) -> bool {
    matches!(
        reason,
        Beacon::MISSION_COMPLETE | Beacon::STUCK | Beacon::OPERATOR_HALT | Beacon::FAULT
    )
}

pub fn beacon_reason_name(reason: u8) -> String {
    match reason {
        Beacon::MISSION_COMPLETE => "MISSION_COMPLETE".into(),
        Beacon::STUCK => "STUCK".into(),
        Beacon::SENSOR_TIMEOUT => "SENSOR_TIMEOUT".into(),
        Beacon::OPERATOR_HALT => "OPERATOR_HALT".into(),
        Beacon::FAULT => "FAULT".into(),
        other => format!("reason {other}"),
    }
}

/// The spec of a topic named without namespace (`/robot/pose` or `robot/pose`).
pub fn find(name: &str) -> Option<&'static TopicSpec> {
    let name = name.trim();
    ALL.iter()
        .find(|t| t.name == name || t.name.strip_prefix('/') == Some(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_resolves_and_names_match() {
        for t in &ALL {
            assert!(!(t.schema)().is_empty(), "{}", t.name);
            assert_eq!(t.type_name, format!("{}/msg/{}", t.package, t.msg_name));
            assert!(t.type_hash.starts_with("RIHS01_") && t.type_hash.len() == 7 + 64);
        }
        assert!(find("robot/pose").is_some());
        assert!(find("/world/map").unwrap().latched);
        assert!(find("/robot/nope").is_none());
    }

    #[test]
    fn same_topics_as_the_shared_node_library() {
        let mut ours: Vec<_> = ALL
            .iter()
            .map(|t| (t.name, t.type_name, t.latched))
            .collect();
        let mut theirs: Vec<_> = kohonav_node::topics::ALL
            .iter()
            .map(|t| (t.path, t.type_name, t.latched))
            .collect();
        ours.sort();
        theirs.sort();
        assert_eq!(ours, theirs);
        assert_eq!(BEACON, kohonav_node::topics::BEACON);
    }

    #[test]
    fn stamps_decode() {
        let mut m = Move::default();
        m.header.stamp = kohonav_msgs::builtin_interfaces::Time::new(3, 5);
        let bytes = kohonav_msgs::encode(&m);
        let t = find("/robot/cmd_move").unwrap();
        assert_eq!((t.decode_stamp)(&bytes).unwrap(), 3_000_000_005);
        assert!((t.decode_stamp)(&bytes[..6]).is_err());
    }
}
