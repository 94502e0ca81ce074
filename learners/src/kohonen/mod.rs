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

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Readings};

use crate::error::check;
use crate::{Policy, Result};

mod variants;
pub use variants::{DitherPenalty, HeadingMemory, Masking, VariantState};

/// Shape of the neighbourhood function `ρ(i, j, r)` for `d = |i − j| < ⌊r⌋`. The paper's formula
/// (§5) is garbled in print; its words, "equal to 1 if i = j, decreasing as |i − j| increases,
/// down to 0 when |i − j| = r", fit both (docs/algorithm.md, "ρ").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RhoShape {
    /// `1 − (d/⌊r⌋)²`: flat near the winner, steep at the edge (the `spec` reading).
    OneMinusSquare,
    /// `(1 − d/⌊r⌋)²`: peaked at the winner, flat at the edge.
    SquareOfOneMinus,
}

impl RhoShape {
    pub const ALL: [RhoShape; 2] = [RhoShape::OneMinusSquare, RhoShape::SquareOfOneMinus];

    /// `ρ` at offset `d` from the winner for the integer radius `rr = ⌊r⌋ ≥ 1`; 0 from `rr` on.
    pub fn rho(self, d: usize, rr: usize) -> f32 {
        self.rho_at(d as f32, rr)
    }

    /// `ρ` at a distance `d` on the map that need not be whole (the grid's Euclidean distance);
    /// for a whole `d` exactly [`RhoShape::rho`].
    pub fn rho_at(self, d: f32, rr: usize) -> f32 {
        if d >= rr as f32 {
            return 0.0;
        }
        let q = d / rr as f32;
        match self {
            RhoShape::OneMinusSquare => 1.0 - q * q,
            RhoShape::SquareOfOneMinus => (1.0 - q) * (1.0 - q),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            RhoShape::OneMinusSquare => "one_minus_square",
            RhoShape::SquareOfOneMinus => "square_of_one_minus",
        }
    }
}

/// How the winner's neighbourhood raises its activities (§4 prose: the winner's activity is
/// "set to 1, and activities in a neighbourhood ... set to lesser values"; §5 prints a garbled
/// `max(1, A + ρ)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActivityRule {
    /// `a := min(1, a + ρ)` (§5 with the cap that makes the winner 1; the `spec` reading).
    AddCapped,
    /// `a := max(a, ρ)` (§4: set to ρ unless already higher).
    Max,
}

impl ActivityRule {
    pub const ALL: [ActivityRule; 2] = [ActivityRule::AddCapped, ActivityRule::Max];

    pub fn apply(self, a: f32, rho: f32) -> f32 {
        match self {
            ActivityRule::AddCapped => (a + rho).min(1.0),
            ActivityRule::Max => a.max(rho),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ActivityRule::AddCapped => "add_capped",
            ActivityRule::Max => "max",
        }
    }
}

/// When the value shift from the winner's state value `V_i` runs (§5 says only "we also update
/// values based on the perceived value V_i of the current sensor state", beside the updates on
/// capture and collision).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftTiming {
    /// At the start of the step, with the activities the previous steps left: the current
    /// state judges the states and moves that led to it (the `spec` reading's order).
    BeforeMove,
    /// After the move is chosen and the activities raised, once the step's outcome is known,
    /// and only when it was neither a capture nor a collision (those credit instead).
    AfterMove,
    /// As `AfterMove`, and also on a capture or collision step, before the terminal credit.
    AfterMoveAndTerminal,
}

impl ShiftTiming {
    pub const ALL: [ShiftTiming; 3] = [
        ShiftTiming::BeforeMove,
        ShiftTiming::AfterMove,
        ShiftTiming::AfterMoveAndTerminal,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ShiftTiming::BeforeMove => "before_move",
            ShiftTiming::AfterMove => "after_move",
            ShiftTiming::AfterMoveAndTerminal => "after_move_and_terminal",
        }
    }
}

/// Which mean the positive shift moves values away from ("using V̄ as an estimate of the
/// average value over the network").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanValue {
    /// The mean of the N state values `V_i`, before the step's updates.
    StateValues,
    /// The mean of all 4N values, state and move.
    AllValues,
}

impl MeanValue {
    pub const ALL: [MeanValue; 2] = [MeanValue::StateValues, MeanValue::AllValues];

    pub fn name(self) -> &'static str {
        match self {
            MeanValue::StateValues => "state_values",
            MeanValue::AllValues => "all_values",
        }
    }
}

/// Which frequencies the conscience bias uses ("at each training step, we first find the
/// weight vector closest to the data point, and update f").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConscienceTiming {
    /// The frequencies before this step's update (one pass; the `spec` reading).
    OldFrequencies,
    /// The frequencies after the closest neuron has been counted.
    NewFrequencies,
}

impl ConscienceTiming {
    pub const ALL: [ConscienceTiming; 2] = [
        ConscienceTiming::OldFrequencies,
        ConscienceTiming::NewFrequencies,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ConscienceTiming::OldFrequencies => "old_frequencies",
            ConscienceTiming::NewFrequencies => "new_frequencies",
        }
    }
}

/// What α and r decay with ("decreases with time"): half-lives count ticks of this clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DecayClock {
    /// One tick per step.
    Steps,
    /// One tick per captured target.
    Captures,
}

impl DecayClock {
    pub const ALL: [DecayClock; 2] = [DecayClock::Steps, DecayClock::Captures];

    pub fn name(self) -> &'static str {
        match self {
            DecayClock::Steps => "steps",
            DecayClock::Captures => "captures",
        }
    }
}

macro_rules! from_name {
    ($($t:ty),*) => {$(
        impl std::str::FromStr for $t {
            type Err = crate::Error;
            fn from_str(s: &str) -> Result<Self> {
                let s = s.replace('-', "_");
                <$t>::ALL.into_iter().find(|v| v.name() == s).ok_or_else(|| {
                    crate::Error::UnknownSwitchValue {
                        switch: stringify!($t),
                        value: s.to_string(),
                        choices: <$t>::ALL.map(|v| v.name()).join(", "),
                    }
                })
            }
        }
    )*};
}
from_name!(
    RhoShape,
    ActivityRule,
    ShiftTiming,
    MeanValue,
    ConscienceTiming,
    DecayClock
);

/// How the neurons are arranged: what "distance on the map" `d` means for both neighbourhoods
/// (docs/algorithm.md, "The two-dimensional map"). Neither arrangement wraps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Topology {
    /// The paper's chain: `d = |i − j|`.
    #[default]
    Chain,
    /// A `side × side` grid, neuron `i` at column `i mod side`, row `i div side`; `d` is the
    /// Euclidean distance between grid points. The paper's radii `r` and `r_a` (chain units)
    /// become grid radii by `radii`.
    Grid {
        side: usize,
        init: GridInit,
        radii: GridRadii,
    },
}

/// Where the grid's weights start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridInit {
    /// Across the sensor cube's diagonal plane `A = (L + R)/2`: column x sets L and row y sets
    /// R, each from −1 to 1, so the grid's diagonal is the chain's diagonal.
    Plane,
    /// The paper's chain folded row by row (boustrophedon): every weight where the chain has
    /// it, on the main diagonal; row neighbours are chain neighbours, and column neighbours at
    /// most 31 apart on the chain, inside its starting neighbourhood (r = 32).
    Snake,
}

/// What the chain's radii `r` and `r_a` mean on the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridRadii {
    /// The grid radius whose disc holds the number of neurons nearest the chain's `2⌊r⌋ − 1`
    /// (ties to the larger): r = 32, 6 and r_a = 12 become 5, 2 and 3 (69, 9 and 25 neurons,
    /// for the chain's 63, 11 and 23).
    SameNeurons,
    /// The chain's `⌊r⌋` as the grid distance (r_a = 12 then raises nearly every neuron).
    SameDistance,
}

/// The 16 × 16 map of policy `kohonen-2d`: the folded chain, chosen over the plane on seed 2
/// (docs/algorithm.md, "The two-dimensional map").
pub const KOHONEN_2D: Topology = Topology::Grid {
    side: 16,
    init: GridInit::Snake,
    radii: GridRadii::SameNeurons,
};

/// Grid points `(dx, dy)` with `dx² + dy² < rr²`: the neurons of an uncut grid neighbourhood.
pub fn grid_disc_size(rr: usize) -> usize {
    let rr = rr.max(1);
    (0..rr)
        .map(|dy| {
            let h = grid_half_width(rr, dy);
            if dy == 0 { 2 * h + 1 } else { 2 * (2 * h + 1) }
        })
        .sum()
}

/// The largest `k` with `k² + dy² < rr²`, for `dy < rr`: the half-width of the disc's row `dy`
/// (integers only, so every machine cuts the same disc).
fn grid_half_width(rr: usize, dy: usize) -> usize {
    let mut k = 0;
    while (k + 1) * (k + 1) + dy * dy < rr * rr {
        k += 1;
    }
    k
}

impl Topology {
    pub fn is_chain(&self) -> bool {
        *self == Topology::Chain
    }

    /// The distance on the map between neurons `i` and `j`.
    pub fn distance(self, i: usize, j: usize) -> f32 {
        match self {
            Topology::Chain => i.abs_diff(j) as f32,
            Topology::Grid { side, .. } => {
                let (dx, dy) = ((i % side).abs_diff(j % side), (i / side).abs_diff(j / side));
                ((dx * dx + dy * dy) as f32).sqrt()
            }
        }
    }

    /// The integer radius `R` the neighbourhood of chain radius `r` has on this map: on the
    /// chain its own `⌊r⌋`, at least 1; on the grid by [`GridRadii`].
    pub fn map_radius(self, r: f32) -> usize {
        let rr = (r.floor() as usize).max(1);
        match self {
            Topology::Chain
            | Topology::Grid {
                radii: GridRadii::SameDistance,
                ..
            } => rr,
            Topology::Grid {
                radii: GridRadii::SameNeurons,
                ..
            } => {
                let want = 2 * rr - 1;
                let mut g = 1;
                while grid_disc_size(g) < want {
                    g += 1;
                }
                // grid_disc_size(g) ≥ want > grid_disc_size(g − 1): the nearer, ties to g.
                if g > 1 && want - grid_disc_size(g - 1) < grid_disc_size(g) - want {
                    g - 1
                } else {
                    g
                }
            }
        }
    }

    /// `ρ` of `shape` over the neighbourhood of chain radius `r`, indexed as
    /// [`Topology::for_each_span`] expects: on the chain for offsets `−(⌊r⌋−1)..=⌊r⌋−1`; on the
    /// grid for the `(2R−1)²` offsets of the square around the disc of radius `R`, row by row.
    fn rho_table(self, r: f32, shape: RhoShape) -> Vec<f32> {
        match self {
            Topology::Chain => rho_table(r, shape),
            Topology::Grid { .. } => {
                let rr = self.map_radius(r) as i64;
                let mut t = Vec::with_capacity(((2 * rr - 1) * (2 * rr - 1)) as usize);
                for dy in -(rr - 1)..rr {
                    for dx in -(rr - 1)..rr {
                        let d = ((dx * dx + dy * dy) as f32).sqrt();
                        t.push(shape.rho_at(d, rr as usize));
                    }
                }
                t
            }
        }
    }

    /// Calls `f(lo, hi, off)` for each contiguous run `lo..=hi` of neuron indices in the
    /// neighbourhood of `i` of map radius `rr` ([`Topology::map_radius`], cut at the map's
    /// edges), `off` being where `lo` falls in [`Topology::rho_table`]: one run on the chain,
    /// one per grid row on the grid.
    fn for_each_span(self, i: usize, rr: usize, n: usize, mut f: impl FnMut(usize, usize, usize)) {
        match self {
            Topology::Chain => {
                let (lo, hi, off) = KohonenLearner::neighbourhood(i, rr as f32, n);
                f(lo, hi, off);
            }
            Topology::Grid { side, .. } => {
                let width = 2 * rr - 1;
                let (x, y) = (i % side, i / side);
                for row in y.saturating_sub(rr - 1)..=(y + rr - 1).min(side - 1) {
                    let h = grid_half_width(rr, row.abs_diff(y));
                    let (x_lo, x_hi) = (x.saturating_sub(h), (x + h).min(side - 1));
                    let off = (row + rr - 1 - y) * width + (x_lo + rr - 1 - x);
                    f(row * side + x_lo, row * side + x_hi, off);
                }
            }
        }
    }

    /// The grid's starting weights, one array per sensor (`None` for the chain).
    fn grid_weights(self) -> Option<[Vec<f32>; 3]> {
        let Topology::Grid { side, init, .. } = self else {
            return None;
        };
        let n = side * side;
        let step = |k: usize, of: usize| -1.0 + 2.0 * k as f32 / (of - 1) as f32;
        let weight = |i: usize| {
            let (x, y) = (i % side, i / side);
            match init {
                GridInit::Plane => {
                    let (u, v) = (step(x, side), step(y, side));
                    [u, 0.5 * (u + v), v]
                }
                GridInit::Snake => {
                    let along = if y % 2 == 0 { x } else { side - 1 - x };
                    [step(y * side + along, n); 3]
                }
            }
        };
        Some([0, 1, 2].map(|k| (0..n).map(|i| weight(i)[k]).collect()))
    }
}

/// Every constant of the learner, and the readings of what the paper leaves open.
/// `Default` is [`ReadingPreset::Corrected`]; the constants the paper prints are the same in
/// every preset.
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
    // The readings of what the paper leaves garbled or unsaid (docs/algorithm.md). A state file
    // written before these existed was written under the `spec` reading, so that is what a
    // missing field means.
    /// `ρ` of the weight update.
    #[serde(default = "spec_rho")]
    pub rho_weight: RhoShape,
    /// `ρ` of the activity update.
    #[serde(default = "spec_rho")]
    pub rho_activity: RhoShape,
    #[serde(default = "spec_activity_rule")]
    pub activity_rule: ActivityRule,
    #[serde(default = "spec_shift_timing")]
    pub shift_timing: ShiftTiming,
    #[serde(default = "spec_mean_value")]
    pub mean_value: MeanValue,
    #[serde(default = "spec_conscience")]
    pub conscience: ConscienceTiming,
    /// The clock of the α and r half-lives.
    #[serde(default = "spec_decay_clock")]
    pub decay_clock: DecayClock,
    /// Set weights within ±1e-30 to 0. Not a reading: arithmetic. A masked sensor's input is
    /// 0, and with α high (the corrected half-life) the repeated pulls toward it take weights
    /// into the subnormal floats, which made every later winner scan cost 1.6× as much. Off in
    /// the `spec` preset, whose results were measured without it.
    #[serde(default)]
    pub flush_weights: bool,
    /// Chain (the paper's) or grid. Not written for the chain, so a chain's state file is what
    /// it was before the grid existed, and an older file loads as a chain.
    #[serde(default, skip_serializing_if = "Topology::is_chain")]
    pub topology: Topology,
    // The further-work variants (docs/algorithm.md, "Variants"); off in every preset, and not
    // written when off, for the same reason.
    /// Penalise dithering (`kohonen-dither`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dither: Option<DitherPenalty>,
    /// Masking of walls beside a target: the paper's, none, or learned (`kohonen-gate`).
    #[serde(default, skip_serializing_if = "Masking::is_imposed")]
    pub masking: Masking,
}

fn spec_rho() -> RhoShape {
    RhoShape::OneMinusSquare
}
fn spec_activity_rule() -> ActivityRule {
    ActivityRule::AddCapped
}
fn spec_shift_timing() -> ShiftTiming {
    ShiftTiming::BeforeMove
}
fn spec_mean_value() -> MeanValue {
    MeanValue::StateValues
}
fn spec_conscience() -> ConscienceTiming {
    ConscienceTiming::OldFrequencies
}
fn spec_decay_clock() -> DecayClock {
    DecayClock::Steps
}

/// Named sets of readings (`--reading`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReadingPreset {
    /// The first restoration of the garbled formulas, with the half-lives of the first calibration (α 1600, r 400 steps):
    /// kohonav's behaviour before the reproduction study, kept so its results stay reproducible.
    Spec,
    /// The reading that best reproduces Figure 5 among those the text admits (the default).
    Corrected,
}

impl ReadingPreset {
    pub const ALL: [ReadingPreset; 2] = [ReadingPreset::Spec, ReadingPreset::Corrected];

    pub fn name(self) -> &'static str {
        match self {
            ReadingPreset::Spec => "spec",
            ReadingPreset::Corrected => "corrected",
        }
    }
}

from_name!(ReadingPreset);

/// Half-lives of the `spec` preset (the first calibration, README "Calibration").
pub const SPEC_ALPHA_HALF_LIFE: f32 = 1600.0;
pub const SPEC_RADIUS_HALF_LIFE: f32 = 400.0;
/// Half-lives of the `corrected` preset (the reading study).
pub const CORRECTED_ALPHA_HALF_LIFE: f32 = 6400.0;
pub const CORRECTED_RADIUS_HALF_LIFE: f32 = 50.0;

impl Default for KohonenParams {
    /// The default reading, [`ReadingPreset::Corrected`].
    fn default() -> Self {
        KohonenParams::preset(ReadingPreset::Corrected)
    }
}

impl KohonenParams {
    /// The paper's constants under the readings of `preset`.
    pub fn preset(preset: ReadingPreset) -> KohonenParams {
        let spec = KohonenParams {
            neurons: 256,
            alpha_start: 1.0,
            alpha_floor: 1.0 / 32.0,
            alpha_half_life: SPEC_ALPHA_HALF_LIFE,
            radius_start: 32.0,
            radius_floor: 6.0,
            radius_half_life: SPEC_RADIUS_HALF_LIFE,
            activity_radius: 12.0,
            activity_decay: 0.75,
            conscience_beta: 1.0 / 1024.0,
            conscience_gamma: 8.0,
            move_offset: 0.03,
            negative_decay_divisor: 30.0,
            initial_ahead_value: 0.5,
            rho_weight: spec_rho(),
            rho_activity: spec_rho(),
            activity_rule: spec_activity_rule(),
            shift_timing: spec_shift_timing(),
            mean_value: spec_mean_value(),
            conscience: spec_conscience(),
            decay_clock: spec_decay_clock(),
            flush_weights: false,
            topology: Topology::Chain,
            dither: None,
            masking: Masking::Imposed,
        };
        match preset {
            ReadingPreset::Spec => spec,
            // Chosen by `kohonav study readings` on seed 1, confirmed on seed 2
            // (docs/algorithm.md, "Evidence").
            ReadingPreset::Corrected => KohonenParams {
                rho_weight: RhoShape::SquareOfOneMinus,
                rho_activity: RhoShape::SquareOfOneMinus,
                activity_rule: ActivityRule::Max,
                shift_timing: ShiftTiming::AfterMove,
                mean_value: MeanValue::AllValues,
                alpha_half_life: CORRECTED_ALPHA_HALF_LIFE,
                radius_half_life: CORRECTED_RADIUS_HALF_LIFE,
                flush_weights: true,
                ..spec
            },
        }
    }

    /// The preset whose readings and half-lives these are, if any, on whichever topology.
    /// The variants' switches do not count: a variant runs under a reading like any learner.
    pub fn preset_name(&self) -> Option<&'static str> {
        let reading = KohonenParams {
            dither: None,
            masking: Masking::Imposed,
            ..self.clone()
        };
        ReadingPreset::ALL
            .into_iter()
            .find(|&p| {
                KohonenParams {
                    topology: self.topology,
                    ..KohonenParams::preset(p)
                } == reading
            })
            .map(ReadingPreset::name)
    }

    /// These parameters on another topology.
    pub fn with_topology(&self, topology: Topology) -> KohonenParams {
        KohonenParams {
            topology,
            ..self.clone()
        }
    }

    /// The variants' switches, `name=value` each, or "" when none is on.
    pub fn variants(&self) -> String {
        let mut out = Vec::new();
        if let Some(d) = self.dither {
            out.push(format!(
                "dither_strength={} dither_warmup_steps={}",
                d.strength, d.warmup_steps
            ));
        }
        match self.masking {
            Masking::Imposed => {}
            Masking::Unmasked => out.push(format!("masking={}", self.masking.name())),
            Masking::Learned { rate } => {
                out.push(format!("masking={} gate_rate={rate}", self.masking.name()))
            }
        }
        out.join(" ")
    }

    /// The readings, one `name=value` each, for tables and logs.
    pub fn readings(&self) -> String {
        format!(
            "rho_weight={} rho_activity={} activity_rule={} shift_timing={} mean_value={} conscience={} decay_clock={} alpha_half_life={} radius_half_life={}",
            self.rho_weight.name(),
            self.rho_activity.name(),
            self.activity_rule.name(),
            self.shift_timing.name(),
            self.mean_value.name(),
            self.conscience.name(),
            self.decay_clock.name(),
            self.alpha_half_life,
            self.radius_half_life
        )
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
        )?;
        if let Topology::Grid { side, .. } = self.topology {
            check("topology.side", side as f64, 2.0, 256.0)?;
            if side * side != self.neurons {
                return Err(crate::Error::InvalidParam {
                    name: "topology.side",
                    value: side as f64,
                    why: "side × side must equal neurons",
                });
            }
            // A disc wider than the grid holds nothing more; the bound keeps its ρ tables small.
            let most = 2.0 * self.neurons as f64;
            check("radius_start", self.radius_start.into(), 1.0, most)?;
            check("activity_radius", self.activity_radius.into(), 1.0, most)?;
        }
        if let Some(d) = &self.dither {
            d.validate()?;
        }
        self.masking.validate()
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

/// The move that a uniform draw `u` in `[0, 1)` picks from the probabilities `p` of
/// (LEFT, AHEAD, RIGHT): LEFT below `p_L`, AHEAD below `p_L + p_A`, RIGHT above.
pub fn pick_move(p: [f32; 3], u: f32) -> Move {
    if u < p[0] {
        Move::Left
    } else if u < p[0] + p[1] {
        Move::Ahead
    } else {
        Move::Right
    }
}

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

/// `ρ(i, j, r)` of `shape` for `j − i` from `−(⌊r⌋−1)` to `⌊r⌋−1`.
fn rho_table(r: f32, shape: RhoShape) -> Vec<f32> {
    let rr = (r.floor() as i64).max(1);
    (-(rr - 1)..rr)
        .map(|d| shape.rho(d.unsigned_abs() as usize, rr as usize))
        .collect()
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

    /// Closest neuron and conscience winner for `x` (step 2, before the frequencies learn).
    /// Ties go to the lowest index.
    pub fn winners(&mut self, x: [f32; 3]) -> (usize, usize) {
        let n = self.params.neurons;
        if self.scratch.len() != 2 * n {
            // A learner just loaded from a state file: rebuild the caches serde left out
            // (the weight ρ table follows the radius in `update_weights`).
            self.scratch = vec![0.0; 2 * n];
            let (topology, r_a) = (self.params.topology, self.params.activity_radius);
            self.activity_rho = topology.rho_table(r_a, self.params.rho_activity);
            self.activity_map_radius = topology.map_radius(r_a);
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

    /// The mean `V̄` of [`MeanValue`] over the values as they are now, summed in fixed lanes
    /// (the after-move pass sums the same values in its own lanes).
    pub fn mean_value(&self) -> f32 {
        let n = self.params.neurons;
        match self.params.mean_value {
            MeanValue::StateValues => kernels::sum(&self.values[..n]) / n as f32,
            MeanValue::AllValues => kernels::sum(&self.values) / self.values.len() as f32,
        }
    }

    /// Entries read to compute `V̄`.
    fn mean_work(&self) -> usize {
        match self.params.mean_value {
            MeanValue::StateValues => self.params.neurons,
            MeanValue::AllValues => self.values.len(),
        }
    }

    /// The neighbourhood `|i − j| < ⌊r⌋` of `i` on the unwrapped chain as `lo..=hi`, and the
    /// offset into a [`rho_table`] of that radius at which `lo` falls.
    fn neighbourhood(i: usize, r: f32, n: usize) -> (usize, usize, usize) {
        let rr = (r.floor() as usize).max(1);
        let lo = i.saturating_sub(rr - 1);
        let hi = (i + rr - 1).min(n - 1);
        (lo, hi, lo + rr - 1 - i)
    }

    /// Step 3: negative decay, then (at [`ShiftTiming::BeforeMove`]) the shift from the winner's
    /// state value; the activities' decay of step 6 runs in the same pass. At the later timings
    /// the shift's `V_i` and `V̄` are kept for after the move ([`Self::shift_after_move`]).
    fn update_values(&mut self, winner: usize) {
        let neg_factor = 1.0 - self.alpha / self.params.negative_decay_divisor;
        let decay = self.params.activity_decay;
        if self.params.shift_timing != ShiftTiming::BeforeMove {
            self.shift_and_decay(winner, neg_factor, decay);
            return;
        }
        let raw = self.values[winner];
        let vi = if raw < 0.0 { raw * neg_factor } else { raw };
        if vi > 0.0 {
            let mean = self.mean_value();
            self.work.value_updates += self.mean_work();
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

    /// Step 3 at the after-move timings: the last step's shift, if its outcome left one pending,
    /// then this step's negative and activity decay, in one pass that also sums `V̄` (the values
    /// as the last step left them, as at [`ShiftTiming::BeforeMove`]). Doing the last shift here
    /// rather than at its outcome saves a pass over the network; the arithmetic, and its order,
    /// is the same.
    fn shift_and_decay(&mut self, winner: usize, neg: f32, decay: f32) {
        let n = self.params.neurons;
        // The shift as `v := k·a·c + (1 + s·k·a)·v`: toward `V_i` (c = V_i, s = −1) or away
        // from `V̄` (c = −V̄, s = +1); k = 0 shifts nothing.
        let (k, c, s) = match self.pending_shift.take() {
            Some((vi, mean)) if vi > 0.0 => (vi.abs(), -mean, 1.0),
            Some((vi, _)) => (vi.abs(), vi, -1.0),
            None => (0.0, 0.0, -1.0),
        };
        let ka = k * self.activity[winner];
        let shifted = (ka * c + (1.0 + s * ka) * self.values[winner]).clamp(-1.0, 1.0);
        let vi = kernels::decay_negative_flushed(shifted, neg);
        // The sum comes from the same pass.
        let (values, activity) = (&mut self.values, &mut self.activity);
        let mean = match self.params.mean_value {
            MeanValue::AllValues => {
                let sum = kernels::shift_then_decay(values, activity, k, c, s, neg, decay);
                sum / values.len() as f32
            }
            MeanValue::StateValues => {
                let (sv, mv) = values.split_at_mut(n);
                let (sa, ma) = activity.split_at_mut(n);
                let sum = kernels::shift_then_decay(sv, sa, k, c, s, neg, decay);
                kernels::shift_then_decay(mv, ma, k, c, s, neg, decay);
                sum / n as f32
            }
        };
        self.pending_shift = Some((vi, mean));
        self.work.value_updates += self.values.len();
    }

    /// The step's outcome decides its pending shift: it waits for the next step's pass after
    /// nothing happened; a capture or collision credits instead, and drops it unless the timing
    /// is [`ShiftTiming::AfterMoveAndTerminal`] (then it runs now, before the credit).
    fn shift_after_move(&mut self, outcome: Outcome) {
        if outcome == Outcome::Nothing {
            return;
        }
        let Some((vi, mean)) = self.pending_shift.take() else {
            return;
        };
        if self.params.shift_timing == ShiftTiming::AfterMoveAndTerminal {
            if vi > 0.0 {
                kernels::values_away(&mut self.values, &mut self.activity, vi, mean, 1.0, 1.0);
            } else {
                kernels::values_toward(&mut self.values, &mut self.activity, vi, 1.0, 1.0);
            }
            self.work.value_updates += self.values.len();
        }
    }

    /// Step 4.
    fn update_weights(&mut self, winner: usize, x: [f32; 3]) {
        let n = self.params.neurons;
        let topology = self.params.topology;
        if self.radius.floor() != self.rho_radius {
            self.rho_radius = self.radius.floor();
            self.rho = topology.rho_table(self.rho_radius, self.params.rho_weight);
            self.rho_map_radius = topology.map_radius(self.rho_radius);
        }
        let flush = if self.params.flush_weights {
            kernels::FLUSH_BELOW
        } else {
            0.0
        };
        let (rho, weights, alpha) = (&self.rho, &mut self.weights, self.alpha);
        let mut touched = 0;
        topology.for_each_span(winner, self.rho_map_radius, n, |lo, hi, off| {
            for (w, xs) in weights.iter_mut().zip(x) {
                kernels::pull(&mut w[lo..=hi], &rho[off..], alpha, xs, flush);
            }
            touched += hi - lo + 1;
        });
        self.work.weight_updates += touched;
    }

    /// Step 5.
    fn choose_move(&mut self, winner: usize) -> Move {
        let p = move_probabilities(self.move_values(winner), self.params.move_offset);
        pick_move(p, unit_f64(&mut self.rng) as f32)
    }

    /// Step 6 (the decay of all activities already ran, fused into step 3).
    fn raise_activities(&mut self, winner: usize, mv: Move) {
        let n = self.params.neurons;
        let block = (1 + mv.index()) * n;
        let (rule, table, activity) = (
            self.params.activity_rule,
            &self.activity_rho,
            &mut self.activity,
        );
        let mut touched = 0;
        let rr = self.activity_map_radius;
        self.params
            .topology
            .for_each_span(winner, rr, n, |lo, hi, off| {
                let rho = &table[off..];
                match rule {
                    ActivityRule::AddCapped => {
                        kernels::raise(&mut activity[lo..=hi], rho);
                        kernels::raise(&mut activity[block + lo..=block + hi], rho);
                    }
                    ActivityRule::Max => {
                        kernels::raise_max(&mut activity[lo..=hi], rho);
                        kernels::raise_max(&mut activity[block + lo..=block + hi], rho);
                    }
                }
                touched += 2 * (hi - lo + 1);
            });
        self.work.activity_updates += touched;
    }

    /// One step on an already scaled and masked input (steps 2–7).
    pub fn act_on(&mut self, x: [f32; 3]) -> Move {
        self.work = StepWork::default();
        let n = self.params.neurons;

        let (closest, mut winner) = self.winners(x);
        self.work.winner_scan = n;
        kernels::decay_frequencies(&mut self.frequency, self.params.conscience_beta);
        self.frequency[closest] += self.params.conscience_beta;
        self.work.frequency_updates = n;
        if self.params.conscience == ConscienceTiming::NewFrequencies {
            winner = self.winners(x).1;
            self.work.winner_scan += n;
        }

        self.update_values(winner);
        self.update_weights(winner, x);
        let mv = self.choose_move(winner);
        self.raise_activities(winner, mv);

        if self.params.decay_clock == DecayClock::Steps {
            self.shrink();
        }
        self.steps += 1;
        self.last_winner = Some(winner);
        mv
    }

    /// Step 7: α and r one tick of their clock toward their floors.
    fn shrink(&mut self) {
        self.alpha = (self.alpha * self.alpha_factor).max(self.params.alpha_floor);
        self.radius = (self.radius * self.radius_factor).max(self.params.radius_floor);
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
        let x = self.sense(readings);
        let mv = self.act_on(x);
        self.last_move = Some(mv);
        mv
    }

    fn outcome(&mut self, outcome: Outcome) {
        self.outcome_of_step(outcome);
        let mv = self.last_move.take();
        self.variants_outcome(mv, outcome);
    }
}

impl KohonenLearner {
    /// The paper's credit for a step's outcome.
    fn outcome_of_step(&mut self, outcome: Outcome) {
        self.shift_after_move(outcome);
        match outcome {
            Outcome::Nothing => {}
            Outcome::Capture => {
                self.reinforce(1.0);
                if self.params.decay_clock == DecayClock::Captures {
                    self.shrink();
                }
            }
            Outcome::Collision => self.reinforce(-1.0),
        }
    }
}

/// The per-step scans over the whole network, compiled for SSE2, AVX2 and AVX-512 and chosen at
/// run time. Each lane does the same IEEE operations in the same order on every path, so the
/// results are bit-identical whichever runs.
mod kernels {
    use multiversion::multiversion;

    /// Defines each kernel from one body twice: the `multiversion` function the learner calls,
    /// and, for the tests, one function per target compiled with exactly the target features
    /// `multiversion` gives that clone (its AVX-512 target adds the Ice Lake set), so a test can
    /// run every path the machine supports and compare the bits. (`multiversion` keeps its
    /// clones private to the dispatcher.)
    macro_rules! kernels {
        ($(
            $(#[$meta:meta])*
            pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
        )*) => {
            $(
                $(#[$meta])*
                #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
                pub fn $name($($arg: $ty),*) $(-> $ret)? $body
            )*

            #[cfg(test)]
            pub mod variants {
                $(
                    #[allow(clippy::too_many_arguments)]
                    pub mod $name {
                        // The kernel's helpers (not every kernel uses one).
                        #[allow(unused_imports)]
                        use super::super::*;
                        /// What the dispatcher falls back to: the build's baseline (SSE2).
                        pub fn baseline($($arg: $ty),*) $(-> $ret)? $body
                        #[cfg(target_arch = "x86_64")]
                        #[target_feature(enable = "avx2")]
                        pub fn avx2($($arg: $ty),*) $(-> $ret)? $body
                        #[cfg(target_arch = "x86_64")]
                        #[target_feature(enable = "avx512bitalg,avx512bw,avx512cd,avx512dq,avx512f,avx512ifma,avx512vbmi,avx512vbmi2,avx512vl,avx512vnni,avx512vpopcntdq,gfni,vaes,vpclmulqdq")]
                        pub fn avx512($($arg: $ty),*) $(-> $ret)? $body
                    }
                )*
            }
        };
    }

    /// Lanes of the hand-split reductions: fixed, so sums and minima come out the same on every
    /// machine while the compiler is free to vectorise each lane.
    const LANES: usize = 16;

    /// Lanes of the sum fused into the value pass.
    const WIDE_LANES: usize = 16;

    /// Activities and frequencies that decay below this are set to exactly 0. Left alone they
    /// would pass through the subnormal floats, which cost about a hundred times a normal
    /// operation on x86; flushing them in the code (not with a CPU flag) keeps every machine's
    /// results identical. Their effect on any value is below 1e-30.
    pub const FLUSH_BELOW: f32 = 1e-30;

    #[inline(always)]
    fn flush(x: f32) -> f32 {
        if x < FLUSH_BELOW { 0.0 } else { x }
    }

    #[inline(always)]
    fn decay_negative(v: f32, factor: f32) -> f32 {
        if v < 0.0 { v * factor } else { v }
    }

    /// Negative decay, then any value within `±FLUSH_BELOW` set to 0: at the corrected reading
    /// α stays high, so `1 − α/30` takes forgotten values into the subnormals within a run, and
    /// shifts by tiny activities leave tiny values of either sign.
    #[inline(always)]
    pub fn decay_negative_flushed(v: f32, factor: f32) -> f32 {
        let d = if v < 0.0 { v * factor } else { v };
        if d.abs() < FLUSH_BELOW { 0.0 } else { d }
    }

    kernels! {
        /// Manhattan distance of every neuron to `x`, and that distance less the conscience bias
        /// `γ(1/N − f_i)`.
        #[allow(clippy::too_many_arguments)]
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

        /// `w := αρ·x + (1 − αρ)·w` over one contiguous neighbourhood, `rho[j]` for `w[j]`; a
        /// weight within `±flush_below` is set to 0 (0 flushes nothing).
        pub fn pull(w: &mut [f32], rho: &[f32], alpha: f32, x: f32, flush_below: f32) {
            let rho = &rho[..w.len()];
            for (w, &r) in w.iter_mut().zip(rho) {
                let ar = alpha * r;
                let v = ar * x + (1.0 - ar) * *w;
                *w = if v.abs() < flush_below { 0.0 } else { v };
            }
        }

        /// `a := min(1, a + ρ)` over one contiguous neighbourhood.
        pub fn raise(a: &mut [f32], rho: &[f32]) {
            let rho = &rho[..a.len()];
            for (a, &r) in a.iter_mut().zip(rho) {
                *a = (*a + r).min(1.0);
            }
        }

        /// `a := max(a, ρ)` over one contiguous neighbourhood.
        pub fn raise_max(a: &mut [f32], rho: &[f32]) {
            let rho = &rho[..a.len()];
            for (a, &r) in a.iter_mut().zip(rho) {
                *a = a.max(r);
            }
        }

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
        pub fn decay_frequencies(f: &mut [f32], beta: f32) {
            for x in f {
                *x = flush(*x - beta * *x);
            }
        }

        /// Negative decay, then `V := |V_i|a·V_i + (1 − |V_i|a)·V` (toward a non-positive `V_i`),
        /// clamped; then `a := decay·a`, flushed.
        pub fn values_toward(values: &mut [f32], activity: &mut [f32], vi: f32, neg: f32, decay: f32) {
            let k = vi.abs();
            let activity = &mut activity[..values.len()];
            for (v, a) in values.iter_mut().zip(activity.iter_mut()) {
                let ka = k * *a;
                *v = (ka * vi + (1.0 - ka) * decay_negative(*v, neg)).clamp(-1.0, 1.0);
                *a = flush(*a * decay);
            }
        }

        /// The last step's shift `V := k·a·c + (1 + s·k·a)·V`, clamped (see `shift_and_decay`);
        /// then this step's negative decay and `a := decay·a`, flushed. Returns the lane sum of the
        /// shifted values over [`WIDE_LANES`] lanes.
        #[allow(clippy::too_many_arguments)]
        pub fn shift_then_decay(
            values: &mut [f32],
            activity: &mut [f32],
            k: f32,
            c: f32,
            s: f32,
            neg: f32,
            decay: f32,
        ) -> f32 {
            let activity = &mut activity[..values.len()];
            let mut lanes = [0.0f32; WIDE_LANES];
            let mut vc = values.chunks_exact_mut(WIDE_LANES);
            let mut ac = activity.chunks_exact_mut(WIDE_LANES);
            for (vs, as_) in (&mut vc).zip(&mut ac) {
                for j in 0..WIDE_LANES {
                    let ka = k * as_[j];
                    let v = (ka * c + (1.0 + s * ka) * vs[j]).clamp(-1.0, 1.0);
                    lanes[j] += v;
                    vs[j] = decay_negative_flushed(v, neg);
                    as_[j] = flush(as_[j] * decay);
                }
            }
            let (vr, ar) = (vc.into_remainder(), ac.into_remainder());
            for (j, (v, a)) in vr.iter_mut().zip(ar.iter_mut()).enumerate() {
                let ka = k * *a;
                let x = (ka * c + (1.0 + s * ka) * *v).clamp(-1.0, 1.0);
                lanes[j] += x;
                *v = decay_negative_flushed(x, neg);
                *a = flush(*a * decay);
            }
            lanes.iter().sum()
        }

        /// Negative decay, then `V := −|V_i|a·V̄ + (1 + |V_i|a)·V` (away from the mean `V̄`, for a
        /// positive `V_i`), clamped; then `a := decay·a`, flushed.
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

    /// Every path the machine supports gives the bits of the baseline path, on long random
    /// inputs from the learner's domains with the edges it meets (exact 0, ±1, values at and
    /// around the flush threshold, ties for the argmin, lengths off the lane count).
    #[cfg(test)]
    mod tests {
        use super::*;
        use sim_world::rng::{KohonavRng, below, rng_from_seed, unit_f64};

        #[derive(Debug, Clone, Copy, PartialEq)]
        enum Path {
            Dispatched,
            Baseline,
            Avx2,
            Avx512,
        }

        impl Path {
            fn supported(self) -> bool {
                match self {
                    Path::Dispatched | Path::Baseline => true,
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx2 => std::is_x86_feature_detected!("avx2"),
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx512 => {
                        std::is_x86_feature_detected!("avx512bitalg")
                            && std::is_x86_feature_detected!("avx512bw")
                            && std::is_x86_feature_detected!("avx512cd")
                            && std::is_x86_feature_detected!("avx512dq")
                            && std::is_x86_feature_detected!("avx512f")
                            && std::is_x86_feature_detected!("avx512ifma")
                            && std::is_x86_feature_detected!("avx512vbmi")
                            && std::is_x86_feature_detected!("avx512vbmi2")
                            && std::is_x86_feature_detected!("avx512vl")
                            && std::is_x86_feature_detected!("avx512vnni")
                            && std::is_x86_feature_detected!("avx512vpopcntdq")
                            && std::is_x86_feature_detected!("gfni")
                            && std::is_x86_feature_detected!("vaes")
                            && std::is_x86_feature_detected!("vpclmulqdq")
                    }
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => false,
                }
            }
        }

        /// Calls kernel `$k` on path `$p`.
        macro_rules! on {
            ($p:expr, $k:ident($($a:expr),* $(,)?)) => {
                match $p {
                    Path::Dispatched => $k($($a),*),
                    Path::Baseline => variants::$k::baseline($($a),*),
                    // SAFETY: only for paths whose features the CPU has (`Path::supported`).
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx2 => unsafe { variants::$k::avx2($($a),*) },
                    #[cfg(target_arch = "x86_64")]
                    Path::Avx512 => unsafe { variants::$k::avx512($($a),*) },
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => unreachable!(),
                }
            };
        }

        /// Lengths: below, at and off the 16 lanes, the network's 256 and 1024, and a long one.
        const LENGTHS: [usize; 8] = [1, 15, 16, 17, 255, 256, 1024, 100_003];

        fn uniform(rng: &mut KohonavRng, lo: f32, hi: f32) -> f32 {
            lo + (hi - lo) * unit_f64(rng) as f32
        }

        /// A value in `[lo, hi]`, often one of the edges a run meets. No NaN: the learner never
        /// holds one, and Rust leaves a NaN's bits unspecified. A negative zero only with
        /// `neg_zero` (activities, frequencies and ρ are never −0, and f32::min/max may pick
        /// either zero).
        fn edgy(rng: &mut KohonavRng, lo: f32, hi: f32, neg_zero: bool) -> f32 {
            let v = match below(rng, 12) {
                0 => 0.0,
                1 => lo,
                2 => hi,
                3 => FLUSH_BELOW,
                4 => FLUSH_BELOW * 0.999,
                5 => -FLUSH_BELOW * 1.001,
                6 => f32::MIN_POSITIVE * 0.5,
                7 if neg_zero => -0.0,
                _ => uniform(rng, lo, hi),
            };
            if v < lo || v > hi {
                uniform(rng, lo, hi)
            } else {
                v
            }
        }

        fn vec(rng: &mut KohonavRng, n: usize, lo: f32, hi: f32, neg_zero: bool) -> Vec<f32> {
            (0..n).map(|_| edgy(rng, lo, hi, neg_zero)).collect()
        }

        fn bits(xs: &[f32]) -> Vec<u32> {
            xs.iter().map(|x| x.to_bits()).collect()
        }

        /// Every kernel on every supported path, the bits of its outputs keyed by kernel and
        /// length, for inputs drawn from `seed`.
        fn outputs(path: Path, seed: u64) -> Vec<(String, Vec<u32>)> {
            let mut rng = rng_from_seed(seed);
            let mut out = Vec::new();
            for n in LENGTHS {
                let mut put = |name: &str, b: Vec<u32>| out.push((format!("{name}[{n}]"), b));
                let x = [uniform(&mut rng, 0.0, 1.0), 0.0, 1.0];
                let w: Vec<Vec<f32>> = (0..3).map(|_| vec(&mut rng, n, -0.5, 1.5, true)).collect();
                let f = vec(&mut rng, n, 0.0, 1.0, false);
                let (mut dist, mut biased) = (vec![0.0; n], vec![0.0; n]);
                on!(
                    path,
                    distances(
                        x,
                        &w[0],
                        &w[1],
                        &w[2],
                        &f,
                        10.0,
                        1.0 / n as f32,
                        &mut dist,
                        &mut biased
                    )
                );
                put("distances", [bits(&dist), bits(&biased)].concat());

                // Ties: few distinct values, so the first of equal minima must win in every lane.
                let coarse: Vec<f32> = (0..n).map(|_| below(&mut rng, 5) as f32 * 0.25).collect();
                put(
                    "argmin",
                    vec![
                        on!(path, argmin(&biased)) as u32,
                        on!(path, argmin(&coarse)) as u32,
                    ],
                );

                let values = vec(&mut rng, n, -1.0, 1.0, true);
                put("sum", vec![on!(path, sum(&values)).to_bits()]);

                let rho = vec(&mut rng, n, 0.0, 1.0, false);
                let mut wp = w[0].clone();
                on!(
                    path,
                    pull(
                        &mut wp,
                        &rho,
                        uniform(&mut rng, 0.0, 1.0),
                        x[0],
                        FLUSH_BELOW
                    )
                );
                put("pull", bits(&wp));

                let act = vec(&mut rng, n, 0.0, 1.0, false);
                let mut a = act.clone();
                on!(path, raise(&mut a, &rho));
                put("raise", bits(&a));
                let mut a = act.clone();
                on!(path, raise_max(&mut a, &rho));
                put("raise_max", bits(&a));

                let mut fr = f.clone();
                on!(path, decay_frequencies(&mut fr, 0.0001));
                put("decay_frequencies", bits(&fr));

                let (neg, decay) = (
                    1.0 - uniform(&mut rng, 0.0, 0.1),
                    uniform(&mut rng, 0.5, 1.0),
                );
                let (mut v, mut a) = (values.clone(), act.clone());
                on!(
                    path,
                    values_toward(&mut v, &mut a, -uniform(&mut rng, 0.0, 1.0), neg, decay)
                );
                put("values_toward", [bits(&v), bits(&a)].concat());

                let (mut v, mut a) = (values.clone(), act.clone());
                let mean = uniform(&mut rng, -1.0, 1.0);
                on!(
                    path,
                    values_away(
                        &mut v,
                        &mut a,
                        uniform(&mut rng, 0.0, 1.0),
                        mean,
                        neg,
                        decay
                    )
                );
                put("values_away", [bits(&v), bits(&a)].concat());

                for (c, s) in [(1.0, -1.0), (-1.0, -1.0), (0.0, 1.0)] {
                    let (mut v, mut a) = (values.clone(), act.clone());
                    let k = uniform(&mut rng, 0.0, 1.0);
                    let total = on!(path, shift_then_decay(&mut v, &mut a, k, c, s, neg, decay));
                    put(
                        "shift_then_decay",
                        [bits(&v), bits(&a), vec![total.to_bits()]].concat(),
                    );
                }
            }
            out
        }

        #[test]
        fn every_supported_path_gives_the_baseline_bits() {
            let paths = [Path::Dispatched, Path::Avx2, Path::Avx512];
            let checked: Vec<Path> = paths.into_iter().filter(|p| p.supported()).collect();
            eprintln!("kernel paths checked against the baseline: {checked:?}");
            for seed in [1, 2, 3] {
                let want = outputs(Path::Baseline, seed);
                for &path in &checked {
                    let got = outputs(path, seed);
                    assert_eq!(got.len(), want.len());
                    for ((name, g), (_, w)) in got.iter().zip(&want) {
                        if let Some(i) = (0..g.len()).find(|&i| g[i] != w[i]) {
                            panic!(
                                "{path:?} {name} (seed {seed}): output {i} is {:#010x} ({}), baseline {:#010x} ({})",
                                g[i],
                                f32::from_bits(g[i]),
                                w[i],
                                f32::from_bits(w[i])
                            );
                        }
                        assert_eq!(g.len(), w.len(), "{path:?} {name}");
                    }
                }
            }
        }
    }
}
