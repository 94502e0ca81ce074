use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sim_world::{Move, Outcome, Readings};

use crate::rules::{RuleSet, RulesPolicy};
use crate::{
    Error, FixedBehaviour, KohonenLearner, KohonenParams, LionParams, LionStandIn, Result,
};

/// The interface the controller node drives: one `act` per step, then the step's `outcome`.
pub trait Policy {
    /// Sees the step's three readings and chooses a move.
    fn act(&mut self, readings: &Readings) -> Move;
    /// Learns from what the chosen move led to.
    fn outcome(&mut self, outcome: Outcome);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    Kohonen,
    Lion,
    Fixed,
    /// Rules read from a trained network ([`crate::rules`]). Not in [`PolicyKind::ALL`] and
    /// not parsed by name: it needs its rules ([`PolicySpec::Rules`], [`PolicyParams::rules`]).
    Rules,
}

impl PolicyKind {
    pub const ALL: [PolicyKind; 3] = [PolicyKind::Kohonen, PolicyKind::Lion, PolicyKind::Fixed];

    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Kohonen => "kohonen",
            PolicyKind::Lion => "lion",
            PolicyKind::Fixed => "fixed",
            PolicyKind::Rules => "rules",
        }
    }

    /// How the policy is labelled in tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            PolicyKind::Kohonen => "Kohonen network",
            PolicyKind::Lion => "Lion stand-in (tabular Q)",
            PolicyKind::Fixed => "fixed behaviour",
            PolicyKind::Rules => "rules from a network",
        }
    }
}

impl fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PolicyKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        PolicyKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| Error::UnknownPolicy(s.to_string()))
    }
}

/// A policy as a command line names it: a kind by name, or `rules:FILE`. Parsing reads no
/// file; the caller loads the rules into [`PolicyParams::rules`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum PolicySpec {
    Kind(PolicyKind),
    Rules(PathBuf),
}

impl PolicySpec {
    pub fn kind(&self) -> PolicyKind {
        match self {
            PolicySpec::Kind(k) => *k,
            PolicySpec::Rules(_) => PolicyKind::Rules,
        }
    }
}

impl fmt::Display for PolicySpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PolicySpec::Kind(k) => f.write_str(k.name()),
            PolicySpec::Rules(path) => write!(f, "rules:{}", path.display()),
        }
    }
}

impl FromStr for PolicySpec {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.strip_prefix("rules:") {
            Some("") => Err(Error::RulesNeedFile),
            Some(path) => Ok(PolicySpec::Rules(PathBuf::from(path))),
            None if s == PolicyKind::Rules.name() => Err(Error::RulesNeedFile),
            None => s.parse().map(PolicySpec::Kind),
        }
    }
}

/// Parameters of every policy, so one value configures whichever is chosen.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PolicyParams {
    pub kohonen: KohonenParams,
    pub lion: LionParams,
    /// The rules of [`PolicyKind::Rules`] (loaded by the caller; not serialised: a state
    /// file holds its rules policy's rules).
    #[serde(skip)]
    pub rules: Option<RuleSet>,
}

impl PolicyParams {
    pub fn validate(&self) -> Result<()> {
        self.kohonen.validate()?;
        self.lion.validate()?;
        self.rules.as_ref().map_or(Ok(()), RuleSet::validate)
    }
}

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
    pub fn new(kind: PolicyKind, params: &PolicyParams, seed: u64) -> Result<AnyPolicy> {
        Ok(match kind {
            PolicyKind::Kohonen => {
                AnyPolicy::Kohonen(Box::new(KohonenLearner::new(params.kohonen.clone(), seed)?))
            }
            PolicyKind::Lion => {
                AnyPolicy::Lion(Box::new(LionStandIn::new(params.lion.clone(), seed)?))
            }
            PolicyKind::Fixed => AnyPolicy::Fixed(Box::new(FixedBehaviour::new(seed))),
            PolicyKind::Rules => {
                let rules = params.rules.clone().ok_or(Error::RulesNeedFile)?;
                AnyPolicy::Rules(Box::new(RulesPolicy::new(rules, seed)?))
            }
        })
    }

    /// Checks a loaded state (see [`crate::state`]).
    pub fn check_consistent(&self) -> Result<()> {
        match self {
            AnyPolicy::Kohonen(k) => k.check_consistent(),
            AnyPolicy::Lion(l) => l.check_consistent(),
            AnyPolicy::Fixed(_) => Ok(()),
            AnyPolicy::Rules(r) => r.check_consistent(),
        }
    }

    pub fn kind(&self) -> PolicyKind {
        match self {
            AnyPolicy::Kohonen(_) => PolicyKind::Kohonen,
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
