//! The kohonav protocol (docs/protocol.md) without DDS, written down once for the nodes, the
//! tools and the offline CLI (`kohonav bag ...`):
//!
//! * [`topics`]: every topic (path, ROS type, QoS class, REP-2011 type hash, schema text) and
//!   the node names.
//! * [`beacon`]: the beacon reasons, their names, and which of them halt the stack.
//! * [`convert`]: sim_world values ⇄ kohonav_msgs messages.
//!
//! The steps-per-target tally is [`sim_world::StepsPerTarget`] (the learners count with it
//! too, and they stay below the messages).

pub mod beacon;
pub mod convert;
pub mod topics;

pub use sim_world::StepsPerTarget;
