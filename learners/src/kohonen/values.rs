//! The value updates: step 3's one pass over the network (negative decay, the shift from the
//! winner's state value at its [`ShiftTiming`], and the activities' decay, fused), the pending
//! shift's fate at the step's outcome, and the terminal credit of a capture or collision.

use sim_world::Outcome;

use super::{KohonenLearner, MeanValue, ShiftTiming, kernels};

impl KohonenLearner {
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

    /// Step 3: negative decay, then (at [`ShiftTiming::BeforeMove`]) the shift from the winner's
    /// state value; the activities' decay of step 6 runs in the same pass. At the later timings
    /// the shift's `V_i` and `V̄` are kept for after the move ([`Self::shift_after_move`]).
    pub(super) fn update_values(&mut self, winner: usize) {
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
    pub(super) fn shift_after_move(&mut self, outcome: Outcome) {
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

    /// Terminal update: every value toward `target` (±1) by its activity; activities cleared.
    pub(super) fn reinforce(&mut self, target: f32) {
        for (v, a) in self.values.iter_mut().zip(self.activity.iter_mut()) {
            *v = (target * *a + (1.0 - *a) * *v).clamp(-1.0, 1.0);
            *a = 0.0;
        }
    }
}
