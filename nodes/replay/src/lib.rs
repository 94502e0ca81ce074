//! `kohonav_replay`: publishes a recorded bag's messages on their topics with the protocol's
//! QoS (the QoS the recorder saw them offered with), at the recorded pace, `--rate` times it, or
//! as fast as possible; with a topic filter, `--loop` and a start offset. It starts once its
//! readers have matched (`--wait-for-subscribers N` on every topic, so several late listeners
//! all get the whole bag; `--start-delay`), and its writers stay a moment after the last
//! message so that message is delivered.
//!
//! With `--compare` it replays only what a driver publishes (sensors, outcome, pose, map,
//! targets), listens to the moves a live controller computes from them, and reports how often
//! they agree with the recorded moves. `--lockstep` does that step by step: it publishes the
//! outcome of step k−1 and the readings of step k, waits for the controller's move k, and only
//! then goes on, so a controller with the recorded seed and state reproduces the recorded moves
//! exactly, whatever the machine's load.
//!
//! [`core`] holds the logic without DDS (which messages go out when, the wait for readers,
//! the lockstep script and its pairing of moves, the summary's counts); `play.rs` the loops
//! that publish what it schedules; `publishers.rs` the typed publishers. This file: the
//! command line, setting the replay up, waiting for its readers and shutting it down.

pub mod core;
mod play;
mod publishers;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use kohonav_bag::Bag;
use kohonav_node::params::{FloatRange, IntRange, POSITIVE_SECS, SECS};

use kohonav_node::shell::{self, secs};
use kohonav_node::topics;
use kohonav_node::{DdsArgs, DdsConfig, Parameters, RosNode, Warnings, shutdown::Shutdown};

pub use crate::core::{Agreement, Pacing, Summary};
use crate::core::{ReaderWaiting, records_to_play, spec_of, topics_to_publish};
use crate::play::Replay;
use crate::publishers::AnyPublisher;
pub use crate::publishers::recorded_qos;

/// The binary's name: the start of its log and error lines.
pub const BINARY: &str = "kohonav_replay";

/// `--rate`: any positive pace.
pub const RATE: FloatRange = FloatRange::above(0.0, f64::MAX);

#[derive(Debug, clap::Parser)]
#[command(
    name = "kohonav_replay",
    version,
    allow_negative_numbers = true,
    about = "Replay a kohonav bag onto DDS"
)]
pub struct Args {
    /// A bag directory (metadata.yaml + .mcap) or a bare .mcap file.
    pub bag: PathBuf,
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Pace: 1 is the recorded pace, 10 ten times faster.
    #[arg(
        long,
        default_value_t = 1.0,
        conflicts_with = "fast",
        allow_negative_numbers = true,
        add = RATE
    )]
    pub rate: f64,
    /// As fast as possible.
    #[arg(long)]
    pub fast: bool,
    /// Only these topics (protocol names, e.g. /robot/pose); default: all.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// The robot of a fleet bag to replay (its namespace, `r3` or `/r3`), published under
    /// this node's namespace; a bag of one robot needs none.
    #[arg(long, value_name = "NAMESPACE")]
    pub robot: Option<String>,
    /// Start again from the beginning after the end, until interrupted.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Skip the first SECS seconds of the recording.
    #[arg(
        long,
        value_name = "SECS",
        default_value_t = 0.0,
        allow_negative_numbers = true,
        add = SECS
    )]
    pub start_offset: f64,
    /// Feed a live controller and compare its moves with the recorded ones.
    #[arg(long)]
    pub compare: bool,
    /// With --compare: one step at a time, waiting for each move.
    #[arg(long, requires = "compare")]
    pub lockstep: bool,
    /// With --lockstep: give up on a step's move after SECS (counted as missing).
    #[arg(long, value_name = "SECS", default_value_t = 5.0, add = POSITIVE_SECS)]
    pub move_timeout: f64,
    /// Before publishing, wait until every replayed topic has at least N matched
    /// subscribers (default: wait until each has one, or 0.3 s after the first match, at
    /// most 1.5 s).
    #[arg(long, value_name = "N", add = IntRange::new(1, i64::MAX))]
    pub wait_for_subscribers: Option<usize>,
    /// With --wait-for-subscribers: give up after SECS (an error, exit status 1).
    #[arg(long, value_name = "SECS", default_value_t = 30.0, add = SECS)]
    pub wait_timeout: f64,
    /// Wait SECS more after the subscribers' wait before the first message.
    #[arg(long, value_name = "SECS", default_value_t = 0.0, add = SECS)]
    pub start_delay: f64,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
}

/// The subscribers a replay waits for before its first message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReaderWait {
    /// Every topic's first subscriber, or 0.3 s after the first match, at most 1.5 s.
    FirstMatches,
    /// `n` matched subscribers on every topic, an error after `timeout`.
    AtLeast { n: usize, timeout: Duration },
}

impl kohonav_node::shell::NodeArgs for Args {
    fn dds_mut(&mut self) -> &mut DdsArgs {
        &mut self.dds
    }
}

#[derive(Debug, Clone)]
pub struct Config {
    pub dds: DdsConfig,
    pub bag_path: PathBuf,
    /// `None`: as fast as possible.
    pub rate: Option<f64>,
    pub topics: Vec<String>,
    /// `--robot`: one robot's view of a fleet bag.
    pub robot: Option<String>,
    pub repeat: bool,
    pub start_offset: Duration,
    pub compare: bool,
    pub lockstep: bool,
    pub move_timeout: Duration,
    pub wait: ReaderWait,
    /// `--wait-timeout` as given (used by [`ReaderWait::AtLeast`]).
    pub wait_timeout: Duration,
    pub start_delay: Duration,
    pub summary: Option<PathBuf>,
    /// The options as ROS parameters (see [`Config::parameters`]).
    pub parameters: Parameters,
}

impl Config {
    /// The configuration the command line gives (its defaults are clap's), every option
    /// checked before any DDS traffic.
    pub fn from_args(args: Args) -> anyhow::Result<Config> {
        let rate = (!args.fast).then_some(args.rate);
        let start_offset = secs("start-offset", args.start_offset)?;
        let move_timeout = secs("move-timeout", args.move_timeout)?;
        for t in &args.topics {
            if spec_of(t).is_none() {
                bail!(
                    "--topics: {t} is not a kohonav topic (one of {})",
                    topics::ALL.map(|s| s.path).join(", ")
                );
            }
        }
        if args.repeat && args.compare {
            bail!("--loop and --compare do not go together: a comparison runs once");
        }
        let wait_timeout = secs("wait-timeout", args.wait_timeout)?;
        let wait = match args.wait_for_subscribers {
            None => ReaderWait::FirstMatches,
            Some(n) => ReaderWait::AtLeast {
                n,
                timeout: wait_timeout,
            },
        };
        Ok(Config {
            dds: args.dds.resolve()?,
            bag_path: args.bag,
            rate,
            topics: args.topics,
            robot: args.robot,
            repeat: args.repeat,
            start_offset,
            compare: args.compare,
            lockstep: args.lockstep,
            move_timeout,
            wait,
            wait_timeout,
            start_delay: secs("start-delay", args.start_delay)?,
            summary: args.summary,
            parameters: args.dds.parameters,
        })
    }
}

impl Config {
    /// Every option as a read-only ROS parameter (`rate` not set with `--fast`, `topics` not
    /// set: every topic).
    pub fn parameters(&self) -> Parameters {
        self.dds
            .parameters(self.parameters.clone())
            .derived("rate", self.rate)
    }
}

impl shell::Summary for Summary {
    /// The replay prints its summary as the JSON `--summary` writes.
    fn text(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Opens the bag and replays it until its end (or `shutdown`); prints the summary to stderr
/// and writes it to `config.summary`. [`shell::main`] runs it.
pub async fn run(config: Config, shutdown: Shutdown) -> anyhow::Result<Summary> {
    let bag =
        Bag::open(&config.bag_path)?.robot(config.robot.as_deref(), &topics::robot_paths())?;
    let summary = replay(&config, &bag, shutdown).await?;
    shell::report(&summary, config.summary.as_deref())?;
    Ok(summary)
}

async fn replay(config: &Config, bag: &Bag, mut shutdown: Shutdown) -> anyhow::Result<Summary> {
    let mut node = RosNode::new(&config.dds, topics::NODE_REPLAY, config.parameters())
        .context("creating the replay node")?;
    let mut publishers: BTreeMap<&'static str, AnyPublisher> = BTreeMap::new();
    let specs = topics_to_publish(config, bag);
    for spec in &specs {
        publishers.insert(
            spec.path,
            AnyPublisher::new(&mut node, spec, recorded_qos(bag, spec))?,
        );
    }
    let moves_sub = if config.compare {
        Some(node.subscription(&topics::CMD_MOVE)?)
    } else {
        None
    };
    let summary = Summary::new(config, bag);
    let records = records_to_play(config, bag, &specs)?;
    let ready = ready_to_start(config, &node, &publishers, &mut shutdown).await;

    let mut r = Replay {
        config,
        bag,
        node,
        publishers,
        shutdown,
        warnings: Warnings::new("replay"),
        summary,
    };
    match (&ready, &moves_sub) {
        (Ok(Some(signal)), _) => r.summary.stopped_by = signal.to_string(),
        (Err(_), _) => {}
        (Ok(None), Some(moves)) if config.lockstep => r.lockstep(moves).await,
        (Ok(None), moves) => {
            log::info!(
                "replaying {} messages on {} topics",
                records.len(),
                r.publishers.len()
            );
            r.paced(&records, moves.as_ref()).await
        }
    }
    r.summary.count_warnings(&r.warnings);
    if !r.summary.published.is_empty() {
        tokio::time::sleep(END_LINGER).await;
    }
    drop(r.publishers);
    drop(moves_sub);
    r.node.shutdown(Duration::from_secs(2)).await;
    ready?;
    Ok(r.summary)
}

/// The subscribers' wait, then `--start-delay`; the signal that cut it short, if one did.
async fn ready_to_start(
    config: &Config,
    node: &RosNode,
    publishers: &BTreeMap<&'static str, AnyPublisher>,
    shutdown: &mut Shutdown,
) -> anyhow::Result<Option<&'static str>> {
    let waits = async {
        wait_for_readers(node, publishers, config.wait).await?;
        tokio::time::sleep(config.start_delay).await;
        anyhow::Ok(())
    };
    tokio::select! {
        waited = waits => waited.map(|()| None),
        signal = shutdown.recv() => Ok(Some(signal)),
    }
}

/// How long the writers stay after the last message. rustdds sends a written sample from its
/// event-loop thread, and a writer dropped at once can take its last sample with it: CI's
/// recorder missed the last pose of a replay (206 of 207; reproduced here, always the last
/// one). The time also covers a repair round (rustdds heartbeats every 100 ms while a reader
/// is behind).
const END_LINGER: Duration = Duration::from_millis(500);

/// Lets discovery match the readers first, as [`ReaderWaiting`] says, polling the publishers'
/// matched subscribers.
async fn wait_for_readers(
    node: &RosNode,
    publishers: &BTreeMap<&'static str, AnyPublisher>,
    wait: ReaderWait,
) -> anyhow::Result<()> {
    let paths: Vec<&str> = publishers.keys().copied().collect();
    let mut waiting = ReaderWaiting::new(wait, publishers.len(), Instant::now());
    loop {
        let counts: Vec<usize> = publishers.values().map(|p| p.subscribers(node)).collect();
        if waiting.observe(Instant::now(), counts, &paths)? {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if let Some(at) = waiting.settled_at() {
        tokio::time::sleep_until(at.into()).await;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_is_a_described_parameter() {
        use kohonav_node::params::{Range, Value};
        let parse = |args: &[&str]| {
            let argv = [BINARY, "BAG", "--domain", "0"].iter().chain(args);
            shell::try_parse_from::<Args>(topics::NODE_REPLAY, argv)
        };
        let parameters = |args: &[&str]| {
            Config::from_args(parse(args).unwrap())
                .unwrap()
                .parameters()
        };
        let p = parameters(&[]);
        p.check_documented().unwrap();
        assert!(p.declared().all(|d| !d.description.is_empty()));
        assert_eq!(
            p.declaration("rate").unwrap().range,
            Some(Range::Float(RATE))
        );
        assert_eq!(p.value("bag"), Some(&Value::from("BAG")));
        let p = parameters(&["--fast", "--topics", "/robot/pose", "--loop"]);
        assert_eq!(p.value("rate"), Some(&Value::NotSet));
        assert_eq!(p.value("fast"), Some(&Value::Bool(true)));
        assert_eq!(p.value("loop"), Some(&Value::Bool(true)));
        assert_eq!(
            p.value("topics"),
            Some(&Value::StringArray(vec!["/robot/pose".into()]))
        );
        for (args, needle) in [
            (
                &["--rate", "-2"][..],
                "invalid value '-2' for '--rate <RATE>': must be in (0, 1.7976931348623157e308]",
            ),
            (
                &["--move-timeout", "0"][..],
                "for '--move-timeout <SECS>': must be in (0, 1000000]",
            ),
            (
                &["--wait-for-subscribers", "0"][..],
                "must be in 1..=9223372036854775807",
            ),
        ] {
            let e = parse(args).unwrap_err().to_string();
            assert!(e.contains(needle), "{args:?}: {e}");
        }
    }
}
