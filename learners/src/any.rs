//! A policy chosen at run time: [`AnyPolicy`], the enum over every learner.

use serde::{Deserialize, Serialize};
use sim_world::{Move, Outcome, Readings};

use crate::rules::RulesPolicy;
use crate::{
    Error, FixedBehaviour, KohonenLearner, LionStandIn, Policy, PolicyKind, PolicyParams, Result,
};

/// A policy chosen at run time, without dynamic dispatch on the hot path.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AnyPolicy {
    Kohonen(Box<KohonenLearner>),
    Lion(Box<LionStandIn>),
    Fixed(Box<FixedBehaviour>),
    Rules(Box<RulesPolicy>),
}

impl AnyPolicy {
    /// A fresh policy of `kind`; a Kohonen kind takes [`PolicyKind::kohonen_params`].
    pub fn new(kind: PolicyKind, params: &PolicyParams, seed: u64) -> Result<AnyPolicy> {
        Ok(match kind {
            PolicyKind::Lion => {
                AnyPolicy::Lion(Box::new(LionStandIn::new(params.lion.clone(), seed)?))
            }
            PolicyKind::Fixed => AnyPolicy::Fixed(Box::new(FixedBehaviour::new(seed))),
            PolicyKind::Rules => {
                let rules = params.rules.clone().ok_or(Error::RulesNeedFile)?;
                AnyPolicy::Rules(Box::new(RulesPolicy::new(rules, seed)?))
            }
            k => AnyPolicy::Kohonen(Box::new(KohonenLearner::new(
                k.kohonen_params(&params.kohonen),
                seed,
            )?)),
        })
    }

    /// Checks a loaded state (see the `state` module).
    pub fn check_consistent(&self) -> Result<()> {
        match self {
            AnyPolicy::Kohonen(k) => k.check_consistent(),
            AnyPolicy::Lion(l) => l.check_consistent(),
            AnyPolicy::Fixed(_) => Ok(()),
            AnyPolicy::Rules(r) => r.check_consistent(),
        }
    }

    /// The policy's kind; a Kohonen learner's follows from its parameters (a state file stores
    /// no kind).
    pub fn kind(&self) -> PolicyKind {
        match self {
            AnyPolicy::Kohonen(k) => PolicyKind::of_kohonen(k.params()),
            AnyPolicy::Lion(_) => PolicyKind::Lion,
            AnyPolicy::Fixed(_) => PolicyKind::Fixed,
            AnyPolicy::Rules(_) => PolicyKind::Rules,
        }
    }
}

impl Policy for AnyPolicy {
    fn act(&mut self, readings: &Readings) -> Move {
        match self {
            AnyPolicy::Kohonen(p) => p.act(readings),
            AnyPolicy::Lion(p) => p.act(readings),
            AnyPolicy::Fixed(p) => p.act(readings),
            AnyPolicy::Rules(p) => p.act(readings),
        }
    }

    fn outcome(&mut self, outcome: Outcome) {
        match self {
            AnyPolicy::Kohonen(p) => p.outcome(outcome),
            AnyPolicy::Lion(p) => p.outcome(outcome),
            AnyPolicy::Fixed(p) => p.outcome(outcome),
            AnyPolicy::Rules(p) => p.outcome(outcome),
        }
    }
}
