//! The topics the recorder knows: the protocol's table ([`kohonav_protocol::topics`]: name,
//! type, QoS class, MCAP schema, type hash, stamp decoder) and the recorder's reader depths.

pub use kohonav_protocol::topics::*;

/// Depth of the recorder's readers on the volatile step topics. Far above the publishers'
/// keep-last 100 so that a burst waiting in the DDS reader cache is not overwritten before the
/// receive task takes it (history depth does not take part in QoS matching).
pub const VOLATILE_READER_DEPTH: usize = 10_000;
