//! The interface every learner offers: [`Policy`].

use sim_world::{Move, Outcome, Readings};

/// The interface the controller node drives: one `act` per step, then the step's `outcome`.
pub trait Policy {
    /// Sees the step's three readings and chooses a move.
    fn act(&mut self, readings: &Readings) -> Move;
    /// Learns from what the chosen move led to.
    fn outcome(&mut self, outcome: Outcome);
}
