//! The Kohonen learner of Dekker & Piggott (1995), exactly as `SPEC.md` §3 restores it.
//!
//! A chain of N neurons, each with a weight vector in the scaled sensor cube, a state value and
//! three move values, and matching activities. One step ([`Policy::act`]) runs, in this order
//! (the paper leaves the order open; this one is fixed here and never changes):
//!
//! 1. **sense**: scale and mask the readings to `x = (L, A, R)`;
//! 2. **winner**: the closest neuron `c` (Manhattan) and the winner `i` with DeSieno's
//!    conscience, both from the frequencies *before* this step; then the frequencies learn `c`;
//! 3. **values**: every negative value decays by `1 − α/30`; then every value moves by its own
//!    activity from the winner's (decayed) state value `V_i`: toward `V_i` when it is negative,
//!    away from the network's mean state value when it is positive; clamped to `[−1, 1]`.
//!    The activities used are those left by the previous steps, so a state is judged by where
//!    it led;
//! 4. **weights**: the winner's neighbourhood moves toward `x` by `αρ`;
//! 5. **move**: sampled from the winner's move values with the paper's `q`/`p` rule;
//! 6. **activities**: all decay by 3/4, then the winner's neighbourhood (radius 12) gains `ρ`
//!    in its state activity and in the activity of the move just chosen (capped at 1);
//! 7. α and r shrink one step toward their floors.
//!
//! The outcome of the move ([`Policy::outcome`]) then credits a capture (`V → +1` by `a`) or a
//! collision (`V → −1` by `a`) with the activities of step 6, which include the move just
//! taken, and clears all activities.
//!
//! Every step touches the same number of entries whatever the history (see
//! [`KohonenLearner::last_step_work`]).

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Readings, scale_and_mask};

use crate::error::check;
use crate::{Policy, Result};

/// Every constant of the learner. `Default` is the paper's, with the two decay half-lives
/// the paper leaves open chosen by `kohonav sweep decay` (README, "Calibration").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KohonenParams {
    /// Neurons in the chain (paper: 256).
    pub neurons: usize,
    /// Learning rate α: start, floor and half-life in steps of its exponential decay.
    pub alpha_start: f32,
    pub alpha_floor: f32,
    pub alpha_half_life: f32,
    /// Neighbourhood radius r of the weight update: start, floor, half-life in steps.
    pub radius_start: f32,
    pub radius_floor: f32,
    pub radius_half_life: f32,
    /// Radius r_a of the activity update (paper: 12).
    pub activity_radius: f32,
    /// Factor applied to every activity each step (paper: 3/4).
    pub activity_decay: f32,
    /// Conscience: frequency learning rate β (1/1024) and bias gain γ (8).
    pub conscience_beta: f32,
    pub conscience_gamma: f32,
    /// The 0.03 of the move-probability rule.
    pub move_offset: f32,
    /// Negative values decay by `1 − α/negative_decay_divisor` each step (paper: 30).
    pub negative_decay_divisor: f32,
    /// Initial move value of AHEAD (paper: 0.5; LEFT, RIGHT and the state value start at 0).
    pub initial_ahead_value: f32,
}

/// Calibrated half-lives (README, "Calibration").
pub const DEFAULT_ALPHA_HALF_LIFE: f32 = 1600.0;
pub const DEFAULT_RADIUS_HALF_LIFE: f32 = 400.0;

impl Default for KohonenParams {
    fn default() -> Self {
        KohonenParams {
            neurons: 256,
            alpha_start: 1.0,
            alpha_floor: 1.0 / 32.0,
            alpha_half_life: DEFAULT_ALPHA_HALF_LIFE,
            radius_start: 32.0,
            radius_floor: 6.0,
            radius_half_life: DEFAULT_RADIUS_HALF_LIFE,
            activity_radius: 12.0,
            activity_decay: 0.75,
            conscience_beta: 1.0 / 1024.0,
            conscience_gamma: 8.0,
            move_offset: 0.03,
            negative_decay_divisor: 30.0,
            initial_ahead_value: 0.5,
        }
    }
}

impl KohonenParams {
    pub fn validate(&self) -> Result<()> {
        check("neurons", self.neurons as f64, 2.0, 65536.0)?;
        check("alpha_start", self.alpha_start.into(), 0.0, 1.0)?;
        check(
            "alpha_floor",
            self.alpha_floor.into(),
            0.0,
            f64::from(self.alpha_start),
        )?;
        check("alpha_half_life", self.alpha_half_life.into(), 1e-3, 1e12)?;
        check("radius_start", self.radius_start.into(), 1.0, 1e9)?;
        check(
            "radius_floor",
            self.radius_floor.into(),
            1.0,
            f64::from(self.radius_start),
        )?;
        check("radius_half_life", self.radius_half_life.into(), 1e-3, 1e12)?;
        check("activity_radius", self.activity_radius.into(), 1.0, 1e9)?;
        check("activity_decay", self.activity_decay.into(), 0.0, 1.0)?;
        check("conscience_beta", self.conscience_beta.into(), 0.0, 1.0)?;
        check("conscience_gamma", self.conscience_gamma.into(), 0.0, 1e6)?;
        check("move_offset", self.move_offset.into(), 1e-9, 1e3)?;
        check(
            "negative_decay_divisor",
            self.negative_decay_divisor.into(),
            1.0,
            1e12,
        )?;
        check(
            "initial_ahead_value",
            self.initial_ahead_value.into(),
            -1.0,
            1.0,
        )
    }

    /// Per-step factor of an exponential decay with the given half-life.
    fn factor(half_life: f32) -> f32 {
        libm::powf(0.5, 1.0 / half_life)
    }
}

/// The paper's move-choice rule (§4): with the winner's move values sorted
/// `V_x ≥ V_y ≥ V_z`, `q_j = ((c + V_j − V_z)/(c + V_x − V_z))²` and `p_j = q_j / Σq`.
pub fn move_probabilities(values: [f32; 3], offset: f32) -> [f32; 3] {
    let hi = values[0].max(values[1]).max(values[2]);
    let lo = values[0].min(values[1]).min(values[2]);
    let q = values.map(|v| {
        let r = (offset + v - lo) / (offset + hi - lo);
        r * r
    });
    let sum = q[0] + q[1] + q[2];
    q.map(|x| x / sum)
}

/// Entries one step read or wrote, by kind; the total is independent of history.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepWork {
    pub winner_scan: usize,
    pub frequency_updates: usize,
    pub value_updates: usize,
    pub weight_updates: usize,
    pub activity_updates: usize,
}

impl StepWork {
    pub fn total(&self) -> usize {
        self.winner_scan
            + self.frequency_updates
            + self.value_updates
            + self.weight_updates
            + self.activity_updates
    }
}

/// The learner's whole state: everything needed to continue a run exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KohonenLearner {
    params: KohonenParams,
    rng: KohonavRng,
    /// Weight vectors, one array per sensor (structure of arrays, for the scans).
    weights: [Vec<f32>; 3],
    frequency: Vec<f32>,
    /// `[V_i | V_iL | V_iA | V_iR]`, each block N long; `activity` has the same layout.
    values: Vec<f32>,
    activity: Vec<f32>,
    alpha: f32,
    radius: f32,
    alpha_factor: f32,
    radius_factor: f32,
    steps: u64,
    last_winner: Option<usize>,
    #[serde(skip)]
    work: StepWork,
    /// Distances and biased distances of the winner scan, 2N long; no allocation per step.
    /// This and the ρ tables are caches, not state: left out of a saved state and rebuilt on
    /// the first step after loading (see [`KohonenLearner::winners`]).
    #[serde(skip)]
    scratch: Vec<f32>,
    /// `ρ` for offsets `−(⌊r⌋−1)..=⌊r⌋−1` at the current weight radius, and at `r_a`.
    #[serde(skip)]
    rho: Vec<f32>,
    #[serde(skip)]
    rho_radius: f32,
    #[serde(skip)]
    activity_rho: Vec<f32>,
}

impl KohonenLearner {
    /// Checks a loaded learner's arrays against its parameters, so a foreign or damaged state
    /// is refused instead of half-used.
    pub fn check_consistent(&self) -> Result<()> {
        self.params.validate()?;
        let n = self.params.neurons;
        let ok = self.weights.iter().all(|w| w.len() == n)
            && self.frequency.len() == n
            && self.values.len() == 4 * n
            && self.activity.len() == 4 * n
            && self.last_winner.is_none_or(|w| w < n)
            && self.values.iter().all(|v| (-1.0..=1.0).contains(v))
            && self.activity.iter().all(|a| (0.0..=1.0).contains(a))
            && self
                .weights
                .iter()
                .flatten()
                .chain(&self.frequency)
                .all(|x| x.is_finite())
            && self.alpha.is_finite()
            && self.radius.is_finite()
            && self.radius >= 1.0;
        if ok {
            Ok(())
        } else {
            Err(crate::Error::CorruptState(
                "Kohonen arrays do not match their parameters".into(),
            ))
        }
    }
}

/// `ρ(i, j, r) = 1 − (|i − j| / ⌊r⌋)²` for `j − i` from `−(⌊r⌋−1)` to `⌊r⌋−1`.
fn rho_table(r: f32) -> Vec<f32> {
    let rr = (r.floor() as i64).max(1);
    (-(rr - 1)..rr)
        .map(|d| {
            let q = d.unsigned_abs() as f32 / rr as f32;
            1.0 - q * q
        })
        .collect()
}

impl KohonenLearner {
    pub fn new(params: KohonenParams, seed: u64) -> Result<KohonenLearner> {
        params.validate()?;
        let n = params.neurons;
        let diagonal: Vec<f32> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f32 / (n - 1) as f32)
            .collect();
        let mut values = vec![0.0; 4 * n];
        values[2 * n..3 * n].fill(params.initial_ahead_value);
        Ok(KohonenLearner {
            rng: rng_from_seed(seed),
            weights: [diagonal.clone(), diagonal.clone(), diagonal],
            frequency: vec![1.0 / n as f32; n],
            values,
            activity: vec![0.0; 4 * n],
            alpha: params.alpha_start,
            radius: params.radius_start,
            alpha_factor: KohonenParams::factor(params.alpha_half_life),
            radius_factor: KohonenParams::factor(params.radius_half_life),
            steps: 0,
            last_winner: None,
            work: StepWork::default(),
            scratch: vec![0.0; 2 * n],
            rho: rho_table(params.radius_start),
            rho_radius: params.radius_start.floor(),
            activity_rho: rho_table(params.activity_radius),
            params,
        })
    }

    pub fn params(&self) -> &KohonenParams {
        &self.params
    }

    pub fn neurons(&self) -> usize {
        self.params.neurons
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Weight vector `(L, A, R)` of neuron `i`.
    pub fn weight(&self, i: usize) -> [f32; 3] {
        [self.weights[0][i], self.weights[1][i], self.weights[2][i]]
    }

    pub fn state_values(&self) -> &[f32] {
        &self.values[..self.params.neurons]
    }

    /// Move values `(V_iL, V_iA, V_iR)` of neuron `i`.
    pub fn move_values(&self, i: usize) -> [f32; 3] {
        let n = self.params.neurons;
        [
            self.values[n + i],
            self.values[2 * n + i],
            self.values[3 * n + i],
        ]
    }

    /// All values, `[V_i | V_iL | V_iA | V_iR]`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// All activities, laid out like [`values`](Self::values).
    pub fn activities(&self) -> &[f32] {
        &self.activity
    }

    pub fn frequencies(&self) -> &[f32] {
        &self.frequency
    }

    /// The winner of the last step, if any.
    pub fn last_winner(&self) -> Option<usize> {
        self.last_winner
    }

    /// Entries touched by the last `act`.
    pub fn last_step_work(&self) -> StepWork {
        self.work
    }

    /// Closest neuron and conscience winner for `x` (step 2, before the frequencies learn).
    /// Ties go to the lowest index.
    pub fn winners(&mut self, x: [f32; 3]) -> (usize, usize) {
        let n = self.params.neurons;
        if self.scratch.len() != 2 * n {
            // A learner just loaded from a state file: rebuild the caches serde left out
            // (the weight ρ table follows the radius in `update_weights`).
            self.scratch = vec![0.0; 2 * n];
            self.activity_rho = rho_table(self.params.activity_radius);
        }
        let [wl, wa, wr] = &self.weights;
        let (dist, biased) = self.scratch.split_at_mut(n);
        kernels::distances(
            x,
            wl,
            wa,
            wr,
            &self.frequency,
            self.params.conscience_gamma,
            1.0 / n as f32,
            dist,
            biased,
        );
        (kernels::argmin(dist), kernels::argmin(biased))
    }

    /// Mean state value over the network, summed in fixed lanes.
    fn mean_state_value(&self) -> f32 {
        let n = self.params.neurons;
        kernels::sum(&self.values[..n]) / n as f32
    }

    /// The neighbourhood `|i − j| < ⌊r⌋` of `i` on the unwrapped chain as `lo..=hi`, and the
    /// offset into a [`rho_table`] of that radius at which `lo` falls.
    fn neighbourhood(i: usize, r: f32, n: usize) -> (usize, usize, usize) {
        let rr = (r.floor() as usize).max(1);
        let lo = i.saturating_sub(rr - 1);
        let hi = (i + rr - 1).min(n - 1);
        (lo, hi, lo + rr - 1 - i)
    }

    /// Step 3: negative decay, then the shift from the winner's state value; the activities'
    /// decay of step 6 runs in the same pass.
    fn update_values(&mut self, winner: usize) {
        let neg_factor = 1.0 - self.alpha / self.params.negative_decay_divisor;
        let raw = self.values[winner];
        let vi = if raw < 0.0 { raw * neg_factor } else { raw };
        let decay = self.params.activity_decay;
        if vi > 0.0 {
            let mean = self.mean_state_value();
            self.work.value_updates += self.params.neurons;
            kernels::values_away(
                &mut self.values,
                &mut self.activity,
                vi,
                mean,
                neg_factor,
                decay,
            );
        } else {
            // vi = 0 moves nothing but still decays: the same kernel with a zero shift.
            kernels::values_toward(&mut self.values, &mut self.activity, vi, neg_factor, decay);
        }
        self.work.value_updates += self.values.len();
    }

    /// Step 4.
    fn update_weights(&mut self, winner: usize, x: [f32; 3]) {
        let n = self.params.neurons;
        if self.radius.floor() != self.rho_radius {
            self.rho_radius = self.radius.floor();
            self.rho = rho_table(self.rho_radius);
        }
        let (lo, hi, off) = Self::neighbourhood(winner, self.radius, n);
        let rho = &self.rho[off..];
        for (w, xs) in self.weights.iter_mut().zip(x) {
            kernels::pull(&mut w[lo..=hi], rho, self.alpha, xs);
        }
        self.work.weight_updates += hi - lo + 1;
    }

    /// Step 5.
    fn choose_move(&mut self, winner: usize) -> Move {
        let p = move_probabilities(self.move_values(winner), self.params.move_offset);
        let u = unit_f64(&mut self.rng) as f32;
        if u < p[0] {
            Move::Left
        } else if u < p[0] + p[1] {
            Move::Ahead
        } else {
            Move::Right
        }
    }

    /// Step 6 (the decay of all activities already ran, fused into step 3).
    fn raise_activities(&mut self, winner: usize, mv: Move) {
        let n = self.params.neurons;
        let (lo, hi, off) = Self::neighbourhood(winner, self.params.activity_radius, n);
        let rho = &self.activity_rho[off..];
        kernels::raise(&mut self.activity[lo..=hi], rho);
        let block = (1 + mv.index()) * n;
        kernels::raise(&mut self.activity[block + lo..=block + hi], rho);
        self.work.activity_updates += 2 * (hi - lo + 1);
    }

    /// One step on an already scaled and masked input (steps 2–7).
    pub fn act_on(&mut self, x: [f32; 3]) -> Move {
        self.work = StepWork::default();
        let n = self.params.neurons;

        let (closest, winner) = self.winners(x);
        self.work.winner_scan = n;
        kernels::decay_frequencies(&mut self.frequency, self.params.conscience_beta);
        self.frequency[closest] += self.params.conscience_beta;
        self.work.frequency_updates = n;

        self.update_values(winner);
        self.update_weights(winner, x);
        let mv = self.choose_move(winner);
        self.raise_activities(winner, mv);

        self.alpha = (self.alpha * self.alpha_factor).max(self.params.alpha_floor);
        self.radius = (self.radius * self.radius_factor).max(self.params.radius_floor);
        self.steps += 1;
        self.last_winner = Some(winner);
        mv
    }

    /// Terminal update: every value toward `target` (±1) by its activity; activities cleared.
    fn reinforce(&mut self, target: f32) {
        for (v, a) in self.values.iter_mut().zip(self.activity.iter_mut()) {
            *v = (target * *a + (1.0 - *a) * *v).clamp(-1.0, 1.0);
            *a = 0.0;
        }
    }
}

impl Policy for KohonenLearner {
    fn act(&mut self, readings: &Readings) -> Move {
        self.act_on(scale_and_mask(readings))
    }

    fn outcome(&mut self, outcome: Outcome) {
        match outcome {
            Outcome::Nothing => {}
            Outcome::Capture => self.reinforce(1.0),
            Outcome::Collision => self.reinforce(-1.0),
        }
    }
}

/// The per-step scans over the whole network, compiled for SSE2, AVX2 and AVX-512 and chosen at
/// run time. Each lane does the same IEEE operations in the same order on every path, so the
/// results are bit-identical whichever runs.
mod kernels {
    use multiversion::multiversion;

    /// Lanes of the hand-split reductions: fixed, so sums and minima come out the same on every
    /// machine while the compiler is free to vectorise each lane.
    const LANES: usize = 16;

    /// Activities and frequencies that decay below this are set to exactly 0. Left alone they
    /// would pass through the subnormal floats, which cost about a hundred times a normal
    /// operation on x86; flushing them in the code (not with a CPU flag) keeps every machine's
    /// results identical. Their effect on any value is below 1e-30.
    const FLUSH_BELOW: f32 = 1e-30;

    #[inline(always)]
    fn flush(x: f32) -> f32 {
        if x < FLUSH_BELOW { 0.0 } else { x }
    }

    #[inline(always)]
    fn decay_negative(v: f32, factor: f32) -> f32 {
        if v < 0.0 { v * factor } else { v }
    }

    /// Manhattan distance of every neuron to `x`, and that distance less the conscience bias
    /// `γ(1/N − f_i)`.
    #[allow(clippy::too_many_arguments)]
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn distances(
        x: [f32; 3],
        wl: &[f32],
        wa: &[f32],
        wr: &[f32],
        f: &[f32],
        gamma: f32,
        inv_n: f32,
        dist: &mut [f32],
        biased: &mut [f32],
    ) {
        let n = dist.len();
        let (wl, wa, wr, f, biased) = (&wl[..n], &wa[..n], &wr[..n], &f[..n], &mut biased[..n]);
        for i in 0..n {
            let d = (x[0] - wl[i]).abs() + (x[1] - wa[i]).abs() + (x[2] - wr[i]).abs();
            dist[i] = d;
            biased[i] = d - gamma * (inv_n - f[i]);
        }
    }

    /// Index of the first minimum: each lane keeps its first minimum and its index (32-bit
    /// both, so they blend in one vector), then the lanes are merged, lowest index on ties.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn argmin(xs: &[f32]) -> usize {
        let mut best = [f32::INFINITY; LANES];
        let mut index = [0u32; LANES];
        let mut chunks = xs.chunks_exact(LANES);
        let mut base = 0u32;
        for chunk in &mut chunks {
            for k in 0..LANES {
                let better = chunk[k] < best[k];
                best[k] = if better { chunk[k] } else { best[k] };
                index[k] = if better { base + k as u32 } else { index[k] };
            }
            base += LANES as u32;
        }
        for (k, &x) in chunks.remainder().iter().enumerate() {
            if x < best[k] {
                best[k] = x;
                index[k] = base + k as u32;
            }
        }
        let mut k = 0;
        for lane in 1..LANES {
            if best[lane] < best[k] || (best[lane] == best[k] && index[lane] < index[k]) {
                k = lane;
            }
        }
        index[k] as usize
    }

    /// `w := αρ·x + (1 − αρ)·w` over one contiguous neighbourhood, `rho[j]` for `w[j]`.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn pull(w: &mut [f32], rho: &[f32], alpha: f32, x: f32) {
        let rho = &rho[..w.len()];
        for (w, &r) in w.iter_mut().zip(rho) {
            let ar = alpha * r;
            *w = ar * x + (1.0 - ar) * *w;
        }
    }

    /// `a := min(1, a + ρ)` over one contiguous neighbourhood.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn raise(a: &mut [f32], rho: &[f32]) {
        let rho = &rho[..a.len()];
        for (a, &r) in a.iter_mut().zip(rho) {
            *a = (*a + r).min(1.0);
        }
    }

    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn sum(xs: &[f32]) -> f32 {
        let mut lanes = [0.0f32; LANES];
        let mut chunks = xs.chunks_exact(LANES);
        for chunk in &mut chunks {
            for k in 0..LANES {
                lanes[k] += chunk[k];
            }
        }
        for (k, &x) in chunks.remainder().iter().enumerate() {
            lanes[k] += x;
        }
        lanes.iter().sum()
    }

    /// `f := f − βf`, flushed.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn decay_frequencies(f: &mut [f32], beta: f32) {
        for x in f {
            *x = flush(*x - beta * *x);
        }
    }

    /// Negative decay, then `V := |V_i|a·V_i + (1 − |V_i|a)·V` (toward a non-positive `V_i`),
    /// clamped; then `a := decay·a`, flushed.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn values_toward(values: &mut [f32], activity: &mut [f32], vi: f32, neg: f32, decay: f32) {
        let k = vi.abs();
        let activity = &mut activity[..values.len()];
        for (v, a) in values.iter_mut().zip(activity.iter_mut()) {
            let ka = k * *a;
            *v = (ka * vi + (1.0 - ka) * decay_negative(*v, neg)).clamp(-1.0, 1.0);
            *a = flush(*a * decay);
        }
    }

    /// Negative decay, then `V := −|V_i|a·V̄ + (1 + |V_i|a)·V` (away from the mean `V̄`, for a
    /// positive `V_i`), clamped; then `a := decay·a`, flushed.
    #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
    pub fn values_away(
        values: &mut [f32],
        activity: &mut [f32],
        vi: f32,
        mean: f32,
        neg: f32,
        decay: f32,
    ) {
        let k = vi.abs();
        let activity = &mut activity[..values.len()];
        for (v, a) in values.iter_mut().zip(activity.iter_mut()) {
            let ka = k * *a;
            *v = (-ka * mean + (1.0 + ka) * decay_negative(*v, neg)).clamp(-1.0, 1.0);
            *a = flush(*a * decay);
        }
    }
}
