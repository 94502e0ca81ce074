use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use kohonav::experiment::{DEFAULT_STEP_CAP, ExperimentConfig, run_experiment};
use kohonav::{plot, report, sweep};
use kohonav_protocol::WorldArgs;
use learners::kohonen::{
    ActivityRule, ConscienceTiming, DecayClock, DitherPenalty, KohonenParams, Masking, MeanValue,
    ReadingPreset, RhoShape, ShiftTiming,
};
use learners::{PolicyKind, PolicySpec, RuleSet};
use sim_world::rng::rng_from_seed;
use sim_world::{RunSeeds, SensorNoise, World};

mod security;

/// Every subcommand that takes a number has `allow_negative_numbers` (clap's setting of a
/// command, for all its options and their flattened groups): without it `--linger -1` is
/// "unexpected argument '-1'" instead of the option's own range message.
#[derive(Parser)]
#[command(
    name = "kohonav",
    version,
    about = "A learning reactive robot after Dekker & Piggott (1995)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Figure 5: N training runs per policy, mean steps per target beside the paper's numbers.
    #[command(allow_negative_numbers = true)]
    Experiment(ExperimentArgs),
    /// The experiment's paired runs under unreliable sensors: all-40 and last-target steps per
    /// target for each policy in each cell of a σ × miss × swap grid.
    ///
    /// Run `r` of every policy in every cell sees the world of `RunSeeds::new(seed, r)` and
    /// draws its noise from that world seed's noise stream (the same numbers in every cell).
    #[command(allow_negative_numbers = true)]
    Robustness(RobustnessArgs),
    /// The experiment's paired runs, instrumented: why a policy needs the steps it needs.
    ///
    /// Per policy and per segment (a step belongs to the target hunted when it was taken; a run
    /// counts in a segment only if it captured all its targets; counts pooled over runs):
    /// 1 P(AHEAD | ahead sensor sees a target), per distance band d = 0, 1-5, 6-15, 16+ and
    /// overall, with the step counts. 2 Steps with no target ahead and a target on exactly one
    /// side: fractions that turned toward it, turned away, went AHEAD. 3 Steps with no target
    /// in sight, per target, and P(AHEAD) in them. 4 Collisions per target. 5 Dithers per target (a turn reversing
    /// the previous step's turn: L right after R or R right after L) and alternating runs per
    /// target (maximal runs of consecutive dithering turns L R L R..., of at least 4 turns,
    /// counted at their last turn). 6 Kohonen only: neurons that never won in the segment and
    /// in the run so far (mean over runs); per input class of x = scale_and_mask(readings)
    /// (target: a component > 0; wall: none > 0, one < 0; empty: all 0; and the left-only /
    /// right-only target states) the distinct winners (mean over runs with such a step) and
    /// the share of the class's steps won by each run's most used neuron (pooled).
    #[command(allow_negative_numbers = true)]
    Diagnose(DiagnoseArgs),
    /// The reproduction study: the Kohonen learner under the readings the paper admits.
    Study {
        #[command(subcommand)]
        what: StudyCommand,
    },
    /// Calibration sweeps for the values the paper leaves open.
    Sweep {
        #[command(subcommand)]
        what: SweepCommand,
    },
    /// One training run offline (run 0 of the seed), optionally saving the learned state.
    #[command(allow_negative_numbers = true)]
    Run {
        /// A policy name (kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed) or
        /// rules:FILE.
        #[arg(long, value_parser = parse_policies, default_value = "kohonen")]
        policy: PolicyList,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
        step_cap: u64,
        /// Write the learner's final state here (the controller's --state format).
        #[arg(long)]
        state_out: Option<PathBuf>,
        #[command(flatten)]
        reading: ReadingArgs,
        /// Unreliable sensors: `sigma=CELLS,miss=P,swap=Q` (any subset) or `off`; the run's
        /// readings are then those `kohonav_simulator --sensor-noise` publishes.
        #[arg(long, value_name = "SPEC", default_value = "off")]
        sensor_noise: SensorNoise,
    },
    /// Read recorded bags: what is in them, a learner over their sensor stream, a picture;
    /// recover the bag of a recorder that died.
    Bag {
        #[command(subcommand)]
        what: BagCommand,
    },
    /// Draw a saved Kohonen network like the paper's Figures 2-4.
    Network {
        #[command(subcommand)]
        what: NetworkCommand,
    },
    /// Draw the world of a seed (run 0) as text, or as SVG with --svg.
    #[command(allow_negative_numbers = true)]
    World {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        svg: Option<PathBuf>,
        #[command(flatten)]
        world: WorldArgs,
    },
    /// Start a node graph from a launch file in ROS 2's YAML format (launch/train.launch.yaml),
    /// wait for its end, stop the nodes in reverse order and report each node's exit.
    #[command(allow_negative_numbers = true)]
    Launch(LaunchArgs),
    /// DDS Security keystores (SROS2 layout) for the node stack: CA, governance, enclaves.
    Security {
        #[command(subcommand)]
        what: security::SecurityCommand,
    },
}

#[derive(Subcommand)]
enum BagCommand {
    /// Topics, types, counts, duration, steps, captures, collisions, per-target steps, beacons.
    Info {
        /// A bag directory (metadata.yaml + .mcap) or a bare .mcap file.
        bag: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Run a learner over the bag's sensor and outcome stream, without DDS, and compare its
    /// moves with the recorded ones.
    #[command(allow_negative_numbers = true)]
    Evaluate {
        bag: PathBuf,
        /// A policy name (kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed) or
        /// rules:FILE.
        #[arg(long, value_parser = parse_policies, default_value = "kohonen")]
        policy: PolicyList,
        /// The seed the recorded controller ran with (its policy seed is run 0's).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Start from this saved learner state instead of a fresh learner.
        #[arg(long)]
        state: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        reading: ReadingArgs,
    },
    /// The world map with the trajectory, captures and collisions, and steps per target.
    Plot {
        bag: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Complete the bag of a recorder that died (kill -9, power loss): keep every message of
    /// every complete chunk, drop the incomplete trailing one, write summary, index and
    /// metadata.yaml. A complete bag is left as it is.
    Recover {
        /// The bag directory (metadata.yaml, if any, and one .mcap file).
        bag: PathBuf,
        /// Also print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum NetworkCommand {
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
enum ColourChoice {
    Value,
    Activity,
}

/// The rules `--policy all` includes: made by docs/rules/make_rules.sh from a network trained
/// on seed 3 (not one of the experiment's seed-1 worlds), built into the binary.
const COMMITTED_RULES_PATH: &str = "docs/rules/seed3.rules";
const COMMITTED_RULES: &str = include_str!("../../docs/rules/seed3.rules");

/// One entry of `--policy`.
#[derive(Clone, Debug, PartialEq)]
enum PolicyItem {
    Spec(PolicySpec),
    /// The committed rules of `all`.
    Committed,
}

/// `--policy`: a comma-separated list of policy names, rules:FILE, or all.
#[derive(Clone, Debug)]
struct PolicyList(Vec<PolicyItem>);

fn parse_policies(s: &str) -> Result<PolicyList, String> {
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
    fn load(&self) -> anyhow::Result<(Vec<PolicyKind>, Option<RuleSet>)> {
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
    fn single(&self) -> anyhow::Result<(PolicyKind, Option<RuleSet>)> {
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
struct ReadingArgs {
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
    fn params(&self) -> KohonenParams {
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

    fn policy_params(&self, rules: Option<RuleSet>) -> learners::PolicyParams {
        learners::PolicyParams {
            kohonen: self.params(),
            rules,
            ..learners::PolicyParams::default()
        }
    }
}

/// What selects a set of paired training runs: policies, count, seed, cap, reading, world.
#[derive(Args)]
struct RunsArgs {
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
    fn config(&self) -> anyhow::Result<ExperimentConfig> {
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

#[derive(Args)]
struct ExperimentArgs {
    #[command(flatten)]
    runs: RunsArgs,
    /// Print the result as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Also draw Figure 5 to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
struct RobustnessArgs {
    /// Policies, comma-separated, as for `experiment` (default all).
    #[arg(long, value_parser = parse_policies, default_value = "all")]
    policy: PolicyList,
    /// Independent training runs per policy per cell.
    #[arg(long, default_value_t = 1000)]
    runs: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Steps after which a run stops and is counted as capped.
    #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
    step_cap: u64,
    /// Distance noise's standard deviations, in cells.
    #[arg(long, value_delimiter = ',', default_value = "0,1,3")]
    sigma: Vec<f32>,
    /// Probabilities of a missed detection.
    #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.3")]
    miss: Vec<f32>,
    /// Probabilities of a wall/target swap.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    swap: Vec<f32>,
    #[command(flatten)]
    reading: ReadingArgs,
    #[command(flatten)]
    world: WorldArgs,
    /// Print the result as JSON instead of the tables.
    #[arg(long)]
    json: bool,
    /// Also draw the two panels (all 40, target 40) to this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

#[derive(Args)]
struct DiagnoseArgs {
    #[command(flatten)]
    runs: RunsArgs,
    /// Print the result as JSON instead of the tables.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// Every combination of the given switch values, each a full experiment on paired worlds
    /// (search seed), ordered by fit to the paper's Kohonen column; the best `--top` cells are
    /// rerun on `--confirm-seed`. A switch not listed keeps the `--reading` preset's value.
    #[command(allow_negative_numbers = true)]
    Readings(StudyArgs),
}

#[derive(Args)]
struct StudyArgs {
    #[arg(long, default_value_t = 1000)]
    runs: u32,
    /// The search seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The fresh seed the best cells are confirmed on.
    #[arg(long, default_value_t = 2)]
    confirm_seed: u64,
    /// How many of the best cells to confirm.
    #[arg(long, default_value_t = 5)]
    top: usize,
    #[arg(long, default_value_t = DEFAULT_STEP_CAP)]
    step_cap: u64,
    /// The preset the unlisted switches come from.
    #[arg(long, default_value = "spec")]
    reading: ReadingPreset,
    #[arg(long, value_delimiter = ',')]
    rho_weight: Vec<RhoShape>,
    #[arg(long, value_delimiter = ',')]
    rho_activity: Vec<RhoShape>,
    #[arg(long, value_delimiter = ',')]
    activity_rule: Vec<ActivityRule>,
    #[arg(long, value_delimiter = ',')]
    shift_timing: Vec<ShiftTiming>,
    #[arg(long, value_delimiter = ',')]
    mean_value: Vec<MeanValue>,
    #[arg(long, value_delimiter = ',')]
    conscience: Vec<ConscienceTiming>,
    #[arg(long, value_delimiter = ',')]
    decay_clock: Vec<DecayClock>,
    #[arg(long, value_delimiter = ',')]
    alpha_half_life: Vec<f32>,
    #[arg(long, value_delimiter = ',')]
    radius_half_life: Vec<f32>,
    /// Print every cell as JSON instead of the tables.
    #[arg(long)]
    json: bool,
}

fn study(what: StudyCommand) -> anyhow::Result<()> {
    let StudyCommand::Readings(a) = what;
    let mut base = ExperimentConfig::new(vec![PolicyKind::Kohonen], a.runs, a.seed);
    base.step_cap = a.step_cap;
    base.params.kohonen = KohonenParams::preset(a.reading);
    let k = &base.params.kohonen;
    // An unlisted switch is the preset's one value.
    fn or<T: Copy>(v: Vec<T>, base: T) -> Vec<T> {
        if v.is_empty() { vec![base] } else { v }
    }
    let design = kohonav::study::Design {
        rho_weight: or(a.rho_weight, k.rho_weight),
        rho_activity: or(a.rho_activity, k.rho_activity),
        activity_rule: or(a.activity_rule, k.activity_rule),
        shift_timing: or(a.shift_timing, k.shift_timing),
        mean_value: or(a.mean_value, k.mean_value),
        conscience: or(a.conscience, k.conscience),
        decay_clock: or(a.decay_clock, k.decay_clock),
        alpha_half_life: or(a.alpha_half_life, k.alpha_half_life),
        radius_half_life: or(a.radius_half_life, k.radius_half_life),
    };
    anyhow::ensure!(
        a.confirm_seed != a.seed,
        "--confirm-seed must differ from --seed"
    );
    let tick = |done: usize, total: usize| eprintln!("  study cell {done}/{total} done");
    let (search, confirm) = kohonav::study::readings(&base, &design, a.confirm_seed, a.top, &tick)?;
    if a.json {
        let doc = serde_json::json!({"runs": a.runs, "search": search, "confirm": confirm});
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    let varied = design.varied();
    println!(
        "Reading study: Kohonen learner, {} runs per cell, base preset {}; paper 23 | 27 | 160 | 276 | 43; fit = mean |ln(kohonav/paper)| over the five segments; plausibility = fraction of 20000 draws of 10 runs at or below the paper\n",
        a.runs,
        a.reading.name()
    );
    println!(
        "Search seed {} ({} cells, best fit first):\n",
        a.seed,
        search.len()
    );
    print!("{}", kohonav::study::markdown(&search, &varied));
    println!(
        "\nConfirmation seed {} (the {} best cells of the search, same order):\n",
        a.confirm_seed,
        confirm.len()
    );
    print!("{}", kohonav::study::markdown(&confirm, &varied));
    Ok(())
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Wall count × length range, scored by the fixed behaviour against the paper's column.
    #[command(allow_negative_numbers = true)]
    Walls {
        #[arg(long, default_value_t = 1000)]
        runs: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_delimiter = ',', default_value = "6,9,12,15,18,24")]
        counts: Vec<u32>,
        /// Length ranges as MIN-MAX.
        #[arg(long, value_delimiter = ',', default_value = "2-6,3-9,4-12,6-18,8-24")]
        lengths: Vec<String>,
    },
    /// Half-lives of α and r, scored by the Kohonen learner's all-40 mean.
    #[command(allow_negative_numbers = true)]
    Decay {
        /// The reading whose half-lives are swept.
        #[arg(long, default_value = "corrected")]
        reading: ReadingPreset,
        #[arg(long, default_value_t = 200)]
        runs: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_delimiter = ',', default_value = "50,200,800,3200")]
        alpha: Vec<f32>,
        #[arg(long, value_delimiter = ',', default_value = "50,200,800,3200")]
        radius: Vec<f32>,
    },
}

fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {per_sec} eta {eta}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    let config = args.runs.config()?;
    let bar = progress_bar(
        u64::from(config.runs) * config.policies.len() as u64,
        "runs",
    );
    let outcomes = run_experiment(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::json(&config, &outcomes))?
        );
    } else {
        print!("{}", report::table(&config, &outcomes));
    }
    if let Some(path) = args.plot {
        std::fs::write(
            &path,
            plot::figure5_svg(&outcomes, config.runs, config.seed),
        )
        .with_context(|| format!("writing the plot to {}", path.display()))?;
        eprintln!("Figure 5 drawn to {}", path.display());
    }
    Ok(())
}

fn robustness(args: RobustnessArgs) -> anyhow::Result<()> {
    use kohonav::robustness::{self, Grid};
    let (kinds, rules) = args.policy.load()?;
    let mut base = ExperimentConfig::new(kinds, args.runs, args.seed);
    base.step_cap = args.step_cap;
    args.world.apply(&mut base.world);
    base.params.kohonen = args.reading.params();
    base.params.rules = rules;
    base.validate()?;
    let grid = Grid {
        sigma: args.sigma,
        miss: args.miss,
        swap: args.swap,
    };
    grid.validate()?;
    let total = u64::from(base.runs) * base.policies.len() as u64 * grid.cells().len() as u64;
    let bar = progress_bar(total, "runs");
    let started = std::time::Instant::now();
    let cells = robustness::run_robustness(&base, &grid, &|| bar.inc(1))?;
    bar.finish_and_clear();
    eprintln!(
        "{} cells x {} policies x {} runs in {:.1} s",
        cells.len(),
        base.policies.len(),
        base.runs,
        started.elapsed().as_secs_f64()
    );
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&robustness::json(&base, &grid, &cells))?
        );
    } else {
        print!("{}", robustness::table(&base, &cells));
    }
    if let Some(path) = args.plot {
        write_file(&path, &robustness::svg(&base, &grid, &cells))?;
        eprintln!("robustness drawn to {}", path.display());
    }
    Ok(())
}

fn diagnose(args: DiagnoseArgs) -> anyhow::Result<()> {
    use kohonav::diagnose;
    let config = args.runs.config()?;
    let bar = progress_bar(
        u64::from(config.runs) * config.policies.len() as u64,
        "runs",
    );
    let diagnoses = diagnose::run_diagnosis(&config, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&diagnose::json(&config, &diagnoses))?
        );
    } else {
        print!("{}", diagnose::table(&config, &diagnoses));
    }
    Ok(())
}

fn parse_range(s: &str) -> anyhow::Result<(u32, u32)> {
    let (a, b) = s
        .split_once('-')
        .with_context(|| format!("length range {s:?} is not MIN-MAX"))?;
    Ok((
        a.trim().parse().with_context(|| format!("in {s:?}"))?,
        b.trim().parse().with_context(|| format!("in {s:?}"))?,
    ))
}

fn sweep(what: SweepCommand) -> anyhow::Result<()> {
    let tick = |done: usize, total: usize| eprintln!("  sweep cell {done}/{total} done");
    match what {
        SweepCommand::Walls {
            runs,
            seed,
            counts,
            lengths,
        } => {
            let lengths: Vec<(u32, u32)> = lengths
                .iter()
                .map(|s| parse_range(s))
                .collect::<anyhow::Result<_>>()?;
            let base = ExperimentConfig::new(vec![PolicyKind::Fixed], runs, seed);
            base.validate()?;
            let rows = sweep::walls(&base, &counts, &lengths, &tick)?;
            println!(
                "Wall sweep: fixed behaviour, {runs} runs per cell, seed {seed}; paper's fixed column 11 | 17 | 134 | 426 | 31; best first\n"
            );
            print!("{}", sweep::markdown(&rows, false));
        }
        SweepCommand::Decay {
            reading,
            runs,
            seed,
            alpha,
            radius,
        } => {
            let mut base = ExperimentConfig::new(vec![PolicyKind::Kohonen], runs, seed);
            base.params.kohonen = KohonenParams::preset(reading);
            base.validate()?;
            let rows = sweep::decay(&base, &alpha, &radius, &tick)?;
            println!(
                "Decay sweep: Kohonen learner, {runs} runs per cell, seed {seed}; paper's Kohonen column 23 | 27 | 160 | 276 | 43; best all_40 first\n"
            );
            print!("{}", sweep::markdown(&rows, true));
        }
    }
    Ok(())
}

fn write_file(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn run_once(
    policy: PolicyList,
    seed: u64,
    step_cap: u64,
    state_out: Option<PathBuf>,
    reading: &ReadingArgs,
    sensor_noise: SensorNoise,
) -> anyhow::Result<()> {
    let (kind, rules) = policy.single()?;
    anyhow::ensure!(step_cap > 0, "--step-cap must be at least 1");
    let seeds = RunSeeds::new(seed, 0);
    let mut world = World::generate(
        &sim_world::WorldConfig::default(),
        &mut rng_from_seed(seeds.world),
    )?;
    world.set_sensor_noise(sensor_noise, seeds.world)?;
    let mut learner = learners::AnyPolicy::new(kind, &reading.policy_params(rules), seeds.policy)?;
    let result = learners::training::run_in(&mut world, &mut learner, step_cap);
    println!(
        "{kind} seed {seed}: {} steps, {} targets, {} collisions{}{}",
        result.total_steps,
        result.steps_per_target.len(),
        result.collisions,
        if result.capped { " (capped)" } else { "" },
        if sensor_noise.is_off() {
            String::new()
        } else {
            format!(", sensor noise {sensor_noise}")
        }
    );
    println!("steps per target: {:?}", result.steps_per_target);
    if let Some(path) = state_out {
        std::fs::write(&path, learners::state::to_bytes(&learner))
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("learner state written to {}", path.display());
    }
    Ok(())
}

fn bag(what: BagCommand) -> anyhow::Result<()> {
    use kohonav::bag;
    match what {
        BagCommand::Info { bag: path, json } => {
            let info = bag::info(&path)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print!("{}", bag::info_text(&info));
            }
        }
        BagCommand::Evaluate {
            bag: path,
            policy,
            seed,
            state,
            json,
            reading,
        } => {
            let (kind, rules) = policy.single()?;
            let learner = match state {
                Some(file) => learners::state::load(&file, Some(kind))?,
                None => learners::AnyPolicy::new(
                    kind,
                    &reading.policy_params(rules),
                    RunSeeds::new(seed, 0).policy,
                )?,
            };
            let bag = bag::Bag::open(&path)?;
            let e = bag::evaluate(&bag, learner)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&e)?);
            } else {
                println!(
                    "{}: {} steps, agreement with the recorded moves {}/{} = {:.4}",
                    e.policy, e.steps, e.agreed, e.compared, e.agreement
                );
                if let Some(step) = e.first_disagreement {
                    println!("first disagreement at step {step}");
                }
                if let (Some(all), Some(seen), Some(none)) = (
                    e.mean_winner_value,
                    e.mean_winner_value_target_seen,
                    e.mean_winner_value_no_target,
                ) {
                    println!(
                        "mean state value of the winner: {all:.3} (target seen {seen:.3}, none seen {none:.3})"
                    );
                }
            }
        }
        BagCommand::Plot { bag: path, out } => {
            let bag = bag::Bag::open(&path)?;
            let title = format!("{}", path.display());
            write_file(&out, &kohonav::bag_plot::bag_svg(&bag, &title)?)?;
            eprintln!("run drawn to {}", out.display());
        }
        BagCommand::Recover { bag: path, json } => {
            let r = kohonav_bag::recover::recover(&path)?;
            eprint!("{}", r.text());
            if json {
                println!("{}", r.json());
            }
        }
    }
    Ok(())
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

fn network(what: NetworkCommand) -> anyhow::Result<()> {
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

/// Rust starts with SIGPIPE ignored, so a write to a closed pipe (`kohonav … | head`) returns an
/// error and `println!` panics. A command-line tool should end quietly there, as the Unix tools
/// do: restore the default action, which ends the process on the signal.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> std::process::ExitCode {
    restore_sigpipe();
    kohonav_protocol::exit::status(run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run {
            policy,
            seed,
            step_cap,
            state_out,
            reading,
            sensor_noise,
        } => run_once(policy, seed, step_cap, state_out, &reading, sensor_noise),
        Command::Bag { what } => bag(what),
        Command::Network { what } => network(what),
        Command::Experiment(args) => experiment(args),
        Command::Diagnose(args) => diagnose(args),
        Command::Robustness(args) => robustness(args),
        Command::Sweep { what } => sweep(what),
        Command::Study { what } => study(what),
        Command::Launch(args) => launch(args),
        Command::Security { what } => security::run(what),
        Command::World { seed, svg, world } => {
            let mut config = sim_world::WorldConfig::default();
            world.apply(&mut config);
            let w = World::generate(&config, &mut rng_from_seed(RunSeeds::new(seed, 0).world))?;
            match svg {
                Some(path) => std::fs::write(&path, w.render_svg())
                    .with_context(|| format!("writing {}", path.display()))?,
                None => print!("{}", w.render_text()),
            }
            Ok(())
        }
    }
}

#[derive(Args)]
struct LaunchArgs {
    /// The launch file.
    file: PathBuf,
    /// Launch arguments, as NAME:=VALUE.
    #[arg(value_name = "NAME:=VALUE")]
    args: Vec<String>,
    /// Each node's stderr to DIR/NAME.log and stdout to DIR/NAME.out (default: this terminal).
    #[arg(long, value_name = "DIR")]
    log_dir: Option<PathBuf>,
    /// Where the node executables are [default: this kohonav's own directory].
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// After the shutdown node's normal exit, seconds the others get to stop by themselves.
    #[arg(long, value_name = "SECS", default_value_t = 3.0)]
    linger: f64,
    /// Start only these nodes (comma-separated names), in the file's order.
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    nodes: Vec<String>,
    /// Print each node's command line and start nothing.
    #[arg(long)]
    dry_run: bool,
}

/// `kohonav launch`: exit status 0 when every node exited cleanly, 1 when one failed (or had
/// to be killed), 130 after Ctrl-C.
fn launch(a: LaunchArgs) -> anyhow::Result<()> {
    use kohonav::launch::{Launch, LaunchFile, Options, catch_interrupts, parse_override};
    if !(a.linger.is_finite() && a.linger >= 0.0) {
        anyhow::bail!(
            "--linger must be a number of seconds >= 0, got {}",
            a.linger
        );
    }
    let file = LaunchFile::read(&a.file)?;
    let overrides = a
        .args
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut plan = file
        .plan(&overrides)
        .with_context(|| format!("in {}", a.file.display()))?;
    if !a.nodes.is_empty() {
        let names: Vec<&str> = a.nodes.iter().map(String::as_str).collect();
        plan = plan.only(&names)?;
    }
    let bin_dir = match a.bin_dir {
        Some(d) => d,
        None => std::env::current_exe()?
            .parent()
            .context("the directory of this kohonav")?
            .to_path_buf(),
    };
    if a.dry_run {
        plan.check_executables(&bin_dir)?;
        for n in &plan.nodes {
            println!("{}: {}", n.name, n.display(&bin_dir));
        }
        return Ok(());
    }
    let mut options = Options::new(bin_dir);
    options.log_dir = a.log_dir;
    options.linger = std::time::Duration::from_secs_f64(a.linger);
    let interrupted = catch_interrupts();
    let launch = Launch::start(&plan, options)?;
    let report = launch.run(&interrupted);
    eprint!("{report}");
    if interrupted() {
        std::process::exit(130);
    }
    if !report.success() {
        std::process::exit(1);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::any::TypeId;

    use clap::CommandFactory;

    use super::Cli;

    /// Every option that takes a number reads `-1` as its value (its range check then refuses
    /// it with its own message), in every subcommand.
    #[test]
    fn numeric_options_take_negative_numbers() {
        let numeric = [
            TypeId::of::<u16>(),
            TypeId::of::<u32>(),
            TypeId::of::<u64>(),
            TypeId::of::<usize>(),
            TypeId::of::<f32>(),
            TypeId::of::<f64>(),
        ];
        let mut cmd = Cli::command();
        cmd.build();
        let mut todo = vec![cmd];
        let mut checked = 0;
        while let Some(c) = todo.pop() {
            for a in c.get_arguments() {
                let id = a.get_value_parser().type_id();
                if numeric.iter().any(|t| id == *t) {
                    assert!(
                        a.is_allow_negative_numbers_set(),
                        "kohonav {}: --{} would take -1 for a flag",
                        c.get_name(),
                        a.get_id()
                    );
                    checked += 1;
                }
            }
            todo.extend(c.get_subcommands().cloned());
        }
        assert!(checked > 30, "only {checked} numeric options found");
    }
}
