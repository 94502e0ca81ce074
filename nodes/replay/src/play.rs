//! A replay under way: the tokio loops that publish what [`crate::core`] schedules, paced
//! ([`Replay::paced`]) or in lockstep with a live controller ([`Replay::lockstep`]), sleeping
//! until each message is due, listening for the controller's moves and for a signal, and
//! renewing a writer a killed reader holds up.

use std::collections::BTreeMap;
use std::pin::pin;
use std::time::{Duration, Instant};

use futures::StreamExt;
use kohonav_bag::{Bag, Record};
use kohonav_msgs::Move;
use kohonav_node::driver::StepDue;
use kohonav_node::topics;
use kohonav_node::{RosNode, Warnings, shutdown::Shutdown};
use ros2_client::{MessageInfo, Subscription};

use crate::Config;
use crate::core::{
    Cut, END_OF_BAG, Ending, LastOutcome, LiveMoves, Lockstep, MATCH_SETTLE, PacingErrors, Pass,
    Script, ScriptStep, Summary, recorded_moves,
};
use crate::publishers::{AnyPublisher, Wrote};

/// A replay under way: what it publishes with and what it counts into.
pub(crate) struct Replay<'a> {
    pub config: &'a Config,
    pub bag: &'a Bag,
    /// The node the publishers renew their writers on.
    pub node: RosNode,
    pub publishers: BTreeMap<&'static str, AnyPublisher>,
    pub shutdown: Shutdown,
    pub warnings: Warnings,
    pub summary: Summary,
}

/// The moves a live controller publishes.
trait MoveStream: futures::Stream<Item = ros2_client::ReadResult<(Move, MessageInfo)>> + Unpin {}
impl<S: futures::Stream<Item = ros2_client::ReadResult<(Move, MessageInfo)>> + Unpin> MoveStream
    for S
{
}

impl Replay<'_> {
    /// At the recorded pace (or as fast as possible), `--loop` times; with `--compare`, the
    /// controller's moves are collected meanwhile and compared at the end.
    pub async fn paced(
        &mut self,
        records: &[(&Record, &'static str)],
        moves: Option<&Subscription<Move>>,
    ) {
        let mut controller_moves = LiveMoves::default();
        let mut pacing = PacingErrors::default();
        let stopped = loop {
            let mut stream = moves.map(|s| Box::pin(s.async_stream()));
            if let Some(signal) = self
                .pass(records, stream.as_mut(), &mut controller_moves, &mut pacing)
                .await
            {
                break signal.to_string();
            }
            self.summary.passes += 1;
            if let Some(mut s) = stream.take() {
                // Moves still in flight for the last steps.
                let grace = tokio::time::sleep(Duration::from_secs(1));
                let mut grace = pin!(grace);
                loop {
                    tokio::select! {
                        _ = &mut grace => break,
                        Some(Ok((m, _))) = s.next() => controller_moves.seen(&m),
                    }
                }
            }
            if !self.config.repeat {
                break END_OF_BAG.to_string();
            }
        };
        self.summary.stopped_by = stopped;
        self.summary.pacing = pacing.pacing();
        if self.config.compare {
            self.summary.compare = Some(controller_moves.agreement(&recorded_moves(self.bag)));
        }
    }

    /// One pass over the records; the signal that interrupted it, if one did.
    async fn pass(
        &mut self,
        records: &[(&Record, &'static str)],
        mut moves: Option<&mut impl MoveStream>,
        controller_moves: &mut LiveMoves,
        pacing: &mut PacingErrors,
    ) -> Option<&'static str> {
        let mut pass = Pass::new(self.config.rate, records, Instant::now());
        for &(record, path) in records {
            let due = pass.due(record.log_time);
            if let Some(due) = due {
                // While waiting, collect the controller's moves and watch for a signal.
                loop {
                    tokio::select! {
                        _ = tokio::time::sleep_until(due.into()) => break,
                        signal = self.shutdown.recv() => return Some(signal),
                        Some(m) = async { match moves.as_mut() { Some(s) => s.next().await, None => std::future::pending().await } } => {
                            if let Ok((m, _)) = m { controller_moves.seen(&m); }
                        }
                    }
                }
            } else if let Some(signal) = futures::FutureExt::now_or_never(self.shutdown.recv()) {
                return Some(signal);
            }
            let now = Instant::now();
            let (written, at) = match self.write(path, &record.data) {
                Wrote::Yes => (true, now),
                Wrote::No => (false, now),
                Wrote::HeldUp => {
                    let written = match self.renew_and_write(path, &record.data).await {
                        Ok(written) => written,
                        Err(signal) => return Some(signal),
                    };
                    let resumed = Instant::now();
                    pass.held_up(due, resumed);
                    (written, resumed)
                }
            };
            if !written {
                continue;
            }
            self.summary.count(path);
            pass.written(record.log_time, now, at, pacing);
        }
        None
    }

    /// Publishes recorded `data` on `path`, if the replay publishes that topic, renewing at once
    /// a writer a reader holds up; whether it was written. Bytes that do not decode are a
    /// `not_published` warning.
    fn publish(&mut self, path: &str, data: &[u8]) -> bool {
        let Some(p) = self.publishers.get_mut(path) else {
            return false;
        };
        match p.publish(&mut self.node, data, &mut self.warnings) {
            Ok(written) => written,
            Err(e) => {
                self.warnings
                    .warn("not_published", format_args!("{path}: {e}"));
                false
            }
        }
    }

    /// As [`Replay::publish`], but a write a reader holds up is left to the caller.
    fn write(&mut self, path: &str, data: &[u8]) -> Wrote {
        let Some(p) = self.publishers.get_mut(path) else {
            return Wrote::No;
        };
        match p.write(data, &mut self.warnings) {
            Ok(wrote) => wrote,
            Err(e) => {
                self.warnings
                    .warn("not_published", format_args!("{path}: {e}"));
                Wrote::No
            }
        }
    }

    /// After a write to `path` a reader held up: renews the writer, lets the live readers
    /// match the new one ([`MATCH_SETTLE`], as before the first message) and writes `data` with
    /// it; whether it was written, or the signal that cut the wait short. Until a reader has
    /// matched the new writer it drops what that sends, and repair does not bring a reader that
    /// matched late the writer's first samples. Measured with a live recorder and a replay of
    /// 2500 poses a second: writing at once, it lost the held-up pose and the 267 after it
    /// (those that fell due during the write's 100 ms timeout, sent at once); waiting, but
    /// writing the held-up pose at once, it lost that pose at each renewal.
    async fn renew_and_write(&mut self, path: &str, data: &[u8]) -> Result<bool, &'static str> {
        let Some(p) = self.publishers.get_mut(path) else {
            return Ok(false);
        };
        if !p.renew(&mut self.node, &mut self.warnings) {
            return Ok(false);
        }
        tokio::select! {
            _ = tokio::time::sleep(MATCH_SETTLE) => {}
            signal = self.shutdown.recv() => return Err(signal),
        }
        Ok(self.publish(path, data))
    }

    /// The recorded driver's steps one at a time, each published until the live controller's
    /// move for it comes (re-sent and given up on by [`Lockstep`]), then the mission's end.
    pub async fn lockstep(&mut self, moves: &Subscription<Move>) {
        // The latched world first, as a simulator would have it up before step 0.
        let bag = self.bag;
        for path in [topics::MAP.path, topics::TARGETS.path] {
            if let Some(r) = bag.on(path).next()
                && self.publish(path, &r.data)
            {
                self.summary.count(path);
            }
        }
        let script = Script::of(bag, &mut self.warnings);
        let mut stream = pin!(moves.async_stream());
        let mut lockstep = Lockstep::new(script, self.config.move_timeout, Instant::now());
        // An interrupted run ends with the outcome it had reached and re-sends nothing.
        let mut cut = None;
        while let Some(s) = lockstep.begin(Instant::now()) {
            self.publish_step(&s);
            match self.await_move(&s, &mut lockstep, &mut stream).await {
                Ok(()) => self.summary.count_step(&s),
                Err(c) => {
                    cut = Some(c);
                    break;
                }
            }
        }
        let stopped = self.end(lockstep.ending(cut)).await;
        self.summary.compare = Some(lockstep.agreement());
        self.summary.passes = 1;
        self.summary.stopped_by = stopped.to_string();
    }

    /// Publishes step `s` again until its move comes or the move timeout passes; what cut
    /// that short otherwise.
    async fn await_move(
        &mut self,
        s: &ScriptStep<'_>,
        lockstep: &mut Lockstep<'_>,
        moves: &mut impl MoveStream,
    ) -> Result<(), Cut> {
        loop {
            let resend_at = lockstep.resend_at().unwrap_or_else(Instant::now);
            tokio::select! {
                _ = tokio::time::sleep_until(resend_at.into()) => match lockstep.due(Instant::now(), &mut self.warnings) {
                    StepDue::Wait => {}
                    StepDue::Resend => self.publish_step(s),
                    StepDue::GiveUp => return Ok(()),
                },
                signal = self.shutdown.recv() => return Err(Cut::Signal(signal)),
                item = moves.next() => match item {
                    Some(Ok((m, _))) => {
                        if lockstep.answers(&m, &mut self.warnings) {
                            return Ok(());
                        }
                    }
                    Some(Err(e)) => { self.warnings.warn("bad_move", format_args!("{e:?}")); }
                    None => return Err(Cut::NoMoves),
                }
            }
        }
    }

    /// The outcome of step k−1 (if any) and the readings of step k.
    fn publish_step(&mut self, s: &ScriptStep<'_>) {
        if let Some(o) = s.outcome_before {
            self.publish(topics::OUTCOME.path, o);
        }
        for (topic, data) in topics::SENSORS.iter().zip(s.readings) {
            self.publish(topic.path, data);
        }
    }

    /// The mission's end: its last outcome and the unanswered readings once, then (unless
    /// stopped by a signal) the outcome again; returns what stopped the replay.
    async fn end(&mut self, ending: Ending<'_>) -> &'static str {
        if let Some(o) = ending.last_outcome {
            self.publish(topics::OUTCOME.path, o);
            self.summary.count(topics::OUTCOME.path);
        }
        let unanswered = ending.unanswered.into_iter().flatten();
        for (topic, data) in topics::SENSORS.iter().zip(unanswered) {
            self.publish(topic.path, data);
            self.summary.count(topic.path);
        }
        let Some(o) = ending.resent() else {
            return ending.stopped;
        };
        let mut resends = LastOutcome::new(Instant::now());
        while let Some(at) = resends.next_at() {
            tokio::select! {
                _ = tokio::time::sleep_until(at.into()) => {
                    if resends.due(Instant::now()) {
                        self.publish(topics::OUTCOME.path, o);
                    }
                }
                signal = self.shutdown.recv() => return signal,
            }
        }
        ending.stopped
    }
}
