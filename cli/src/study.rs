//! The reproduction study: the Kohonen learner under every combination of the readings the
//! paper's text admits (docs/algorithm.md), each cell a full experiment on paired worlds,
//! scored against the paper's Figure 5 column on a search seed and confirmed on a fresh one.

use learners::PolicyKind;
use learners::kohonen::{
    ActivityRule, ConscienceTiming, DecayClock, KohonenParams, MeanValue, RhoShape, ShiftTiming,
};
use serde::Serialize;

use crate::experiment::{ExperimentConfig, run_experiment};
use crate::paper::{SEGMENTS, paper_segments};
use crate::stats::Plausibility;
use crate::sweep::log_error;

/// The values to try for each switch; the study runs their full product.
#[derive(Debug, Clone)]
pub struct Design {
    pub rho_weight: Vec<RhoShape>,
    pub rho_activity: Vec<RhoShape>,
    pub activity_rule: Vec<ActivityRule>,
    pub shift_timing: Vec<ShiftTiming>,
    pub mean_value: Vec<MeanValue>,
    pub conscience: Vec<ConscienceTiming>,
    pub decay_clock: Vec<DecayClock>,
    pub alpha_half_life: Vec<f32>,
    pub radius_half_life: Vec<f32>,
}

impl Design {
    /// Every cell, in a fixed order (the last switch varies fastest).
    pub fn cells(&self, base: &KohonenParams) -> Vec<KohonenParams> {
        let mut cells = vec![base.clone()];
        macro_rules! expand {
            ($($f:ident),*) => {$(
                cells = cells
                    .iter()
                    .flat_map(|c| {
                        self.$f.iter().map(move |&v| {
                            let mut c = c.clone();
                            c.$f = v;
                            c
                        })
                    })
                    .collect();
            )*};
        }
        expand!(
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
        cells
    }

    /// The names of the switches given more than one value (the table's setting columns).
    pub fn varied(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let counts = [
            ("rho_weight", self.rho_weight.len()),
            ("rho_activity", self.rho_activity.len()),
            ("activity_rule", self.activity_rule.len()),
            ("shift_timing", self.shift_timing.len()),
            ("mean_value", self.mean_value.len()),
            ("conscience", self.conscience.len()),
            ("decay_clock", self.decay_clock.len()),
            ("alpha_half_life", self.alpha_half_life.len()),
            ("radius_half_life", self.radius_half_life.len()),
        ];
        for (name, n) in counts {
            if n > 1 {
                v.push(name);
            }
        }
        v
    }
}

/// The value of switch `name` in `p`, as the table prints it.
pub fn switch_value(p: &KohonenParams, name: &str) -> String {
    match name {
        "rho_weight" => p.rho_weight.name().into(),
        "rho_activity" => p.rho_activity.name().into(),
        "activity_rule" => p.activity_rule.name().into(),
        "shift_timing" => p.shift_timing.name().into(),
        "mean_value" => p.mean_value.name().into(),
        "conscience" => p.conscience.name().into(),
        "decay_clock" => p.decay_clock.name().into(),
        "alpha_half_life" => format!("{}", p.alpha_half_life),
        "radius_half_life" => format!("{}", p.radius_half_life),
        _ => "?".into(),
    }
}

/// One cell on one seed.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub params: KohonenParams,
    pub seed: u64,
    /// Mean steps per target per segment (NaN where no run finished it).
    pub segments: Vec<f64>,
    pub ci95: Vec<f64>,
    pub capped_runs: usize,
    /// Mean |ln(kohonav / paper)| over the five segments: 0 is a perfect fit.
    pub fit: f64,
    pub plausibility: Option<Plausibility>,
}

/// Runs one cell: `base`'s runs, world and cap with the Kohonen learner of `params`.
pub fn run_cell(
    base: &ExperimentConfig,
    params: &KohonenParams,
    seed: u64,
) -> anyhow::Result<Cell> {
    let mut config = base.clone();
    config.policies = vec![PolicyKind::Kohonen];
    config.seed = seed;
    config.params.kohonen = params.clone();
    let outcome = run_experiment(&config, &|| {})?.remove(0);
    let segments = outcome.summary.segment_means();
    let ci95 = outcome
        .summary
        .segments
        .iter()
        .map(|e| e.map_or(f64::NAN, |e| e.ci95))
        .collect();
    Ok(Cell {
        params: params.clone(),
        seed,
        fit: log_error(&segments, &paper_segments(PolicyKind::Kohonen)),
        segments,
        ci95,
        capped_runs: outcome.summary.capped_runs,
        plausibility: outcome.plausibility,
    })
}

/// The study: every cell of `design` on `base.seed`, best fit first; then the `top` best on
/// `confirm_seed`, in the same order.
pub fn readings(
    base: &ExperimentConfig,
    design: &Design,
    confirm_seed: u64,
    top: usize,
    progress: &dyn Fn(usize, usize),
) -> anyhow::Result<(Vec<Cell>, Vec<Cell>)> {
    base.validate()?;
    let cells = design.cells(&base.params.kohonen);
    for c in &cells {
        c.validate()?;
    }
    let total = cells.len() + top.min(cells.len());
    let mut search = Vec::with_capacity(cells.len());
    for params in &cells {
        search.push(run_cell(base, params, base.seed)?);
        progress(search.len(), total);
    }
    search.sort_by(|a, b| a.fit.total_cmp(&b.fit));
    let mut confirm = Vec::new();
    for cell in search.iter().take(top) {
        confirm.push(run_cell(base, &cell.params, confirm_seed)?);
        progress(search.len() + confirm.len(), total);
    }
    Ok((search, confirm))
}

/// A Markdown table of `cells` in their order, with the `varied` switches as setting columns.
pub fn markdown(cells: &[Cell], varied: &[&str]) -> String {
    let mut out = String::new();
    let seg_names: Vec<&str> = SEGMENTS.iter().map(|s| s.label).collect();
    out.push_str(&format!(
        "| {} | {} | capped | fit | plausibility per segment | all five |\n",
        varied.join(" | "),
        seg_names.join(" | ")
    ));
    out.push_str(&format!("|{}\n", "---|".repeat(varied.len() + 9)));
    for c in cells {
        let settings: Vec<String> = varied.iter().map(|n| switch_value(&c.params, n)).collect();
        let segs: Vec<String> = c.segments.iter().map(|v| format!("{v:.1}")).collect();
        let (each, all) = match &c.plausibility {
            Some(p) => (
                p.per_statistic
                    .iter()
                    .map(|f| format!("{f:.3}"))
                    .collect::<Vec<_>>()
                    .join(" "),
                format!("{:.4}", p.all_at_once),
            ),
            None => ("-".into(), "-".into()),
        };
        let settings = if settings.is_empty() {
            "(base)".to_string()
        } else {
            settings.join(" | ")
        };
        out.push_str(&format!(
            "| {settings} | {} | {} | {:.3} | {each} | {all} |\n",
            segs.join(" | "),
            c.capped_runs,
            c.fit
        ));
    }
    out
}
