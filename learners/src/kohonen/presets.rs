//! The named reading presets as whole parameter sets ([`KohonenParams::preset`]), and the
//! `name=value` summaries of a parameter set's readings and variants' switches.

use super::readings::{
    spec_activity_rule, spec_conscience, spec_decay_clock, spec_mean_value, spec_rho,
    spec_shift_timing,
};
use super::{
    ActivityRule, CORRECTED_ALPHA_HALF_LIFE, CORRECTED_RADIUS_HALF_LIFE, KohonenParams, Masking,
    MeanValue, ReadingPreset, RhoShape, SPEC_ALPHA_HALF_LIFE, SPEC_RADIUS_HALF_LIFE, ShiftTiming,
    Topology,
};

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

impl KohonenParams {
    /// The variants' switches, `name=value` each, or "" when none is on.
    pub fn variants(&self) -> String {
        let mut out = Vec::new();
        if let Some(d) = self.dither {
            out.push(format!(
                "dither_strength={} dither_warmup_steps={}",
                d.strength, d.warmup_steps
            ));
        }
        match self.masking {
            Masking::Imposed => {}
            Masking::Unmasked => out.push(format!("masking={}", self.masking.name())),
            Masking::Learned { rate } => {
                out.push(format!("masking={} gate_rate={rate}", self.masking.name()))
            }
        }
        out.join(" ")
    }
}
