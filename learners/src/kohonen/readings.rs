//! The readings of what the paper leaves garbled or unsaid (docs/algorithm.md, "Readings"):
//! one switch per point, each a field of `KohonenParams`, and the named presets that set
//! them all at once (`--reading`; what each sets is in `presets.rs`). Each switch only names its choices (and, for the two
//! formulas, computes them); the step acts on them.

use serde::{Deserialize, Serialize};

use crate::Result;

/// Shape of the neighbourhood function `ρ(i, j, r)` for `d = |i − j| < ⌊r⌋`. The paper's formula
/// (§5) is garbled in print; its words, "equal to 1 if i = j, decreasing as |i − j| increases,
/// down to 0 when |i − j| = r", fit both (docs/algorithm.md, "ρ").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RhoShape {
    /// `1 − (d/⌊r⌋)²`: flat near the winner, steep at the edge (the `spec` reading).
    OneMinusSquare,
    /// `(1 − d/⌊r⌋)²`: peaked at the winner, flat at the edge.
    SquareOfOneMinus,
}

impl RhoShape {
    pub const ALL: [RhoShape; 2] = [RhoShape::OneMinusSquare, RhoShape::SquareOfOneMinus];

    /// `ρ` at offset `d` from the winner for the integer radius `rr = ⌊r⌋ ≥ 1`; 0 from `rr` on.
    pub fn rho(self, d: usize, rr: usize) -> f32 {
        self.rho_at(d as f32, rr)
    }

    /// `ρ` at a distance `d` on the map that need not be whole (the grid's Euclidean distance);
    /// for a whole `d` exactly [`RhoShape::rho`].
    pub fn rho_at(self, d: f32, rr: usize) -> f32 {
        if d >= rr as f32 {
            return 0.0;
        }
        let q = d / rr as f32;
        match self {
            RhoShape::OneMinusSquare => 1.0 - q * q,
            RhoShape::SquareOfOneMinus => (1.0 - q) * (1.0 - q),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            RhoShape::OneMinusSquare => "one_minus_square",
            RhoShape::SquareOfOneMinus => "square_of_one_minus",
        }
    }
}

/// How the winner's neighbourhood raises its activities (§4 prose: the winner's activity is
/// "set to 1, and activities in a neighbourhood ... set to lesser values"; §5 prints a garbled
/// `max(1, A + ρ)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActivityRule {
    /// `a := min(1, a + ρ)` (§5 with the cap that makes the winner 1; the `spec` reading).
    AddCapped,
    /// `a := max(a, ρ)` (§4: set to ρ unless already higher).
    Max,
}

impl ActivityRule {
    pub const ALL: [ActivityRule; 2] = [ActivityRule::AddCapped, ActivityRule::Max];

    pub fn apply(self, a: f32, rho: f32) -> f32 {
        match self {
            ActivityRule::AddCapped => (a + rho).min(1.0),
            ActivityRule::Max => a.max(rho),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ActivityRule::AddCapped => "add_capped",
            ActivityRule::Max => "max",
        }
    }
}

/// When the value shift from the winner's state value `V_i` runs (§5 says only "we also update
/// values based on the perceived value V_i of the current sensor state", beside the updates on
/// capture and collision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftTiming {
    /// At the start of the step, with the activities the previous steps left: the current
    /// state judges the states and moves that led to it (the `spec` reading's order).
    BeforeMove,
    /// After the move is chosen and the activities raised, once the step's outcome is known,
    /// and only when it was neither a capture nor a collision (those credit instead).
    AfterMove,
    /// As `AfterMove`, and also on a capture or collision step, before the terminal credit.
    AfterMoveAndTerminal,
}

impl ShiftTiming {
    pub const ALL: [ShiftTiming; 3] = [
        ShiftTiming::BeforeMove,
        ShiftTiming::AfterMove,
        ShiftTiming::AfterMoveAndTerminal,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ShiftTiming::BeforeMove => "before_move",
            ShiftTiming::AfterMove => "after_move",
            ShiftTiming::AfterMoveAndTerminal => "after_move_and_terminal",
        }
    }
}

/// Which mean the positive shift moves values away from ("using V̄ as an estimate of the
/// average value over the network").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanValue {
    /// The mean of the N state values `V_i`, before the step's updates.
    StateValues,
    /// The mean of all 4N values, state and move.
    AllValues,
}

impl MeanValue {
    pub const ALL: [MeanValue; 2] = [MeanValue::StateValues, MeanValue::AllValues];

    pub fn name(self) -> &'static str {
        match self {
            MeanValue::StateValues => "state_values",
            MeanValue::AllValues => "all_values",
        }
    }
}

/// Which frequencies the conscience bias uses ("at each training step, we first find the
/// weight vector closest to the data point, and update f").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConscienceTiming {
    /// The frequencies before this step's update (one pass; the `spec` reading).
    OldFrequencies,
    /// The frequencies after the closest neuron has been counted.
    NewFrequencies,
}

impl ConscienceTiming {
    pub const ALL: [ConscienceTiming; 2] = [
        ConscienceTiming::OldFrequencies,
        ConscienceTiming::NewFrequencies,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ConscienceTiming::OldFrequencies => "old_frequencies",
            ConscienceTiming::NewFrequencies => "new_frequencies",
        }
    }
}

/// What α and r decay with ("decreases with time"): half-lives count ticks of this clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecayClock {
    /// One tick per step.
    Steps,
    /// One tick per captured target.
    Captures,
}

impl DecayClock {
    pub const ALL: [DecayClock; 2] = [DecayClock::Steps, DecayClock::Captures];

    pub fn name(self) -> &'static str {
        match self {
            DecayClock::Steps => "steps",
            DecayClock::Captures => "captures",
        }
    }
}

macro_rules! from_name {
    ($($t:ty),*) => {$(
        impl std::str::FromStr for $t {
            type Err = crate::Error;
            fn from_str(s: &str) -> Result<Self> {
                let s = s.replace('-', "_");
                <$t>::ALL.into_iter().find(|v| v.name() == s).ok_or_else(|| {
                    crate::Error::UnknownSwitchValue {
                        switch: stringify!($t),
                        value: s.to_string(),
                        choices: <$t>::ALL.map(|v| v.name()).join(", "),
                    }
                })
            }
        }
    )*};
}
from_name!(
    RhoShape,
    ActivityRule,
    ShiftTiming,
    MeanValue,
    ConscienceTiming,
    DecayClock
);

/// Named sets of readings (`--reading`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReadingPreset {
    /// The first restoration of the garbled formulas, with the half-lives of the first calibration (α 1600, r 400 steps):
    /// kohonav's behaviour before the reproduction study, kept so its results stay reproducible.
    Spec,
    /// The reading that best reproduces Figure 5 among those the text admits (the default).
    Corrected,
}

impl ReadingPreset {
    pub const ALL: [ReadingPreset; 2] = [ReadingPreset::Spec, ReadingPreset::Corrected];

    pub fn name(self) -> &'static str {
        match self {
            ReadingPreset::Spec => "spec",
            ReadingPreset::Corrected => "corrected",
        }
    }
}

from_name!(ReadingPreset);

/// Half-lives of the `spec` preset (the first calibration, README "Calibration").
pub const SPEC_ALPHA_HALF_LIFE: f32 = 1600.0;
pub const SPEC_RADIUS_HALF_LIFE: f32 = 400.0;
/// Half-lives of the `corrected` preset (the reading study).
pub const CORRECTED_ALPHA_HALF_LIFE: f32 = 6400.0;
pub const CORRECTED_RADIUS_HALF_LIFE: f32 = 50.0;

pub(super) fn spec_rho() -> RhoShape {
    RhoShape::OneMinusSquare
}
pub(super) fn spec_activity_rule() -> ActivityRule {
    ActivityRule::AddCapped
}
pub(super) fn spec_shift_timing() -> ShiftTiming {
    ShiftTiming::BeforeMove
}
pub(super) fn spec_mean_value() -> MeanValue {
    MeanValue::StateValues
}
pub(super) fn spec_conscience() -> ConscienceTiming {
    ConscienceTiming::OldFrequencies
}
pub(super) fn spec_decay_clock() -> DecayClock {
    DecayClock::Steps
}
