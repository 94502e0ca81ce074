//! `kohonav sweep walls|decay`: the calibration sweeps for the values the paper leaves open.

use anyhow::Context;
use clap::Subcommand;
use kohonav::experiment::ExperimentConfig;
use kohonav::sweep;
use learners::PolicyKind;
use learners::kohonen::{KohonenParams, ReadingPreset};

#[derive(Subcommand)]
pub enum SweepCommand {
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

fn parse_range(s: &str) -> anyhow::Result<(u32, u32)> {
    let (a, b) = s
        .split_once('-')
        .with_context(|| format!("length range {s:?} is not MIN-MAX"))?;
    Ok((
        a.trim().parse().with_context(|| format!("in {s:?}"))?,
        b.trim().parse().with_context(|| format!("in {s:?}"))?,
    ))
}

pub fn sweep(what: SweepCommand) -> anyhow::Result<()> {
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
