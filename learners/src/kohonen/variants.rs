//! Two of the paper's further-work items (§7, §9) as switches of the Kohonen learner
//! (docs/algorithm.md, "Variants"): a penalty for dithering, and masking learned instead of
//! imposed. Both are off in every reading preset, so the presets' results do not change.

use serde::{Deserialize, Serialize};
use sim_world::{Kind, Move, Outcome, Readings, scale_reading};

use super::KohonenLearner;
use crate::Result;
use crate::error::check;

/// Dithering penalty (`kohonen-dither`). The robot knows its own moves, so it knows its
/// heading relative to the one it had when it last entered a cell. A turn that brings it back
/// to a relative heading it already faced in this cell (`L R`, `R L`, or the eighth turn of a
/// spin) shows it exactly what it saw before: a cycle that undoes itself without progress.
/// Each such turn is penalised like a weak collision, through the learner's own value
/// mechanism, on the turns alone: every LEFT and RIGHT move value moves toward −1 by `s·a`
/// (its activity `a`, which holds the turns of the cycle). State and AHEAD values are left
/// alone (penalising them too was worse, docs/algorithm.md), and the activities are kept,
/// since the run goes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DitherPenalty {
    /// Strength `s` once the schedule is over; a collision's is 1.
    pub strength: f32,
    /// Steps over which `s` ramps up linearly from 0, so that early exploration, when every
    /// value is still near 0 and turning back is how the robot looks around, goes unpunished.
    pub warmup_steps: f32,
}

impl DitherPenalty {
    /// The variant's defaults: a quarter of a collision, ramped in over 1000 steps (about
    /// the first 30 targets of a run). Chosen on seed 2 (docs/algorithm.md, "Variants").
    pub const DEFAULT: DitherPenalty = DitherPenalty {
        strength: 0.25,
        warmup_steps: 1000.0,
    };

    pub fn validate(&self) -> Result<()> {
        // Below a collision's, as the penalty of a lesser fault.
        check("dither.strength", self.strength.into(), 0.0, 0.999)?;
        check("dither.warmup_steps", self.warmup_steps.into(), 0.0, 1e12)
    }

    /// The strength after `steps` steps.
    pub fn strength_at(&self, steps: u64) -> f32 {
        if self.warmup_steps <= 0.0 {
            return self.strength;
        }
        self.strength * (steps as f32 / self.warmup_steps).min(1.0)
    }
}

/// How walls seen beside a target enter the network's input.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Masking {
    /// The paper's: when any sensor sees a target, every wall reading is set to 0.
    #[default]
    Imposed,
    /// None: the network sees every reading as scaled, and must tell the cases apart itself.
    Unmasked,
    /// A learned gate per sensor (`kohonen-gate`): when any sensor sees a target, a wall
    /// reading enters as `g·s` (`s` its scaled reading); every gate starts at 1 (unmasked).
    /// Each sensor keeps an eligibility trace `e` (set to 1 on a step its wall was gated,
    /// decaying by the activity decay, 3/4, each step). A capture moves every gate toward 0
    /// by `rate·e` (the walls beside the target did not matter), a collision toward 1 by
    /// `rate·e` (they did).
    Learned { rate: f32 },
}

impl Masking {
    pub const DEFAULT_GATE_RATE: f32 = 0.05;

    pub fn is_imposed(&self) -> bool {
        *self == Masking::Imposed
    }

    pub fn name(self) -> &'static str {
        match self {
            Masking::Imposed => "imposed",
            Masking::Unmasked => "unmasked",
            Masking::Learned { .. } => "learned",
        }
    }

    pub fn validate(&self) -> Result<()> {
        match *self {
            Masking::Learned { rate } => check("masking.rate", rate.into(), 0.0, 1.0),
            _ => Ok(()),
        }
    }
}

/// The dithering detector: the relative headings the robot faced since it last moved AHEAD
/// (bit `h` for `h` eighth-turns clockwise of the heading it had then), and the current one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeadingMemory {
    faced: u8,
    heading: u8,
}

impl Default for HeadingMemory {
    fn default() -> Self {
        HeadingMemory {
            faced: 1,
            heading: 0,
        }
    }
}

impl HeadingMemory {
    /// Records a move; true if it was a turn back to a heading already faced since the last
    /// AHEAD (a dither). AHEAD, whether it entered a cell or collided, starts afresh.
    pub fn record(&mut self, mv: Move) -> bool {
        let turn = match mv {
            Move::Left => 7,
            Move::Right => 1,
            Move::Ahead => {
                *self = HeadingMemory::default();
                return false;
            }
        };
        self.heading = (self.heading + turn) % 8;
        let bit = 1u8 << self.heading;
        let revisit = self.faced & bit != 0;
        self.faced |= bit;
        revisit
    }

    fn is_consistent(&self) -> bool {
        self.heading < 8 && self.faced & (1 << self.heading) != 0
    }
}

/// What the variants remember between steps: part of the saved state (absent in files
/// written before the variants existed, hence the defaults).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct VariantState {
    headings: HeadingMemory,
    /// Penalties applied so far.
    dither_penalties: u64,
    #[serde(flatten)]
    gates: Gates,
}

/// The learned gates and their eligibility traces, per sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Gates {
    gates: [f32; 3],
    eligibility: [f32; 3],
}

impl Default for Gates {
    fn default() -> Self {
        Gates {
            gates: [1.0; 3],
            eligibility: [0.0; 3],
        }
    }
}

impl VariantState {
    /// Nothing remembered yet (what a learner without the variants always holds).
    pub fn is_default(&self) -> bool {
        *self == VariantState::default()
    }

    pub fn is_consistent(&self) -> bool {
        self.headings.is_consistent()
            && self
                .gates
                .gates
                .iter()
                .chain(&self.gates.eligibility)
                .all(|g| (0.0..=1.0).contains(g))
    }
}

impl KohonenLearner {
    /// Step 1 under the learner's [`Masking`]: the scaled input, with the learned gates
    /// applied (and their traces updated) for [`Masking::Learned`].
    pub(super) fn sense(&mut self, readings: &Readings) -> [f32; 3] {
        let masking = self.params.masking;
        if masking == Masking::Imposed {
            return sim_world::scale_and_mask(readings);
        }
        let any_target = readings.iter().any(|r| r.kind == Kind::Target);
        let decay = self.params.activity_decay;
        let v = &mut self.variant.gates;
        let mut x = [0.0; 3];
        for (s, r) in readings.iter().enumerate() {
            x[s] = scale_reading(*r);
            if let Masking::Learned { .. } = masking {
                v.eligibility[s] *= decay;
                if any_target && r.kind == Kind::Wall {
                    x[s] *= v.gates[s];
                    v.eligibility[s] = 1.0;
                }
            }
        }
        x
    }

    /// The variants' part of a step's outcome, after the learner's own credit.
    pub(super) fn variants_outcome(&mut self, mv: Option<Move>, outcome: Outcome) {
        if let Masking::Learned { rate } = self.params.masking {
            let v = &mut self.variant.gates;
            let toward = match outcome {
                Outcome::Capture => Some(0.0),
                Outcome::Collision => Some(1.0),
                Outcome::Nothing => None,
            };
            if let Some(t) = toward {
                for (g, e) in v.gates.iter_mut().zip(&mut v.eligibility) {
                    *g = (*g + rate * *e * (t - *g)).clamp(0.0, 1.0);
                    *e = 0.0;
                }
            }
        }
        let Some(dither) = self.params.dither else {
            return;
        };
        let Some(mv) = mv else {
            return;
        };
        if !self.variant.headings.record(mv) {
            return;
        }
        let s = dither.strength_at(self.steps);
        self.variant.dither_penalties += 1;
        if s > 0.0 {
            let n = self.params.neurons;
            for block in [1, 3] {
                let r = block * n..(block + 1) * n;
                for (val, a) in self.values[r.clone()].iter_mut().zip(&self.activity[r]) {
                    let k = s * a;
                    *val = (-k + (1.0 - k) * *val).clamp(-1.0, 1.0);
                }
            }
            self.work.penalty_updates += 2 * n;
        }
    }

    /// Dithering penalties applied so far.
    pub fn dither_penalties(&self) -> u64 {
        self.variant.dither_penalties
    }

    /// The learned masking gates (1 = unmasked, 0 = the paper's masking), per sensor.
    pub fn gates(&self) -> [f32; 3] {
        self.variant.gates.gates
    }
}
