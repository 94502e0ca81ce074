//! Rules read from a trained Kohonen network, and the policy that runs them (issue #10, item 5;
//! docs/rules/README.md).
//!
//! **Terms.** Each sensor's scaled reading `s` (the learner's own input, `scale_and_mask`) has a
//! membership in seven fuzzy terms: `empty`, and `wall` or `target` at `near`, `mid` or `far`.
//! With `u = |s| = exp(−d/15)` and the knots `u(5)`, `u(15)`, `u(38)` (distances d in cells),
//! the memberships are piecewise linear in `s` and sum to 1 (a Ruspini partition): `near` is 1 at
//! d = 0 and falls to 0 at d = 5, `mid` peaks at d = 5 and is 0 at d = 0 and d ≥ 15, `far` is 1
//! from d = 15 out to d = 38 (the faintest reading on the 40-torus), and `empty` is 1 at s = 0
//! and falls to 0 at d = 38. A real reading is crisp in its class (wall or target) and fuzzy
//! only in its distance; a neuron's weight between the classes is partly `empty`.
//!
//! **Extraction** ([`extract`]). Each neuron goes to its best-matching term per sensor; neurons
//! with the same term triple form a group, whose move probabilities are the mean of its neurons'
//! (from the learner's own rule, [`move_probabilities`]) weighted by their win frequencies (the
//! conscience's moving average of how often each was the closest neuron). Then, sensor by
//! sensor (left, right, ahead; first dropping distances, then whole sensors; repeated until
//! nothing changes), groups that differ only there merge into one rule that names the sensor's
//! class without a distance (`target ahead`) or does not name the sensor: if every member with
//! at least `min_support` of the wins or of the neurons prefers the same move and is within
//! `merge_tolerance` of the merged probabilities (smaller members are absorbed), and the merged
//! rule overlaps no other, so rules never overlap. A merged rule may so cover term combinations
//! no neuron had. What is still below `min_support` in both goes to the `otherwise` rule (no
//! rule covers its neurons). Wins alone would favour where the robot was at the end of its run
//! (the frequencies forget with β = 1/1024) and drop the target states of a long last search.
//!
//! **Policy** ([`RulesPolicy`]). A rule fires with the product of its named sensors'
//! memberships; the `otherwise` rule gets what is left, `max(0, 1 − Σ firing)`, so it alone
//! decides when no rule fires. The move probabilities are the firing-weighted mean of the rules',
//! and the move is drawn from them with one uniform draw per step, as the learner draws its own.
//! It does not learn.
//!
//! One concern a file: this one the terms, `file.rs` the rules and their file, `extraction.rs`
//! the extraction, `policy.rs` the policy.
//!
//! [`move_probabilities`]: crate::kohonen::move_probabilities

use serde::{Deserialize, Serialize};

mod extraction;
mod file;
mod policy;

pub use extraction::{ExtractOptions, extract};
pub use file::{MAGIC, Rule, RuleSet, VERSION};
pub use policy::RulesPolicy;

/// `exp(−5/15)`: the scaled reading at d = 5, where `mid` peaks.
pub const U_MID: f32 = 0.716_531_3;
/// `exp(−15/15)`: from d = 15 on a reading is `far`.
pub const U_FAR: f32 = 0.367_879_45;
/// `exp(−38/15)`: the faintest reading a sensor gives on the 40-torus; `empty` ends here.
pub const U_FAINTEST: f32 = 0.079_393_94;

/// One sensor's fuzzy term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    Empty,
    WallNear,
    WallMid,
    WallFar,
    TargetNear,
    TargetMid,
    TargetFar,
}

impl Term {
    /// In membership order (the index into [`memberships`]).
    pub const ALL: [Term; 7] = [
        Term::Empty,
        Term::WallNear,
        Term::WallMid,
        Term::WallFar,
        Term::TargetNear,
        Term::TargetMid,
        Term::TargetFar,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// `empty`, `wall` or `target`.
    pub fn class(self) -> &'static str {
        match self {
            Term::Empty => "empty",
            Term::WallNear | Term::WallMid | Term::WallFar => "wall",
            _ => "target",
        }
    }

    /// `near`, `mid` or `far`; none for `empty`.
    pub fn distance(self) -> Option<&'static str> {
        match self {
            Term::Empty => None,
            Term::WallNear | Term::TargetNear => Some("near"),
            Term::WallMid | Term::TargetMid => Some("mid"),
            Term::WallFar | Term::TargetFar => Some("far"),
        }
    }

    fn from_words(class: &str, distance: Option<&str>) -> Option<Term> {
        Term::ALL
            .into_iter()
            .find(|t| t.class() == class && t.distance() == distance)
    }
}

/// Membership of the scaled reading `s` in each term, in [`Term::ALL`] order; they sum to 1.
/// A non-finite `s` (never given by `scale_and_mask`) counts as empty.
pub fn memberships(s: f32) -> [f32; 7] {
    let mut m = [0.0; 7];
    if !s.is_finite() {
        m[0] = 1.0;
        return m;
    }
    let u = s.abs().min(1.0);
    let (near, mid, far, empty) = if u > U_MID {
        let near = (u - U_MID) / (1.0 - U_MID);
        (near, 1.0 - near, 0.0, 0.0)
    } else if u > U_FAR {
        let mid = (u - U_FAR) / (U_MID - U_FAR);
        (0.0, mid, 1.0 - mid, 0.0)
    } else if u >= U_FAINTEST {
        (0.0, 0.0, 1.0, 0.0)
    } else {
        let far = u / U_FAINTEST;
        (0.0, 0.0, far, 1.0 - far)
    };
    m[0] = empty;
    let base = if s < 0.0 { 1 } else { 4 };
    m[base] = near;
    m[base + 1] = mid;
    m[base + 2] = far;
    m
}

/// The term `s` belongs to most (the first in [`Term::ALL`] order on a tie).
pub fn best_term(s: f32) -> Term {
    let m = memberships(s);
    let mut best = 0;
    for k in 1..7 {
        if m[k] > m[best] {
            best = k;
        }
    }
    Term::ALL[best]
}

/// What a rule asks of one sensor: a term, a class at any distance, or nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cond {
    Is(Term),
    /// A wall at any distance.
    Wall,
    /// A target at any distance.
    Target,
    /// Anything (the sensor is not named).
    Any,
}

impl Cond {
    /// The index of this condition's membership in [`Cond::memberships`].
    pub fn index(self) -> usize {
        match self {
            Cond::Is(t) => t.index(),
            Cond::Wall => 7,
            Cond::Target => 8,
            Cond::Any => 9,
        }
    }

    /// The membership of the scaled reading `s` in every condition, by [`Cond::index`]: the
    /// seven terms, then wall (the sum of its three), target (likewise) and any (1).
    pub fn memberships(s: f32) -> [f32; 10] {
        let t = memberships(s);
        [
            t[0],
            t[1],
            t[2],
            t[3],
            t[4],
            t[5],
            t[6],
            t[1] + t[2] + t[3],
            t[4] + t[5] + t[6],
            1.0,
        ]
    }

    /// Can a reading meet both?
    fn meets(self, other: Cond) -> bool {
        match (self, other) {
            (Cond::Any, _) | (_, Cond::Any) => true,
            (Cond::Is(a), Cond::Is(b)) => a == b,
            (Cond::Wall, Cond::Is(t)) | (Cond::Is(t), Cond::Wall) => t.class() == "wall",
            (Cond::Target, Cond::Is(t)) | (Cond::Is(t), Cond::Target) => t.class() == "target",
            (a, b) => a == b,
        }
    }

    /// The condition as the words of a clause around the sensor's name: `("wall", Some("near"))`
    /// for `wall left near`; none for [`Cond::Any`].
    pub fn words(self) -> Option<(&'static str, Option<&'static str>)> {
        match self {
            Cond::Any => None,
            Cond::Wall => Some(("wall", None)),
            Cond::Target => Some(("target", None)),
            Cond::Is(t) => Some((t.class(), t.distance())),
        }
    }

    /// The class-wide condition a distance term generalises to.
    fn class_of(self) -> Option<Cond> {
        match self {
            Cond::Is(t) if t.class() == "wall" => Some(Cond::Wall),
            Cond::Is(t) if t.class() == "target" => Some(Cond::Target),
            Cond::Wall | Cond::Target => Some(self),
            _ => None,
        }
    }
}

/// Do two antecedents fire together on some reading (every sensor the same term, or unnamed in
/// one of them)?
fn overlap(a: &[Cond; 3], b: &[Cond; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.meets(*y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::{Reading, scale_reading};

    #[test]
    fn knots_are_the_sensor_transform_at_their_distances() {
        assert_eq!(U_MID, scale_reading(Reading::target(5)));
        assert_eq!(U_FAR, scale_reading(Reading::target(15)));
        assert_eq!(U_FAINTEST, scale_reading(Reading::target(38)));
    }
}
