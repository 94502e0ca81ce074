//! Calibration sweeps for what the paper leaves open: the walls (so the fixed behaviour matches
//! the paper's fixed column) and the decay half-lives of α and r (so the Kohonen learner does
//! its best).

use learners::PolicyKind;
use serde::Serialize;

use crate::experiment::{ExperimentConfig, run_experiment};
use crate::paper::{SEGMENTS, paper_segments};

/// One cell of a sweep: its settings, the policy's segment means and its distance to the paper.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    pub settings: Vec<(String, f64)>,
    pub segments: Vec<f64>,
    pub capped_runs: usize,
    /// Mean |ln(kohonav / paper)| over the five segments.
    pub log_error: f64,
}

fn row(
    settings: Vec<(String, f64)>,
    config: &ExperimentConfig,
    kind: PolicyKind,
) -> anyhow::Result<SweepRow> {
    let outcome = run_experiment(config, &|| {})?.remove(0);
    let segments = outcome.summary.segment_means();
    Ok(SweepRow {
        log_error: log_error(&segments, &paper_segments(kind)),
        settings,
        segments,
        capped_runs: outcome.summary.capped_runs,
    })
}

/// Mean |ln(kohonav / paper)| over the five segments (NaN if a segment has no value).
pub fn log_error(segments: &[f64], paper: &[f64; 5]) -> f64 {
    segments
        .iter()
        .zip(paper)
        .map(|(k, p)| (k / p).ln().abs())
        .sum::<f64>()
        / SEGMENTS.len() as f64
}

/// Wall counts and length ranges, scored by the fixed behaviour against the paper's fixed column.
pub fn walls(
    base: &ExperimentConfig,
    counts: &[u32],
    lengths: &[(u32, u32)],
    progress: &dyn Fn(usize, usize),
) -> anyhow::Result<Vec<SweepRow>> {
    let mut rows = Vec::new();
    let total = counts.len() * lengths.len();
    for &count in counts {
        for &(min_len, max_len) in lengths {
            let mut config = base.clone();
            config.policies = vec![PolicyKind::Fixed];
            config.world.walls.count = count;
            config.world.walls.min_len = min_len;
            config.world.walls.max_len = max_len;
            let settings = vec![
                ("walls".into(), count.into()),
                ("min_len".into(), min_len.into()),
                ("max_len".into(), max_len.into()),
            ];
            rows.push(row(settings, &config, PolicyKind::Fixed)?);
            progress(rows.len(), total);
        }
    }
    Ok(rows)
}

/// Half-lives of α and r, scored by the Kohonen learner's mean steps over all 40 targets.
pub fn decay(
    base: &ExperimentConfig,
    alpha: &[f32],
    radius: &[f32],
    progress: &dyn Fn(usize, usize),
) -> anyhow::Result<Vec<SweepRow>> {
    let mut rows = Vec::new();
    let total = alpha.len() * radius.len();
    for &a in alpha {
        for &r in radius {
            let mut config = base.clone();
            config.policies = vec![PolicyKind::Kohonen];
            config.params.kohonen.alpha_half_life = a;
            config.params.kohonen.radius_half_life = r;
            let settings = vec![
                ("alpha_half_life".into(), a.into()),
                ("radius_half_life".into(), r.into()),
            ];
            rows.push(row(settings, &config, PolicyKind::Kohonen)?);
            progress(rows.len(), total);
        }
    }
    Ok(rows)
}

/// A Markdown table of `rows` (as the README shows them), best first by `key`.
pub fn markdown(rows: &[SweepRow], by_all40: bool) -> String {
    let mut sorted: Vec<&SweepRow> = rows.iter().collect();
    if by_all40 {
        sorted.sort_by(|a, b| a.segments[4].total_cmp(&b.segments[4]));
    } else {
        sorted.sort_by(|a, b| a.log_error.total_cmp(&b.log_error));
    }
    let mut out = String::new();
    let names: Vec<&str> = rows
        .first()
        .map(|r| r.settings.iter().map(|(n, _)| n.as_str()).collect())
        .unwrap_or_default();
    out.push_str(&format!(
        "| {} | {} | capped | mean abs log error |\n",
        names.join(" | "),
        SEGMENTS.map(|s| s.key).join(" | ")
    ));
    out.push_str(&format!(
        "|{}\n",
        "---|".repeat(names.len() + SEGMENTS.len() + 2)
    ));
    for r in sorted {
        let settings: Vec<String> = r.settings.iter().map(|(_, v)| format!("{v}")).collect();
        let segs: Vec<String> = r.segments.iter().map(|v| format!("{v:.1}")).collect();
        out.push_str(&format!(
            "| {} | {} | {} | {:.3} |\n",
            settings.join(" | "),
            segs.join(" | "),
            r.capped_runs,
            r.log_error
        ));
    }
    out
}
