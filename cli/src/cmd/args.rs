//! The arguments several commands share: `--policy` (names, rules:FILE, all), the Kohonen
//! learner's reading (`--reading` and its switches) and what selects a set of paired runs.

use anyhow::Context;
use clap::{Args, ValueEnum};
use kohonav::experiment::{DEFAULT_STEP_CAP, ExperimentConfig};
use kohonav_protocol::WorldArgs;
use learners::kohonen::{
    ActivityRule, ConscienceTiming, DecayClock, DitherPenalty, KohonenParams, Masking, MeanValue,
    ReadingPreset, RhoShape, ShiftTiming,
};
use learners::{PolicyKind, PolicySpec, RuleSet};
use sim_world::SensorNoise;

/// The rules `--policy all` includes: made by docs/rules/make_rules.sh from a network trained
/// on seed 3 (not one of the experiment's seed-1 worlds), built into the binary.
const COMMITTED_RULES_PATH: &str = "docs/rules/seed3.rules";
const COMMITTED_RULES: &str = include_str!("../../../docs/rules/seed3.rules");

/// One entry of `--policy`.
#[derive(Clone, Debug, PartialEq)]
enum PolicyItem {
    Spec(PolicySpec),
    /// The committed rules of `all`.
    Committed,
}

/// `--policy`: a comma-separated list of policy names, rules:FILE, or all.
#[derive(Clone, Debug)]
pub struct PolicyList(Vec<PolicyItem>);

pub fn parse_policies(s: &str) -> Result<PolicyList, String> {
    let mut items = Vec::new();
    for part in s.split(',').map(str::trim) {
        if part == "all" {
            items.extend(PolicyKind::ALL.map(|k| PolicyItem::Spec(PolicySpec::Kind(k))));
            items.push(PolicyItem::Committed);
        } else {
            let spec = part.parse::<PolicySpec>().map_err(|e| match e {
                learners::Error::UnknownPolicy(_) => format!(
                    "unknown policy {part:?}; expected a comma-separated list of {}, rules:FILE or all",
                    PolicyKind::names()
                ),
                e => e.to_string(),
            })?;
            items.push(PolicyItem::Spec(spec));
        }
    }
    Ok(PolicyList(items))
}

impl PolicyList {
    /// The kinds in order, and the rules of the rules policy if one is listed (at most one:
    /// the results are keyed by kind; runs are paired by seed across invocations anyway).
    pub fn load(&self) -> anyhow::Result<(Vec<PolicyKind>, Option<RuleSet>)> {
        let mut kinds: Vec<PolicyKind> = Vec::new();
        let mut rules: Option<(String, RuleSet)> = None;
        for item in &self.0 {
            let (kind, loaded) = match item {
                PolicyItem::Spec(PolicySpec::Kind(k)) => (*k, None),
                PolicyItem::Spec(spec @ PolicySpec::Rules(path)) => (
                    PolicyKind::Rules,
                    Some((spec.to_string(), load_rules(path)?)),
                ),
                PolicyItem::Committed => {
                    let set = RuleSet::parse(COMMITTED_RULES)
                        .with_context(|| format!("the built-in {COMMITTED_RULES_PATH}"))?;
                    (
                        PolicyKind::Rules,
                        Some((format!("rules:{COMMITTED_RULES_PATH}"), set)),
                    )
                }
            };
            // A kind listed twice runs once; two rules files cannot share the `rules` key.
            anyhow::ensure!(
                !(kinds.contains(&kind) && kind == PolicyKind::Rules),
                "--policy lists rules twice (one rules file per invocation: `all` includes the built-in rules:docs/rules/seed3.rules; runs are paired by seed, so run other rules in a separate invocation)"
            );
            if kinds.contains(&kind) {
                continue;
            }
            kinds.push(kind);
            if let Some(r) = loaded {
                rules = Some(r);
            }
        }
        Ok((kinds, rules.map(|(_, set)| set)))
    }

    /// The one policy of a command that runs one.
    pub fn single(&self) -> anyhow::Result<(PolicyKind, Option<RuleSet>)> {
        let (kinds, rules) = self.load()?;
        match kinds.as_slice() {
            [one] => Ok((*one, rules)),
            _ => anyhow::bail!(
                "choose one policy ({}, or rules:FILE), not {}",
                PolicyKind::names(),
                kinds.len()
            ),
        }
    }
}

/// Reads and parses a rules file.
fn load_rules(path: &std::path::Path) -> anyhow::Result<RuleSet> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the rules file {}", path.display()))?;
    RuleSet::parse(&text).with_context(|| format!("in {}", path.display()))
}

/// Which reading of the paper the Kohonen learner runs (docs/algorithm.md): a preset, then any
/// single switch overridden.
#[derive(Args, Clone)]
pub struct ReadingArgs {
    /// Preset: `corrected` (the default; best reproduces Figure 5) or `spec` (the first
    /// restoration, half-lives 1600/400: kohonav's behaviour before the reading study).
    #[arg(long, default_value = "corrected")]
    reading: ReadingPreset,
    /// ρ of the weight update: one_minus_square (1 − (d/⌊r⌋)²) or square_of_one_minus ((1 − d/⌊r⌋)²).
    #[arg(long)]
    rho_weight: Option<RhoShape>,
    /// ρ of the activity update (same choices).
    #[arg(long)]
    rho_activity: Option<RhoShape>,
    /// add_capped (a := min(1, a + ρ)) or max (a := max(a, ρ)).
    #[arg(long)]
    activity_rule: Option<ActivityRule>,
    /// before_move, after_move or after_move_and_terminal.
    #[arg(long)]
    shift_timing: Option<ShiftTiming>,
    /// V̄ of the positive shift: state_values or all_values.
    #[arg(long)]
    mean_value: Option<MeanValue>,
    /// Conscience bias from old_frequencies or new_frequencies.
    #[arg(long)]
    conscience: Option<ConscienceTiming>,
    /// What the α and r half-lives count: steps or captures.
    #[arg(long)]
    decay_clock: Option<DecayClock>,
    /// Half-life of the Kohonen learning rate α, in ticks of the decay clock.
    #[arg(long)]
    alpha_half_life: Option<f32>,
    /// Half-life of the Kohonen neighbourhood radius r, in ticks of the decay clock.
    #[arg(long)]
    radius_half_life: Option<f32>,
    /// Dithering penalty strength (a collision's is 1); turns the penalty on for any Kohonen
    /// policy (kohonen-dither: 0.25).
    #[arg(long)]
    dither_strength: Option<f32>,
    /// Steps over which the dithering penalty ramps up from 0 (kohonen-dither: 1000).
    #[arg(long)]
    dither_warmup: Option<f32>,
    /// Masking of walls beside a target: imposed (the paper's), unmasked or learned
    /// (kohonen-gate).
    #[arg(long, value_enum)]
    masking: Option<MaskingChoice>,
    /// Learning rate of the learned masking gates (kohonen-gate: 0.05).
    #[arg(long)]
    gate_rate: Option<f32>,
}

#[derive(Clone, Copy, ValueEnum)]
enum MaskingChoice {
    Imposed,
    Unmasked,
    Learned,
}

impl ReadingArgs {
    pub fn params(&self) -> KohonenParams {
        let mut p = KohonenParams::preset(self.reading);
        macro_rules! set {
            ($($f:ident),*) => {$( if let Some(v) = self.$f { p.$f = v; } )*};
        }
        set!(
            rho_weight,
            rho_activity,
            activity_rule,
            shift_timing,
            mean_value,
            conscience,
            decay_clock,
            alpha_half_life,
            radius_half_life
        );
        if self.dither_strength.is_some() || self.dither_warmup.is_some() {
            let d = p.dither.get_or_insert(DitherPenalty::DEFAULT);
            d.strength = self.dither_strength.unwrap_or(d.strength);
            d.warmup_steps = self.dither_warmup.unwrap_or(d.warmup_steps);
        }
        let rate = self.gate_rate.unwrap_or(Masking::DEFAULT_GATE_RATE);
        match (self.masking, self.gate_rate) {
            (Some(MaskingChoice::Imposed), _) => p.masking = Masking::Imposed,
            (Some(MaskingChoice::Unmasked), _) => p.masking = Masking::Unmasked,
            (Some(MaskingChoice::Learned), _) | (None, Some(_)) => {
                p.masking = Masking::Learned { rate }
            }
            (None, None) => {}
        }
        p
    }

    pub fn policy_params(&self, rules: Option<RuleSet>) -> learners::PolicyParams {
        learners::PolicyParams {
            kohonen: self.params(),
            rules,
            ..learners::PolicyParams::default()
        }
    }
}

/// What selects a set of paired training runs: policies, count, seed, cap, reading, world.
#[derive(Args)]
pub struct RunsArgs {
    /// Comma-separated policy names (kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion,
    /// fixed) and rules:FILE; all: every named policy and the built-in rules
    /// (docs/rules/seed3.rules).
    #[arg(long, value_parser = parse_policies, default_value = "all")]
    policy: PolicyList,
    /// Independent training runs per policy.
    #[arg(long, default_value_t = 10)]
    runs: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Steps after which a run stops and is counted as capped.
    #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
    step_cap: u64,
    #[command(flatten)]
    reading: ReadingArgs,
    #[command(flatten)]
    world: WorldArgs,
    /// Unreliable sensors: `sigma=CELLS,miss=P,swap=Q` (any subset, any order; distance
    /// noise's s.d. in cells, P(object not detected), P(wall/target swapped)) or `off`.
    #[arg(long, value_name = "SPEC", default_value = "off")]
    sensor_noise: SensorNoise,
}

impl RunsArgs {
    pub fn config(&self) -> anyhow::Result<ExperimentConfig> {
        let (kinds, rules) = self.policy.load()?;
        let mut config = ExperimentConfig::new(kinds, self.runs, self.seed);
        config.step_cap = self.step_cap;
        self.world.apply(&mut config.world);
        config.sensor_noise = self.sensor_noise;
        config.params.kohonen = self.reading.params();
        config.params.rules = rules;
        config.validate()?;
        Ok(config)
    }
}
