//! Means and 95% confidence intervals.

use serde::Serialize;

/// Mean of a sample with the half-width of its 95% confidence interval (Student's t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub ci95: f64,
    pub n: usize,
}

impl Estimate {
    /// `None` for an empty sample; `ci95` is infinite for a sample of one.
    pub fn of(sample: &[f64]) -> Option<Estimate> {
        let n = sample.len();
        if n == 0 {
            return None;
        }
        let mean = sample.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Some(Estimate {
                mean,
                ci95: f64::INFINITY,
                n,
            });
        }
        let var = sample.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        Some(Estimate {
            mean,
            ci95: t975(n - 1) * (var / n as f64).sqrt(),
            n,
        })
    }
}

/// How plausible a figure reported as the mean of a few runs is under a sample of many runs:
/// the fraction of random subsets of `subset` distinct runs whose mean is at or below the
/// figure, for each of `K` statistics alone and for all `K` at once.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plausibility {
    pub per_statistic: Vec<f64>,
    pub all_at_once: f64,
    pub subset: usize,
    pub draws: u32,
}

/// Draws the subsets of [`Plausibility`] with kohonav's seeded RNG. `per_run[r][k]` is run r's
/// value of statistic k, `None` where the run never finished it (capped): a subset holding
/// such a run is counted as not at or below the figure for that statistic, since the reported
/// runs all finished. `None` when there are fewer runs than `subset`.
pub fn plausibility<const K: usize>(
    per_run: &[[Option<f64>; K]],
    figures: &[f64; K],
    subset: usize,
    draws: u32,
    seed: u64,
) -> Option<Plausibility> {
    let n = per_run.len();
    if subset == 0 || n < subset || draws == 0 {
        return None;
    }
    let mut rng = sim_world::rng::rng_from_seed(seed);
    // A permutation shuffled in place, partly, per draw: its first `subset` entries are then a
    // uniform draw of distinct runs whatever order earlier draws left it in.
    let mut order: Vec<usize> = (0..n).collect();
    let mut at_or_below = [0u32; K];
    let mut all = 0u32;
    for _ in 0..draws {
        for i in 0..subset {
            let j = i + sim_world::rng::below(&mut rng, (n - i) as u32) as usize;
            order.swap(i, j);
        }
        let mut every = true;
        for k in 0..K {
            let mut sum = 0.0;
            let mut finished = true;
            for &r in &order[..subset] {
                match per_run[r][k] {
                    Some(v) => sum += v,
                    None => finished = false,
                }
            }
            let ok = finished && sum / subset as f64 <= figures[k];
            at_or_below[k] += u32::from(ok);
            every &= ok;
        }
        all += u32::from(every);
    }
    Some(Plausibility {
        per_statistic: at_or_below
            .iter()
            .map(|&c| f64::from(c) / f64::from(draws))
            .collect(),
        all_at_once: f64::from(all) / f64::from(draws),
        subset,
        draws,
    })
}

/// Two-sided 97.5% quantile of Student's t with `df` degrees of freedom.
pub fn t975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => TABLE[df - 1],
        // Cornish–Fisher expansion around the normal quantile; error below 0.001 past 30.
        _ => {
            let z: f64 = 1.959_964;
            let d = df as f64;
            z + (z.powi(3) + z) / (4.0 * d)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_of_a_known_sample() {
        let e = Estimate::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(e.mean, 2.5);
        // s = 1.291, se = 0.6455, t(3) = 3.182.
        assert!((e.ci95 - 2.054).abs() < 1e-3, "{e:?}");
        assert!(Estimate::of(&[]).is_none());
        assert!((t975(1000) - 1.962).abs() < 1e-3);
        assert!((t975(31) - 2.040).abs() < 1e-3);
    }

    /// `C(n, k)` as a float (small n).
    fn choose(n: u64, k: u64) -> f64 {
        (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64)
    }

    #[test]
    fn plausibility_of_a_sample_with_a_known_answer() {
        // 12 runs of 0 and 8 runs of 100 for statistic 0; subsets of 10 have mean <= 30 when
        // they hold at most 3 runs of 100: a hypergeometric probability, exactly.
        let mut per_run: Vec<[Option<f64>; 2]> = (0..20)
            .map(|r| [Some(if r < 12 { 0.0 } else { 100.0 }), Some(1.0)])
            .collect();
        let exact: f64 = (0..=3)
            .map(|k| choose(8, k) * choose(12, 10 - k))
            .sum::<f64>()
            / choose(20, 10);
        let draws = 40_000;
        let p = plausibility(&per_run, &[30.0, 1.0], 10, draws, 7).unwrap();
        let sigma = (exact * (1.0 - exact) / f64::from(draws)).sqrt();
        assert!(
            (p.per_statistic[0] - exact).abs() < 4.0 * sigma,
            "{p:?} vs {exact}"
        );
        // Statistic 1 is always exactly at the figure: every subset counts.
        assert_eq!(p.per_statistic[1], 1.0);
        assert_eq!(p.all_at_once, p.per_statistic[0]);
        // Seeded: the same draws again.
        assert_eq!(plausibility(&per_run, &[30.0, 1.0], 10, draws, 7), Some(p));

        // A run that never finished statistic 1 fails every subset that holds it: half of them.
        per_run[19][1] = None;
        let q = plausibility(&per_run, &[30.0, 1.0], 10, draws, 8).unwrap();
        let sigma = (0.25 / f64::from(draws)).sqrt();
        assert!((q.per_statistic[1] - 0.5).abs() < 4.0 * sigma, "{q:?}");
        assert!(plausibility(&per_run, &[30.0, 1.0], 21, draws, 7).is_none());
    }
}
