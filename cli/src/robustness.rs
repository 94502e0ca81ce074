//! The robustness experiment: the paired runs of Figure 5 repeated for each cell of a grid of
//! sensor-noise settings (σ × miss × swap), reported as each policy's all-40 and last-target
//! mean steps per target per cell.
//!
//! Pairing: run `r` of every policy in every cell draws the world of `RunSeeds::new(seed, r)`,
//! and its noise from that world seed's noise stream, which takes the same four numbers per
//! reading whatever the settings (sim_world::noise): cells differ in their settings only.

use std::fmt::Write;

use learners::PolicyKind;
use serde_json::{Map, Value, json};
use sim_world::SensorNoise;

use crate::experiment::{ExperimentConfig, Summary, paired_runs, training_run};
use crate::paper::SEGMENTS;
use crate::stats::Estimate;
use crate::svg;

/// The noise settings to cross. Each list is tried in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub sigma: Vec<f32>,
    pub miss: Vec<f32>,
    pub swap: Vec<f32>,
}

impl Default for Grid {
    /// σ ∈ {0, 1, 3} × miss ∈ {0, 0.1, 0.3}, no swaps.
    fn default() -> Grid {
        Grid {
            sigma: vec![0.0, 1.0, 3.0],
            miss: vec![0.0, 0.1, 0.3],
            swap: vec![0.0],
        }
    }
}

impl Grid {
    /// Every cell: σ slowest, then miss, then swap.
    pub fn cells(&self) -> Vec<SensorNoise> {
        let mut out = Vec::new();
        for &sigma in &self.sigma {
            for &miss in &self.miss {
                for &swap in &self.swap {
                    out.push(SensorNoise { sigma, miss, swap });
                }
            }
        }
        out
    }

    /// Each list non-empty, without repeats, each value a valid setting.
    pub fn validate(&self) -> anyhow::Result<()> {
        for (flag, values) in [
            ("--sigma", &self.sigma),
            ("--miss", &self.miss),
            ("--swap", &self.swap),
        ] {
            anyhow::ensure!(!values.is_empty(), "{flag}: give at least one value");
            for (i, v) in values.iter().enumerate() {
                anyhow::ensure!(!values[..i].contains(v), "{flag}: {v} is given twice");
            }
        }
        for cell in self.cells() {
            cell.validate()?;
        }
        Ok(())
    }
}

/// One policy in one cell.
#[derive(Debug, Clone)]
pub struct PolicyCell {
    pub kind: PolicyKind,
    pub summary: Summary,
}

impl PolicyCell {
    pub fn all_40(&self) -> Option<Estimate> {
        self.summary.segment("all_40")
    }

    /// The last target's steps (the paper's "target 40").
    pub fn last_target(&self) -> Option<Estimate> {
        self.summary.segment("final")
    }
}

/// Every policy in one cell, in the order asked for.
#[derive(Debug, Clone)]
pub struct Cell {
    pub noise: SensorNoise,
    pub policies: Vec<PolicyCell>,
}

/// Runs `base` (its policies, runs, seed, cap, world and parameters; its own noise is
/// ignored) in every cell of `grid`, each cell's runs on all cores. `tick` is called once per
/// finished run.
pub fn run_robustness(
    base: &ExperimentConfig,
    grid: &Grid,
    tick: &(dyn Fn() + Sync),
) -> anyhow::Result<Vec<Cell>> {
    grid.validate()?;
    base.validate()?;
    let targets = base.world.targets as usize;
    grid.cells()
        .into_iter()
        .map(|noise| {
            let mut config = base.clone();
            config.sensor_noise = noise;
            let per_policy = paired_runs(&config, tick, |kind, seeds| {
                training_run(&config, kind, seeds)
            })?;
            Ok(Cell {
                noise,
                policies: per_policy
                    .into_iter()
                    .map(|(kind, runs)| PolicyCell {
                        kind,
                        summary: Summary::of(&runs, targets),
                    })
                    .collect(),
            })
        })
        .collect()
}

/// A statistic of one policy in one cell.
type Statistic = fn(&PolicyCell) -> Option<Estimate>;

/// What the table and the plot show, in their order.
const STATISTICS: [(&str, Statistic); 2] = [
    ("all 40 targets", PolicyCell::all_40),
    ("target 40 (the last)", PolicyCell::last_target),
];

/// An `f32` setting as the decimal it was written as (0.1, not 0.10000000149).
fn decimal(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(f64::from(v))
}

fn estimate_text(e: Option<Estimate>) -> String {
    match e {
        Some(e) if e.ci95.is_finite() => format!("{:.1} ± {:.1}", e.mean, e.ci95),
        Some(e) => format!("{:.1}", e.mean),
        None => "-".into(),
    }
}

/// The two tables (all 40 targets, then the last target), rows the cells, columns the policies,
/// and the capped runs where there were any.
pub fn table(base: &ExperimentConfig, cells: &[Cell]) -> String {
    const COL: usize = 16;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Robustness: mean steps per target under sensor noise, {} runs per policy per cell, seed {}, paired worlds \
         (mean ± 95% interval; a capped run counts only in the segments it finished)",
        base.runs, base.seed
    );
    let _ = writeln!(
        out,
        "noise: sigma = distance error s.d. in cells, miss = P(object not detected), swap = P(wall/target swapped)"
    );
    let kinds: Vec<PolicyKind> = cells
        .first()
        .map(|c| c.policies.iter().map(|p| p.kind).collect())
        .unwrap_or_default();
    for (title, of) in STATISTICS {
        let _ = writeln!(out, "\n{title}");
        let mut header = format!("{:>5} | {:>5} | {:>5}", "sigma", "miss", "swap");
        for k in &kinds {
            let _ = write!(header, " | {:>COL$}", k.name());
        }
        let _ = writeln!(out, "{header}");
        let _ = writeln!(out, "{}", "-".repeat(header.chars().count()));
        for c in cells {
            let mut row = format!(
                "{:>5} | {:>5} | {:>5}",
                c.noise.sigma, c.noise.miss, c.noise.swap
            );
            for p in &c.policies {
                let _ = write!(row, " | {:>COL$}", estimate_text(of(p)));
            }
            let _ = writeln!(out, "{row}");
        }
    }
    let capped: Vec<String> = cells
        .iter()
        .flat_map(|c| {
            c.policies
                .iter()
                .filter(|p| p.summary.capped_runs > 0)
                .map(move |p| format!("{} {} {}", c.noise, p.kind, p.summary.capped_runs))
        })
        .collect();
    let _ = writeln!(
        out,
        "\ncapped at {} steps: {}",
        base.step_cap,
        if capped.is_empty() {
            "none".to_string()
        } else {
            capped.join("; ")
        }
    );
    let steps: Vec<String> = kinds
        .iter()
        .map(|&k| {
            let n: u64 = cells
                .iter()
                .flat_map(|c| c.policies.iter().filter(move |p| p.kind == k))
                .map(|p| p.summary.total_steps)
                .sum();
            format!("{k} {n}")
        })
        .collect();
    let _ = writeln!(out, "steps in all: {}", steps.join(", "));
    if kinds.contains(&PolicyKind::Kohonen) {
        let k = &base.params.kohonen;
        let _ = writeln!(
            out,
            "Kohonen reading: {} ({})",
            k.preset_name().unwrap_or("custom"),
            k.readings()
        );
    }
    out
}

fn estimate_json(e: Option<Estimate>) -> Value {
    e.map_or(Value::Null, |e| {
        json!({
            "mean": e.mean,
            "ci95": if e.ci95.is_finite() { json!(e.ci95) } else { Value::Null },
            "n": e.n,
        })
    })
}

/// The `--json` document: `{"runs", "seed", "step_cap", "grid", "cells": [{"sensor_noise",
/// "sigma", "miss", "swap", "policies": {name: {"all_40", "final", "segments",
/// "capped_runs", "total_steps"}}}]}`, each estimate `{"mean", "ci95", "n"}` or null.
pub fn json(base: &ExperimentConfig, grid: &Grid, cells: &[Cell]) -> Value {
    let list = |v: &[f32]| v.iter().map(|&x| decimal(x)).collect::<Vec<f64>>();
    let cells: Vec<Value> = cells
        .iter()
        .map(|c| {
            let mut policies = Map::new();
            for p in &c.policies {
                let mut segments = Map::new();
                for (seg, e) in SEGMENTS.iter().zip(&p.summary.segments) {
                    segments.insert(seg.key.into(), estimate_json(*e));
                }
                policies.insert(
                    p.kind.name().into(),
                    json!({
                        "all_40": estimate_json(p.all_40()),
                        "final": estimate_json(p.last_target()),
                        "segments": segments,
                        "capped_runs": p.summary.capped_runs,
                        "total_steps": p.summary.total_steps,
                    }),
                );
            }
            json!({
                "sensor_noise": c.noise,
                "sigma": decimal(c.noise.sigma),
                "miss": decimal(c.noise.miss),
                "swap": decimal(c.noise.swap),
                "policies": policies,
            })
        })
        .collect();
    json!({
        "runs": base.runs,
        "seed": base.seed,
        "step_cap": base.step_cap,
        "kohonen_params": base.params.kohonen,
        "kohonen_reading": base.params.kohonen.preset_name(),
        "lion_params": base.params.lion,
        "grid": {"sigma": list(&grid.sigma), "miss": list(&grid.miss), "swap": list(&grid.swap)},
        "cells": cells,
    })
}

const W: f64 = 980.0;
const H: f64 = 470.0;
const TOP: f64 = 60.0;
const BOTTOM: f64 = 80.0;
const LEFT: f64 = 60.0;
const GAP: f64 = 70.0;
const LEGEND: f64 = 170.0;
/// The aims of issue #10: all 40 targets at <= 20 steps per target, the last at <= 150.
const AIMS: [f64; 2] = [20.0, 150.0];

/// Two panels, all 40 targets and the last target: per policy, its mean over the cells (log
/// axis) with 95% whiskers, cells grouped by σ; dashed grey: the aims 20 and 150.
pub fn svg(base: &ExperimentConfig, grid: &Grid, cells: &[Cell]) -> String {
    let title = format!(
        "Sensor noise: mean steps per target, {} runs per policy per cell, seed {} (whiskers: 95% intervals)",
        base.runs, base.seed
    );
    let mut s = svg::page_start(W, H, 22.0, &title);
    let panel_w = (W - LEFT - LEGEND - GAP) / 2.0;
    let kinds: Vec<PolicyKind> = cells
        .first()
        .map(|c| c.policies.iter().map(|p| p.kind).collect())
        .unwrap_or_default();
    let show_swap = grid.swap.len() > 1 || grid.swap.iter().any(|&q| q != 0.0);
    let n = cells.len().max(1);
    for (i, ((name, of), aim)) in STATISTICS.iter().zip(AIMS).enumerate() {
        let x0 = LEFT + i as f64 * (panel_w + GAP);
        // Log axis over every whisker and the aim, in whole decades.
        let (mut lo, mut hi) = (aim, aim);
        for p in cells.iter().flat_map(|c| &c.policies) {
            if let Some(e) = of(p) {
                let half = if e.ci95.is_finite() { e.ci95 } else { 0.0 };
                lo = lo.min((e.mean - half).max(e.mean / 2.0).max(1e-3));
                hi = hi.max(e.mean + half);
            }
        }
        let (dlo, dhi) = (
            lo.log10().floor(),
            hi.log10().ceil().max(lo.log10().floor() + 1.0),
        );
        let y = |v: f64| TOP + (dhi - v.max(1e-3).log10()) / (dhi - dlo) * (H - TOP - BOTTOM);
        let x = |k: usize| x0 + (k as f64 + 0.5) / n as f64 * panel_w;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle" font-size="13">{name}</text>"#,
            x0 + panel_w / 2.0,
            TOP - 14.0
        );
        let _ = writeln!(
            s,
            r#"<g class="axes" stroke="black" fill="none"><path d="M{x0:.1},{TOP} V{} H{:.1}"/></g>"#,
            H - BOTTOM,
            x0 + panel_w
        );
        let mut d = dlo;
        while d <= dhi + 1e-9 {
            let v = 10f64.powf(d);
            let _ = writeln!(
                s,
                r##"<line x1="{x0:.1}" x2="{:.1}" y1="{yv:.1}" y2="{yv:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{v}</text>"##,
                x0 + panel_w,
                x0 - 6.0,
                y(v) + 4.0,
                yv = y(v)
            );
            d += 1.0;
        }
        let _ = writeln!(
            s,
            r##"<line class="aim" x1="{x0:.1}" x2="{:.1}" y1="{ya:.1}" y2="{ya:.1}" stroke="#888" stroke-dasharray="4,4"/><text x="{:.1}" y="{:.1}" fill="#888">aim {aim}</text>"##,
            x0 + panel_w,
            x0 + 4.0,
            y(aim) - 4.0,
            ya = y(aim)
        );
        // Cell labels: miss (and swap) per cell, σ per group, separators between groups.
        for (k, c) in cells.iter().enumerate() {
            let mut label = format!("{}", c.noise.miss);
            if show_swap {
                label += &format!("/{}", c.noise.swap);
            }
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{}" text-anchor="middle" font-size="10">{label}</text>"#,
                x(k),
                H - BOTTOM + 14.0
            );
        }
        let per_sigma = n / grid.sigma.len().max(1);
        for (g, sigma) in grid.sigma.iter().enumerate() {
            let (a, b) = (g * per_sigma, (g + 1) * per_sigma);
            let mid = x0 + (a + b) as f64 / 2.0 / n as f64 * panel_w;
            let _ = writeln!(
                s,
                r#"<text x="{mid:.1}" y="{}" text-anchor="middle">σ = {sigma}</text>"#,
                H - BOTTOM + 32.0
            );
            if g > 0 {
                let xs = x0 + a as f64 / n as f64 * panel_w;
                let _ = writeln!(
                    s,
                    r##"<line x1="{xs:.1}" x2="{xs:.1}" y1="{TOP}" y2="{}" stroke="#ccc"/>"##,
                    H - BOTTOM
                );
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#,
            x0 + panel_w / 2.0,
            H - BOTTOM + 50.0,
            if show_swap {
                "miss/swap within each σ"
            } else {
                "miss within each σ"
            }
        );
        // One line per policy and σ group, so that a line joins only the cells of one σ.
        for (j, &kind) in kinds.iter().enumerate() {
            let c = crate::plot::colour(kind);
            // Policies side by side within a cell, so whiskers do not overlap.
            let dx = (j as f64 - (kinds.len() as f64 - 1.0) / 2.0) * 5.0;
            for g in 0..grid.sigma.len() {
                let pts: Vec<String> = (g * per_sigma..(g + 1) * per_sigma)
                    .filter_map(|k| {
                        let e = of(cells[k].policies.get(j)?)?;
                        Some(format!("{:.1},{:.1}", x(k) + dx, y(e.mean)))
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    r#"<polyline class="policy {}" fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
                    kind.name(),
                    pts.join(" ")
                );
            }
            for (k, cell) in cells.iter().enumerate() {
                let Some(e) = cell.policies.get(j).and_then(of) else {
                    continue;
                };
                let xk = x(k) + dx;
                if e.ci95.is_finite() {
                    let _ = writeln!(
                        s,
                        r#"<line class="ci {}" x1="{xk:.1}" x2="{xk:.1}" y1="{:.1}" y2="{:.1}" stroke="{c}"/>"#,
                        kind.name(),
                        y(e.mean + e.ci95),
                        y((e.mean - e.ci95).max(e.mean / 2.0))
                    );
                }
                let _ = writeln!(
                    s,
                    r#"<circle class="mean {}" cx="{xk:.1}" cy="{:.1}" r="3" fill="{c}"><title>{} {}: {}</title></circle>"#,
                    kind.name(),
                    y(e.mean),
                    kind.name(),
                    cell.noise,
                    estimate_text(Some(e))
                );
            }
        }
    }
    let _ = writeln!(
        s,
        r#"<text transform="translate(16,{}) rotate(-90)" text-anchor="middle">steps per target (log scale)</text>"#,
        (TOP + H - BOTTOM) / 2.0
    );
    for (row, &kind) in kinds.iter().enumerate() {
        let c = crate::plot::colour(kind);
        let ly = TOP + 10.0 + 22.0 * row as f64;
        let lx = W - LEGEND + 20.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" x2="{}" y1="{ly}" y2="{ly}" stroke="{c}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
            lx + 20.0,
            lx + 26.0,
            ly + 4.0,
            kind.name()
        );
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_crosses_its_lists_and_refuses_bad_ones() {
        let g = Grid::default();
        let cells = g.cells();
        assert_eq!(cells.len(), 9);
        assert_eq!(cells[0], SensorNoise::NONE);
        assert_eq!(cells[5].to_string(), "sigma=1,miss=0.3,swap=0");
        assert!(g.validate().is_ok());
        let bad = |g: Grid, needle: &str| {
            let e = format!("{:#}", g.validate().unwrap_err());
            assert!(e.contains(needle), "{e}");
        };
        bad(
            Grid {
                miss: vec![0.1, 0.1],
                ..Grid::default()
            },
            "--miss: 0.1 is given twice",
        );
        bad(
            Grid {
                sigma: vec![],
                ..Grid::default()
            },
            "--sigma: give at least one value",
        );
        bad(
            Grid {
                swap: vec![1.2],
                ..Grid::default()
            },
            "swap must be a probability",
        );
    }

    #[test]
    fn cells_share_their_worlds_and_noise_changes_the_runs() {
        let base = ExperimentConfig::new(vec![PolicyKind::Fixed, PolicyKind::Kohonen], 4, 3);
        let grid = Grid {
            sigma: vec![0.0, 2.0],
            miss: vec![0.0],
            swap: vec![0.0],
        };
        let cells = run_robustness(&base, &grid, &|| {}).unwrap();
        assert_eq!(cells.len(), 2);
        // The noise-free cell is the plain experiment, run for run.
        let plain = crate::experiment::run_experiment(&base, &|| {}).unwrap();
        for (p, q) in cells[0].policies.iter().zip(&plain) {
            assert_eq!(p.kind, q.kind);
            assert_eq!(
                p.summary.mean_steps_per_target,
                q.summary.mean_steps_per_target
            );
        }
        assert_ne!(
            cells[1].policies[1].summary.mean_steps_per_target,
            cells[0].policies[1].summary.mean_steps_per_target,
            "σ = 2 changes what the learner sees"
        );
        let text = table(&base, &cells);
        assert!(text.contains("all 40 targets") && text.contains("target 40 (the last)"));
        let doc = json(&base, &grid, &cells);
        assert_eq!(doc["cells"][1]["sensor_noise"], "sigma=2,miss=0,swap=0");
        assert_eq!(doc["cells"][1]["sigma"], 2.0);
        assert!(doc["cells"][0]["policies"]["kohonen"]["all_40"]["mean"].is_number());
        let svg = svg(&base, &grid, &cells);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<circle class=\"mean kohonen\"").count(), 4);
    }
}
