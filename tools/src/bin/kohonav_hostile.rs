//! kohonav_hostile: a hostile publisher for robustness tests of the node stack.
//!
//!   kohonav_hostile [--domain D] [--namespace NS] --duration SECS [--rate-multiplier 10]
//!                   [--step-rate 100] [--seed 1] [--topics sensors,outcome,cmd_move]
//!   kohonav_hostile [--domain D] --burst ROUNDS --handshake controller|simulator [--seed 1]
//!
//! From its own DDS participant it floods the robot's step topics (the three sensor topics,
//! `/robot/outcome`, `/robot/cmd_move`) for `--duration` seconds with one message per topic
//! per round, `--step-rate × --rate-multiplier` rounds per second (default 100 Hz × 10, i.e.
//! ten times the real-time step rate the tests use), and prints a JSON report of what it sent
//! to stdout.
//!
//! Every message goes out through a raw publisher registered under the topic's own name and
//! type name, whose payload is a byte string serialized verbatim: random bytes, other types'
//! encodings (std_msgs/String, Beacon, the other kohonav messages), truncated encodings, and
//! well-formed messages that break the contract (NaN / infinite / negative distances, unknown
//! kind, move and result codes, wrong frame_ids, bad max_range, targets_remaining < -1).
//! Once it has seen the controller's first move (so the controller is synced) it adds
//! well-formed, valid messages of past steps (at least 10 before the newest move seen) and of
//! far-future steps (a million or more ahead).
//!
//! What it never sends: a valid message any node could accept for a current or near step. The
//! payloads of the random, wrong-type and truncated categories are checked before they go out
//! by decoding every prefix of them (a decoder that ignores trailing bytes sees one of them) as
//! the topic's type; one of which some prefix decodes to a valid message that is neither stale
//! nor far-future by the margins above is discarded unsent (counted as `discarded_dangerous`,
//! and per category in `discarded`). So a lockstep run under attack must move exactly as it
//! does without it.
//!
//! The contract-violation categories (`CONTRACT`) are built to break docs/protocol.md and are
//! always sent, at the tempting steps: they are what the nodes' own `validate()` and frame
//! checks must refuse, so a too-lenient check changes the run instead of silencing the
//! attacker. Those of them the nodes' checks would accept are counted in `passed_validate`
//! (it must stay empty).
//!
//! `--burst ROUNDS --handshake controller|simulator` counts exactly how one node treats
//! contract violations. Against a lone controller (sensor and outcome topics): valid readings
//! of step 1000 until its `Move{1000}`, then the outcome and readings of 1001 until
//! `Move{1001}` (so every topic is matched), then ROUNDS rounds of contract violations only,
//! then the outcome of 1001 and readings of 1002 until `Move{1002}`. Against a lone lockstep
//! simulator (`/robot/cmd_move`): its first readings, a valid move until the next step's
//! readings, the ROUNDS rounds, a valid move until the next readings. Each topic's samples are
//! delivered in order, so when the last answer comes, the node has taken every violation: its
//! `bad_reading` / `bad_outcome` / `bad_move` counts must equal what `sent` reports.
//!
//! The choices come from `sim_world::rng::rng_from_seed(--seed)`; what is sent depends only on
//! the seed and on the newest step seen (the live step, for the past / far-future messages).

use std::collections::BTreeMap;
use std::pin::{Pin, pin};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use futures::{Stream, StreamExt};
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading};
use kohonav_node::{DdsArgs, Parameters, RosNode, logging, qos, topics};
use ros2_client::{MessageInfo, MessageTypeName, Name, Publisher, ReadResult};
use serde::ser::SerializeTuple;
use serde::{Serialize, Serializer};
use sim_world::rng::{KohonavRng, below, rng_from_seed};

/// Valid messages of the past are at least this many steps before the newest move seen.
const PAST_MARGIN: u64 = 10;
/// Valid messages of the future are at least this many steps after the newest move seen.
const FUTURE_MARGIN: u64 = 1_000_000;

/// Well-formed messages that break the contract of docs/protocol.md: always sent, never
/// discarded (see the module doc).
const CONTRACT: [&str; 9] = [
    "nan_distance",
    "inf_distance",
    "negative_distance",
    "unknown_kind",
    "wrong_frame_id",
    "bad_max_range",
    "unknown_result",
    "bad_targets_remaining",
    "unknown_move",
];

fn is_contract(category: &str) -> bool {
    CONTRACT.contains(&category)
}

/// The controller's first step in a `--burst` (far from the tempting steps of a fresh run).
const BURST_STEP: u64 = 1000;
/// How long a `--burst` handshake may wait for the node's answer.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(15);

/// The node a `--burst` is aimed at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Handshake {
    /// A lone controller: sensor and outcome topics.
    Controller,
    /// A lone lockstep simulator: `/robot/cmd_move`.
    Simulator,
}

#[derive(Parser)]
#[command(
    name = "kohonav_hostile",
    about = "Flood the robot's topics with invalid, stale, far-future and undecodable messages",
    allow_negative_numbers = true
)]
struct Cli {
    #[command(flatten)]
    dds: DdsArgs,
    /// How long to attack, in seconds.
    #[arg(long, required_unless_present = "burst")]
    duration: Option<f64>,
    /// Instead of a timed flood: this many rounds of contract violations only, between the
    /// handshakes of --handshake (see the module doc), then exit.
    #[arg(long, requires = "handshake", conflicts_with = "duration")]
    burst: Option<u64>,
    /// The node a --burst is aimed at (it sets the topics).
    #[arg(long, value_enum, requires = "burst")]
    handshake: Option<Handshake>,
    /// The flood rate as a multiple of --step-rate.
    #[arg(long, default_value_t = 10.0)]
    rate_multiplier: f64,
    /// The normal step rate (Hz) the flood rate is a multiple of.
    #[arg(long, default_value_t = 100.0)]
    step_rate: f64,
    /// Seed of the choices.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Topics to attack (comma separated): sensors, outcome, cmd_move.
    #[arg(
        long,
        default_value = "sensors,outcome,cmd_move",
        value_delimiter = ','
    )]
    topics: Vec<String>,
}

/// A payload serialized verbatim (a CDR tuple of bytes has neither length nor padding).
struct Raw(Vec<u8>);

impl Serialize for Raw {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

/// `std_msgs/msg/String`, sent under another type's name.
#[derive(Serialize)]
struct StringMsg {
    data: String,
}

/// Which protocol topic a payload is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Sensor(usize),
    Outcome,
    Move,
}

impl Target {
    fn path(self) -> &'static str {
        match self {
            Target::Sensor(i) => topics::SENSORS[i].path,
            Target::Outcome => topics::OUTCOME.path,
            Target::Move => topics::CMD_MOVE.path,
        }
    }

    fn type_name(self) -> MessageTypeName {
        match self {
            Target::Sensor(_) => MessageTypeName::new("kohonav_msgs", "SensorReading"),
            Target::Outcome => MessageTypeName::new("kohonav_msgs", "Outcome"),
            Target::Move => MessageTypeName::new("kohonav_msgs", "Move"),
        }
    }

    /// The categories this topic gets; the ones needing the live step last.
    fn categories(self) -> &'static [&'static str] {
        match self {
            Target::Sensor(_) => &[
                "random_bytes",
                "wrong_type",
                "truncated",
                "nan_distance",
                "inf_distance",
                "negative_distance",
                "unknown_kind",
                "wrong_frame_id",
                "bad_max_range",
                "past_step",
                "far_future_step",
            ],
            Target::Outcome => &[
                "random_bytes",
                "wrong_type",
                "truncated",
                "unknown_result",
                "bad_targets_remaining",
                "past_step",
                "far_future_step",
            ],
            Target::Move => &[
                "random_bytes",
                "wrong_type",
                "truncated",
                "unknown_move",
                "past_step",
                "far_future_step",
            ],
        }
    }
}

fn needs_live(category: &str) -> bool {
    matches!(category, "past_step" | "far_future_step")
}

/// The CDR body (no encapsulation header) of `msg`.
fn body<T: Serialize>(msg: &T) -> Vec<u8> {
    kohonav_msgs::encode(msg)[4..].to_vec()
}

fn stamp(rng: &mut KohonavRng) -> Time {
    Time::new(below(rng, 2_000_000_000) as i32, below(rng, 1_000_000_000))
}

fn header(rng: &mut KohonavRng, frame: &str) -> Header {
    Header::new(stamp(rng), frame)
}

fn u32_of(rng: &mut KohonavRng) -> u32 {
    (below(rng, 1 << 16) << 16) | below(rng, 1 << 16)
}

fn u64_of(rng: &mut KohonavRng) -> u64 {
    (u64::from(u32_of(rng)) << 32) | u64::from(u32_of(rng))
}

/// A step "near" the live one (or anywhere when none is known), to make invalid messages as
/// tempting as possible.
fn tempting_step(rng: &mut KohonavRng, live: Option<u64>) -> u64 {
    match live {
        Some(l) => l + u64::from(below(rng, 3)),
        None => u64::from(below(rng, 4)),
    }
}

fn sensor_msg(
    rng: &mut KohonavRng,
    frame: &str,
    step: u64,
    kind: u8,
    distance: f32,
    max_range: f32,
) -> SensorReading {
    SensorReading {
        header: header(rng, frame),
        step,
        kind,
        distance,
        max_range,
    }
}

/// A valid message of `target` at `step`.
fn valid_body(rng: &mut KohonavRng, target: Target, step: u64) -> Vec<u8> {
    match target {
        Target::Sensor(i) => {
            let frame = SensorReading::FRAME_IDS[i];
            let kind = below(rng, 3) as u8;
            let m = if kind == SensorReading::EMPTY {
                sensor_msg(rng, frame, step, kind, f32::NAN, 40.0)
            } else {
                let d = below(rng, 40) as f32;
                sensor_msg(rng, frame, step, kind, d, 40.0)
            };
            body(&m)
        }
        Target::Outcome => body(&Outcome {
            header: header(rng, ""),
            step,
            result: below(rng, 3) as u8,
            // 0 would be MISSION_COMPLETE, were the outcome accepted.
            targets_remaining: below(rng, 3) as i32 - 1,
        }),
        Target::Move => body(&Move {
            header: header(rng, ""),
            step,
            r#move: below(rng, 3) as u8,
        }),
    }
}

fn random_bytes(rng: &mut KohonavRng, max_len: u32) -> Vec<u8> {
    let n = below(rng, max_len + 1);
    (0..n).map(|_| below(rng, 256) as u8).collect()
}

/// One candidate payload of `category` for `target`.
fn payload(rng: &mut KohonavRng, target: Target, category: &str, live: Option<u64>) -> Vec<u8> {
    let step = tempting_step(rng, live);
    match category {
        "random_bytes" => random_bytes(rng, 96),
        "wrong_type" => match below(rng, 5) {
            0 => body(&StringMsg {
                data: String::from_utf8_lossy(&random_bytes(rng, 40)).into_owned(),
            }),
            1 => body(&Beacon {
                header: header(rng, "left"),
                step,
                reason: below(rng, 5) as u8,
                detail: "hostile".into(),
            }),
            2 => valid_body(rng, Target::Move, step),
            3 => valid_body(rng, Target::Outcome, step),
            _ => {
                let i = below(rng, 3) as usize;
                valid_body(rng, Target::Sensor(i), step)
            }
        },
        "truncated" => {
            let mut b = valid_body(rng, target, step);
            let keep = below(rng, b.len() as u32);
            b.truncate(keep as usize);
            b
        }
        "nan_distance" | "inf_distance" | "negative_distance" | "unknown_kind"
        | "wrong_frame_id" | "bad_max_range" => {
            let Target::Sensor(i) = target else {
                unreachable!("sensor categories only for sensor topics")
            };
            let frame = SensorReading::FRAME_IDS[i];
            let seen = 1 + below(rng, 2) as u8;
            let m = match category {
                "nan_distance" => sensor_msg(rng, frame, step, seen, f32::NAN, 40.0),
                "inf_distance" => {
                    let d = if below(rng, 2) == 0 {
                        f32::INFINITY
                    } else {
                        f32::NEG_INFINITY
                    };
                    let kind = below(rng, 3) as u8;
                    sensor_msg(rng, frame, step, kind, d, 40.0)
                }
                "negative_distance" => {
                    let d = -((1 + below(rng, 1000)) as f32) / 10.0;
                    sensor_msg(rng, frame, step, seen, d, 40.0)
                }
                "unknown_kind" => {
                    let kind = 3 + below(rng, 253) as u8;
                    sensor_msg(rng, frame, step, kind, 1.0, 40.0)
                }
                "wrong_frame_id" => {
                    let others = ["map", "", "LEFT", "ahead ", "base_link", "left\0"];
                    let wrong = if below(rng, 2) == 0 {
                        SensorReading::FRAME_IDS[(i + 1 + below(rng, 2) as usize) % 3]
                    } else {
                        others[below(rng, others.len() as u32) as usize]
                    };
                    sensor_msg(rng, wrong, step, seen, 1.0, 40.0)
                }
                _ => {
                    let ranges = [f32::NAN, 0.0, -40.0, f32::INFINITY];
                    let r = ranges[below(rng, 4) as usize];
                    sensor_msg(rng, frame, step, seen, 1.0, r)
                }
            };
            body(&m)
        }
        "unknown_result" => body(&Outcome {
            header: header(rng, ""),
            step,
            result: 3 + below(rng, 253) as u8,
            targets_remaining: 0,
        }),
        "bad_targets_remaining" => body(&Outcome {
            header: header(rng, ""),
            step,
            result: below(rng, 3) as u8,
            targets_remaining: -2 - below(rng, 1000) as i32,
        }),
        "unknown_move" => body(&Move {
            header: header(rng, ""),
            step,
            r#move: 3 + below(rng, 253) as u8,
        }),
        "past_step" => {
            let live = live.expect("past_step needs the live step");
            let s = u64_of(rng) % (live - PAST_MARGIN + 1);
            valid_body(rng, target, s)
        }
        "far_future_step" => {
            let live = live.expect("far_future_step needs the live step");
            let s = if below(rng, 4) == 0 {
                u64::MAX - u64::from(below(rng, 1000))
            } else {
                live.saturating_add(FUTURE_MARGIN + u64::from(below(rng, 1 << 30)))
            };
            valid_body(rng, target, s)
        }
        other => unreachable!("unknown category {other}"),
    }
}

/// The payload as it goes on the wire: rustdds pads a serialized payload with zero bytes to a
/// multiple of 4, so pad it here and check exactly those bytes (a truncated outcome whose
/// lost tail was zero is whole again after the padding).
fn wire(mut bytes: Vec<u8>) -> Vec<u8> {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(0);
    }
    bytes
}

/// Whether a valid message of `step` is harmless: stale or far future by the margins.
fn harmless_step(step: u64, live: Option<u64>) -> bool {
    match live {
        None => false,
        Some(l) => step + PAST_MARGIN <= l || step >= l.saturating_add(FUTURE_MARGIN),
    }
}

/// The steps of the prefixes of `payload` that decode as a `target` message the nodes' checks
/// (`validate()`, and the sensor topic's frame) accept.
fn accepted_steps(target: Target, payload: &[u8]) -> impl Iterator<Item = u64> + '_ {
    let mut bytes = kohonav_msgs::CDR_LE.to_vec();
    bytes.extend_from_slice(payload);
    (4..=bytes.len()).filter_map(move |n| {
        let b = &bytes[..n];
        match target {
            Target::Sensor(i) => kohonav_msgs::decode::<SensorReading>(b).ok().and_then(|m| {
                (m.validate().is_ok() && m.header.frame_id == SensorReading::FRAME_IDS[i])
                    .then_some(m.step)
            }),
            Target::Outcome => kohonav_msgs::decode::<Outcome>(b)
                .ok()
                .and_then(|m| m.validate().is_ok().then_some(m.step)),
            Target::Move => kohonav_msgs::decode::<Move>(b)
                .ok()
                .and_then(|m| m.validate().is_ok().then_some(m.step)),
        }
    })
}

/// Whether some prefix of `payload` decodes as a valid `target` message that a node could
/// accept (see the module doc).
fn dangerous(target: Target, payload: &[u8], live: Option<u64>) -> bool {
    accepted_steps(target, payload).any(|s| !harmless_step(s, live))
}

/// Whether the nodes' checks accept some prefix of `payload`, whatever its step.
fn passes_validate(target: Target, payload: &[u8]) -> bool {
    accepted_steps(target, payload).next().is_some()
}

#[derive(Default)]
struct Report {
    seed: u64,
    duration_s: f64,
    rounds_per_s: f64,
    rounds: u64,
    /// Per topic, per category: messages published.
    sent: BTreeMap<&'static str, BTreeMap<&'static str, u64>>,
    total_sent: u64,
    /// Candidates that could have been accepted by a node, not sent.
    discarded_dangerous: u64,
    /// The same per category (never a contract-violation one).
    discarded: BTreeMap<&'static str, u64>,
    /// Contract violations sent although the nodes' checks accept them (a too-lenient
    /// `validate()`): must stay empty.
    passed_validate: BTreeMap<&'static str, u64>,
    /// `--burst`: valid messages of the handshakes (not in `sent`).
    handshake_sent: u64,
    publish_errors: u64,
    /// Seconds from the start until the controller's first move was seen.
    live_seen_after_s: Option<f64>,
    /// The newest controller move step seen.
    last_live_step: Option<u64>,
    /// Moves of the controller seen (its steps/s, roughly, over the attack).
    moves_seen: u64,
}

/// JSON without serde_json (this crate does not depend on it): numbers and plain keys only.
impl Report {
    fn json(&self) -> String {
        fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
            v.map_or_else(|| "null".to_string(), |x| x.to_string())
        }
        fn map(m: &BTreeMap<&str, u64>) -> String {
            let c: Vec<String> = m.iter().map(|(k, n)| format!("\"{k}\": {n}")).collect();
            format!("{{{}}}", c.join(", "))
        }
        let sent: Vec<String> = self
            .sent
            .iter()
            .map(|(topic, cats)| format!("    \"{topic}\": {}", map(cats)))
            .collect();
        format!(
            "{{\n  \"seed\": {},\n  \"duration_s\": {},\n  \"rounds_per_s\": {},\n  \"rounds\": {},\n  \"sent\": {{\n{}\n  }},\n  \"total_sent\": {},\n  \"discarded_dangerous\": {},\n  \"discarded\": {},\n  \"passed_validate\": {},\n  \"handshake_sent\": {},\n  \"publish_errors\": {},\n  \"live_seen_after_s\": {},\n  \"last_live_step\": {},\n  \"moves_seen\": {}\n}}",
            self.seed,
            self.duration_s,
            self.rounds_per_s,
            self.rounds,
            sent.join(",\n"),
            self.total_sent,
            self.discarded_dangerous,
            map(&self.discarded),
            map(&self.passed_validate),
            self.handshake_sent,
            self.publish_errors,
            opt(self.live_seen_after_s),
            opt(self.last_live_step),
            self.moves_seen
        )
    }
}

async fn publish(p: &Publisher<Raw>, bytes: Vec<u8>, report: &mut Report) -> bool {
    match p.async_publish(Raw(bytes)).await {
        Ok(()) => true,
        Err(e) => {
            report.publish_errors += 1;
            log::debug!("publish failed: {e}");
            false
        }
    }
}

/// One round: one payload per topic, of the category `round` picks from `pick(topic)`.
async fn round(
    pubs: &[(Target, Publisher<Raw>)],
    rng: &mut KohonavRng,
    live: Option<u64>,
    pick: impl Fn(Target) -> Vec<&'static str>,
    report: &mut Report,
) {
    let r = report.rounds;
    report.rounds += 1;
    for (k, (t, p)) in pubs.iter().enumerate() {
        let cats = pick(*t);
        let mut cat = cats[(r as usize + k) % cats.len()];
        if needs_live(cat) && live.is_none() {
            let plain: Vec<_> = cats.iter().filter(|c| !needs_live(c)).collect();
            cat = plain[below(rng, plain.len() as u32) as usize];
        }
        let bytes = wire(payload(rng, *t, cat, live));
        if is_contract(cat) {
            // Sent whatever the nodes' checks say: refusing it is their job.
            if passes_validate(*t, &bytes) {
                *report.passed_validate.entry(cat).or_insert(0) += 1;
            }
        } else if dangerous(*t, &bytes, live) {
            report.discarded_dangerous += 1;
            *report.discarded.entry(cat).or_insert(0) += 1;
            continue;
        }
        if publish(p, bytes, report).await {
            *report
                .sent
                .entry(t.path())
                .or_default()
                .entry(cat)
                .or_insert(0) += 1;
            report.total_sent += 1;
        }
    }
}

/// A `--burst` handshake: publishes the valid `msgs` every 0.2 s until `answers` yields one
/// (not of our own publishers) that `done` accepts.
async fn handshake<T, S>(
    pubs: &[(Target, Publisher<Raw>)],
    msgs: &[(Target, Vec<u8>)],
    answers: &mut Pin<&mut S>,
    own: &[ros2_client::Gid],
    done: impl Fn(&T) -> bool,
    what: &str,
    report: &mut Report,
) -> anyhow::Result<()>
where
    S: Stream<Item = ReadResult<(T, MessageInfo)>>,
{
    let end = Instant::now() + HANDSHAKE_TIMEOUT;
    let mut resend = tokio::time::interval(Duration::from_millis(200));
    loop {
        tokio::select! {
            biased;
            a = answers.next() => match a {
                Some(Ok((m, info))) if !own.contains(&info.publisher_gid()) && done(&m) => return Ok(()),
                Some(_) => {}
                None => anyhow::bail!("the answers' stream ended while waiting for {what}"),
            },
            _ = resend.tick() => {
                anyhow::ensure!(Instant::now() < end, "no {what} within {HANDSHAKE_TIMEOUT:?}");
                for (t, bytes) in msgs {
                    let (_, p) = pubs.iter().find(|(u, _)| u == t).expect("a publisher per target");
                    if publish(p, wire(bytes.clone()), report).await {
                        report.handshake_sent += 1;
                    }
                }
            }
        }
    }
}

fn valid_readings(rng: &mut KohonavRng, step: u64) -> Vec<(Target, Vec<u8>)> {
    (0..3)
        .map(|i| (Target::Sensor(i), valid_body(rng, Target::Sensor(i), step)))
        .collect()
}

/// A valid NOTHING outcome of `step` (targets left, so it never completes a mission).
fn valid_outcome(rng: &mut KohonavRng, step: u64) -> (Target, Vec<u8>) {
    let o = Outcome {
        header: header(rng, ""),
        step,
        result: Outcome::NOTHING,
        targets_remaining: 40,
    };
    (Target::Outcome, body(&o))
}

/// `--burst`: see the module doc.
#[allow(clippy::too_many_arguments)]
async fn burst(
    rounds: u64,
    aim: Handshake,
    pubs: &[(Target, Publisher<Raw>)],
    own: &[ros2_client::Gid],
    moves: &ros2_client::Subscription<Move>,
    readings: Option<&ros2_client::Subscription<SensorReading>>,
    period: Duration,
    rng: &mut KohonavRng,
    report: &mut Report,
) -> anyhow::Result<()> {
    let contract_only = |t: Target| {
        t.categories()
            .iter()
            .copied()
            .filter(|c| is_contract(c))
            .collect::<Vec<_>>()
    };
    let mut tick = tokio::time::interval(period);
    match aim {
        Handshake::Controller => {
            let mut ans = pin!(moves.async_stream());
            let s = BURST_STEP;
            let msgs = valid_readings(rng, s);
            handshake(
                pubs,
                &msgs,
                &mut ans,
                own,
                |m: &Move| m.step == s,
                "Move{1000}",
                report,
            )
            .await?;
            let mut msgs = vec![valid_outcome(rng, s)];
            msgs.extend(valid_readings(rng, s + 1));
            handshake(
                pubs,
                &msgs,
                &mut ans,
                own,
                |m: &Move| m.step == s + 1,
                "Move{1001}",
                report,
            )
            .await?;
            report.live_seen_after_s = Some(0.0);
            for _ in 0..rounds {
                tick.tick().await;
                round(pubs, rng, Some(s + 1), contract_only, report).await;
            }
            let mut msgs = vec![valid_outcome(rng, s + 1)];
            msgs.extend(valid_readings(rng, s + 2));
            handshake(
                pubs,
                &msgs,
                &mut ans,
                own,
                |m: &Move| m.step == s + 2,
                "Move{1002}",
                report,
            )
            .await?;
            report.last_live_step = Some(s + 2);
        }
        Handshake::Simulator => {
            let readings = readings.expect("a reading subscription against the simulator");
            let mut ans = pin!(readings.async_stream());
            // The simulator's first readings give its current step.
            let first = tokio::time::timeout(HANDSHAKE_TIMEOUT, async {
                loop {
                    match ans.next().await {
                        Some(Ok((m, _))) => break Ok(m.step),
                        Some(Err(_)) => continue,
                        None => break Err(anyhow::anyhow!("the readings' stream ended")),
                    }
                }
            })
            .await
            .context("no reading from the simulator")??;
            let mv =
                |rng: &mut KohonavRng, k| vec![(Target::Move, valid_body(rng, Target::Move, k))];
            let msgs = mv(rng, first);
            handshake(
                pubs,
                &msgs,
                &mut ans,
                own,
                |m: &SensorReading| m.step == first + 1,
                "the next step's readings",
                report,
            )
            .await?;
            report.live_seen_after_s = Some(0.0);
            for _ in 0..rounds {
                tick.tick().await;
                round(pubs, rng, Some(first + 1), contract_only, report).await;
            }
            let msgs = mv(rng, first + 1);
            handshake(
                pubs,
                &msgs,
                &mut ans,
                own,
                |m: &SensorReading| m.step == first + 2,
                "the readings after the burst",
                report,
            )
            .await?;
            report.last_live_step = Some(first + 2);
        }
    }
    Ok(())
}

async fn attack(cli: Cli) -> anyhow::Result<Report> {
    let dds = cli.dds.resolve()?;
    let duration = cli.duration.unwrap_or(0.0);
    anyhow::ensure!(
        duration.is_finite() && duration >= 0.0,
        "--duration must be >= 0, got {duration}"
    );
    let rounds_per_s = cli.step_rate * cli.rate_multiplier;
    anyhow::ensure!(
        rounds_per_s.is_finite() && rounds_per_s > 0.0 && rounds_per_s <= 100_000.0,
        "--step-rate × --rate-multiplier must be in (0, 100000]"
    );
    let topics: Vec<String> = match cli.handshake {
        Some(Handshake::Controller) => vec!["sensors".into(), "outcome".into()],
        Some(Handshake::Simulator) => vec!["cmd_move".into()],
        None => cli.topics.clone(),
    };
    let mut targets: Vec<Target> = Vec::new();
    for t in &topics {
        match t.as_str() {
            "sensors" => targets.extend((0..3).map(Target::Sensor)),
            "outcome" => targets.push(Target::Outcome),
            "cmd_move" => targets.push(Target::Move),
            other => anyhow::bail!("unknown --topics entry {other:?}"),
        }
    }
    let mut node = RosNode::new(&dds, "hostile", Parameters::none("hostile"))?;
    let mut pubs: Vec<(Target, Publisher<Raw>)> = Vec::new();
    for &t in &targets {
        let topic = node.node().create_topic(
            &Name::parse(&node.namespace().topic(t.path()))?,
            t.type_name(),
            &qos::step(),
        )?;
        let p = node
            .node_mut()
            .create_publisher::<Raw>(&topic, Some(qos::step()))?;
        pubs.push((t, p));
    }
    let own: Vec<_> = pubs.iter().map(|(_, p)| p.gid()).collect();
    let moves = node.subscription(&topics::CMD_MOVE)?;
    let readings = match cli.handshake {
        Some(Handshake::Simulator) => Some(node.subscription(&topics::SENSORS[1])?),
        _ => None,
    };
    let mut shutdown = kohonav_node::shutdown::Shutdown::install()?;

    let mut rng = rng_from_seed(cli.seed);
    let mut report = Report {
        seed: cli.seed,
        duration_s: duration,
        rounds_per_s,
        ..Report::default()
    };
    let period = Duration::from_secs_f64(1.0 / rounds_per_s);
    if let (Some(rounds), Some(aim)) = (cli.burst, cli.handshake) {
        let start = Instant::now();
        tokio::select! {
            r = burst(rounds, aim, &pubs, &own, &moves, readings.as_ref(), period, &mut rng, &mut report) => r?,
            sig = shutdown.recv() => anyhow::bail!("{sig} during the burst"),
        }
        report.duration_s = start.elapsed().as_secs_f64();
    } else {
        report.last_live_step = flood(
            &pubs,
            &own,
            &moves,
            duration,
            period,
            &mut rng,
            &mut report,
            &mut shutdown,
        )
        .await;
    }
    drop(readings);
    drop(moves);
    drop(pubs);
    node.shutdown(Duration::from_secs(2)).await;
    Ok(report)
}

/// The timed flood; returns the newest live step seen.
#[allow(clippy::too_many_arguments)]
async fn flood(
    pubs: &[(Target, Publisher<Raw>)],
    own: &[ros2_client::Gid],
    moves: &ros2_client::Subscription<Move>,
    duration: f64,
    period: Duration,
    rng: &mut KohonavRng,
    report: &mut Report,
    shutdown: &mut kohonav_node::shutdown::Shutdown,
) -> Option<u64> {
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(duration);
    let mut live: Option<u64> = None;
    let mut moves_in = pin!(moves.async_stream());
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            biased;
            _ = shutdown.recv() => break,
            Some(r) = moves_in.next() => {
                // The controller's moves give the live step (ours are filtered out; a
                // valid move is at most the driver's current step).
                if let Ok((m, info)) = r
                    && !own.contains(&info.publisher_gid())
                    && m.validate().is_ok()
                    && live.is_none_or(|l| m.step > l && m.step < l + FUTURE_MARGIN / 10)
                    && (live.is_some() || m.step < FUTURE_MARGIN / 10)
                {
                    if live.is_none() {
                        report.live_seen_after_s = Some(start.elapsed().as_secs_f64());
                    }
                    live = Some(m.step);
                    report.moves_seen += 1;
                }
            }
            _ = tick.tick() => {
                if Instant::now() >= end {
                    break;
                }
                let usable_live = live.filter(|&l| l >= PAST_MARGIN);
                round(pubs, rng, usable_live, |t| t.categories().to_vec(), report).await;
            }
        }
    }
    live
}

fn main() -> std::process::ExitCode {
    logging::init("kohonav_hostile");
    kohonav_protocol::exit::status(run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let rt = kohonav_node::runtime().context("starting the tokio runtime")?;
    let report = rt.block_on(attack(cli))?;
    println!("{}", report.json());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_dangerous_is_generated_for_invalid_categories() {
        let mut rng = rng_from_seed(3);
        for t in [
            Target::Sensor(0),
            Target::Sensor(2),
            Target::Outcome,
            Target::Move,
        ] {
            for cat in t.categories() {
                for live in [None, Some(500)] {
                    if needs_live(cat) && live.is_none() {
                        continue;
                    }
                    for _ in 0..200 {
                        let b = wire(payload(&mut rng, t, cat, live));
                        if matches!(*cat, "random_bytes" | "wrong_type" | "truncated") {
                            continue; // may be discarded, by design
                        }
                        assert!(!dangerous(t, &b, live), "{t:?} {cat} {live:?}");
                        if is_contract(cat) {
                            // Whatever its step: the nodes' checks must refuse it.
                            assert!(!passes_validate(t, &b), "{t:?} {cat} {live:?}");
                        }
                    }
                }
            }
        }
        // A valid current-step reading is dangerous, and so is a truncated outcome that the
        // padding makes whole.
        let whole = body(&Outcome {
            header: Header::default(),
            step: 0,
            result: 0,
            targets_remaining: 0,
        });
        assert!(dangerous(
            Target::Outcome,
            &wire(whole[..whole.len() - 2].to_vec()),
            None
        ));
        let b = valid_body(&mut rng, Target::Sensor(1), 500);
        assert!(dangerous(Target::Sensor(1), &b, Some(500)));
    }
}
