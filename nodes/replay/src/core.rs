//! The replay's logic without DDS: which recorded topics and messages it publishes, when each
//! falls due, when the wait for readers is over, how lockstep pairs the recorded steps with the
//! live controller's moves, and what the summary counts. The shell (lib.rs, play.rs) publishes,
//! sleeps and listens; time is passed in.
//!
//! Rules:
//! * A protocol topic is published if the bag has it (a message, or a publisher the recorder
//!   saw) and `--topics` names it; by default every such topic, with `--compare` all but the
//!   moves and the beacons (the live controller's own).
//! * The messages of those topics from `--start-offset` on go out in log-time order, each
//!   `(log_time - first log_time) / rate` after its pass began (`--fast`: at once). A write a
//!   reader held up shifts what follows by the pause, which is not caught up on.
//! * Pacing compares each gap between two written messages with the recorded gap over the
//!   rate, from the attempt to write the later to the time the earlier went out.
//! * Readers ([`ReaderWait`]): the first message goes [`MATCH_SETTLE`] after the last new match.
//! * Lockstep ([`Script`], [`Lockstep`]): the steps with all three readings, up to the first no
//!   recorded move answered. Step k goes out as the outcome of step k−1 and the readings of step
//!   k, again every [`RESEND_AFTER`] until a move for step k comes, and is given up on after
//!   `--move-timeout` (`missing_move`). The first live move seen for a step is the one compared.
//!   At the end ([`Ending`]) the last outcome and the unanswered readings go out once and, at
//!   the end of the bag, the outcome [`LAST_OUTCOME_RESENDS`] more times.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::bail;
use kohonav_bag::{Bag, Record};
use kohonav_msgs::{Move, Outcome, SensorReading, decode};
use kohonav_node::Warnings;
use kohonav_node::driver::{StepDriver, StepDue};
use kohonav_node::topics::{self, TopicSpec};
use serde::Serialize;

use crate::{Config, ReaderWait};

/// What stops a replay that was not interrupted.
pub const END_OF_BAG: &str = "end of bag";

/// How long a reader our writer has just matched may still take to match our writer: the
/// two sides of discovery are independent (each learns the other's endpoint from the other's
/// announcement), and until the reader knows our writer it drops what we send, so what went
/// out before comes only by repair, after a heartbeat, if at all. The writer side has no sign
/// of the reader's match (ros2-client's `Publisher` exposes no acknowledgement state), so the
/// first message waits this long after the last new match.
pub const MATCH_SETTLE: Duration = Duration::from_millis(500);

/// Re-send a lockstep step without its move after this long, as the simulator does.
pub const RESEND_AFTER: Duration = Duration::from_millis(200);
/// How often the mission's last outcome goes out again (every [`RESEND_AFTER`]): a single
/// sample can still be in flight when the replay shuts its writer down, and a controller that
/// never sees the mission's end waits for it forever.
pub const LAST_OUTCOME_RESENDS: u64 = 5;

/// The protocol topic a recorded topic name is (a namespaced recording matches by suffix).
pub fn spec_of(recorded: &str) -> Option<&'static TopicSpec> {
    topics::ALL
        .iter()
        .find(|s| recorded == s.path || recorded.ends_with(s.path))
}

/// The protocol topics this replay publishes, in the protocol's order.
pub fn topics_to_publish(config: &Config, bag: &Bag) -> Vec<&'static TopicSpec> {
    topics::ALL
        .iter()
        .filter(|s| wanted(config, bag, s))
        .collect()
}

/// Whether the replay publishes `spec`: only topics the bag has (a message, or a publisher
/// the recorder saw), so a bag made before a topic existed does not advertise it.
fn wanted(config: &Config, bag: &Bag, spec: &TopicSpec) -> bool {
    let in_bag = |t: &String| spec_of(t).is_some_and(|s| s.path == spec.path);
    if !bag.offered_qos.keys().any(in_bag) && !bag.records.iter().any(|r| in_bag(&r.topic)) {
        return false;
    }
    if !config.topics.is_empty() {
        return config
            .topics
            .iter()
            .any(|t| spec_of(t).is_some_and(|s| s.path == spec.path));
    }
    // Fed to a live controller, the replay plays the driver only.
    !(config.compare && (spec.path == topics::CMD_MOVE.path || spec.path == topics::BEACON.path))
}

/// Recorded messages on the `published` topics, in log-time order, from the start offset on,
/// each with its protocol topic.
pub fn records_to_play<'a>(
    config: &Config,
    bag: &'a Bag,
    published: &[&'static TopicSpec],
) -> anyhow::Result<Vec<(&'a Record, &'static str)>> {
    let first = bag.records.iter().map(|r| r.log_time).min().unwrap_or(0);
    let from = first + config.start_offset.as_nanos() as u64;
    let mut records: Vec<(&Record, &'static str)> = bag
        .records
        .iter()
        .filter(|r| r.log_time >= from)
        .filter_map(|r| {
            spec_of(&r.topic)
                .filter(|s| published.iter().any(|p| p.path == s.path))
                .map(|s| (r, s.path))
        })
        .collect();
    records.sort_by_key(|(r, _)| r.log_time);
    if records.is_empty() {
        bail!(
            "{}: nothing to replay (check --topics and --start-offset)",
            bag.mcap_path.display()
        );
    }
    Ok(records)
}

/// The wait for readers before the first message, fed each topic's matched subscribers: a
/// sample written before a volatile reader has matched never reaches it.
/// [`ReaderWait::FirstMatches`] is over once every topic has a reader, or 0.3 s after the
/// first one matched, or after 1.5 s; [`ReaderWait::AtLeast`] once every topic has `n`, and
/// fails after its timeout.
#[derive(Debug, Clone)]
pub struct ReaderWaiting {
    wait: ReaderWait,
    begun: Instant,
    first_match: Option<Instant>,
    last_new_match: Option<Instant>,
    counts: Vec<usize>,
}

impl ReaderWaiting {
    /// A wait for the readers of `topics` topics, begun at `now`.
    pub fn new(wait: ReaderWait, topics: usize, now: Instant) -> ReaderWaiting {
        ReaderWaiting {
            wait,
            begun: now,
            first_match: None,
            last_new_match: None,
            counts: vec![0; topics],
        }
    }

    /// The subscribers of each topic (named `paths`, in the same order) at `now`: whether the
    /// wait is over, or the error of an [`ReaderWait::AtLeast`] that timed out.
    pub fn observe(
        &mut self,
        now: Instant,
        counts: Vec<usize>,
        paths: &[&str],
    ) -> anyhow::Result<bool> {
        if counts.iter().zip(&self.counts).any(|(n, c)| n > c) {
            self.last_new_match = Some(now);
        }
        self.counts = counts;
        if self.counts.iter().any(|&c| c > 0) {
            self.first_match.get_or_insert(now);
        }
        let waited = now.saturating_duration_since(self.begun);
        Ok(match self.wait {
            ReaderWait::FirstMatches => {
                let settled = self.first_match.is_some_and(|t| {
                    now.saturating_duration_since(t) >= Duration::from_millis(300)
                });
                self.counts.iter().all(|&c| c > 0)
                    || settled
                    || waited >= Duration::from_millis(1500)
            }
            ReaderWait::AtLeast { n, timeout } => {
                if self.counts.iter().all(|&c| c >= n) {
                    true
                } else if waited >= timeout {
                    let short: Vec<String> = paths
                        .iter()
                        .zip(&self.counts)
                        .filter(|&(_, &c)| c < n)
                        .map(|(path, c)| format!("{path} has {c}"))
                        .collect();
                    bail!(
                        "--wait-for-subscribers {n}: after {:.1} s {} (--wait-timeout SECS waits longer)",
                        timeout.as_secs_f64(),
                        short.join(", ")
                    );
                } else {
                    false
                }
            }
        })
    }

    /// When the first message may go once the wait is over: [`MATCH_SETTLE`] after the last
    /// new match (`None`: nothing matched, at once).
    pub fn settled_at(&self) -> Option<Instant> {
        self.last_new_match.map(|t| t + MATCH_SETTLE)
    }
}

/// The schedule of one pass over the records at `--rate` (or as fast as possible).
#[derive(Debug, Clone)]
pub struct Pass {
    rate: Option<f64>,
    start: Instant,
    /// The first record's log time.
    base: u64,
    /// How far the schedule has moved on for writer renewals.
    paused: Duration,
    /// The log time of the last message written and when it went out.
    last: Option<(u64, Instant)>,
}

impl Pass {
    /// A pass over `records` (not empty) begun at `start`.
    pub fn new(rate: Option<f64>, records: &[(&Record, &str)], start: Instant) -> Pass {
        Pass {
            rate,
            start,
            base: records[0].0.log_time,
            paused: Duration::ZERO,
            last: None,
        }
    }

    /// When the message logged at `log_time` is due (`None`: as fast as possible).
    pub fn due(&self, log_time: u64) -> Option<Instant> {
        self.rate.map(|rate| {
            self.start
                + self.paused
                + Duration::from_secs_f64((log_time - self.base) as f64 / 1e9 / rate)
        })
    }

    /// A write due at `due` that a reader held up was done with at `resumed`: the recorded
    /// pace goes on from there, the pause not caught up on (that would send what fell due
    /// meanwhile, 0.6 s of the bag, in one burst).
    pub fn held_up(&mut self, due: Option<Instant>, resumed: Instant) {
        if let Some(due) = due {
            self.paused += resumed.saturating_duration_since(due);
        }
    }

    /// The message logged at `log_time` was written: tried at `tried`, out at `at` (later
    /// than `tried` after a renewal). Its gap from the last one goes into `pacing`.
    pub fn written(
        &mut self,
        log_time: u64,
        tried: Instant,
        at: Instant,
        pacing: &mut PacingErrors,
    ) {
        if let (Some(rate), Some((t, last_at))) = (self.rate, self.last) {
            let want = (log_time - t) as f64 / 1e9 / rate;
            pacing
                .0
                .push(((tried - last_at).as_secs_f64() - want).abs() * 1e3);
        }
        self.last = Some((log_time, at));
    }
}

/// Each paced gap's distance from the recorded gap over the rate, in ms, over every pass.
#[derive(Debug, Clone, Default)]
pub struct PacingErrors(Vec<f64>);

impl PacingErrors {
    /// Their median and 95th percentile (`None`: no gap was timed).
    pub fn pacing(mut self) -> Option<Pacing> {
        let e = &mut self.0;
        if e.is_empty() {
            return None;
        }
        e.sort_by(f64::total_cmp);
        Some(Pacing {
            gaps: e.len(),
            median_abs_error_ms: e[e.len() / 2],
            p95_abs_error_ms: e[(e.len() * 95 / 100).min(e.len() - 1)],
        })
    }
}

/// The moves a live controller sent, the first for each step.
#[derive(Debug, Clone, Default)]
pub struct LiveMoves(BTreeMap<u64, u8>);

impl LiveMoves {
    pub fn seen(&mut self, m: &Move) {
        self.0.entry(m.step).or_insert(m.r#move);
    }

    /// How they compare with the `recorded` moves.
    pub fn agreement(&self, recorded: &BTreeMap<u64, u8>) -> Agreement {
        let mut a = Agreement::default();
        for (step, mv) in recorded {
            match self.0.get(step) {
                Some(m) if m == mv => {
                    a.compared += 1;
                    a.agreed += 1;
                }
                Some(_) => {
                    a.compared += 1;
                    a.first_disagreement.get_or_insert(*step);
                }
                None => a.missing += 1,
            }
        }
        a.agreement = if a.compared > 0 {
            a.agreed as f64 / a.compared as f64
        } else {
            f64::NAN
        };
        a
    }
}

/// The recorded moves, the first for each step (those that do not decode left out).
pub fn recorded_moves(bag: &Bag) -> BTreeMap<u64, u8> {
    let mut out = BTreeMap::new();
    for r in bag.on(topics::CMD_MOVE.path) {
        if let Ok(m) = decode::<Move>(&r.data) {
            out.entry(m.step).or_insert(m.r#move);
        }
    }
    out
}

/// One recorded step as the driver published it.
#[derive(Default)]
struct StepMessages<'a> {
    readings: [Option<&'a [u8]>; 3],
    /// The outcome of this step's move.
    outcome: Option<&'a [u8]>,
}

/// One step of the recorded driver, as lockstep publishes it again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScriptStep<'a> {
    pub step: u64,
    /// The outcome of the step before (none before the first move).
    pub outcome_before: Option<&'a [u8]>,
    /// Left, ahead, right (the order of [`topics::SENSORS`]).
    pub readings: [&'a [u8]; 3],
}

/// The recorded run as lockstep plays it: the steps the recorded controller answered, then the
/// end: the last outcome (nothing answers it), after it the readings of the step no recorded
/// move answered, if the bag has them.
#[derive(Debug, Clone)]
pub struct Script<'a> {
    recorded: BTreeMap<u64, u8>,
    steps: Vec<ScriptStep<'a>>,
    last_outcome: Option<&'a [u8]>,
    unanswered: Option<[&'a [u8]; 3]>,
}

impl<'a> Script<'a> {
    /// The script of `bag`; readings that do not decode are counted (`undecodable_reading`),
    /// as are steps without all three readings (`incomplete_step`, skipped).
    pub fn of(bag: &'a Bag, warnings: &mut Warnings) -> Script<'a> {
        let mut by_step: BTreeMap<u64, StepMessages<'a>> = BTreeMap::new();
        for (k, topic) in topics::SENSORS.iter().enumerate() {
            for r in bag.on(topic.path) {
                match decode::<SensorReading>(&r.data) {
                    Ok(m) => {
                        by_step.entry(m.step).or_default().readings[k].get_or_insert(&r.data);
                    }
                    Err(_) => warnings.count("undecodable_reading"),
                }
            }
        }
        for r in bag.on(topics::OUTCOME.path) {
            if let Ok(o) = decode::<Outcome>(&r.data) {
                by_step
                    .entry(o.step)
                    .or_default()
                    .outcome
                    .get_or_insert(&r.data);
            }
        }
        let mut script = Script {
            recorded: recorded_moves(bag),
            steps: Vec::new(),
            last_outcome: None,
            unanswered: None,
        };
        for (&step, msgs) in &by_step {
            let [Some(l), Some(a), Some(r)] = msgs.readings else {
                warnings.count("incomplete_step");
                continue;
            };
            if !script.recorded.contains_key(&step) {
                script.unanswered = Some([l, a, r]);
                break;
            }
            script.steps.push(ScriptStep {
                step,
                outcome_before: script.last_outcome,
                readings: [l, a, r],
            });
            script.last_outcome = msgs.outcome;
        }
        script
    }
}

/// What cut a lockstep short at the step that was out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cut {
    Signal(&'static str),
    /// The moves' stream ended.
    NoMoves,
}

/// A lockstep comparison under way: which recorded step is out, when it goes out again or is
/// given up on (a [`StepDriver`]), and the live moves seen.
#[derive(Debug, Clone)]
pub struct Lockstep<'a> {
    script: Script<'a>,
    /// The index of the step out in `script.steps`.
    out: Option<usize>,
    driver: StepDriver,
    move_timeout: Duration,
    live: LiveMoves,
}

impl<'a> Lockstep<'a> {
    pub fn new(script: Script<'a>, move_timeout: Duration, now: Instant) -> Lockstep<'a> {
        Lockstep {
            script,
            out: None,
            driver: StepDriver::new(0, RESEND_AFTER, now).give_up_after(move_timeout),
            move_timeout,
            live: LiveMoves::default(),
        }
    }

    /// The next step, out from `now`: publish it. `None` after the last.
    pub fn begin(&mut self, now: Instant) -> Option<ScriptStep<'a>> {
        let i = self.out.map_or(0, |i| i + 1);
        let s = *self.script.steps.get(i)?;
        self.out = Some(i);
        self.driver.begin(s.step, now);
        Some(s)
    }

    /// When the step out is next due to go out again.
    pub fn resend_at(&self) -> Option<Instant> {
        self.driver.resend_at()
    }

    /// What the step out needs at `now`: [`StepDue::Resend`] (publish it again) or
    /// [`StepDue::GiveUp`] (no move within the move timeout: a `missing_move` warning; go on).
    pub fn due(&mut self, now: Instant, warnings: &mut Warnings) -> StepDue {
        let due = self.driver.due(now);
        if due == StepDue::GiveUp {
            warnings.warn(
                "missing_move",
                format_args!(
                    "no move for step {} within {:?}",
                    self.driver.step(),
                    self.move_timeout
                ),
            );
        }
        due
    }

    /// A move from the live controller, kept if the first for its step; whether it answers
    /// the step out (any other is counted in `warnings`, see [`StepDriver::answers`]).
    pub fn answers(&mut self, m: &Move, warnings: &mut Warnings) -> bool {
        self.live.seen(m);
        self.driver.answers(m.step, warnings)
    }

    /// What goes out at the end: after the last step, the script's last outcome and the
    /// unanswered readings; cut short at a step, the outcome that step began with.
    pub fn ending(&self, cut: Option<Cut>) -> Ending<'a> {
        let at = self.out.map(|i| self.script.steps[i].outcome_before);
        match (cut, at) {
            (None, _) | (Some(_), None) => Ending {
                last_outcome: self.script.last_outcome,
                unanswered: self.script.unanswered,
                stopped: END_OF_BAG,
            },
            (Some(cut), Some(outcome_before)) => Ending {
                last_outcome: outcome_before,
                unanswered: None,
                stopped: match cut {
                    Cut::Signal(signal) => signal,
                    Cut::NoMoves => END_OF_BAG,
                },
            },
        }
    }

    /// The live moves against the recorded ones.
    pub fn agreement(&self) -> Agreement {
        self.live.agreement(&self.script.recorded)
    }
}

/// The end of a lockstep comparison: what goes out once, and what stopped it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ending<'a> {
    pub last_outcome: Option<&'a [u8]>,
    /// Left, ahead, right.
    pub unanswered: Option<[&'a [u8]; 3]>,
    pub stopped: &'static str,
}

impl<'a> Ending<'a> {
    /// The outcome to send [`LAST_OUTCOME_RESENDS`] more times: the last one, at the end of
    /// the bag (an interrupted run re-sends nothing).
    pub fn resent(&self) -> Option<&'a [u8]> {
        self.last_outcome.filter(|_| self.stopped == END_OF_BAG)
    }
}

/// The re-sends of the mission's last outcome: nothing answers it, so it goes out every
/// [`RESEND_AFTER`], [`LAST_OUTCOME_RESENDS`] times.
#[derive(Debug, Clone)]
pub struct LastOutcome(StepDriver);

impl LastOutcome {
    pub fn new(now: Instant) -> LastOutcome {
        LastOutcome(StepDriver::new(0, RESEND_AFTER, now))
    }

    /// When to look again (`None`: every re-send is done).
    pub fn next_at(&self) -> Option<Instant> {
        (self.0.resends() < LAST_OUTCOME_RESENDS)
            .then(|| self.0.resend_at())
            .flatten()
    }

    /// Whether the outcome goes out again at `now`.
    pub fn due(&mut self, now: Instant) -> bool {
        self.0.due(now) == StepDue::Resend
    }
}

/// How the controller's moves compared with the recorded ones.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Agreement {
    /// Steps with a recorded move and a move from the controller.
    pub compared: u64,
    pub agreed: u64,
    pub agreement: f64,
    pub first_disagreement: Option<u64>,
    /// Steps with a recorded move the controller never answered.
    pub missing: u64,
}

/// How closely the replay kept the recorded gaps between messages.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Pacing {
    pub gaps: usize,
    pub median_abs_error_ms: f64,
    pub p95_abs_error_ms: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub bag: String,
    pub mode: String,
    pub published: BTreeMap<String, u64>,
    pub passes: u64,
    pub compare: Option<Agreement>,
    pub pacing: Option<Pacing>,
    /// Writers renewed because a matched reader stopped acknowledging (a killed peer): the
    /// `publisher_renewed` warnings.
    pub writer_renewals: u64,
    pub warnings: BTreeMap<&'static str, u64>,
    pub stopped_by: String,
}

impl Summary {
    /// The summary of a replay of `bag` as `config` says, before anything went out.
    pub fn new(config: &Config, bag: &Bag) -> Summary {
        Summary {
            bag: bag.mcap_path.display().to_string(),
            mode: match (config.compare, config.lockstep) {
                (true, true) => "compare, lockstep".into(),
                (true, false) => "compare, paced".into(),
                _ => "replay".into(),
            },
            ..Summary::default()
        }
    }

    /// One more message published on `path`.
    pub fn count(&mut self, path: &str) {
        *self.published.entry(path.to_string()).or_default() += 1;
    }

    /// A lockstep step played: counted once, however often it went out.
    pub fn count_step(&mut self, s: &ScriptStep<'_>) {
        for topic in topics::SENSORS {
            self.count(topic.path);
        }
        if s.outcome_before.is_some() {
            self.count(topics::OUTCOME.path);
        }
    }

    /// The warnings' totals, the writer renewals among them.
    pub fn count_warnings(&mut self, warnings: &Warnings) {
        self.warnings = warnings.totals();
        self.writer_renewals = warnings.total("publisher_renewed");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Args;
    use clap::Parser;
    use kohonav_msgs::encode;

    const MS: Duration = Duration::from_millis(1);

    fn config(args: &[&str]) -> Config {
        let argv = ["kohonav_replay", "BAG", "--domain", "0"]
            .iter()
            .chain(args);
        Config::from_args(Args::try_parse_from(argv).unwrap()).unwrap()
    }

    fn record(topic: &str, log_time: u64, data: Vec<u8>) -> Record {
        Record {
            topic: topic.into(),
            type_name: String::new(),
            log_time,
            data,
            channel_id: 0,
            sequence: 0,
            publish_time: log_time,
        }
    }

    fn bag(records: Vec<Record>) -> Bag {
        Bag {
            mcap_path: "run.mcap".into(),
            records,
            offered_qos: BTreeMap::new(),
        }
    }

    fn paths(specs: &[&TopicSpec]) -> Vec<&'static str> {
        specs.iter().map(|s| s.path).collect()
    }

    fn reading(step: u64) -> Vec<u8> {
        encode(&SensorReading {
            step,
            ..SensorReading::default()
        })
    }

    fn outcome(step: u64) -> Vec<u8> {
        encode(&Outcome {
            step,
            ..Outcome::default()
        })
    }

    fn mv(step: u64, r#move: u8) -> Move {
        Move {
            step,
            r#move,
            ..Move::default()
        }
    }

    #[test]
    fn only_the_bags_topics_go_out_and_compare_plays_the_driver_only() {
        let mut b = bag(vec![
            record("/ns/robot/pose", 0, vec![]),
            record(topics::CMD_MOVE.path, 0, vec![]),
            record(topics::BEACON.path, 0, vec![]),
            record("/not/a/kohonav/topic", 0, vec![]),
        ]);
        // A publisher the recorder saw, without a message.
        b.offered_qos.insert(topics::MAP.path.into(), String::new());
        let all = topics_to_publish(&config(&[]), &b);
        assert_eq!(
            paths(&all),
            [
                topics::CMD_MOVE.path,
                topics::BEACON.path,
                topics::MAP.path,
                topics::POSE.path
            ]
        );
        let compare = topics_to_publish(&config(&["--compare"]), &b);
        assert_eq!(paths(&compare), [topics::MAP.path, topics::POSE.path]);
        let chosen = topics_to_publish(&config(&["--topics", "/robot/pose,/robot/outcome"]), &b);
        assert_eq!(paths(&chosen), [topics::POSE.path]);
    }

    #[test]
    fn records_go_in_log_time_order_from_the_start_offset() {
        let s = 1_000_000_000;
        let b = bag(vec![
            record(topics::POSE.path, 3 * s, vec![3]),
            record(topics::POSE.path, 0, vec![0]),
            record(topics::MAP.path, 2 * s, vec![2]),
            record(topics::POSE.path, s, vec![1]),
        ]);
        let c = config(&["--start-offset", "1"]);
        let pose = [spec_of(topics::POSE.path).unwrap()];
        let played = records_to_play(&c, &b, &pose).unwrap();
        let got: Vec<(u8, &str)> = played.iter().map(|(r, p)| (r.data[0], *p)).collect();
        assert_eq!(got, [(1, topics::POSE.path), (3, topics::POSE.path)]);
        let e = records_to_play(&config(&["--start-offset", "4"]), &b, &pose).unwrap_err();
        assert_eq!(
            e.to_string(),
            "run.mcap: nothing to replay (check --topics and --start-offset)"
        );
    }

    #[test]
    fn a_pass_keeps_the_rate_and_moves_on_after_a_held_up_write() {
        let s = 1_000_000_000;
        let b = bag(vec![
            record(topics::POSE.path, 10 * s, vec![]),
            record(topics::POSE.path, 11 * s, vec![]),
            record(topics::POSE.path, 13 * s, vec![]),
        ]);
        let records: Vec<(&Record, &str)> =
            b.records.iter().map(|r| (r, topics::POSE.path)).collect();
        let t0 = Instant::now();
        let mut pass = Pass::new(Some(2.0), &records, t0);
        assert_eq!(pass.due(10 * s), Some(t0));
        assert_eq!(pass.due(11 * s), Some(t0 + 500 * MS));
        // The second write was held up 300 ms past its due time: what follows moves on by that.
        pass.held_up(Some(t0 + 500 * MS), t0 + 800 * MS);
        assert_eq!(pass.due(13 * s), Some(t0 + 1800 * MS));
        assert_eq!(Pass::new(None, &records, t0).due(13 * s), None);
    }

    #[test]
    fn pacing_is_each_gaps_distance_from_the_recorded_gap() {
        let s = 1_000_000_000;
        let b = bag(vec![record(topics::POSE.path, 0, vec![])]);
        let records: Vec<(&Record, &str)> =
            b.records.iter().map(|r| (r, topics::POSE.path)).collect();
        let t0 = Instant::now();
        let mut pacing = PacingErrors::default();
        let mut pass = Pass::new(Some(1.0), &records, t0);
        pass.written(0, t0, t0, &mut pacing);
        // 1 s recorded, 1.1 s taken.
        pass.written(s, t0 + 1100 * MS, t0 + 1100 * MS, &mut pacing);
        // Out 0.5 s after its attempt (a renewal): the next gap counts from when it went out.
        pass.written(2 * s, t0 + 2100 * MS, t0 + 2600 * MS, &mut pacing);
        pass.written(3 * s, t0 + 3600 * MS, t0 + 3600 * MS, &mut pacing);
        let p = pacing.pacing().unwrap();
        assert_eq!(p.gaps, 3);
        assert!((p.median_abs_error_ms - 0.0).abs() < 1e-6, "{p:?}");
        assert!((p.p95_abs_error_ms - 100.0).abs() < 1e-6, "{p:?}");
        // As fast as possible, nothing is timed.
        let mut none = PacingErrors::default();
        let mut fast = Pass::new(None, &records, t0);
        fast.written(0, t0, t0, &mut none);
        fast.written(s, t0 + MS, t0 + MS, &mut none);
        assert!(none.pacing().is_none());
    }

    #[test]
    fn the_first_live_move_of_a_step_is_compared() {
        let recorded: BTreeMap<u64, u8> = [(0, 1), (1, 2), (2, 0), (3, 1)].into();
        let mut live = LiveMoves::default();
        live.seen(&mv(0, 1));
        live.seen(&mv(1, 0));
        live.seen(&mv(1, 2));
        live.seen(&mv(3, 1));
        live.seen(&mv(9, 1));
        let a = live.agreement(&recorded);
        assert_eq!((a.compared, a.agreed, a.missing), (3, 2, 1));
        assert_eq!(a.first_disagreement, Some(1));
        assert!((a.agreement - 2.0 / 3.0).abs() < 1e-12);
        assert!(LiveMoves::default().agreement(&recorded).agreement.is_nan());
    }

    #[test]
    fn the_first_matches_wait_ends_soon_after_a_first_reader() {
        let t0 = Instant::now();
        let topics = [topics::POSE.path, topics::MAP.path];
        let mut w = ReaderWaiting::new(ReaderWait::FirstMatches, 2, t0);
        assert!(!w.observe(t0, vec![0, 0], &topics).unwrap());
        assert!(!w.observe(t0 + 100 * MS, vec![1, 0], &topics).unwrap());
        assert!(!w.observe(t0 + 399 * MS, vec![1, 0], &topics).unwrap());
        assert!(w.observe(t0 + 400 * MS, vec![1, 0], &topics).unwrap());
        assert_eq!(w.settled_at(), Some(t0 + 100 * MS + MATCH_SETTLE));
        // Every topic matched: at once, settling after the last new match.
        let mut w = ReaderWaiting::new(ReaderWait::FirstMatches, 2, t0);
        assert!(!w.observe(t0, vec![1, 0], &topics).unwrap());
        assert!(w.observe(t0 + 50 * MS, vec![1, 1], &topics).unwrap());
        assert_eq!(w.settled_at(), Some(t0 + 50 * MS + MATCH_SETTLE));
        // No reader at all: 1.5 s, then no settling.
        let mut w = ReaderWaiting::new(ReaderWait::FirstMatches, 2, t0);
        assert!(!w.observe(t0 + 1499 * MS, vec![0, 0], &topics).unwrap());
        assert!(w.observe(t0 + 1500 * MS, vec![0, 0], &topics).unwrap());
        assert_eq!(w.settled_at(), None);
    }

    #[test]
    fn an_at_least_wait_names_the_topics_short_of_readers() {
        let t0 = Instant::now();
        let topics = [topics::MAP.path, topics::POSE.path];
        let wait = ReaderWait::AtLeast {
            n: 2,
            timeout: Duration::from_secs(1),
        };
        let mut w = ReaderWaiting::new(wait, 2, t0);
        assert!(!w.observe(t0 + 500 * MS, vec![2, 1], &topics).unwrap());
        let e = w.observe(t0 + 1000 * MS, vec![2, 1], &topics).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--wait-for-subscribers 2: after 1.0 s /robot/pose has 1 (--wait-timeout SECS waits longer)"
        );
        let mut w = ReaderWaiting::new(wait, 2, t0);
        assert!(w.observe(t0 + 900 * MS, vec![2, 3], &topics).unwrap());
    }

    /// Steps 0-3 with outcomes; step 1 lacks its right reading, step 3 has no recorded move;
    /// one left reading does not decode.
    fn lockstep_bag() -> Bag {
        let mut records = Vec::new();
        for step in 0..4 {
            for (k, topic) in topics::SENSORS.iter().enumerate() {
                if !(step == 1 && k == 2) {
                    records.push(record(topic.path, step, reading(step)));
                }
            }
            records.push(record(topics::OUTCOME.path, step, outcome(step)));
        }
        records.push(record(topics::SENSORS[0].path, 9, vec![0, 1, 0, 0]));
        for (step, m) in [(0, 2), (1, 0), (2, 1)] {
            records.push(record(topics::CMD_MOVE.path, step, encode(&mv(step, m))));
        }
        bag(records)
    }

    #[test]
    fn the_script_pairs_each_step_with_the_outcome_before_it() {
        let b = lockstep_bag();
        let mut warnings = Warnings::new("test");
        let script = Script::of(&b, &mut warnings);
        assert_eq!(warnings.total("undecodable_reading"), 1);
        assert_eq!(warnings.total("incomplete_step"), 1);
        let steps: Vec<(u64, Option<Vec<u8>>)> = script
            .steps
            .iter()
            .map(|s| (s.step, s.outcome_before.map(<[u8]>::to_vec)))
            .collect();
        // Step 1 is skipped: step 2 goes out with the outcome of step 0's move.
        assert_eq!(steps, [(0, None), (2, Some(outcome(0)))]);
        assert!(
            script
                .steps
                .iter()
                .all(|s| s.readings == [&reading(s.step)[..]; 3])
        );
        assert_eq!(script.last_outcome, Some(&outcome(2)[..]));
        assert_eq!(script.unanswered, Some([&reading(3)[..]; 3]));
        assert_eq!(script.recorded, [(0, 2), (1, 0), (2, 1)].into());
    }

    #[test]
    fn lockstep_resends_a_step_gives_up_on_it_and_ends_with_the_last_outcome() {
        let b = lockstep_bag();
        let mut warnings = Warnings::new("test");
        let t0 = Instant::now();
        let mut ls = Lockstep::new(Script::of(&b, &mut warnings), Duration::from_secs(1), t0);
        assert_eq!(ls.begin(t0).map(|s| s.step), Some(0));
        assert_eq!(ls.due(t0 + 100 * MS, &mut warnings), StepDue::Wait);
        assert_eq!(ls.resend_at(), Some(t0 + RESEND_AFTER));
        assert_eq!(ls.due(t0 + RESEND_AFTER, &mut warnings), StepDue::Resend);
        // A move for a step not out is kept for the comparison all the same.
        assert!(!ls.answers(&mv(1, 1), &mut warnings));
        assert_eq!(warnings.total("early_move"), 1);
        assert!(ls.answers(&mv(0, 2), &mut warnings));
        let t1 = t0 + 300 * MS;
        assert_eq!(ls.begin(t1).map(|s| s.step), Some(2));
        assert!(!ls.answers(&mv(0, 1), &mut warnings));
        assert_eq!(warnings.total("stale_move"), 1);
        // No move for step 2: given up on at the first re-send a second after it began.
        for k in 1..5 {
            assert_eq!(
                ls.due(t1 + k * RESEND_AFTER, &mut warnings),
                StepDue::Resend
            );
        }
        assert_eq!(
            ls.due(t1 + 5 * RESEND_AFTER, &mut warnings),
            StepDue::GiveUp
        );
        assert_eq!(warnings.total("missing_move"), 1);
        assert_eq!(ls.begin(t1 + 5 * RESEND_AFTER), None);
        let end = ls.ending(None);
        assert_eq!(end.last_outcome, Some(&outcome(2)[..]));
        assert_eq!(end.unanswered, Some([&reading(3)[..]; 3]));
        assert_eq!((end.stopped, end.resent()), (END_OF_BAG, end.last_outcome));
        // Step 0 agreed (the first move seen for it, not the later stale one), step 1's early
        // move did not, step 2 was never answered.
        let a = ls.agreement();
        assert_eq!((a.compared, a.agreed, a.missing), (2, 1, 1));
        assert_eq!(a.first_disagreement, Some(1));
    }

    #[test]
    fn a_cut_lockstep_ends_with_the_outcome_it_had_reached() {
        let b = lockstep_bag();
        let mut warnings = Warnings::new("test");
        let t0 = Instant::now();
        let mut ls = Lockstep::new(Script::of(&b, &mut warnings), Duration::from_secs(1), t0);
        ls.begin(t0);
        assert!(ls.answers(&mv(0, 2), &mut warnings));
        ls.begin(t0);
        let signal = ls.ending(Some(Cut::Signal("SIGINT")));
        assert_eq!(signal.last_outcome, Some(&outcome(0)[..]));
        assert_eq!((signal.unanswered, signal.stopped), (None, "SIGINT"));
        assert_eq!(signal.resent(), None);
        // The controller's moves ended: the end of the bag, its outcome re-sent.
        let no_moves = ls.ending(Some(Cut::NoMoves));
        assert_eq!(no_moves.stopped, END_OF_BAG);
        assert_eq!(no_moves.resent(), Some(&outcome(0)[..]));
    }

    #[test]
    fn the_last_outcome_goes_out_again_every_resend_after_five_times() {
        let t0 = Instant::now();
        let mut last = LastOutcome::new(t0);
        assert!(!last.due(t0 + 100 * MS));
        let mut sent = Vec::new();
        while let Some(at) = last.next_at() {
            assert!(last.due(at));
            sent.push(at);
        }
        let want: Vec<Instant> = (1..=5).map(|k| t0 + k * RESEND_AFTER).collect();
        assert_eq!(sent, want);
    }

    #[test]
    fn a_lockstep_step_counts_once_with_its_outcome() {
        let mut s = Summary::new(&config(&["--compare", "--lockstep"]), &bag(vec![]));
        assert_eq!(
            (s.bag.as_str(), s.mode.as_str()),
            ("run.mcap", "compare, lockstep")
        );
        let r = reading(1);
        let o = outcome(0);
        s.count_step(&ScriptStep {
            step: 0,
            outcome_before: None,
            readings: [&r; 3],
        });
        s.count_step(&ScriptStep {
            step: 1,
            outcome_before: Some(&o),
            readings: [&r; 3],
        });
        let want: BTreeMap<String, u64> = topics::SENSORS
            .iter()
            .map(|p| (p.path.to_string(), 2))
            .chain([(topics::OUTCOME.path.to_string(), 1)])
            .collect();
        assert_eq!(s.published, want);
        assert_eq!(
            Summary::new(&config(&["--compare"]), &bag(vec![])).mode,
            "compare, paced"
        );
        assert_eq!(Summary::new(&config(&[]), &bag(vec![])).mode, "replay");
    }
}
