//! The topics the recorder knows: the protocol's table ([`kohonav_protocol::topics`]: name,
//! type, QoS class, MCAP schema, type hash, stamp decoder) and the recorder's reader depths.

pub use kohonav_protocol::topics::*;

/// Depth of the recorder's readers on the volatile step topics. Far above the publishers'
/// keep-last 100 so that a burst waiting in the DDS reader cache is not overwritten before the
/// receive task takes it (history depth does not take part in QoS matching).
pub const VOLATILE_READER_DEPTH: usize = 10_000;

/// How long the recorder's readers of the volatile step topics wait before they acknowledge a
/// writer's HEARTBEATs (which come with every sample): one ACKNACK per writer per this time,
/// not one per sample; a missing sample is still requested at once. Fast DDS's default
/// `heartbeatResponseDelay`. At 4000 steps/s about 20 samples a writer wait for their
/// acknowledgement, far below a reliable writer's window (rustdds: 8192).
pub const HEARTBEAT_RESPONSE_DELAY: std::time::Duration = std::time::Duration::from_millis(5);
