//! `kohonav study readings`: every combination of the reading switches, ranked by fit to the
//! paper, the best confirmed on a fresh seed.

use clap::{Args, Subcommand};
use kohonav::experiment::{DEFAULT_STEP_CAP, ExperimentConfig};
use learners::PolicyKind;
use learners::kohonen::{
    ActivityRule, ConscienceTiming, DecayClock, KohonenParams, MeanValue, ReadingPreset, RhoShape,
    ShiftTiming,
};

#[derive(Subcommand)]
pub enum StudyCommand {
    /// Every combination of the given switch values, each a full experiment on paired worlds
    /// (search seed), ordered by fit to the paper's Kohonen column; the best `--top` cells are
    /// rerun on `--confirm-seed`. A switch not listed keeps the `--reading` preset's value.
    #[command(allow_negative_numbers = true)]
    Readings(StudyArgs),
}

#[derive(Args)]
pub struct StudyArgs {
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

pub fn study(what: StudyCommand) -> anyhow::Result<()> {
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
