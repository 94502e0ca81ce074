//! The readings of what the paper leaves garbled or unsaid (docs/algorithm.md, "Readings"):
//! one switch per point, each a field of [`KohonenParams`], and the named presets that set
//! them all at once (`--reading`). Each switch only names its choices (and, for the two
//! formulas, computes them); the step acts on them.

use serde::{Deserialize, Serialize};

use super::params::{
    spec_activity_rule, spec_conscience, spec_decay_clock, spec_mean_value, spec_rho,
    spec_shift_timing,
};
use super::{KohonenParams, Masking, Topology};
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

impl KohonenParams {
    /// The paper's constants under the readings of `preset`.
    pub fn preset(preset: ReadingPreset) -> KohonenParams {
        let spec = KohonenParams {
            neurons: 256,
            alpha_start: 1.0,
            alpha_floor: 1.0 / 32.0,
            alpha_half_life: SPEC_ALPHA_HALF_LIFE,
            radius_start: 32.0,
            radius_floor: 6.0,
            radius_half_life: SPEC_RADIUS_HALF_LIFE,
            activity_radius: 12.0,
            activity_decay: 0.75,
            conscience_beta: 1.0 / 1024.0,
            conscience_gamma: 8.0,
            move_offset: 0.03,
            negative_decay_divisor: 30.0,
            initial_ahead_value: 0.5,
            rho_weight: spec_rho(),
            rho_activity: spec_rho(),
            activity_rule: spec_activity_rule(),
            shift_timing: spec_shift_timing(),
            mean_value: spec_mean_value(),
            conscience: spec_conscience(),
            decay_clock: spec_decay_clock(),
            flush_weights: false,
            topology: Topology::Chain,
            dither: None,
            masking: Masking::Imposed,
        };
        match preset {
            ReadingPreset::Spec => spec,
            // Chosen by `kohonav study readings` on seed 1, confirmed on seed 2
            // (docs/algorithm.md, "Evidence").
            ReadingPreset::Corrected => KohonenParams {
                rho_weight: RhoShape::SquareOfOneMinus,
                rho_activity: RhoShape::SquareOfOneMinus,
                activity_rule: ActivityRule::Max,
                shift_timing: ShiftTiming::AfterMove,
                mean_value: MeanValue::AllValues,
                alpha_half_life: CORRECTED_ALPHA_HALF_LIFE,
                radius_half_life: CORRECTED_RADIUS_HALF_LIFE,
                flush_weights: true,
                ..spec
            },
        }
    }

    /// The preset whose readings and half-lives these are, if any, on whichever topology.
    /// The variants' switches do not count: a variant runs under a reading like any learner.
    pub fn preset_name(&self) -> Option<&'static str> {
        let reading = KohonenParams {
            dither: None,
            masking: Masking::Imposed,
            ..self.clone()
        };
        ReadingPreset::ALL
            .into_iter()
            .find(|&p| {
                KohonenParams {
                    topology: self.topology,
                    ..KohonenParams::preset(p)
                } == reading
            })
            .map(ReadingPreset::name)
    }

    /// The readings, one `name=value` each, for tables and logs.
    pub fn readings(&self) -> String {
        format!(
            "rho_weight={} rho_activity={} activity_rule={} shift_timing={} mean_value={} conscience={} decay_clock={} alpha_half_life={} radius_half_life={}",
            self.rho_weight.name(),
            self.rho_activity.name(),
            self.activity_rule.name(),
            self.shift_timing.name(),
            self.mean_value.name(),
            self.conscience.name(),
            self.decay_clock.name(),
            self.alpha_half_life,
            self.radius_half_life
        )
    }
}
