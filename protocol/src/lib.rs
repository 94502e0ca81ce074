//! The kohonav protocol (docs/protocol.md) without DDS, written down once for the nodes, the
//! tools and the offline CLI (`kohonav bag ...`):
//!
//! * [`topics`]: every topic (path, ROS type, QoS class, REP-2011 type hash, schema text) and
//!   the node names.
//! * [`beacon`]: the beacon reasons, their names, and which of them halt the stack.
//! * [`convert`]: sim_world values ⇄ kohonav_msgs messages.
//! * [`exit`]: the one error line and exit status of every kohonav binary.
//! * [`generated`]: the check (and rewrite) of text the code writes into the tree.
//! * [`graph`]: the node graph as data (`protocol/graph.json`): nodes and their parameters,
//!   topics, the domain bound and the RTPS ports, for scripts, Python peers and the launcher.
//! * [`ranges`]: the ranges of the nodes' numeric options (their ROS parameters' ranges).
//! * `WorldArgs` (feature `clap`): the world's command-line flags.
//!
//! The steps-per-target tally is [`sim_world::StepsPerTarget`] (the learners count with it
//! too, and they stay below the messages).

pub mod beacon;
pub mod convert;
pub mod exit;
pub mod generated;
pub mod graph;
pub mod ranges;
pub mod topics;
#[cfg(feature = "clap")]
mod world_args;

pub use sim_world::StepsPerTarget;
#[cfg(feature = "clap")]
pub use world_args::{SIZE, TARGETS, WorldArgs};
