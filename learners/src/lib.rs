//! Learners for the grid-world robot, behind one interface ([`Policy`]): observe the three
//! readings, choose a move, receive the outcome. Pure and seeded; no DDS, no I/O.

mod any;
mod error;
mod fixed;
mod kind;
pub mod kohonen;
mod lion;
mod policy;
pub mod rules;
mod spec;
pub mod state;
pub mod training;

pub use any::AnyPolicy;
pub use error::{Error, Result};
pub use fixed::FixedBehaviour;
pub use kind::PolicyKind;
pub use kohonen::{KohonenLearner, KohonenParams};
pub use lion::{LionParams, LionStandIn};
pub use policy::Policy;
pub use rules::{RuleSet, RulesPolicy};
pub use spec::{PolicyParams, PolicySpec};
