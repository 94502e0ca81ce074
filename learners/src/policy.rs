use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sim_world::{Move, Outcome, Readings};

use crate::kohonen::{DitherPenalty, KOHONEN_2D, Masking, Topology};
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
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    Kohonen,
    Lion,
    Fixed,
    /// The Kohonen learner with the dithering penalty (docs/algorithm.md, "Variants").
    KohonenDither,
    /// The Kohonen learner with learned masking gates instead of the paper's masking.
    KohonenGate,
    /// The Kohonen learner on a 16 × 16 map ([`KOHONEN_2D`]), the paper's further work (§9).
    #[serde(rename = "kohonen-2d")]
    Kohonen2d,
    /// Rules read from a trained network ([`crate::rules`]). Not in [`PolicyKind::ALL`] and
    /// not parsed by name: it needs its rules ([`PolicySpec::Rules`], [`PolicyParams::rules`]).
    Rules,
}

impl PolicyKind {
    /// Every named policy (what `--policy all` runs): the paper's three, then kohonav's
    /// variants of the Kohonen learner.
    pub const ALL: [PolicyKind; 6] = [
        PolicyKind::Kohonen,
        PolicyKind::Lion,
        PolicyKind::Fixed,
        PolicyKind::KohonenDither,
        PolicyKind::KohonenGate,
        PolicyKind::Kohonen2d,
    ];

    /// The three systems of the paper's Figure 5.
    pub const PAPER: [PolicyKind; 3] = [PolicyKind::Kohonen, PolicyKind::Lion, PolicyKind::Fixed];

    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Kohonen => "kohonen",
            PolicyKind::Lion => "lion",
            PolicyKind::Fixed => "fixed",
            PolicyKind::KohonenDither => "kohonen-dither",
            PolicyKind::KohonenGate => "kohonen-gate",
            PolicyKind::Kohonen2d => "kohonen-2d",
            PolicyKind::Rules => "rules",
        }
    }

    /// How the policy is labelled in tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            PolicyKind::Kohonen => "Kohonen network",
            PolicyKind::Lion => "Lion stand-in (tabular Q)",
            PolicyKind::Fixed => "fixed behaviour",
            PolicyKind::KohonenDither => "Kohonen + dithering penalty",
            PolicyKind::KohonenGate => "Kohonen + learned masking",
            PolicyKind::Kohonen2d => "Kohonen network, 16×16 map",
            PolicyKind::Rules => "rules from a network",
        }
    }

    /// The paper's system this one is, if it is one (the variants are kohonav's).
    pub fn in_paper(self) -> bool {
        PolicyKind::PAPER.contains(&self)
    }

    /// Whether the policy is a Kohonen learner (the base or a variant).
    pub fn is_kohonen(self) -> bool {
        matches!(
            self,
            PolicyKind::Kohonen
                | PolicyKind::KohonenDither
                | PolicyKind::KohonenGate
                | PolicyKind::Kohonen2d
        )
    }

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

    /// The names of [`PolicyKind::ALL`], comma-separated (for messages).
    pub fn names() -> String {
        PolicyKind::ALL.map(PolicyKind::name).join(", ")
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

    /// Checks a loaded state (see [`crate::state`]).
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
