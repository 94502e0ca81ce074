//! kohonav_hostile: a hostile publisher for robustness tests of the node stack.
//!
//!   kohonav_hostile [--domain D] [--namespace NS] --duration SECS [--rate-multiplier 10]
//!                   [--step-rate 100] [--seed 1] [--topics sensors,outcome,cmd_move]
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
//! What it never sends: a message any node could accept for a current or near step. Each
//! payload is checked before it goes out by decoding every prefix of it (a decoder that
//! ignores trailing bytes sees one of them) as the topic's type; a payload of which some prefix
//! decodes to a valid message that is neither stale nor far-future by the margins above is
//! discarded unsent (counted as `discarded_dangerous`). So a lockstep run under attack must
//! move exactly as it does without it.
//!
//! The choices come from `sim_world::rng::rng_from_seed(--seed)`; what is sent depends only on
//! the seed and on the newest step seen (the live step, for the past / far-future messages).

use std::collections::BTreeMap;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use futures::StreamExt;
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading};
use kohonav_node::{DdsArgs, RosNode, logging, qos, topics};
use ros2_client::{MessageTypeName, Name, NodeOptions, Publisher};
use serde::ser::SerializeTuple;
use serde::{Serialize, Serializer};
use sim_world::rng::{KohonavRng, below, rng_from_seed};

/// Valid messages of the past are at least this many steps before the newest move seen.
const PAST_MARGIN: u64 = 10;
/// Valid messages of the future are at least this many steps after the newest move seen.
const FUTURE_MARGIN: u64 = 1_000_000;

#[derive(Parser)]
#[command(
    name = "kohonav_hostile",
    about = "Flood the robot's topics with invalid, stale, far-future and undecodable messages"
)]
struct Cli {
    #[command(flatten)]
    dds: DdsArgs,
    /// How long to attack, in seconds.
    #[arg(long)]
    duration: f64,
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
            Target::Sensor(i) => topics::SENSORS[i],
            Target::Outcome => topics::OUTCOME,
            Target::Move => topics::CMD_MOVE,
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

/// Whether some prefix of `payload` decodes as a valid `target` message that a node could
/// accept (see the module doc).
fn dangerous(target: Target, payload: &[u8], live: Option<u64>) -> bool {
    let mut bytes = kohonav_msgs::CDR_LE.to_vec();
    bytes.extend_from_slice(payload);
    (4..=bytes.len()).any(|n| {
        let b = &bytes[..n];
        let valid_step = match target {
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
        };
        valid_step.is_some_and(|s| !harmless_step(s, live))
    })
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
        let sent: Vec<String> = self
            .sent
            .iter()
            .map(|(topic, cats)| {
                let c: Vec<String> = cats.iter().map(|(k, n)| format!("\"{k}\": {n}")).collect();
                format!("    \"{topic}\": {{{}}}", c.join(", "))
            })
            .collect();
        format!(
            "{{\n  \"seed\": {},\n  \"duration_s\": {},\n  \"rounds_per_s\": {},\n  \"rounds\": {},\n  \"sent\": {{\n{}\n  }},\n  \"total_sent\": {},\n  \"discarded_dangerous\": {},\n  \"publish_errors\": {},\n  \"live_seen_after_s\": {},\n  \"last_live_step\": {},\n  \"moves_seen\": {}\n}}",
            self.seed,
            self.duration_s,
            self.rounds_per_s,
            self.rounds,
            sent.join(",\n"),
            self.total_sent,
            self.discarded_dangerous,
            self.publish_errors,
            opt(self.live_seen_after_s),
            opt(self.last_live_step),
            self.moves_seen
        )
    }
}

async fn attack(cli: Cli) -> anyhow::Result<Report> {
    let dds = cli.dds.resolve()?;
    anyhow::ensure!(
        cli.duration.is_finite() && cli.duration >= 0.0,
        "--duration must be >= 0"
    );
    let rounds_per_s = cli.step_rate * cli.rate_multiplier;
    anyhow::ensure!(
        rounds_per_s.is_finite() && rounds_per_s > 0.0 && rounds_per_s <= 100_000.0,
        "--step-rate × --rate-multiplier must be in (0, 100000]"
    );
    let mut targets: Vec<Target> = Vec::new();
    for t in &cli.topics {
        match t.as_str() {
            "sensors" => targets.extend((0..3).map(Target::Sensor)),
            "outcome" => targets.push(Target::Outcome),
            "cmd_move" => targets.push(Target::Move),
            other => anyhow::bail!("unknown --topics entry {other:?}"),
        }
    }
    let mut node = RosNode::new(&dds, "hostile", NodeOptions::new())?;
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
    let moves = node.subscription::<Move>(topics::CMD_MOVE, qos::step())?;
    let mut shutdown = kohonav_node::shutdown::Shutdown::install()?;

    let mut rng = rng_from_seed(cli.seed);
    let mut report = Report {
        seed: cli.seed,
        duration_s: cli.duration,
        rounds_per_s,
        ..Report::default()
    };
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(cli.duration);
    let mut live: Option<u64> = None;
    {
        let mut moves_in = pin!(moves.async_stream());
        let period = Duration::from_secs_f64(1.0 / rounds_per_s);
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
                    let round = report.rounds;
                    report.rounds += 1;
                    let usable_live = live.filter(|&l| l >= PAST_MARGIN);
                    for (k, (t, p)) in pubs.iter().enumerate() {
                        let cats = t.categories();
                        let mut cat = cats[(round as usize + k) % cats.len()];
                        if needs_live(cat) && usable_live.is_none() {
                            let plain: Vec<_> = cats.iter().filter(|c| !needs_live(c)).collect();
                            cat = plain[below(&mut rng, plain.len() as u32) as usize];
                        }
                        let bytes = wire(payload(&mut rng, *t, cat, usable_live));
                        if dangerous(*t, &bytes, usable_live) {
                            report.discarded_dangerous += 1;
                            continue;
                        }
                        match p.async_publish(Raw(bytes)).await {
                            Ok(()) => {
                                *report.sent.entry(t.path()).or_default().entry(cat).or_insert(0) += 1;
                                report.total_sent += 1;
                            }
                            Err(e) => {
                                report.publish_errors += 1;
                                log::debug!("publish failed: {e}");
                            }
                        }
                    }
                }
            }
        }
    }
    report.last_live_step = live;
    drop(moves);
    drop(pubs);
    node.shutdown(Duration::from_secs(2)).await;
    Ok(report)
}

fn main() -> anyhow::Result<()> {
    logging::init("kohonav_hostile");
    let cli = Cli::parse();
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
