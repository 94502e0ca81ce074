//! The Kohonen learner of Dekker & Piggott (1995), described in the project's own words in
//! `docs/algorithm.md`: what each step does, and the readings of the paper's garbled or silent
//! points as named switches of [`KohonenParams`] ([`ReadingPreset::Corrected`] by default,
//! [`ReadingPreset::Spec`] for the first restoration).
//!
//! A chain of N neurons (or a grid: [`Topology`]), each with a weight vector in the scaled
//! sensor cube, a state value and three move values, and matching activities. One step
//! ([`Policy::act`]) runs, in this order (fixed here and never changed):
//!
//! 1. **sense**: scale and mask the readings to `x = (L, A, R)`;
//! 2. **winner**: the closest neuron `c` (Manhattan) and the winner `i` with DeSieno's
//!    conscience (from the frequencies before or after they learn `c`: [`ConscienceTiming`]);
//! 3. **values**: one pass over all values: every negative value decays by `1 − α/30`, and the
//!    value shift from a state value moves every value by its own activity: toward `V_i` when
//!    it is negative, away from the mean `V̄` ([`MeanValue`]) when it is positive; clamped to
//!    `[−1, 1]`; the activities decay by 3/4 in the same pass. At
//!    [`ShiftTiming::BeforeMove`] the shift is this step's, from the winner's decayed `V_i`
//!    with the activities the previous steps left; at the after-move timings it is the
//!    previous step's shift, once its outcome came to nothing (so with the activities that
//!    include its own move), and this step's `V_i` and `V̄` wait for the outcome;
//! 4. **weights**: the winner's neighbourhood moves toward `x` by `αρ` ([`RhoShape`]);
//! 5. **move**: sampled from the winner's move values with the paper's `q`/`p` rule;
//! 6. **activities**: the winner's neighbourhood (radius 12) raises its state activity and
//!    that of the move just chosen ([`ActivityRule`], with its own [`RhoShape`]);
//! 7. α and r shrink one tick toward their floors (if the [`DecayClock`] counts steps).
//!
//! The outcome of the move ([`Policy::outcome`]) then credits a capture (`V → +1` by `a`) or a
//! collision (`V → −1` by `a`) with the activities of step 6, which include the move just
//! taken, and clears all activities (dropping a pending shift, or first running it at
//! [`ShiftTiming::AfterMoveAndTerminal`]); a capture ticks the [`DecayClock::Captures`] clock.
//!
//! Every step touches the same number of entries whatever the history (see
//! [`KohonenLearner::last_step_work`]).
//!
//! One concern a file: `readings.rs` the reading switches and presets, `params.rs` the
//! constants, `presets.rs` what each preset sets, `topology.rs` the chain or grid and its
//! neighbourhoods, `step.rs` one step (steps 2 and 4–7) and its outcome, `values.rs` the value
//! updates (step 3 and the terminal credit), `kernels.rs` the scans over the whole network,
//! `variants.rs` the further-work variants; this file the learner's state.
//!
//! [`Policy::act`]: crate::Policy::act
//! [`Policy::outcome`]: crate::Policy::outcome

use serde::{Deserialize, Serialize};
use sim_world::Move;
use sim_world::rng::{KohonavRng, rng_from_seed};

use crate::Result;

mod kernels;
mod params;
mod presets;
mod readings;
mod step;
mod topology;
mod values;
mod variants;

pub use params::KohonenParams;
pub use readings::{
    ActivityRule, CORRECTED_ALPHA_HALF_LIFE, CORRECTED_RADIUS_HALF_LIFE, ConscienceTiming,
    DecayClock, MeanValue, ReadingPreset, RhoShape, SPEC_ALPHA_HALF_LIFE, SPEC_RADIUS_HALF_LIFE,
    ShiftTiming,
};
pub use step::{move_probabilities, pick_move};
pub use topology::{GridInit, GridRadii, KOHONEN_2D, Topology, grid_disc_size};
pub use variants::{DitherPenalty, HeadingMemory, Masking, VariantState};

/// Entries one step read or wrote, by kind; the total is independent of history.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepWork {
    pub winner_scan: usize,
    pub frequency_updates: usize,
    pub value_updates: usize,
    pub weight_updates: usize,
    pub activity_updates: usize,
    /// The dithering penalty's pass over the values, on a step that earned one.
    #[serde(default)]
    pub penalty_updates: usize,
}

impl StepWork {
    pub fn total(&self) -> usize {
        self.winner_scan
            + self.frequency_updates
            + self.value_updates
            + self.weight_updates
            + self.activity_updates
            + self.penalty_updates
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
    /// `(V_i, V̄)` of a shift that runs once the step's outcome is known
    /// ([`ShiftTiming::AfterMove`]).
    #[serde(default)]
    pending_shift: Option<(f32, f32)>,
    /// The move of the last `act`, for the variants' part of its outcome.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    last_move: Option<Move>,
    /// Not written while default, so a learner without the variants saves what it did before.
    #[serde(default, skip_serializing_if = "VariantState::is_default")]
    variant: VariantState,
    #[serde(skip)]
    work: StepWork,
    /// Distances and biased distances of the winner scan, 2N long; no allocation per step.
    /// This and the ρ tables are caches, not state: left out of a saved state and rebuilt on
    /// the first step after loading (see [`KohonenLearner::winners`]).
    #[serde(skip)]
    scratch: Vec<f32>,
    /// `ρ` at the current weight radius, and at `r_a` ([`Topology::rho_table`]).
    #[serde(skip)]
    rho: Vec<f32>,
    #[serde(skip)]
    rho_radius: f32,
    #[serde(skip)]
    activity_rho: Vec<f32>,
    /// The map radii of the two tables ([`Topology::map_radius`]), kept with them.
    #[serde(skip)]
    rho_map_radius: usize,
    #[serde(skip)]
    activity_map_radius: usize,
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
            && self
                .pending_shift
                .is_none_or(|(v, m)| v.is_finite() && m.is_finite())
            && self.alpha.is_finite()
            && self.radius.is_finite()
            // r only shrinks from its start: a larger one is damage (and would size ρ tables).
            && (1.0..=self.params.radius_start).contains(&self.radius)
            && self.variant.is_consistent();
        if ok {
            Ok(())
        } else {
            Err(crate::Error::CorruptState(
                "Kohonen arrays do not match their parameters".into(),
            ))
        }
    }
}

impl KohonenLearner {
    pub fn new(params: KohonenParams, seed: u64) -> Result<KohonenLearner> {
        params.validate()?;
        let n = params.neurons;
        let topology = params.topology;
        let weights = topology.grid_weights().unwrap_or_else(|| {
            let diagonal: Vec<f32> = (0..n)
                .map(|i| -1.0 + 2.0 * i as f32 / (n - 1) as f32)
                .collect();
            [diagonal.clone(), diagonal.clone(), diagonal]
        });
        let mut values = vec![0.0; 4 * n];
        values[2 * n..3 * n].fill(params.initial_ahead_value);
        Ok(KohonenLearner {
            rng: rng_from_seed(seed),
            weights,
            frequency: vec![1.0 / n as f32; n],
            values,
            activity: vec![0.0; 4 * n],
            alpha: params.alpha_start,
            radius: params.radius_start,
            alpha_factor: KohonenParams::factor(params.alpha_half_life),
            radius_factor: KohonenParams::factor(params.radius_half_life),
            steps: 0,
            last_winner: None,
            pending_shift: None,
            last_move: None,
            variant: VariantState::default(),
            work: StepWork::default(),
            scratch: vec![0.0; 2 * n],
            rho: topology.rho_table(params.radius_start, params.rho_weight),
            rho_radius: params.radius_start.floor(),
            activity_rho: topology.rho_table(params.activity_radius, params.rho_activity),
            rho_map_radius: topology.map_radius(params.radius_start),
            activity_map_radius: topology.map_radius(params.activity_radius),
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

    /// All values, `[V_i | V_iL | V_iA | V_iR]`. At the after-move timings the last step's
    /// shift, if pending, is not in them yet: it runs in the next step's pass.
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
}
