//! **Stand-in** for the paper's "improved Lion algorithm" (Piggott & Sattar 1994), whose details
//! the paper does not give: rule-based tabular Q-learning. Each rule is one discretised sensor
//! state with one move; the sense of value is the Kohonen learner's (capture +1, collision −1,
//! nothing else rewarded). Its numbers are a reference point, not the paper's Lion.

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, below, rng_from_seed, unit_f64};
use sim_world::{Kind, Move, Outcome, Reading, Readings};

use crate::error::check;
use crate::{Policy, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LionParams {
    /// Q-learning rate.
    pub learning_rate: f32,
    /// Discount per step.
    pub discount: f32,
    /// Exploration: probability of a uniformly random move, decaying per step to a floor.
    pub epsilon_start: f32,
    pub epsilon_floor: f32,
    pub epsilon_half_life: f32,
}

impl Default for LionParams {
    fn default() -> Self {
        LionParams {
            learning_rate: 0.5,
            discount: 0.9,
            epsilon_start: 0.5,
            epsilon_floor: 0.05,
            epsilon_half_life: 200.0,
        }
    }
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
        )
    }
}

/// Codes per sensor: empty; wall at 0, 1–3, 4+; target at 0, 1–5, 6+. Walls are masked
/// (read as empty) when any target is seen, as the Kohonen learner's input is.
const CODES: usize = 7;
pub const LION_STATES: usize = CODES * CODES * CODES;

fn code(r: Reading, masked: bool) -> usize {
    let d = if r.distance.is_nan() || r.distance < 0.0 {
        0.0
    } else {
        r.distance
    };
    match r.kind {
        Kind::Empty => 0,
        Kind::Wall if masked => 0,
        Kind::Wall if d < 1.0 => 1,
        Kind::Wall if d < 4.0 => 2,
        Kind::Wall => 3,
        Kind::Target if d < 1.0 => 4,
        Kind::Target if d < 6.0 => 5,
        Kind::Target => 6,
    }
}

/// Index of the discretised state of `readings`.
pub fn lion_state(readings: &Readings) -> usize {
    let masked = readings.iter().any(|r| r.kind == Kind::Target);
    readings.iter().fold(0, |s, &r| s * CODES + code(r, masked))
}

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
            q: vec![0.0; LION_STATES * 3],
            epsilon: params.epsilon_start,
            epsilon_factor: libm::powf(0.5, 1.0 / params.epsilon_half_life),
            pending: None,
            params,
        })
    }

    pub fn check_consistent(&self) -> Result<()> {
        self.params.validate()?;
        let ok = self.q.len() == LION_STATES * 3
            && self.q.iter().all(|q| q.is_finite())
            && self
                .pending
                .is_none_or(|(s, _, r)| s < LION_STATES && r.is_finite());
        if ok {
            Ok(())
        } else {
            Err(crate::Error::CorruptState(
                "Lion table does not match its parameters".into(),
            ))
        }
    }

    pub fn q_values(&self, state: usize) -> [f32; 3] {
        [
            self.q[state * 3],
            self.q[state * 3 + 1],
            self.q[state * 3 + 2],
        ]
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
}

impl Policy for LionStandIn {
    fn act(&mut self, readings: &Readings) -> Move {
        let state = lion_state(readings);
        if let Some((s, m, reward)) = self.pending.take() {
            let q = self.q_values(state);
            let target = reward + self.params.discount * q[0].max(q[1]).max(q[2]);
            let entry = &mut self.q[s * 3 + m.index()];
            *entry += self.params.learning_rate * (target - *entry);
        }
        let mv = if unit_f64(&mut self.rng) < f64::from(self.epsilon) {
            Move::ALL[below(&mut self.rng, 3) as usize]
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
