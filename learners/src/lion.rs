//! **Stand-in** for the paper's "improved Lion algorithm" (Piggott & Sattar 1994), whose details
//! the paper does not give: rule-based tabular Q-learning. Each rule is one discretised sensor
//! state with one move; the sense of value is the Kohonen learner's (capture +1, collision −1,
//! nothing else rewarded). Its numbers are a reference point, not the paper's Lion.
//!
//! By default each sensor is coded as empty / wall adjacent / wall farther / target (walls
//! masked when a target is seen), 4³ = 64 states; one-step Q-learning (α 0.1, γ 0.9) from an
//! optimistic Q = 0.1, moves drawn by Boltzmann selection at temperature 0.03. The first
//! stand-in (343 states with distance bands, greedy with ties at random, Q = 0, ε-greedy) did
//! not learn: its greedy policy spun in place, because a move whose value had decayed towards
//! 0 from a once-positive bootstrap still beat an untried 0, and its 1029 entries were too many
//! to fill in one 40-target run.

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, below, rng_from_seed, unit_f64};
use sim_world::{Kind, Move, Outcome, Reading, Readings};

use crate::error::check;
use crate::{Error, Policy, Result};

/// Parameters of the stand-in. `Default` is the setting chosen on seed 1 of
/// `kohonav experiment --policy lion --runs 1000` (and confirmed on seed 2); fields missing from an older saved state take the
/// values of the first stand-in (`serde` defaults), so such a state resumes as it was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LionParams {
    /// Q-learning rate α: each update moves `Q(s, m)` the fraction α of the way to
    /// `r + γ·max Q(s′, ·)`. Small, because one state stands for targets at every distance and
    /// its return is noisy.
    pub learning_rate: f32,
    /// Discount γ per step. The only thing that makes a quicker capture worth more.
    pub discount: f32,
    /// ε-greedy exploration on top of the move selection: with probability ε a uniformly random
    /// move. ε starts at `epsilon_start` and halves every `epsilon_half_life` steps down to
    /// `epsilon_floor`. Off (0) by default: the Boltzmann selection explores by itself.
    pub epsilon_start: f32,
    /// Lowest ε; at most `epsilon_start`.
    pub epsilon_floor: f32,
    /// Steps over which ε halves.
    pub epsilon_half_life: f32,
    /// Boltzmann (softmax) move selection: move `m` is drawn with probability proportional to
    /// `exp(Q(s, m) / temperature)`, so moves whose values differ by much less than the
    /// temperature are chosen almost uniformly (the robot random-walks where it has learned no
    /// preference) and a clearly better move almost always. `0` selects greedily (ties broken
    /// uniformly at random), which was the first stand-in's rule.
    #[serde(default)]
    pub temperature: f32,
    /// Initial value of every `Q(s, m)`. Optimistic (above the value of wandering without a
    /// capture in sight), so a move never tried in a state keeps a chance against one whose
    /// value has only decayed; with 0 a decayed-but-positive move beats untried ones for ever.
    #[serde(default)]
    pub q_init: f32,
    /// Wall distance cut points of the state coding: a wall at `d` free cells has wall code
    /// `#(cuts ≤ d)`, so `[1]` distinguishes a wall adjacent (`d = 0`) from a wall farther
    /// away. Increasing, at most [`MAX_CUTS`].
    #[serde(default = "legacy_wall_cuts")]
    pub wall_cuts: Vec<f32>,
    /// Target distance cut points, likewise; `[]` codes every visible target alike.
    #[serde(default = "legacy_target_cuts")]
    pub target_cuts: Vec<f32>,
}

fn legacy_wall_cuts() -> Vec<f32> {
    vec![1.0, 4.0]
}

fn legacy_target_cuts() -> Vec<f32> {
    vec![1.0, 6.0]
}

impl Default for LionParams {
    fn default() -> Self {
        LionParams {
            learning_rate: 0.1,
            discount: 0.9,
            epsilon_start: 0.0,
            epsilon_floor: 0.0,
            epsilon_half_life: 200.0,
            temperature: 0.03,
            q_init: 0.1,
            wall_cuts: vec![1.0],
            target_cuts: vec![],
        }
    }
}

/// Most cut points per kind, so the table stays small.
pub const MAX_CUTS: usize = 4;

fn check_cuts(name: &'static str, cuts: &[f32]) -> Result<()> {
    if cuts.len() > MAX_CUTS {
        return Err(Error::InvalidParam {
            name,
            value: cuts.len() as f64,
            why: "too many cut points",
        });
    }
    for (i, &c) in cuts.iter().enumerate() {
        check(name, c.into(), 1e-6, 1e6)?;
        if i > 0 && c <= cuts[i - 1] {
            return Err(Error::InvalidParam {
                name,
                value: c.into(),
                why: "cut points must increase",
            });
        }
    }
    Ok(())
}

impl LionParams {
    pub fn validate(&self) -> Result<()> {
        check("lion.learning_rate", self.learning_rate.into(), 0.0, 1.0)?;
        check("lion.discount", self.discount.into(), 0.0, 1.0)?;
        check("lion.epsilon_start", self.epsilon_start.into(), 0.0, 1.0)?;
        check(
            "lion.epsilon_floor",
            self.epsilon_floor.into(),
            0.0,
            f64::from(self.epsilon_start),
        )?;
        check(
            "lion.epsilon_half_life",
            self.epsilon_half_life.into(),
            1e-3,
            1e12,
        )?;
        check_cuts("lion.wall_cuts", &self.wall_cuts)?;
        check_cuts("lion.target_cuts", &self.target_cuts)?;
        check("lion.temperature", self.temperature.into(), 0.0, 10.0)?;
        check("lion.q_init", self.q_init.into(), -10.0, 10.0)
    }

    /// Codes per sensor: empty, the wall codes, the target codes.
    pub fn codes(&self) -> usize {
        1 + (self.wall_cuts.len() + 1) + (self.target_cuts.len() + 1)
    }

    /// Number of discretised states.
    pub fn states(&self) -> usize {
        self.codes().pow(3)
    }

    /// Code of one reading: 0 empty (or a masked wall); `1..=wall_cuts.len() + 1` a wall,
    /// nearest band first; then the target bands, nearest first. A negative or NaN distance of
    /// a non-empty reading counts as 0.
    pub fn code(&self, r: Reading, masked: bool) -> usize {
        let d = if r.distance.is_nan() || r.distance < 0.0 {
            0.0
        } else {
            r.distance
        };
        let bin = |cuts: &[f32]| cuts.iter().filter(|&&c| c <= d).count();
        match r.kind {
            Kind::Empty => 0,
            Kind::Wall if masked => 0,
            Kind::Wall => 1 + bin(&self.wall_cuts),
            Kind::Target => 2 + self.wall_cuts.len() + bin(&self.target_cuts),
        }
    }

    /// Index of the discretised state of `readings`, `(left·codes + ahead)·codes + right` in
    /// [`LionParams::code`]s. Walls are masked (read as empty) when any target is seen, as the
    /// Kohonen learner's input is.
    pub fn state(&self, readings: &Readings) -> usize {
        let masked = readings.iter().any(|r| r.kind == Kind::Target);
        let codes = self.codes();
        readings
            .iter()
            .fold(0, |s, &r| s * codes + self.code(r, masked))
    }
}

/// The stand-in learner: a table of `Q(state, move)`, learned by one-step Q-learning.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LionStandIn {
    params: LionParams,
    rng: KohonavRng,
    /// `q[state * 3 + move]`.
    q: Vec<f32>,
    epsilon: f32,
    epsilon_factor: f32,
    /// The last step's state, move and reward, waiting for the next state to bootstrap from.
    pending: Option<(usize, Move, f32)>,
}

impl LionStandIn {
    pub fn new(params: LionParams, seed: u64) -> Result<LionStandIn> {
        params.validate()?;
        Ok(LionStandIn {
            rng: rng_from_seed(seed),
            q: vec![params.q_init; params.states() * 3],
            epsilon: params.epsilon_start,
            epsilon_factor: libm::powf(0.5, 1.0 / params.epsilon_half_life),
            pending: None,
            params,
        })
    }

    pub fn params(&self) -> &LionParams {
        &self.params
    }

    pub fn check_consistent(&self) -> Result<()> {
        self.params.validate()?;
        let states = self.params.states();
        let ok = self.q.len() == states * 3
            && self.q.iter().all(|q| q.is_finite())
            && self.epsilon.is_finite()
            && self
                .pending
                .is_none_or(|(s, _, r)| s < states && r.is_finite());
        if ok {
            Ok(())
        } else {
            Err(crate::Error::CorruptState(
                "Lion table does not match its parameters".into(),
            ))
        }
    }

    /// `Q(state, ·)` in [`Move::ALL`] order. `state < self.params().states()`.
    pub fn q_values(&self, state: usize) -> [f32; 3] {
        [
            self.q[state * 3],
            self.q[state * 3 + 1],
            self.q[state * 3 + 2],
        ]
    }

    /// The one move of highest value in `state`, or `None` when two or more tie.
    pub fn greedy_move(&self, state: usize) -> Option<Move> {
        let q = self.q_values(state);
        let best = q[0].max(q[1]).max(q[2]);
        let mut best_moves = Move::ALL.into_iter().filter(|m| q[m.index()] == best);
        let first = best_moves.next();
        if best_moves.next().is_some() {
            None
        } else {
            first
        }
    }

    /// Best move of `state`; ties broken uniformly at random.
    fn greedy(&mut self, state: usize) -> Move {
        let q = self.q_values(state);
        let best = q[0].max(q[1]).max(q[2]);
        let ties: Vec<Move> = Move::ALL
            .into_iter()
            .filter(|m| q[m.index()] == best)
            .collect();
        ties[below(&mut self.rng, ties.len() as u32) as usize]
    }

    /// A move drawn with probability proportional to `exp(Q / temperature)` (libm's `expf`,
    /// so the draw is the same on every machine). `temperature > 0`.
    fn boltzmann(&mut self, state: usize) -> Move {
        let q = self.q_values(state);
        let best = q[0].max(q[1]).max(q[2]);
        let w = q.map(|v| libm::expf((v - best) / self.params.temperature));
        let mut u = unit_f64(&mut self.rng) as f32 * (w[0] + w[1] + w[2]);
        for m in [Move::Left, Move::Ahead] {
            if u < w[m.index()] {
                return m;
            }
            u -= w[m.index()];
        }
        Move::Right
    }
}

impl Policy for LionStandIn {
    fn act(&mut self, readings: &Readings) -> Move {
        let state = self.params.state(readings);
        if let Some((s, m, reward)) = self.pending.take() {
            let q = self.q_values(state);
            let target = reward + self.params.discount * q[0].max(q[1]).max(q[2]);
            let entry = &mut self.q[s * 3 + m.index()];
            *entry += self.params.learning_rate * (target - *entry);
        }
        let mv = if self.epsilon > 0.0 && unit_f64(&mut self.rng) < f64::from(self.epsilon) {
            Move::ALL[below(&mut self.rng, 3) as usize]
        } else if self.params.temperature > 0.0 {
            self.boltzmann(state)
        } else {
            self.greedy(state)
        };
        self.epsilon = (self.epsilon * self.epsilon_factor).max(self.params.epsilon_floor);
        self.pending = Some((state, mv, 0.0));
        mv
    }

    fn outcome(&mut self, outcome: Outcome) {
        if let Some((_, _, reward)) = &mut self.pending {
            *reward = match outcome {
                Outcome::Nothing => 0.0,
                Outcome::Capture => 1.0,
                Outcome::Collision => -1.0,
            };
        }
    }
}
