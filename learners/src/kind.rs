//! The named learners, [`PolicyKind`]: their names and labels.

use std::fmt;

use serde::{Deserialize, Serialize};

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
    /// The Kohonen learner on a 16 × 16 map (`KOHONEN_2D`), the paper's further work (§9).
    #[serde(rename = "kohonen-2d")]
    Kohonen2d,
    /// Rules read from a trained network (the `rules` module). Not in [`PolicyKind::ALL`] and
    /// not parsed by name: it needs its rules (`PolicySpec::Rules`, `PolicyParams::rules`).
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
