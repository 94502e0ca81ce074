//! The two QoS profiles of docs/protocol.md. Always pass them explicitly (`Some(qos)`):
//! ros2-client's own subscription default is best-effort, keep-last 1.

use kohonav_protocol::topics::QosClass;
use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, WhenFull};

pub use kohonav_protocol::topics::STEP_DEPTH;

/// The DDS profile of a protocol QoS class (a topic's [`crate::topics::TopicSpec::qos`]).
pub const fn profile(class: QosClass) -> QosProfile {
    match class {
        QosClass::Step => step(),
        QosClass::Latched => latched(),
    }
}

/// Step topics (sensors, outcome, cmd_move, pose): reliable, volatile, keep last 100.
/// rclpy: `QoSProfile(depth=100, reliability=RELIABLE, durability=VOLATILE)`.
pub const fn step() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: STEP_DEPTH })
}

/// Latched topics (beacon, map, targets): reliable, transient local, keep last 1, so a late
/// joiner gets the last sample. rclpy:
/// `QoSProfile(depth=1, reliability=RELIABLE, durability=TRANSIENT_LOCAL)`.
pub const fn latched() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// The second reader of every beacon listener (`beacons::BeaconReaders`, which uses this module): reliable,
/// volatile, keep last 10, the default of rclpy and of `ros2 topic pub`. It matches any
/// reliable beacon writer, so the operator's first command (`ros2 topic pub --once
/// /robot/beacon kohonav_msgs/msg/Beacon "{reason: 3}"`) halts the robot; the
/// [`latched`] reader, which such a writer cannot match, still gets the last beacon raised
/// before the listener joined.
pub const fn beacon_volatile() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}
