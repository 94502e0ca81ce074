//! The controller's step logic without DDS: joins one step's three readings, feeds the learner
//! each outcome exactly once and before the next act, and decides when to act and when to halt.
//!
//! Rules (docs/protocol.md, plus what it leaves open):
//! * Sync: the controller takes its step numbers from the driver. Unsynced (at start, after
//!   `--resume`, after a sensor timeout) the first valid reading of any step `s` starts the
//!   join of step `s`.
//! * A reading of the step being joined fills its sensor's slot (a second one for the same
//!   slot is a counted duplicate). A reading of a later step (<= 1000 ahead) means the driver
//!   went on without us (real time): the join restarts at that step. Older: stale, except a
//!   reading of the step we last answered, which means the driver has not got our move: the
//!   caller publishes it again ([`ReadingEffect::Resend`]), the learner does not act twice.
//! * An outcome of the step we last acted on is given to the learner once. Outcomes of steps
//!   we did not act on (before the sync, or real-time steps we missed) are not learned from,
//!   but count for captures and for `targets_remaining == 0`.
//! * We act on step `k` when its three readings are in and the outcome of our last move is
//!   applied; if readings of a step two or more past our last move are complete and that
//!   outcome still has not come, it is counted as missing and we act anyway.
//! * STUCK when the step to act on is `stuck_steps` or more steps past the last capture (or
//!   past the sync when there was none): `stuck_steps` moves without a capture.

use kohonav_msgs::{Outcome as OutcomeMsg, SensorReading};
use kohonav_node::Warnings;
use kohonav_node::convert::{outcome_from_msg, reading_from_msg};
use kohonav_node::steps::{MAX_AHEAD, StepClass, classify};
use learners::{AnyPolicy, Policy};
use sim_world::{Move, Outcome, Reading, SENSOR_COUNT};

/// What a reading did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadingEffect {
    /// Taken into the join (or a harmless duplicate of it).
    Accepted,
    /// A reading of the step we already answered: publish that move again.
    Resend { step: u64, mv: Move },
    /// Dropped (stale or invalid; counted in the warnings).
    Dropped,
}

/// Why the controller halts by itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halt {
    /// An outcome reported `targets_remaining == 0` (its step).
    MissionComplete { step: u64 },
    /// No capture for `steps` steps before acting on `step`.
    Stuck { step: u64, steps: u64 },
}

/// The step numbers taken from the driver and the readings of one step being joined (absent
/// while unsynced).
#[derive(Debug, Clone)]
struct StepJoin {
    /// The step whose readings are being joined.
    join_step: u64,
    slots: [Option<Reading>; SENSOR_COUNT],
    /// Our last move and whether its outcome has been applied.
    last_acted: Option<(u64, Move)>,
    outcome_applied: bool,
    /// First step of the current capture-less stretch.
    stretch_start: u64,
}

impl StepJoin {
    fn at(step: u64) -> StepJoin {
        StepJoin {
            join_step: step,
            slots: [None; SENSOR_COUNT],
            last_acted: None,
            outcome_applied: false,
            stretch_start: step,
        }
    }
}

/// Counters for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    pub acts: u64,
    pub outcomes_applied: u64,
    pub captures: u64,
    pub collisions: u64,
    /// How often the controller (re)synced to the driver's step numbers.
    pub syncs: u64,
    pub first_step: Option<u64>,
}

pub struct Core {
    policy: AnyPolicy,
    stuck_steps: u64,
    sync: Option<StepJoin>,
    /// The last step acted on, kept across re-syncs (a beacon's `step`).
    last_step: Option<u64>,
    pub stats: Stats,
    pub warnings: Warnings,
}

impl Core {
    /// `stuck_steps == 0`: never STUCK.
    pub fn new(policy: AnyPolicy, stuck_steps: u64) -> Core {
        Core {
            policy,
            stuck_steps,
            sync: None,
            last_step: None,
            stats: Stats::default(),
            warnings: Warnings::new("controller"),
        }
    }

    /// Names the node in every line from now on: its fully qualified name (`/r3/controller`).
    pub fn set_name(&mut self, name: &str) {
        self.warnings.set_prefix(name);
    }

    pub fn policy(&self) -> &AnyPolicy {
        &self.policy
    }

    /// The policy (to save it) and the warnings (to report on the save) at once.
    pub fn policy_and_warnings(&mut self) -> (&AnyPolicy, &mut Warnings) {
        (&self.policy, &mut self.warnings)
    }

    /// The last step acted on (0 if none), for beacons.
    pub fn last_step(&self) -> u64 {
        self.last_step.unwrap_or(0)
    }

    pub fn is_synced(&self) -> bool {
        self.sync.is_some()
    }

    /// The step being joined, if synced.
    pub fn join_step(&self) -> Option<u64> {
        self.sync.as_ref().map(|s| s.join_step)
    }

    /// Forget the driver's step numbers (after a sensor timeout): the next reading re-syncs.
    pub fn unsync(&mut self) {
        self.sync = None;
    }

    pub fn on_reading(&mut self, sensor: usize, msg: &SensorReading) -> ReadingEffect {
        let reading = match reading_from_msg(msg, sensor) {
            Ok(r) => r,
            Err(e) => {
                self.warnings
                    .warn("bad_reading", format_args!("step {}: {e}", msg.step));
                return ReadingEffect::Dropped;
            }
        };
        let step = msg.step;
        let sync = match &mut self.sync {
            Some(s) => s,
            None => {
                self.stats.syncs += 1;
                self.stats.first_step.get_or_insert(step);
                log::info!(
                    "{}: following the driver from step {step}",
                    self.warnings.prefix()
                );
                self.sync.insert(StepJoin::at(step))
            }
        };
        if let Some((la, mv)) = sync.last_acted
            && step == la
        {
            self.warnings.count("reading_of_answered_step");
            return ReadingEffect::Resend { step, mv };
        }
        match classify(step, sync.join_step) {
            StepClass::Current => {}
            StepClass::Stale => {
                self.warnings.warn(
                    "stale_reading",
                    format_args!("reading of step {step} while at step {}", sync.join_step),
                );
                return ReadingEffect::Dropped;
            }
            StepClass::FarFuture => {
                self.warnings.warn(
                    "far_future_reading",
                    format_args!(
                        "reading of step {step} while at step {} (more than {MAX_AHEAD} ahead)",
                        sync.join_step
                    ),
                );
                return ReadingEffect::Dropped;
            }
            StepClass::Ahead => {
                if sync.slots.iter().any(Option::is_some) {
                    self.warnings.count("abandoned_step");
                }
                sync.join_step = step;
                sync.slots = [None; SENSOR_COUNT];
            }
        }
        if sync.slots[sensor].is_some() {
            self.warnings.count("duplicate_reading");
        } else {
            sync.slots[sensor] = Some(reading);
        }
        ReadingEffect::Accepted
    }

    /// Takes an outcome; `Some(Halt::MissionComplete)` when it reports no targets left.
    pub fn on_outcome(&mut self, msg: &OutcomeMsg) -> Option<Halt> {
        let outcome = match outcome_from_msg(msg) {
            Ok(o) => o,
            Err(e) => {
                self.warnings
                    .warn("bad_outcome", format_args!("step {}: {e}", msg.step));
                return None;
            }
        };
        let step = msg.step;
        match &mut self.sync {
            None => {
                // Not following a driver yet: nothing to learn, and no stray outcome may end a
                // run that has not started.
                self.warnings.count("outcome_before_sync");
                return None;
            }
            Some(sync) => {
                let ours = sync.last_acted.is_some_and(|(la, _)| la == step);
                if ours {
                    if sync.outcome_applied {
                        self.warnings.count("duplicate_outcome");
                        return None;
                    }
                    sync.outcome_applied = true;
                    self.policy.outcome(outcome);
                    self.stats.outcomes_applied += 1;
                } else if step > sync.join_step + MAX_AHEAD {
                    self.warnings.warn(
                        "far_future_outcome",
                        format_args!("outcome of step {step} while at step {}", sync.join_step),
                    );
                    return None;
                } else if sync.last_acted.is_some_and(|(la, _)| step < la) {
                    self.warnings.warn(
                        "stale_outcome",
                        format_args!("outcome of step {step} while at step {}", sync.join_step),
                    );
                    return None;
                } else {
                    // A move we did not make (before the sync, or a real-time step we missed).
                    self.warnings.count("outcome_not_ours");
                }
                match outcome {
                    Outcome::Capture => {
                        self.stats.captures += 1;
                        sync.stretch_start = sync.stretch_start.max(step + 1);
                    }
                    Outcome::Collision => self.stats.collisions += 1,
                    Outcome::Nothing => {}
                }
            }
        }
        (msg.targets_remaining == 0).then_some(Halt::MissionComplete { step })
    }

    /// Whether a move can be chosen now (readings complete, last outcome in).
    pub fn ready(&self) -> bool {
        let Some(s) = &self.sync else { return false };
        if s.slots.iter().any(Option::is_none) {
            return false;
        }
        match s.last_acted {
            None => true,
            Some((la, _)) => s.outcome_applied || s.join_step >= la + 2,
        }
    }

    /// Acts if [`Core::ready`]: the step and move to publish, or STUCK.
    pub fn act(&mut self) -> Option<Result<(u64, Move), Halt>> {
        if !self.ready() {
            return None;
        }
        let stuck_steps = self.stuck_steps;
        let s = self.sync.as_mut().expect("ready implies synced");
        let step = s.join_step;
        if let Some((la, _)) = s.last_acted
            && !s.outcome_applied
        {
            self.warnings.warn(
                "missing_outcome",
                format_args!("no outcome for step {la}; acting on step {step} without it"),
            );
        }
        let without_capture = step - s.stretch_start;
        if stuck_steps > 0 && without_capture >= stuck_steps {
            return Some(Err(Halt::Stuck {
                step,
                steps: without_capture,
            }));
        }
        let readings = s.slots.map(|r| r.expect("ready implies complete"));
        let mv = self.policy.act(&readings);
        s.last_acted = Some((step, mv));
        s.outcome_applied = false;
        s.join_step = step + 1;
        s.slots = [None; SENSOR_COUNT];
        self.last_step = Some(step);
        self.stats.acts += 1;
        Some(Ok((step, mv)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_msgs::builtin_interfaces::Time;
    use kohonav_node::convert::{outcome_msg, reading_msg};
    use learners::training::run_in;
    use learners::{PolicyKind, PolicyParams};
    use sim_world::rng::rng_from_seed;
    use sim_world::{RunSeeds, World, WorldConfig};

    fn policy(kind: PolicyKind, seed: u64) -> AnyPolicy {
        AnyPolicy::new(
            kind,
            &PolicyParams::default(),
            RunSeeds::new(seed, 0).policy,
        )
        .unwrap()
    }

    fn world(seed: u64) -> World {
        World::generate(
            &WorldConfig::default(),
            &mut rng_from_seed(RunSeeds::new(seed, 0).world),
        )
        .unwrap()
    }

    fn readings(w: &World, step: u64) -> [SensorReading; SENSOR_COUNT] {
        let r = w.sense();
        [0, 1, 2].map(|i| reading_msg(r[i], i, step, 40.0, Time::default()))
    }

    /// The protocol in-process with shuffled arrival orders gives run_in's exact counts.
    #[test]
    fn matches_run_in_whatever_the_arrival_order() {
        for kind in [PolicyKind::Kohonen, PolicyKind::Fixed] {
            let expected = run_in(&mut world(3), &mut policy(kind, 3), 100_000);
            let mut w = world(3);
            let mut core = Core::new(policy(kind, 3), 0);
            let mut counts = Vec::new();
            let (mut since, mut step) = (0u64, 0u64);
            let mut last: Option<kohonav_msgs::Outcome> = None;
            loop {
                let rs = readings(&w, step);
                // Vary the order: outcome first, last, or in the middle; readings rotated.
                let order = step % 4;
                let rot = (step % 3) as usize;
                for (j, i) in [0, 1, 2].map(|j| (j, (j + rot) % 3)) {
                    if order == j as u64
                        && let Some(o) = &last
                    {
                        assert_eq!(core.on_outcome(o), None);
                    }
                    assert_eq!(core.on_reading(i, &rs[i]), ReadingEffect::Accepted);
                }
                if order == 3
                    && let Some(o) = &last
                {
                    assert_eq!(core.on_outcome(o), None);
                }
                let (s, mv) = core.act().expect("ready").unwrap();
                assert_eq!(s, step);
                // A duplicate reading asks for the same move again and does not act.
                assert_eq!(
                    core.on_reading(1, &rs[1]),
                    ReadingEffect::Resend { step, mv }
                );
                assert!(core.act().is_none());
                let outcome = w.apply(mv);
                since += 1;
                if outcome == Outcome::Capture {
                    counts.push(since);
                    since = 0;
                }
                let msg = outcome_msg(outcome, step, w.targets_remaining() as i32, Time::default());
                step += 1;
                if w.targets_remaining() == 0 {
                    assert_eq!(
                        core.on_outcome(&msg),
                        Some(Halt::MissionComplete { step: step - 1 })
                    );
                    break;
                }
                last = Some(msg);
            }
            assert_eq!(counts, expected.steps_per_target, "{kind}");
            assert_eq!(core.stats.acts, expected.total_steps);
            assert_eq!(core.stats.outcomes_applied, expected.total_steps);
        }
    }

    #[test]
    fn waits_for_the_outcome_and_drops_bad_and_stale() {
        let w = world(1);
        let mut core = Core::new(policy(PolicyKind::Fixed, 1), 0);
        // Resume-like start at step 500.
        for (i, r) in readings(&w, 500).iter().enumerate() {
            assert_eq!(core.on_reading(i, r), ReadingEffect::Accepted);
        }
        assert_eq!(core.join_step(), Some(500));
        let (s, _) = core.act().unwrap().unwrap();
        assert_eq!(s, 500);
        for (i, r) in readings(&w, 501).iter().enumerate() {
            core.on_reading(i, r);
        }
        assert!(!core.ready(), "outcome of 500 missing");
        // Stale, far-future and invalid outcomes do not unblock it.
        let o = |step, result| kohonav_msgs::Outcome {
            step,
            result,
            targets_remaining: 5,
            ..Default::default()
        };
        core.on_outcome(&o(499, 0));
        core.on_outcome(&o(5000, 0));
        core.on_outcome(&o(500, 9));
        assert!(!core.ready());
        core.on_outcome(&o(500, 0));
        assert!(core.ready());
        core.on_outcome(&o(500, 0));
        assert_eq!(core.warnings.total("duplicate_outcome"), 1);
        assert_eq!(core.warnings.total("stale_outcome"), 1);
        assert_eq!(core.warnings.total("far_future_outcome"), 1);
        assert_eq!(core.warnings.total("bad_outcome"), 1);
        // Bad readings.
        let mut bad = readings(&w, 502)[0].clone();
        bad.kind = 7;
        assert_eq!(core.on_reading(0, &bad), ReadingEffect::Dropped);
        let wrong_frame = readings(&w, 501)[0].clone();
        assert_eq!(core.on_reading(2, &wrong_frame), ReadingEffect::Dropped);
        let mut nan = readings(&w, 501)[1].clone();
        nan.kind = SensorReading::WALL;
        nan.distance = f32::NAN;
        assert_eq!(core.on_reading(1, &nan), ReadingEffect::Dropped);
        assert_eq!(core.warnings.total("bad_reading"), 3);
        core.act().unwrap().unwrap();
        let stale = readings(&w, 400)[0].clone();
        assert_eq!(core.on_reading(0, &stale), ReadingEffect::Dropped);
        let far = readings(&w, 5000)[0].clone();
        assert_eq!(core.on_reading(0, &far), ReadingEffect::Dropped);
        assert_eq!(core.warnings.total("stale_reading"), 1);
        assert_eq!(core.warnings.total("far_future_reading"), 1);
        // Re-sync after a timeout: a new driver at step 0.
        core.unsync();
        for (i, r) in readings(&w, 0).iter().enumerate() {
            assert_eq!(core.on_reading(i, r), ReadingEffect::Accepted);
        }
        assert_eq!(core.act().unwrap().unwrap().0, 0);
        assert_eq!(core.stats.syncs, 2);
        assert_eq!(core.last_step(), 0);
    }

    #[test]
    fn real_time_skips_and_stuck() {
        let w = world(1);
        let mut core = Core::new(policy(PolicyKind::Fixed, 1), 10);
        for (i, r) in readings(&w, 0).iter().enumerate() {
            core.on_reading(i, r);
        }
        core.act().unwrap().unwrap();
        // The driver went on: readings of step 3 complete, outcome of 0 never came.
        for (i, r) in readings(&w, 3).iter().enumerate() {
            core.on_reading(i, r);
        }
        assert!(core.ready());
        assert_eq!(core.act().unwrap().unwrap().0, 3);
        assert_eq!(core.warnings.total("missing_outcome"), 1);
        // A capture reported for a step we did not act on still resets the stretch.
        let cap = kohonav_msgs::Outcome {
            step: 4,
            result: kohonav_msgs::Outcome::CAPTURE,
            targets_remaining: 3,
            ..Default::default()
        };
        assert_eq!(core.on_outcome(&cap), None);
        assert_eq!(core.stats.captures, 1);
        for (i, r) in readings(&w, 14).iter().enumerate() {
            core.on_reading(i, r);
        }
        assert_eq!(
            core.act().unwrap().unwrap().0,
            14,
            "9 steps without capture"
        );
        let nothing = kohonav_msgs::Outcome {
            step: 14,
            ..cap.clone()
        };
        let nothing = kohonav_msgs::Outcome {
            result: kohonav_msgs::Outcome::NOTHING,
            ..nothing
        };
        assert_eq!(core.on_outcome(&nothing), None);
        for (i, r) in readings(&w, 15).iter().enumerate() {
            core.on_reading(i, r);
        }
        assert_eq!(
            core.act(),
            Some(Err(Halt::Stuck {
                step: 15,
                steps: 10
            }))
        );
    }

    /// Found by the hostile-topic test: before the controller follows a driver, a stray
    /// `Outcome{targets_remaining: 0}` must not end the run.
    #[test]
    fn a_stray_final_outcome_before_sync_does_not_halt() {
        let mut core = Core::new(policy(PolicyKind::Fixed, 1), 0);
        let stray = outcome_msg(sim_world::Outcome::Capture, 7, 0, Time::default());
        assert!(core.on_outcome(&stray).is_none());
        assert_eq!(core.warnings.total("outcome_before_sync"), 1);
    }
}
