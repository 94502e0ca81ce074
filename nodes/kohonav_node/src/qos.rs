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
