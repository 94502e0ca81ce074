//! A policy as the caller chooses it: [`PolicySpec`] and the parameters of every policy,
//! [`PolicyParams`]; the Kohonen parameters of each [`PolicyKind`].

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::kohonen::{DitherPenalty, KOHONEN_2D, Masking, Topology};
use crate::rules::RuleSet;
use crate::{Error, KohonenParams, LionParams, PolicyKind, Result};

impl PolicyKind {
    /// The Kohonen parameters of this policy: `base` (the reading) on the policy's own topology,
    /// whatever topology `base` names (the chain, or [`KOHONEN_2D`]), with the variant's switch
    /// turned on (kept as given if `base` already sets it, so its strength can be tuned).
    pub fn kohonen_params(self, base: &KohonenParams) -> KohonenParams {
        let topology = if self == PolicyKind::Kohonen2d {
            KOHONEN_2D
        } else {
            Topology::Chain
        };
        let mut p = base.with_topology(topology);
        match self {
            PolicyKind::KohonenDither => {
                p.dither.get_or_insert(DitherPenalty::DEFAULT);
            }
            PolicyKind::KohonenGate if !matches!(p.masking, Masking::Learned { .. }) => {
                p.masking = Masking::Learned {
                    rate: Masking::DEFAULT_GATE_RATE,
                };
            }
            _ => {}
        }
        p
    }

    /// The kind a Kohonen learner with these parameters runs as: the variant whose switch is
    /// on, or the base learner.
    pub fn of_kohonen(p: &KohonenParams) -> PolicyKind {
        if !p.topology.is_chain() {
            PolicyKind::Kohonen2d
        } else if matches!(p.masking, Masking::Learned { .. }) {
            PolicyKind::KohonenGate
        } else if p.dither.is_some() {
            PolicyKind::KohonenDither
        } else {
            PolicyKind::Kohonen
        }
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
