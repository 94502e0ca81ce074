//! The driver side of lockstep (docs/protocol.md), without DDS: which step is out, whether a
//! move answers it, and when to publish it again. The simulator's core and the replay's
//! lockstep comparison both pace their steps through a [`StepDriver`]; time is passed in.
//!
//! Rules:
//! * A step goes out when the driver says so ([`StepDriver::begin`], [`StepDriver::resend_due`]);
//!   the time it went out is the `now` of that call, not the time the caller finished
//!   publishing it.
//! * A move answers the step that is out. An older one is `stale_move`, one for a step not yet
//!   out (at most [`MAX_AHEAD`](crate::steps::MAX_AHEAD) ahead) `early_move`, further ahead `far_future_move`; each is
//!   counted and dropped.
//! * Without its move `resend_after` after it went out, the step goes out again (and again
//!   every `resend_after`); a zero `resend_after` never re-sends. With a `give_up_after`, the
//!   step is abandoned instead of re-sent once that long has passed since [`StepDriver::begin`].

use std::time::{Duration, Instant};

use crate::Warnings;
use crate::steps::{StepClass, classify};

/// What a step awaiting its move needs now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepDue {
    /// Nothing yet.
    Wait,
    /// Publish the step again.
    Resend,
    /// No move within `give_up_after`: go on without it.
    GiveUp,
}

#[derive(Debug, Clone)]
pub struct StepDriver {
    /// The step that is out, whose move is awaited.
    step: u64,
    begun_at: Instant,
    /// When the step last went out.
    sent_at: Instant,
    resend_after: Duration,
    give_up_after: Option<Duration>,
    resends: u64,
}

impl StepDriver {
    /// Step `step` goes out at `now`. Zero `resend_after`: never re-send.
    pub fn new(step: u64, resend_after: Duration, now: Instant) -> StepDriver {
        StepDriver {
            step,
            begun_at: now,
            sent_at: now,
            resend_after,
            give_up_after: None,
            resends: 0,
        }
    }

    /// Abandons a step without its move `after` it began, at its next re-send.
    pub fn give_up_after(mut self, after: Duration) -> StepDriver {
        self.give_up_after = Some(after);
        self
    }

    /// The step that is out.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// How often a step went out again for want of its move.
    pub fn resends(&self) -> u64 {
        self.resends
    }

    /// Step `step` goes out at `now`.
    pub fn begin(&mut self, step: u64, now: Instant) {
        self.step = step;
        self.begun_at = now;
        self.sent_at = now;
    }

    /// Whether a move for `move_step` answers the step that is out; anything else is counted
    /// in `warnings`.
    pub fn answers(&self, move_step: u64, warnings: &mut Warnings) -> bool {
        let step = self.step;
        match classify(move_step, step) {
            StepClass::Current => true,
            StepClass::Stale => {
                warnings.warn(
                    "stale_move",
                    format_args!("move for step {move_step} arrived at step {step}"),
                );
                false
            }
            StepClass::Ahead => {
                warnings.warn(
                    "early_move",
                    format_args!(
                        "move for step {move_step} arrived at step {step}, before its readings"
                    ),
                );
                false
            }
            StepClass::FarFuture => {
                warnings.warn(
                    "far_future_move",
                    format_args!("move for step {move_step} at step {step}"),
                );
                false
            }
        }
    }

    /// When the step is next due to go out again (`None`: never).
    pub fn resend_at(&self) -> Option<Instant> {
        (!self.resend_after.is_zero()).then(|| self.sent_at + self.resend_after)
    }

    /// What the step needs at `now`; a [`StepDue::Resend`] is counted and the step recorded as
    /// out again at `now`.
    pub fn due(&mut self, now: Instant) -> StepDue {
        match self.resend_at() {
            Some(at) if now >= at => {}
            _ => return StepDue::Wait,
        }
        if self
            .give_up_after
            .is_some_and(|g| now.duration_since(self.begun_at) >= g)
        {
            return StepDue::GiveUp;
        }
        self.resends += 1;
        self.sent_at = now;
        StepDue::Resend
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::steps::MAX_AHEAD;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn moves_answer_only_the_step_that_is_out() {
        let t0 = Instant::now();
        let d = StepDriver::new(5, 200 * MS, t0);
        let mut w = Warnings::new("test");
        assert!(d.answers(5, &mut w));
        assert!(!d.answers(4, &mut w));
        assert!(!d.answers(6, &mut w));
        assert!(!d.answers(5 + MAX_AHEAD, &mut w));
        assert!(!d.answers(6 + MAX_AHEAD, &mut w));
        assert!(!d.answers(u64::MAX, &mut w));
        assert_eq!(w.total("stale_move"), 1);
        assert_eq!(w.total("early_move"), 2);
        assert_eq!(w.total("far_future_move"), 2);
    }

    #[test]
    fn a_step_goes_out_again_every_resend_after() {
        let t0 = Instant::now();
        let mut d = StepDriver::new(0, 200 * MS, t0);
        assert_eq!(d.resend_at(), Some(t0 + 200 * MS));
        assert_eq!(d.due(t0 + 199 * MS), StepDue::Wait);
        assert_eq!(d.due(t0 + 230 * MS), StepDue::Resend);
        // The next one counts from when it went out again, not from the schedule.
        assert_eq!(d.resend_at(), Some(t0 + 430 * MS));
        assert_eq!(d.due(t0 + 429 * MS), StepDue::Wait);
        assert_eq!(d.due(t0 + 430 * MS), StepDue::Resend);
        assert_eq!(d.resends(), 2);
        // A new step starts its own clock.
        d.begin(1, t0 + 500 * MS);
        assert_eq!(d.step(), 1);
        assert_eq!(d.due(t0 + 650 * MS), StepDue::Wait);
        assert_eq!(d.due(t0 + 700 * MS), StepDue::Resend);
        assert_eq!(d.resends(), 3);
    }

    #[test]
    fn zero_resend_after_never_resends() {
        let t0 = Instant::now();
        let mut d = StepDriver::new(0, Duration::ZERO, t0);
        assert_eq!(d.resend_at(), None);
        assert_eq!(d.due(t0 + Duration::from_secs(3600)), StepDue::Wait);
        assert_eq!(d.resends(), 0);
    }

    #[test]
    fn gives_up_at_the_first_resend_past_the_limit() {
        let t0 = Instant::now();
        let mut d = StepDriver::new(3, 200 * MS, t0).give_up_after(500 * MS);
        assert_eq!(d.due(t0 + 200 * MS), StepDue::Resend);
        assert_eq!(d.due(t0 + 400 * MS), StepDue::Resend);
        // 500 ms have passed, but nothing is due before the next re-send.
        assert_eq!(d.due(t0 + 550 * MS), StepDue::Wait);
        assert_eq!(d.due(t0 + 600 * MS), StepDue::GiveUp);
        assert_eq!(d.resends(), 2);
        d.begin(4, t0 + 600 * MS);
        assert_eq!(d.due(t0 + 800 * MS), StepDue::Resend);
    }
}
