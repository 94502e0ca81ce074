//! Learners for the grid-world robot, behind one interface ([`Policy`]): observe the three
//! readings, choose a move, receive the outcome. Pure and seeded; no DDS, no I/O.

mod error;
mod fixed;
pub mod kohonen;
mod lion;
mod policy;
pub mod rules;
pub mod state;
pub mod training;

pub use error::{Error, Result};
pub use fixed::FixedBehaviour;
pub use kohonen::{KohonenLearner, KohonenParams};
pub use lion::{LionParams, LionStandIn};
pub use policy::{AnyPolicy, Policy, PolicyKind, PolicyParams, PolicySpec};
pub use rules::{RuleSet, RulesPolicy};
