//! `kohonav network plot|rules`: a saved Kohonen network drawn, or read as fuzzy rules.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use learners::RuleSet;

use super::write_file;

#[derive(Subcommand)]
pub enum NetworkCommand {
    /// The neuron chain in the sensor cube, coloured by state value (or activity).
    Plot {
        /// A learner state file (controller --state, or kohonav run --state-out).
        state: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "value")]
        colour: ColourChoice,
    },
    /// Readable fuzzy rules from a saved network (docs/rules/README.md): per sensor empty, or
    /// wall / target near, mid or far; each rule with the move it prefers, that move's
    /// probability and the rule's support (neurons, share of wins). The file runs as a policy:
    /// --policy rules:FILE.
    #[command(allow_negative_numbers = true)]
    Rules {
        /// A learner state file (controller --state, or kohonav run --state-out).
        state: PathBuf,
        /// Write the rules file here instead of printing it.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the rules as JSON.
        #[arg(long)]
        json: bool,
        /// A group of neurons (same term per sensor) with less than this percentage of the
        /// network's wins and of its neurons goes to the otherwise rule.
        #[arg(long, default_value_t = 1.0)]
        min_support: f64,
        /// Groups merge into a rule that omits a sensor only if each one's move probabilities
        /// are within this of the merged ones (1: whenever they prefer the same move).
        #[arg(long, default_value_t = 0.15)]
        merge_tolerance: f64,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ColourChoice {
    Value,
    Activity,
}

/// The Kohonen network in a state file.
fn load_network(state: &std::path::Path, what: &str) -> anyhow::Result<learners::KohonenLearner> {
    match learners::state::load(state, None)? {
        learners::AnyPolicy::Kohonen(net) => Ok(*net),
        other => anyhow::bail!(
            "{} holds a {} learner; only a Kohonen network {what}",
            state.display(),
            other.kind()
        ),
    }
}

fn network_rules(
    state: &std::path::Path,
    out: Option<PathBuf>,
    json: bool,
    options: learners::rules::ExtractOptions,
) -> anyhow::Result<()> {
    let net = load_network(state, "has rules to read")?;
    let network = format!(
        "Kohonen network of {} neurons after {} steps, reading {}",
        net.neurons(),
        net.steps(),
        net.params().preset_name().unwrap_or("custom")
    );
    let rules = learners::rules::extract(&net, &options, &network)
        .context("--min-support and --merge-tolerance")?;
    let text = rules.to_text();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rules_json(&rules, &options))?
        );
    } else if out.is_none() {
        print!("{text}");
    }
    if let Some(path) = out {
        write_file(&path, &text)?;
        eprintln!(
            "{} rules and otherwise written to {}",
            rules.rules.len(),
            path.display()
        );
    }
    Ok(())
}

fn rules_json(rules: &RuleSet, options: &learners::rules::ExtractOptions) -> serde_json::Value {
    use serde_json::json;
    let rule = |r: &learners::rules::Rule| {
        let when: serde_json::Map<String, serde_json::Value> = sim_world::SENSOR_NAMES
            .iter()
            .zip(r.when)
            .map(|(s, t)| {
                let term = t.words().map(|(class, distance)| match distance {
                    Some(d) => format!("{class} {d}"),
                    None => class.to_string(),
                });
                (s.to_string(), json!(term))
            })
            .collect();
        let p = r.probabilities();
        json!({
            "text": r.text(),
            "when": when,
            "prefers": format!("{:?}", r.prefers).to_uppercase(),
            "probabilities": {"left": p[0], "ahead": p[1], "right": p[2]},
            "neurons": r.neurons,
            "wins_share": f64::from(r.wins_permille) / 1000.0,
        })
    };
    json!({
        "source": rules.source,
        "min_support_percent": options.min_support_percent,
        "merge_tolerance": options.merge_tolerance,
        "rules": rules.rules.iter().map(rule).collect::<Vec<_>>(),
        "otherwise": rule(&rules.otherwise),
    })
}

pub fn network(what: NetworkCommand) -> anyhow::Result<()> {
    let (state, out, colour) = match what {
        NetworkCommand::Plot { state, out, colour } => (state, out, colour),
        NetworkCommand::Rules {
            state,
            out,
            json,
            min_support,
            merge_tolerance,
        } => {
            let options = learners::rules::ExtractOptions {
                min_support_percent: min_support,
                merge_tolerance,
            };
            return network_rules(&state, out, json, options);
        }
    };
    let net = &load_network(&state, "can be drawn")?;
    let colouring = match colour {
        ColourChoice::Value => kohonav::network_plot::Colouring::Value,
        ColourChoice::Activity => kohonav::network_plot::Colouring::Activity,
    };
    let title = format!("{} after {} steps", state.display(), net.steps());
    write_file(
        &out,
        &kohonav::network_plot::network_svg(net, colouring, &title),
    )?;
    eprintln!("network drawn to {}", out.display());
    Ok(())
}
