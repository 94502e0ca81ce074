//! Every constant of the Kohonen learner in one struct, [`KohonenParams`], and its checks:
//! the numbers the paper prints, the reading switches, the topology and the variants'
//! switches. What each preset sets is in `presets.rs`.

use serde::{Deserialize, Serialize};

use super::readings::{
    spec_activity_rule, spec_conscience, spec_decay_clock, spec_mean_value, spec_rho,
    spec_shift_timing,
};
use super::{
    ActivityRule, ConscienceTiming, DecayClock, DitherPenalty, Masking, MeanValue, ReadingPreset,
    RhoShape, ShiftTiming, Topology,
};
use crate::Result;
use crate::error::check;

/// Every constant of the learner, and the readings of what the paper leaves open.
/// `Default` is [`ReadingPreset::Corrected`]; the constants the paper prints are the same in
/// every preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KohonenParams {
    /// Neurons in the chain (paper: 256).
    pub neurons: usize,
    /// Learning rate α: start, floor and half-life in steps of its exponential decay.
    pub alpha_start: f32,
    pub alpha_floor: f32,
    pub alpha_half_life: f32,
    /// Neighbourhood radius r of the weight update: start, floor, half-life in steps.
    pub radius_start: f32,
    pub radius_floor: f32,
    pub radius_half_life: f32,
    /// Radius r_a of the activity update (paper: 12).
    pub activity_radius: f32,
    /// Factor applied to every activity each step (paper: 3/4).
    pub activity_decay: f32,
    /// Conscience: frequency learning rate β (1/1024) and bias gain γ (8).
    pub conscience_beta: f32,
    pub conscience_gamma: f32,
    /// The 0.03 of the move-probability rule.
    pub move_offset: f32,
    /// Negative values decay by `1 − α/negative_decay_divisor` each step (paper: 30).
    pub negative_decay_divisor: f32,
    /// Initial move value of AHEAD (paper: 0.5; LEFT, RIGHT and the state value start at 0).
    pub initial_ahead_value: f32,
    // The readings of what the paper leaves garbled or unsaid (docs/algorithm.md). A state file
    // written before these existed was written under the `spec` reading, so that is what a
    // missing field means.
    /// `ρ` of the weight update.
    #[serde(default = "spec_rho")]
    pub rho_weight: RhoShape,
    /// `ρ` of the activity update.
    #[serde(default = "spec_rho")]
    pub rho_activity: RhoShape,
    #[serde(default = "spec_activity_rule")]
    pub activity_rule: ActivityRule,
    #[serde(default = "spec_shift_timing")]
    pub shift_timing: ShiftTiming,
    #[serde(default = "spec_mean_value")]
    pub mean_value: MeanValue,
    #[serde(default = "spec_conscience")]
    pub conscience: ConscienceTiming,
    /// The clock of the α and r half-lives.
    #[serde(default = "spec_decay_clock")]
    pub decay_clock: DecayClock,
    /// Set weights within ±1e-30 to 0. Not a reading: arithmetic. A masked sensor's input is
    /// 0, and with α high (the corrected half-life) the repeated pulls toward it take weights
    /// into the subnormal floats, which made every later winner scan cost 1.6× as much. Off in
    /// the `spec` preset, whose results were measured without it.
    #[serde(default)]
    pub flush_weights: bool,
    /// Chain (the paper's) or grid. Not written for the chain, so a chain's state file is what
    /// it was before the grid existed, and an older file loads as a chain.
    #[serde(default, skip_serializing_if = "Topology::is_chain")]
    pub topology: Topology,
    // The further-work variants (docs/algorithm.md, "Variants"); off in every preset, and not
    // written when off, for the same reason.
    /// Penalise dithering (`kohonen-dither`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dither: Option<DitherPenalty>,
    /// Masking of walls beside a target: the paper's, none, or learned (`kohonen-gate`).
    #[serde(default, skip_serializing_if = "Masking::is_imposed")]
    pub masking: Masking,
}

impl Default for KohonenParams {
    /// The default reading, [`ReadingPreset::Corrected`].
    fn default() -> Self {
        KohonenParams::preset(ReadingPreset::Corrected)
    }
}

impl KohonenParams {
    /// These parameters on another topology.
    pub fn with_topology(&self, topology: Topology) -> KohonenParams {
        KohonenParams {
            topology,
            ..self.clone()
        }
    }

    pub fn validate(&self) -> Result<()> {
        check("neurons", self.neurons as f64, 2.0, 65536.0)?;
        check("alpha_start", self.alpha_start.into(), 0.0, 1.0)?;
        check(
            "alpha_floor",
            self.alpha_floor.into(),
            0.0,
            f64::from(self.alpha_start),
        )?;
        check("alpha_half_life", self.alpha_half_life.into(), 1e-3, 1e12)?;
        check("radius_start", self.radius_start.into(), 1.0, 1e9)?;
        check(
            "radius_floor",
            self.radius_floor.into(),
            1.0,
            f64::from(self.radius_start),
        )?;
        check("radius_half_life", self.radius_half_life.into(), 1e-3, 1e12)?;
        check("activity_radius", self.activity_radius.into(), 1.0, 1e9)?;
        check("activity_decay", self.activity_decay.into(), 0.0, 1.0)?;
        check("conscience_beta", self.conscience_beta.into(), 0.0, 1.0)?;
        check("conscience_gamma", self.conscience_gamma.into(), 0.0, 1e6)?;
        check("move_offset", self.move_offset.into(), 1e-9, 1e3)?;
        check(
            "negative_decay_divisor",
            self.negative_decay_divisor.into(),
            1.0,
            1e12,
        )?;
        check(
            "initial_ahead_value",
            self.initial_ahead_value.into(),
            -1.0,
            1.0,
        )?;
        if let Topology::Grid { side, .. } = self.topology {
            check("topology.side", side as f64, 2.0, 256.0)?;
            if side * side != self.neurons {
                return Err(crate::Error::InvalidParam {
                    name: "topology.side",
                    value: side as f64,
                    why: "side × side must equal neurons",
                });
            }
            // A disc wider than the grid holds nothing more; the bound keeps its ρ tables small.
            let most = 2.0 * self.neurons as f64;
            check("radius_start", self.radius_start.into(), 1.0, most)?;
            check("activity_radius", self.activity_radius.into(), 1.0, most)?;
        }
        if let Some(d) = &self.dither {
            d.validate()?;
        }
        self.masking.validate()
    }

    /// Per-step factor of an exponential decay with the given half-life.
    pub(super) fn factor(half_life: f32) -> f32 {
        libm::powf(0.5, 1.0 / half_life)
    }
}
