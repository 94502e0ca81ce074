//! The topics of docs/protocol.md ([`kohonav_protocol::topics`]), before the namespace is
//! applied (see [`crate::Namespace::topic`]); `qos::profile` gives a topic's DDS QoS.

pub use kohonav_protocol::topics::*;
