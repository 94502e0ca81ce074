//! Figure 5 as a table and as JSON.

use std::fmt::Write;

use learners::PolicyKind;
use serde_json::{Map, Value, json};

use crate::experiment::{ExperimentConfig, FleetOutcome, PolicyOutcome};
use crate::paper::{SEGMENTS, paper_segments};

fn cell(e: Option<crate::stats::Estimate>) -> String {
    match e {
        Some(e) if e.ci95.is_finite() => format!("{:.1} ± {:.1}", e.mean, e.ci95),
        Some(e) => format!("{:.1}", e.mean),
        None => "-".into(),
    }
}

/// The paper's Figure 5 as a text table: each policy's mean steps per target per segment with
/// its 95% interval, beside the paper's number.
pub fn table(config: &ExperimentConfig, outcomes: &[PolicyOutcome]) -> String {
    table_with(config, outcomes, true)
}

/// [`table`], with or without the plausibility block (a robot of a fleet has none).
fn table_with(config: &ExperimentConfig, outcomes: &[PolicyOutcome], plausibility: bool) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Figure 5: mean steps per target, {} runs per policy, seed {} (kohonav: mean ± 95% interval; paper: 10 runs)",
        config.runs, config.seed
    );
    if let Some(note) = crate::experiment::noise_note(config) {
        let _ = writeln!(out, "{note}");
    }
    let mut header = format!("{:<14}", "segment");
    for o in outcomes {
        let _ = write!(header, " | {:>28}", format!("{} (kohonav / paper)", o.kind));
    }
    let _ = writeln!(out, "{header}");
    let _ = writeln!(out, "{}", "-".repeat(header.chars().count()));
    for (i, seg) in SEGMENTS.iter().enumerate() {
        let mut row = format!("{:<14}", seg.label);
        for o in outcomes {
            let paper = paper_segments(o.kind)[i];
            let _ = write!(
                row,
                " | {:>28}",
                format!("{} / {paper}", cell(o.summary.segments[i]))
            );
        }
        let _ = writeln!(out, "{row}");
    }
    if plausibility {
        plausibility_block(&mut out, outcomes);
    }
    if config.policies.iter().any(|k| k.is_kohonen()) {
        let k = &config.params.kohonen;
        let _ = writeln!(
            out,
            "Kohonen reading: {} ({})",
            k.preset_name().unwrap_or("custom"),
            k.readings()
        );
    }
    for &kind in config.policies.iter().filter(|k| k.is_kohonen()) {
        let variants = kind.kohonen_params(&config.params.kohonen).variants();
        if !variants.is_empty() {
            let _ = writeln!(out, "{kind}: {variants}");
        }
    }
    if let Some(rules) = config
        .params
        .rules
        .as_ref()
        .filter(|_| config.policies.contains(&learners::PolicyKind::Rules))
    {
        let _ = writeln!(
            out,
            "rules: {} rules and otherwise, from {}",
            rules.rules.len(),
            rules.source
        );
    }
    for o in outcomes {
        let _ = writeln!(
            out,
            "{}: {} runs, {} steps in all, {} capped at {} steps{}",
            o.kind.label(),
            o.runs.len(),
            o.summary.total_steps,
            o.summary.capped_runs,
            config.step_cap,
            if o.summary.capped_runs > 0 {
                " (capped runs count only in the segments they finished)"
            } else {
                ""
            }
        );
    }
    if outcomes.iter().any(|o| o.kind == PolicyKind::Lion) {
        let _ = writeln!(
            out,
            "lion is a stand-in (rule-based tabular Q-learning): the paper does not describe its improved Lion algorithm"
        );
    }
    out
}

/// The table's plausibility rows.
fn plausibility_block(out: &mut String, outcomes: &[PolicyOutcome]) {
    let _ = writeln!(
        out,
        "\nPlausibility of the paper's 10-run means: the fraction of {} seeded draws of {} distinct runs whose mean is at or below the paper's figure",
        crate::experiment::PLAUSIBILITY_DRAWS,
        crate::experiment::PAPER_RUNS
    );
    let labels = SEGMENTS.iter().map(|s| s.label).chain(["all five at once"]);
    for (i, label) in labels.enumerate() {
        let mut row = format!("{label:<16}");
        for o in outcomes {
            let f = o
                .plausibility
                .as_ref()
                .map(|p| p.per_statistic.get(i).copied().unwrap_or(p.all_at_once));
            let text = f.map_or("-".into(), |f| format!("{f:.3}"));
            let _ = write!(row, " | {:>8} {text:>6}", o.kind.name());
        }
        let _ = writeln!(out, "{row}");
    }
}

/// The `--json` document: `{"runs", "seed", "policies": {name: {...}}}`.
pub fn json(config: &ExperimentConfig, outcomes: &[PolicyOutcome]) -> Value {
    let mut policies = Map::new();
    for o in outcomes {
        let mut segments = Map::new();
        let mut ci = Map::new();
        let mut paper = Map::new();
        for (i, seg) in SEGMENTS.iter().enumerate() {
            let e = o.summary.segments[i];
            segments.insert(seg.key.into(), e.map_or(Value::Null, |e| json!(e.mean)));
            ci.insert(
                seg.key.into(),
                e.filter(|e| e.ci95.is_finite())
                    .map_or(Value::Null, |e| json!(e.ci95)),
            );
            paper.insert(seg.key.into(), json!(paper_segments(o.kind)[i]));
        }
        let means: Vec<Value> = o
            .summary
            .mean_steps_per_target
            .iter()
            .map(|&m| if m.is_finite() { json!(m) } else { Value::Null })
            .collect();
        let plausibility = o.plausibility.as_ref().map_or(Value::Null, |p| {
            let mut m = Map::new();
            for (seg, f) in SEGMENTS.iter().zip(&p.per_statistic) {
                m.insert(seg.key.into(), json!(f));
            }
            m.insert("all_five".into(), json!(p.all_at_once));
            m.insert("subset".into(), json!(p.subset));
            m.insert("draws".into(), json!(p.draws));
            Value::Object(m)
        });
        let per_run_steps: Vec<&Vec<u64>> = o.runs.iter().map(|r| &r.steps_per_target).collect();
        policies.insert(
            o.kind.name().into(),
            json!({
                "label": o.kind.label(),
                "mean_steps_per_target": means,
                "segments": segments,
                "segments_ci95": ci,
                "paper_segments": paper,
                "capped_runs": o.summary.capped_runs,
                "total_steps": o.summary.total_steps,
                "plausibility": plausibility,
                "per_run_steps": per_run_steps,
            }),
        );
    }
    json!({
        "runs": config.runs,
        "seed": config.seed,
        "step_cap": config.step_cap,
        "sensor_noise": config.sensor_noise,
        "kohonen_params": config.params.kohonen,
        "kohonen_reading": config.params.kohonen.preset_name(),
        "lion_params": config.params.lion,
        "rules": config.params.rules.as_ref().filter(|_| config.policies.contains(&learners::PolicyKind::Rules)).map(|r| json!({
            "source": r.source,
            "rules": r.rules.len(),
            "text": r.to_text(),
        })),
        "policies": policies,
    })
}

/// A fleet experiment (`--robots N`, N > 1) as text: a line on what the fleet's and a robot's
/// steps count, then [`table`] for the fleet and for each robot `r1` … `rN`.
pub fn fleet_table(config: &ExperimentConfig, outcomes: &[FleetOutcome]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Fleet of {} robots in one world, each with its own learner (docs/algorithm.md, \"Many robots in one world\"). \
         The fleet counts robot steps (every robot's moves) from the previous capture by any robot; \
         a robot counts its own steps from its own previous capture.",
        config.robots
    );
    let fleet: Vec<PolicyOutcome> = outcomes.iter().map(|o| o.fleet.clone()).collect();
    let _ = writeln!(out, "\n== fleet ==");
    out.push_str(&table(config, &fleet));
    for k in 0..config.robots as usize {
        let own: Vec<PolicyOutcome> = outcomes.iter().map(|o| o.robots[k].clone()).collect();
        let _ = writeln!(
            out,
            "\n== r{} == (its own captures only: no plausibility against the paper's lone robot)",
            k + 1
        );
        out.push_str(&table_with(config, &own, false));
    }
    out
}

/// The `--json` document of a fleet experiment: `{"robots", "fleet": json, "per_robot":
/// {"r1": json, ...}}`, each part [`json`]'s document.
pub fn fleet_json(config: &ExperimentConfig, outcomes: &[FleetOutcome]) -> Value {
    let fleet: Vec<PolicyOutcome> = outcomes.iter().map(|o| o.fleet.clone()).collect();
    let mut per_robot = Map::new();
    for k in 0..config.robots as usize {
        let own: Vec<PolicyOutcome> = outcomes.iter().map(|o| o.robots[k].clone()).collect();
        per_robot.insert(format!("r{}", k + 1), json(config, &own));
    }
    json!({
        "robots": config.robots,
        "fleet": json(config, &fleet),
        "per_robot": per_robot,
    })
}
