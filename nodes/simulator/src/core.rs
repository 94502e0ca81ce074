//! The simulator's step logic without DDS: it owns the world, decides which move is executed
//! when, when a step goes out (again), and when the run stops; the shell publishes what each
//! [`Decision`] says. Time is passed in.
//!
//! Rules (docs/protocol.md, plus what it leaves open):
//! * A step goes out when the core decides it: step 0 at [`Core::start`], step `k + 1` when
//!   step `k` is played. Its readings are drawn once, when the step begins ([`World::observe`],
//!   with `--sensor-noise` the noise stream of the world's seed, as `kohonav experiment` draws
//!   them), so a re-send publishes the same readings and never moves the noise stream; pose,
//!   map and targets are the truth.
//! * A move with an unknown code is `bad_move` before any step check; a move for another step
//!   than the one out is `stale_move` / `early_move` / `far_future_move` ([`StepDriver`]).
//! * Lockstep: the move for the step out is executed at once. Without it `resend_after`
//!   (0.2 s) after the step went out, the step goes out again: its outcome and readings (same
//!   step numbers), not the pose, so that samples lost before the controller matched, or a
//!   controller that restarted, do not stall the run.
//! * Real time (`--rate HZ`): a step is played at every tick. The first valid move for the
//!   step out is kept (another is `duplicate_move`) and executed at the tick; with none the
//!   robot stands still (outcome NOTHING, counted). A move that arrives after its tick is for
//!   a step no longer out: stale.
//! * After the last capture no more moves are executed (`move_after_last_target`), nothing is
//!   re-sent and no tick plays a step; MISSION_COMPLETE is awaited for `finish_timeout`, then
//!   the run stops anyway ([`StopReason::WorldEmpty`]).
//! * `--max-steps N`: once N steps are played, that step's outcome goes out and the run stops.
//! * MISSION_COMPLETE, STUCK, OPERATOR_HALT and FAULT beacons stop the run (a latched one left
//!   by an earlier run, too); SENSOR_TIMEOUT is only logged; an invalid beacon is counted.

use std::fmt::Display;
use std::time::{Duration, Instant};

use kohonav_msgs::{Beacon, Move as MoveMsg};
use kohonav_node::Warnings;
use kohonav_node::convert::move_from_msg;
use kohonav_node::driver::{StepDriver, StepDue};
use kohonav_protocol::beacon::Reason;
use sim_world::{Move, Outcome, Readings, StepsPerTarget, World};

use crate::{Clock, NODE, StopReason};

/// What the shell does after an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Nothing to publish.
    Wait,
    /// The step out has had no move for `resend_after`: publish its outcome and readings again
    /// (not the pose).
    Resend,
    /// A new step is out: publish the targets first if `targets` (at the start and after a
    /// capture), then the outcome of the step before, the readings and the pose.
    Step { targets: bool },
    /// `--max-steps` reached: publish the targets if `targets`, then the last outcome, and
    /// stop ([`StopReason::MaxSteps`]).
    LastOutcome { targets: bool },
    /// Stop now.
    Stop(StopReason),
}

/// What the robot does in the step being played.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StepAction {
    Execute(Move),
    /// Real time only: no move by the tick.
    StandStill,
}

/// The limits and clock of a run (from [`crate::Config`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    pub clock: Clock,
    pub max_steps: Option<u64>,
    /// Zero: never re-send.
    pub resend_after: Duration,
    pub finish_timeout: Duration,
}

/// Counters for the summary.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Stats {
    /// Steps taken for each target, in capture order (sim_world's one tally).
    pub steps_per_target: StepsPerTarget,
    pub collisions: u64,
    /// Real time: steps whose move did not arrive in time.
    pub stand_stills: u64,
    /// When the first step was played.
    pub first_move_at: Option<Instant>,
}

pub struct Core {
    world: World,
    /// What the sensors report for the step out, drawn once when the step began.
    readings: Readings,
    driver: StepDriver,
    rules: Rules,
    /// Outcome of the step before the one out.
    last_outcome: Option<Outcome>,
    /// Real time: the move received for the step out.
    pending: Option<Move>,
    /// Every target captured: no more moves.
    finished_at: Option<Instant>,
    pub stats: Stats,
    pub warnings: Warnings,
}

impl Core {
    /// Its lines (and its warnings') start with `NODE` until [`Core::set_name`].
    pub fn new(mut world: World, rules: Rules) -> Core {
        let targets = world.targets_remaining() as usize;
        Core {
            readings: world.observe(),
            world,
            // Re-timed by `start`.
            driver: StepDriver::new(0, rules.resend_after, Instant::now()),
            rules,
            last_outcome: None,
            pending: None,
            finished_at: None,
            stats: Stats {
                steps_per_target: StepsPerTarget::with_capacity(targets),
                ..Stats::default()
            },
            warnings: Warnings::new(NODE),
        }
    }

    /// Names the node in every line from now on: its fully qualified name (`/r3/simulator`).
    pub fn set_name(&mut self, name: &str) {
        self.warnings.set_prefix(name);
    }

    /// Step 0 goes out at `now` (with the targets).
    pub fn start(&mut self, now: Instant) -> Decision {
        self.driver.begin(0, now);
        Decision::Step { targets: true }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The step out, whose move is awaited (= the steps played so far).
    pub fn step(&self) -> u64 {
        self.driver.step()
    }

    /// The readings of the step out.
    pub fn readings(&self) -> &Readings {
        &self.readings
    }

    /// The outcome of the step before the one out (none before the first move).
    pub fn last_outcome(&self) -> Option<Outcome> {
        self.last_outcome
    }

    /// Lockstep: how often a step went out again for want of its move.
    pub fn resends(&self) -> u64 {
        self.driver.resends()
    }

    /// Whether a real-time tick plays a step.
    pub fn ticking(&self) -> bool {
        matches!(self.rules.clock, Clock::RealTime { .. }) && self.finished_at.is_none()
    }

    /// A move (or what could not be read of one) arrived at `now`.
    pub fn on_move<E: Display>(&mut self, r: Result<MoveMsg, E>, now: Instant) -> Decision {
        let Some(mv) = self.check_move(r) else {
            return Decision::Wait;
        };
        match self.rules.clock {
            Clock::Lockstep => self.play(StepAction::Execute(mv), now),
            Clock::RealTime { .. } if self.pending.is_none() => {
                self.pending = Some(mv);
                Decision::Wait
            }
            Clock::RealTime { .. } => {
                self.warnings.count("duplicate_move");
                Decision::Wait
            }
        }
    }

    /// Real time: the tick of the step out, at `now`.
    pub fn on_tick(&mut self, now: Instant) -> Decision {
        if !self.ticking() {
            return Decision::Wait;
        }
        let action = match self.pending.take() {
            Some(mv) => StepAction::Execute(mv),
            None => StepAction::StandStill,
        };
        self.play(action, now)
    }

    /// What is due at `now` without a message: a re-send or the end of the finish timeout.
    pub fn poll(&mut self, now: Instant) -> Decision {
        if let Some(t) = self.finished_at {
            if now.duration_since(t) >= self.rules.finish_timeout {
                log::warn!(
                    "{}: every target captured but no {} beacon within {:?}; stopping",
                    self.warnings.prefix(),
                    Reason::MissionComplete.name(),
                    self.rules.finish_timeout
                );
                return Decision::Stop(StopReason::WorldEmpty);
            }
            return Decision::Wait;
        }
        // Real time re-sends nothing: the next tick brings the next step.
        if self.rules.clock == Clock::Lockstep && self.driver.due(now) == StepDue::Resend {
            return Decision::Resend;
        }
        Decision::Wait
    }

    /// A valid beacon stops the run if it halts the stack.
    pub fn on_beacon(&mut self, b: &Beacon) -> Decision {
        if let Err(e) = b.validate() {
            self.warnings.warn("bad_beacon", e);
            return Decision::Wait;
        }
        if let Some(reason) = StopReason::from_beacon(b.reason) {
            log::info!(
                "{}: beacon {} (step {}, {:?}), stopping",
                self.warnings.prefix(),
                reason.as_str(),
                b.step,
                b.detail
            );
            return Decision::Stop(reason);
        }
        log::info!(
            "{}: beacon {} from the controller ({:?})",
            self.warnings.prefix(),
            Reason::SensorTimeout.name(),
            b.detail
        );
        Decision::Wait
    }

    /// The move if it is a valid one for the step out and may be executed.
    fn check_move<E: Display>(&mut self, r: Result<MoveMsg, E>) -> Option<Move> {
        let msg = match r {
            Ok(m) => m,
            Err(e) => {
                self.warnings.warn("undecodable_move", e);
                return None;
            }
        };
        let mv = match move_from_msg(&msg) {
            Ok(mv) => mv,
            Err(e) => {
                self.warnings
                    .warn("bad_move", format_args!("step {}: {e}", msg.step));
                return None;
            }
        };
        if !self.driver.answers(msg.step, &mut self.warnings) {
            return None;
        }
        if self.finished_at.is_some() {
            self.warnings.count("move_after_last_target");
            return None;
        }
        Some(mv)
    }

    /// Plays the step out at `now`; the next one goes out unless the run ends.
    fn play(&mut self, action: StepAction, now: Instant) -> Decision {
        self.stats.first_move_at.get_or_insert(now);
        let outcome = match action {
            StepAction::Execute(m) => self.world.apply(m),
            StepAction::StandStill => {
                self.stats.stand_stills += 1;
                Outcome::Nothing
            }
        };
        let played = self.driver.step();
        let step = played + 1;
        self.driver.begin(step, now);
        self.readings = self.world.observe();
        match outcome {
            Outcome::Capture => self.stats.steps_per_target.capture(played),
            Outcome::Collision => self.stats.collisions += 1,
            Outcome::Nothing => {}
        }
        self.last_outcome = Some(outcome);
        let targets = outcome == Outcome::Capture;
        if self.rules.max_steps.is_some_and(|m| step >= m) {
            return Decision::LastOutcome { targets };
        }
        if self.world.targets_remaining() == 0 && self.finished_at.is_none() {
            self.finished_at = Some(now);
            log::info!(
                "{}: every target captured at step {step}; waiting for {}",
                self.warnings.prefix(),
                Reason::MissionComplete.name()
            );
        }
        Decision::Step { targets }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_msgs::std_msgs::Header;

    const MS: Duration = Duration::from_millis(1);

    fn rules(clock: Clock) -> Rules {
        Rules {
            clock,
            max_steps: None,
            resend_after: 200 * MS,
            finish_timeout: Duration::from_secs(5),
        }
    }

    fn core(rules: Rules) -> Core {
        let world = crate::tests::config(&[]).validate().unwrap();
        Core::new(world, rules)
    }

    /// A world of one target right ahead of the robot: the first Ahead captures it.
    fn one_target_core(rules: Rules) -> Core {
        let world = World::from_text(".....\n..o..\n..^..\n.....\n.....\n", 3).unwrap();
        Core::new(world, rules)
    }

    fn mv(step: u64, code: u8) -> Result<MoveMsg, &'static str> {
        Ok(MoveMsg {
            header: Header::default(),
            step,
            r#move: code,
        })
    }

    const AHEAD: u8 = MoveMsg::AHEAD;

    #[test]
    fn lockstep_executes_the_move_for_the_step_out_and_sends_the_next() {
        let mut c = core(rules(Clock::Lockstep));
        let t0 = Instant::now();
        assert_eq!(c.start(t0), Decision::Step { targets: true });
        assert_eq!(c.step(), 0);
        assert_eq!(c.last_outcome(), None);
        let d = c.on_move(mv(0, AHEAD), t0 + 10 * MS);
        assert!(matches!(d, Decision::Step { .. }), "{d:?}");
        assert_eq!(c.step(), 1);
        assert!(c.last_outcome().is_some());
        assert_eq!(c.stats.first_move_at, Some(t0 + 10 * MS));
        // The step just sent starts its own re-send clock.
        assert_eq!(c.poll(t0 + 200 * MS), Decision::Wait);
        assert_eq!(c.poll(t0 + 210 * MS), Decision::Resend);
    }

    #[test]
    fn lockstep_resends_every_resend_after_without_a_move() {
        let mut c = core(rules(Clock::Lockstep));
        let t0 = Instant::now();
        c.start(t0);
        assert_eq!(c.poll(t0 + 50 * MS), Decision::Wait);
        assert_eq!(c.poll(t0 + 199 * MS), Decision::Wait);
        assert_eq!(c.poll(t0 + 250 * MS), Decision::Resend);
        // Counted from when it went out again.
        assert_eq!(c.poll(t0 + 400 * MS), Decision::Wait);
        assert_eq!(c.poll(t0 + 450 * MS), Decision::Resend);
        assert_eq!(c.resends(), 2);
        // A re-send repeats the step: same number, same readings.
        let before = format!("{:?}", c.readings());
        assert_eq!(c.poll(t0 + 650 * MS), Decision::Resend);
        assert_eq!((c.step(), format!("{:?}", c.readings())), (0, before));

        let mut never = core(Rules {
            resend_after: Duration::ZERO,
            ..rules(Clock::Lockstep)
        });
        never.start(t0);
        assert_eq!(never.poll(t0 + Duration::from_secs(60)), Decision::Wait);
        assert_eq!(never.resends(), 0);
    }

    #[test]
    fn stale_early_bad_and_duplicate_moves_are_dropped_and_counted() {
        let mut c = core(rules(Clock::Lockstep));
        let t0 = Instant::now();
        c.start(t0);
        assert_eq!(c.on_move(mv(0, 7), t0), Decision::Wait);
        assert_eq!(c.on_move(mv(5000, AHEAD), t0), Decision::Wait);
        assert_eq!(c.on_move(mv(3, AHEAD), t0), Decision::Wait);
        assert_eq!(c.on_move(Err("short"), t0), Decision::Wait);
        assert_eq!(c.step(), 0);
        assert!(matches!(c.on_move(mv(0, AHEAD), t0), Decision::Step { .. }));
        // The controller answering a re-send of step 0 again: stale now.
        assert_eq!(c.on_move(mv(0, AHEAD), t0), Decision::Wait);
        assert_eq!(c.step(), 1);
        for (kind, n) in [
            ("bad_move", 1),
            ("far_future_move", 1),
            ("early_move", 1),
            ("undecodable_move", 1),
            ("stale_move", 1),
        ] {
            assert_eq!(c.warnings.total(kind), n, "{kind}");
        }

        let mut rt = core(rules(Clock::RealTime { rate_hz: 10.0 }));
        rt.start(t0);
        assert_eq!(rt.on_move(mv(0, AHEAD), t0), Decision::Wait);
        assert_eq!(rt.on_move(mv(0, MoveMsg::RIGHT), t0), Decision::Wait);
        assert_eq!(rt.warnings.total("duplicate_move"), 1);
        assert_eq!(rt.step(), 0);
    }

    #[test]
    fn real_time_plays_the_pending_move_at_the_tick_or_stands_still() {
        let mut c = one_target_core(Rules {
            finish_timeout: Duration::from_secs(1),
            ..rules(Clock::RealTime { rate_hz: 10.0 })
        });
        let t0 = Instant::now();
        c.start(t0);
        // No move by the tick: stand still, outcome NOTHING.
        assert!(c.ticking());
        assert_eq!(c.on_tick(t0 + 100 * MS), Decision::Step { targets: false });
        assert_eq!((c.step(), c.stats.stand_stills), (1, 1));
        assert_eq!(c.last_outcome(), Some(Outcome::Nothing));
        // The move for step 0 comes too late: stale, and not executed.
        assert_eq!(c.on_move(mv(0, AHEAD), t0 + 120 * MS), Decision::Wait);
        assert_eq!(c.warnings.total("stale_move"), 1);
        // Never re-sent in real time, however long a step waits for its tick.
        assert_eq!(c.poll(t0 + 190 * MS), Decision::Wait);
        assert_eq!(c.poll(t0 + 5000 * MS), Decision::Wait);
        assert_eq!(c.resends(), 0);
        // In time: executed at the tick, not before.
        assert_eq!(c.on_move(mv(1, AHEAD), t0 + 150 * MS), Decision::Wait);
        assert_eq!(c.step(), 1);
        assert_eq!(c.on_tick(t0 + 200 * MS), Decision::Step { targets: true });
        assert_eq!(c.last_outcome(), Some(Outcome::Capture));
        assert_eq!(c.stats.steps_per_target.as_slice(), [2]);
        // Every target captured: the ticks stop.
        assert!(!c.ticking());
        assert_eq!(c.on_tick(t0 + 300 * MS), Decision::Wait);
        assert_eq!(c.step(), 2);
    }

    #[test]
    fn after_the_last_capture_it_waits_for_the_finish_timeout() {
        let mut c = one_target_core(rules(Clock::Lockstep));
        let t0 = Instant::now();
        c.start(t0);
        assert_eq!(
            c.on_move(mv(0, AHEAD), t0 + 10 * MS),
            Decision::Step { targets: true }
        );
        assert_eq!(c.world().targets_remaining(), 0);
        // No more moves executed, nothing re-sent.
        assert_eq!(c.on_move(mv(1, AHEAD), t0 + 20 * MS), Decision::Wait);
        assert_eq!(c.warnings.total("move_after_last_target"), 1);
        assert_eq!(c.step(), 1);
        assert_eq!(c.poll(t0 + 2 * 1000 * MS), Decision::Wait);
        assert_eq!(c.resends(), 0);
        assert_eq!(c.poll(t0 + 5009 * MS), Decision::Wait);
        assert_eq!(
            c.poll(t0 + 5010 * MS),
            Decision::Stop(StopReason::WorldEmpty)
        );
    }

    #[test]
    fn max_steps_publishes_the_last_outcome_and_stops() {
        let mut c = core(Rules {
            max_steps: Some(3),
            ..rules(Clock::Lockstep)
        });
        let t0 = Instant::now();
        c.start(t0);
        for k in 0..2 {
            assert!(matches!(c.on_move(mv(k, AHEAD), t0), Decision::Step { .. }));
        }
        let d = c.on_move(mv(2, AHEAD), t0);
        assert!(matches!(d, Decision::LastOutcome { .. }), "{d:?}");
        assert_eq!(c.step(), 3);

        let mut rt = core(Rules {
            max_steps: Some(1),
            ..rules(Clock::RealTime { rate_hz: 50.0 })
        });
        rt.start(t0);
        assert_eq!(
            rt.on_tick(t0 + 20 * MS),
            Decision::LastOutcome { targets: false }
        );
        assert_eq!(rt.stats.stand_stills, 1);
    }

    #[test]
    fn halting_beacons_stop_the_run() {
        let mut c = core(rules(Clock::Lockstep));
        let beacon = |reason: u8| Beacon {
            header: Header::default(),
            step: 9,
            reason,
            detail: String::new(),
        };
        for (code, reason) in [
            (Beacon::MISSION_COMPLETE, StopReason::MissionComplete),
            (Beacon::STUCK, StopReason::Stuck),
            (Beacon::OPERATOR_HALT, StopReason::OperatorHalt),
            (Beacon::FAULT, StopReason::Fault),
        ] {
            assert_eq!(c.on_beacon(&beacon(code)), Decision::Stop(reason));
        }
        assert_eq!(c.on_beacon(&beacon(Beacon::SENSOR_TIMEOUT)), Decision::Wait);
        assert_eq!(c.on_beacon(&beacon(200)), Decision::Wait);
        assert_eq!(c.warnings.total("bad_beacon"), 1);
    }
}
