//! One step of the learner, in the order the module docs give (steps 2 and 4–7; step 3, the
//! values, is in `values.rs`), the paper's move-choice rule, and the credit of the step's
//! outcome.

use sim_world::rng::unit_f64;
use sim_world::{Move, Outcome, Readings};

use super::{ActivityRule, ConscienceTiming, DecayClock, KohonenLearner, StepWork, kernels};
use crate::Policy;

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

impl KohonenLearner {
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
