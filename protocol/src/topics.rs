//! The topics of docs/protocol.md, before a namespace is applied, and the node names: the one
//! table the nodes, the recorder, the replay, the tools and `kohonav bag` read.

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::visualization_msgs::MarkerArray;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading};
pub use sim_world::SENSOR_COUNT;

use std::fmt;
use std::marker::PhantomData;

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
    /// Who publishes it (docs/protocol.md's table).
    pub publisher: &'static str,
    /// What it is for, when the name does not say (the tables' notes).
    pub about: &'static str,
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
    /// Reliable + transient local + keep last 1 ([`QosClass::Latched`]).
    pub const fn latched(&self) -> bool {
        matches!(self.qos, QosClass::Latched)
    }

    /// The history depth of the protocol's profile ([`STEP_DEPTH`], or 1 when latched).
    pub const fn depth(&self) -> usize {
        match self.qos {
            QosClass::Step => STEP_DEPTH,
            QosClass::Latched => 1,
        }
    }
}

/// A protocol topic whose messages are `T`: its [`TopicSpec`] with the message type as a type
/// parameter, so that a publisher or subscription made from it (`RosNode::publisher(&topics::
/// CMD_MOVE)`) has exactly that type, and a mismatched one does not compile. Each topic is
/// one such constant; namespaces and remaps are applied to it where the endpoint is created.
pub struct Topic<T> {
    pub spec: TopicSpec,
    message: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Topic<T> {}

impl<T> std::ops::Deref for Topic<T> {
    type Target = TopicSpec;

    fn deref(&self) -> &TopicSpec {
        &self.spec
    }
}

impl<T> fmt::Debug for Topic<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Topic({} {})", self.spec.path, self.spec.type_name)
    }
}

impl<T: Stamped> Topic<T> {
    /// A topic of `T` messages at `path` (also for the tools' own topics, e.g. the bench's).
    pub const fn new(
        path: &'static str,
        qos: QosClass,
        publisher: &'static str,
        about: &'static str,
    ) -> Self {
        Topic {
            spec: TopicSpec {
                path,
                package: T::PACKAGE,
                name: T::NAME,
                type_name: T::TYPE_NAME,
                qos,
                publisher,
                about,
                type_hash: T::TYPE_HASH,
                schema: T::schema_text,
                decode_stamp: decode_stamp::<T>,
            },
            message: PhantomData,
        }
    }
}

impl<T> Topic<T> {
    /// This topic under `prefix` (`/r2` and `/robot/pose`: `/r2/robot/pose`, still relative to
    /// the node's namespace), for one robot of a fleet. The name is made once per robot at
    /// start-up and lives as long as the process (topic names are `&'static str`).
    pub fn under(self, prefix: &str) -> Topic<T> {
        let path: &'static str = Box::leak(format!("{prefix}{}", self.spec.path).into_boxed_str());
        Topic {
            spec: TopicSpec { path, ..self.spec },
            message: PhantomData,
        }
    }
}

/// A message with a stamp the recorder files it under.
pub trait Stamped: RosMessage {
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

const DRIVER: &str = "driver (simulator)";
const SIMULATOR: &str = "simulator";

/// The sensor topics in `sim_world::Readings` order (left, ahead, right); the readings on
/// `SENSORS[i]` carry frame_id `SensorReading::FRAME_IDS[i]` (`sim_world::SENSOR_NAMES[i]`).
pub const SENSORS: [Topic<SensorReading>; SENSOR_COUNT] = [
    Topic::new(
        "/robot/sensors/left",
        Step,
        DRIVER,
        "the line of sight at heading -45°",
    ),
    Topic::new(
        "/robot/sensors/ahead",
        Step,
        DRIVER,
        "the line of sight ahead",
    ),
    Topic::new(
        "/robot/sensors/right",
        Step,
        DRIVER,
        "the line of sight at heading +45°",
    ),
];
pub const OUTCOME: Topic<Outcome> =
    Topic::new("/robot/outcome", Step, DRIVER, "what the last move did");
pub const CMD_MOVE: Topic<Move> = Topic::new(
    "/robot/cmd_move",
    Step,
    "controller",
    "the move that answers a step",
);
pub const BEACON: Topic<Beacon> = Topic::new(
    "/robot/beacon",
    Latched,
    "controller (and an operator)",
    "halts and reports",
);
pub const MAP: Topic<OccupancyGrid> = Topic::new("/world/map", Latched, SIMULATOR, "the walls");
pub const TARGETS: Topic<PoseArray> = Topic::new(
    "/world/targets",
    Latched,
    SIMULATOR,
    "the targets not yet captured",
);
pub const POSE: Topic<PoseStamped> = Topic::new(
    "/robot/pose",
    Step,
    SIMULATOR,
    "the robot's cell and heading",
);
/// Markers for viewers (RViz, Foxglove): the lines of sight and the targets, once per step
/// after the pose.
pub const SENSOR_RAYS: Topic<MarkerArray> = Topic::new(
    "/robot/sensor_rays",
    Step,
    SIMULATOR,
    "the lines of sight and the targets, for viewers",
);

/// Every topic of the protocol, in the order the recorder lists them: the sensors, then the
/// rest.
pub const ALL: [TopicSpec; SENSOR_COUNT + 7] = {
    let rest = [
        OUTCOME.spec,
        CMD_MOVE.spec,
        BEACON.spec,
        MAP.spec,
        TARGETS.spec,
        POSE.spec,
        SENSOR_RAYS.spec,
    ];
    let mut all = [OUTCOME.spec; SENSOR_COUNT + 7];
    let mut i = 0;
    while i < SENSOR_COUNT {
        all[i] = SENSORS[i].spec;
        i += 1;
    }
    while i < all.len() {
        all[i] = rest[i - SENSOR_COUNT];
        i += 1;
    }
    all
};

/// The spec of a topic named without namespace (`/robot/pose` or `robot/pose`).
/// The name of robot `index` (0-based, in the world's order) of a fleet: `r1` for robot 0.
/// Its topics are under `rK/` of the fleet's namespace, and its nodes' namespace is `/rK`
/// (docs/protocol.md, "A fleet").
pub fn robot_name(index: usize) -> String {
    format!("r{}", index + 1)
}

/// The most robots one world (a fleet) has.
pub use sim_world::MAX_ROBOTS;

/// A robot's own topics (`/robot/...`), by which a bag's robots are told apart
/// (`kohonav_bag::Bag::robots`); the `/world/...` topics are not a robot's.
pub fn robot_paths() -> Vec<&'static str> {
    ALL.iter()
        .map(|t| t.path)
        .filter(|p| p.starts_with("/robot/"))
        .collect()
}

pub fn find(name: &str) -> Option<&'static TopicSpec> {
    let name = name.trim();
    ALL.iter()
        .find(|t| t.path == name || t.path.strip_prefix('/') == Some(name))
}

/// The QoS of `spec` in words, as the topic tables write it.
pub fn qos_text(spec: &TopicSpec) -> String {
    match spec.qos {
        QosClass::Step => format!("reliable, volatile, keep last {STEP_DEPTH}"),
        QosClass::Latched => "reliable, **transient local**, keep last 1".to_string(),
    }
}

/// The topic table of docs/protocol.md and README.md, from [`ALL`].
pub fn markdown_table() -> String {
    let mut out =
        String::from("| topic | type | who publishes | QoS | what for |\n|---|---|---|---|---|\n");
    for t in &ALL {
        out.push_str(&format!(
            "| `{}` | `{}` | {} | {} | {} |\n",
            t.path,
            t.type_name,
            t.publisher,
            qos_text(t),
            t.about
        ));
    }
    out
}

/// Checks that `doc` (a path under the repository root) holds [`markdown_table`] between the
/// lines `<!-- topics -->` and `<!-- /topics -->` (see [`crate::generated::check_region`]).
pub fn check_documented(doc: &str) -> Result<(), String> {
    crate::generated::check_region(
        doc,
        "<!-- topics -->\n",
        "<!-- /topics -->",
        &markdown_table(),
        "the topic table",
    )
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
        assert_eq!(latched, [BEACON.path, MAP.path, TARGETS.path]);
        for (i, s) in SENSORS.iter().enumerate() {
            assert_eq!(
                s.path,
                format!("/robot/sensors/{}", sim_world::SENSOR_NAMES[i])
            );
            assert_eq!(SensorReading::FRAME_IDS[i], sim_world::SENSOR_NAMES[i]);
        }
    }

    #[test]
    fn a_fleet_robots_topics_are_the_protocols_under_its_name() {
        let t = SENSORS[2].under("/r2");
        assert_eq!(t.path, "/r2/robot/sensors/right");
        assert_eq!(t.type_name, SENSORS[2].type_name);
        assert_eq!(t.qos, SENSORS[2].qos);
        assert_eq!(CMD_MOVE.under("/r10").path, "/r10/robot/cmd_move");
        assert_eq!(
            SENSORS[2].path, "/robot/sensors/right",
            "the original is unchanged"
        );
    }

    #[test]
    fn the_topic_tables_are_the_code() {
        for doc in ["docs/protocol.md", "README.md"] {
            check_documented(doc).unwrap();
        }
    }

    #[test]
    fn stamps_decode() {
        let mut m = Move::default();
        m.header.stamp = kohonav_msgs::builtin_interfaces::Time::new(3, 5);
        let bytes = kohonav_msgs::encode(&m);
        let t = find(CMD_MOVE.path).unwrap();
        assert_eq!((t.decode_stamp)(&bytes).unwrap(), 3_000_000_005);
        assert!((t.decode_stamp)(&bytes[..6]).is_err());

        let rays = find(SENSOR_RAYS.path).unwrap();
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
