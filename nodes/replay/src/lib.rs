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

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use futures::StreamExt;
use kohonav_bag::{Bag, Record};
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::visualization_msgs::MarkerArray;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading, decode};
use kohonav_node::driver::{StepDriver, StepDue};
use kohonav_node::params::{FloatRange, IntRange, POSITIVE_SECS, SECS};

use kohonav_node::shell::{self, secs};
use kohonav_node::topics::{self, TopicSpec};
use kohonav_node::{
    DdsArgs, DdsConfig, Parameters, RenewingPublisher, RosNode, Warnings, shutdown::Shutdown,
};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{MessageInfo, QosProfile, Subscription};
use serde::Serialize;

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

/// The protocol topic a recorded topic name is (a namespaced recording matches by suffix).
fn spec_of(recorded: &str) -> Option<&'static TopicSpec> {
    topics::ALL
        .iter()
        .find(|s| recorded == s.path || recorded.ends_with(s.path))
}

/// A publisher for any protocol type; the recorded bytes are decoded and published typed. Each
/// renews its writer when a killed reader holds it up, as the simulator's and the controller's
/// do: otherwise, from 8192 messages after such a kill until the dead reader's lease ends, every
/// write would time out after 100 ms and its message be lost, for every reader (see
/// [`RenewingPublisher`]).
enum AnyPublisher {
    Sensor(RenewingPublisher<SensorReading>),
    Outcome(RenewingPublisher<Outcome>),
    Move(RenewingPublisher<Move>),
    Beacon(RenewingPublisher<Beacon>),
    Pose(RenewingPublisher<PoseStamped>),
    Map(RenewingPublisher<OccupancyGrid>),
    Targets(RenewingPublisher<PoseArray>),
    Markers(RenewingPublisher<MarkerArray>),
}

/// `$body` with `$p` bound to the [`RenewingPublisher`] of whichever type `$any` publishes.
macro_rules! each {
    ($any:expr, $p:ident => $body:expr) => {
        match $any {
            AnyPublisher::Sensor($p) => $body,
            AnyPublisher::Outcome($p) => $body,
            AnyPublisher::Move($p) => $body,
            AnyPublisher::Beacon($p) => $body,
            AnyPublisher::Pose($p) => $body,
            AnyPublisher::Map($p) => $body,
            AnyPublisher::Targets($p) => $body,
            AnyPublisher::Markers($p) => $body,
        }
    };
}

fn typed<T: RosMessage>(data: &[u8]) -> Result<T, String> {
    decode::<T>(data).map_err(|e| e.to_string())
}

/// The QoS a topic was offered with when it was recorded (rosbag2's `offered_qos_profiles`
/// channel metadata: reliability, durability and, when known, the history depth), else the
/// protocol's. Publishers discovered over DDS report no depth (`history: unknown`); the
/// protocol's depth stands then.
pub fn recorded_qos(bag: &Bag, spec: &TopicSpec) -> QosProfile {
    let mut q = kohonav_node::qos::profile(spec.qos);
    let Some(yaml) = bag
        .offered_qos
        .iter()
        .find(|(t, _)| spec_of(t).is_some_and(|s| s.path == spec.path))
        .map(|(_, y)| y)
    else {
        return q;
    };
    // The first profile; channel metadata that does not parse leaves the protocol's.
    let Some(offered) = kohonav_bag::metadata::QosProfile::parse_list(yaml)
        .ok()
        .and_then(|list| list.into_iter().next())
    else {
        return q;
    };
    match offered.reliability.as_str() {
        "best_effort" => q = q.reliability_best_effort(),
        "reliable" => q = q.reliability_reliable(WhenFull::DEFAULT),
        _ => {}
    }
    match offered.durability.as_str() {
        "transient_local" => q = q.durability(Durability::TransientLocal),
        "volatile" => q = q.durability(Durability::Volatile),
        _ => {}
    }
    if offered.history == "keep_last"
        && let Ok(depth) = usize::try_from(offered.depth)
        && depth > 0
    {
        q = q.history(History::KeepLast { depth });
    }
    q
}

impl AnyPublisher {
    fn new(node: &mut RosNode, spec: &TopicSpec, q: QosProfile) -> anyhow::Result<AnyPublisher> {
        let path = spec.path;
        Ok(match spec.type_name {
            SensorReading::TYPE_NAME => {
                AnyPublisher::Sensor(RenewingPublisher::new(node, path, q)?)
            }
            Outcome::TYPE_NAME => AnyPublisher::Outcome(RenewingPublisher::new(node, path, q)?),
            Move::TYPE_NAME => AnyPublisher::Move(RenewingPublisher::new(node, path, q)?),
            Beacon::TYPE_NAME => AnyPublisher::Beacon(RenewingPublisher::new(node, path, q)?),
            PoseStamped::TYPE_NAME => AnyPublisher::Pose(RenewingPublisher::new(node, path, q)?),
            OccupancyGrid::TYPE_NAME => AnyPublisher::Map(RenewingPublisher::new(node, path, q)?),
            PoseArray::TYPE_NAME => AnyPublisher::Targets(RenewingPublisher::new(node, path, q)?),
            MarkerArray::TYPE_NAME => AnyPublisher::Markers(RenewingPublisher::new(node, path, q)?),
            other => bail!("no publisher for type {other}"),
        })
    }

    fn subscribers(&self, node: &RosNode) -> usize {
        each!(self, p => p.subscription_count(node))
    }

    /// Decodes recorded `data` and publishes it, renewing a writer a reader holds up (what
    /// could not be written, even by a renewed writer, is a `publish_failed` warning); whether
    /// it was written. Bytes that do not decode as the topic's type are an error.
    fn publish(
        &mut self,
        node: &mut RosNode,
        data: &[u8],
        warnings: &mut Warnings,
    ) -> Result<bool, String> {
        Ok(each!(self, p => p.publish(node, typed(data)?, warnings)))
    }

    /// Decodes recorded `data` and writes it with the current writer, which a reader may hold
    /// up (see [`RenewingPublisher::write`]).
    fn write(&mut self, data: &[u8], warnings: &mut Warnings) -> Result<Wrote, String> {
        let wrote = each!(self, p => p.write(typed(data)?, warnings).map_err(drop));
        Ok(match wrote {
            Ok(true) => Wrote::Yes,
            Ok(false) => Wrote::No,
            Err(()) => Wrote::HeldUp,
        })
    }

    /// A new writer for the one a reader holds up (see [`RenewingPublisher::renew`]).
    fn renew(&mut self, node: &mut RosNode, warnings: &mut Warnings) -> bool {
        each!(self, p => p.renew(node, warnings))
    }
}

/// What became of a recorded message given to a writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wrote {
    Yes,
    /// Not written (a warning says why).
    No,
    /// Not written: the write timed out, a matched reader holds the writer up.
    HeldUp,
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

impl shell::Summary for Summary {
    /// The replay prints its summary as the JSON `--summary` writes.
    fn text(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Opens the bag and replays it until its end (or `shutdown`); prints the summary to stderr
/// and writes it to `config.summary`. [`shell::main`] runs it.
pub async fn run(config: Config, shutdown: Shutdown) -> anyhow::Result<Summary> {
    let bag = Bag::open(&config.bag_path)?;
    let summary = replay(&config, &bag, shutdown).await?;
    shell::report(&summary, config.summary.as_deref())?;
    Ok(summary)
}

/// The recorded topics this replay publishes: those the bag has (a message, or a publisher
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
    !(config.compare && (spec.path == topics::CMD_MOVE || spec.path == topics::BEACON))
}

async fn replay(config: &Config, bag: &Bag, mut shutdown: Shutdown) -> anyhow::Result<Summary> {
    let mut node = RosNode::new(&config.dds, topics::NODE_REPLAY, config.parameters())
        .context("creating the replay node")?;
    let mut publishers: BTreeMap<&'static str, AnyPublisher> = BTreeMap::new();
    for spec in topics::ALL.iter().filter(|s| wanted(config, bag, s)) {
        publishers.insert(
            spec.path,
            AnyPublisher::new(&mut node, spec, recorded_qos(bag, spec))?,
        );
    }
    let moves_sub = if config.compare {
        Some(node.subscription::<Move>(topics::CMD_MOVE, kohonav_node::qos::step())?)
    } else {
        None
    };
    let summary = Summary {
        bag: bag.mcap_path.display().to_string(),
        mode: match (config.compare, config.lockstep) {
            (true, true) => "compare, lockstep".into(),
            (true, false) => "compare, paced".into(),
            _ => "replay".into(),
        },
        ..Summary::default()
    };
    let records = records_to_play(config, bag, &publishers)?;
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
    r.summary.warnings = r.warnings.totals();
    r.summary.writer_renewals = r.warnings.total("publisher_renewed");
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

/// Recorded messages to publish, in log-time order, from the start offset on.
fn records_to_play<'a>(
    config: &Config,
    bag: &'a Bag,
    publishers: &BTreeMap<&'static str, AnyPublisher>,
) -> anyhow::Result<Vec<(&'a Record, &'static str)>> {
    let first = bag.records.iter().map(|r| r.log_time).min().unwrap_or(0);
    let from = first + config.start_offset.as_nanos() as u64;
    let mut records: Vec<(&Record, &'static str)> = bag
        .records
        .iter()
        .filter(|r| r.log_time >= from)
        .filter_map(|r| {
            spec_of(&r.topic)
                .filter(|s| publishers.contains_key(s.path))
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

/// How long a reader our writer has just matched may still take to match our writer: the
/// two sides of discovery are independent (each learns the other's endpoint from the other's
/// announcement), and until the reader knows our writer it drops what we send, so what went
/// out before comes only by repair, after a heartbeat, if at all. The writer side has no sign
/// of the reader's match (ros2-client's `Publisher` exposes no acknowledgement state), so the
/// first message waits this long after the last new match.
const MATCH_SETTLE: Duration = Duration::from_millis(500);

/// How long the writers stay after the last message. rustdds sends a written sample from its
/// event-loop thread, and a writer dropped at once can take its last sample with it: CI's
/// recorder missed the last pose of a replay (206 of 207; reproduced here, always the last
/// one). The time also covers a repair round (rustdds heartbeats every 100 ms while a reader
/// is behind).
const END_LINGER: Duration = Duration::from_millis(500);

/// Lets discovery match the readers first: a sample written before a volatile reader has
/// matched never reaches it. [`ReaderWait::FirstMatches`] waits until every topic has a
/// reader, or until 0.3 s after the first one matched, or 1.5 s; [`ReaderWait::AtLeast`]
/// until every topic has `n`, or fails after its timeout. Then [`MATCH_SETTLE`] after the last
/// new match.
async fn wait_for_readers(
    node: &RosNode,
    publishers: &BTreeMap<&'static str, AnyPublisher>,
    wait: ReaderWait,
) -> anyhow::Result<()> {
    let begun = Instant::now();
    let mut first_match: Option<Instant> = None;
    let mut last_new_match: Option<Instant> = None;
    let mut counts: Vec<usize> = vec![0; publishers.len()];
    loop {
        let now: Vec<usize> = publishers.values().map(|p| p.subscribers(node)).collect();
        if now.iter().zip(&counts).any(|(n, c)| n > c) {
            last_new_match = Some(Instant::now());
        }
        counts = now;
        if counts.iter().any(|&c| c > 0) {
            first_match.get_or_insert_with(Instant::now);
        }
        let done = match wait {
            ReaderWait::FirstMatches => {
                let settled =
                    first_match.is_some_and(|t| t.elapsed() >= Duration::from_millis(300));
                counts.iter().all(|&c| c > 0)
                    || settled
                    || begun.elapsed() >= Duration::from_millis(1500)
            }
            ReaderWait::AtLeast { n, timeout } => {
                if counts.iter().all(|&c| c >= n) {
                    true
                } else if begun.elapsed() >= timeout {
                    let short: Vec<String> = publishers
                        .keys()
                        .zip(&counts)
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
        };
        if done {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if let Some(t) = last_new_match {
        tokio::time::sleep_until((t + MATCH_SETTLE).into()).await;
    }
    Ok(())
}

/// A replay under way: what it publishes with and what it counts into.
struct Replay<'a> {
    config: &'a Config,
    bag: &'a Bag,
    /// The node the publishers renew their writers on.
    node: RosNode,
    publishers: BTreeMap<&'static str, AnyPublisher>,
    shutdown: Shutdown,
    warnings: Warnings,
    summary: Summary,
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
    async fn paced(
        &mut self,
        records: &[(&Record, &'static str)],
        moves: Option<&Subscription<Move>>,
    ) {
        let mut controller_moves: BTreeMap<u64, u8> = BTreeMap::new();
        let mut errors_ms: Vec<f64> = Vec::new();
        let stopped = loop {
            let mut stream = moves.map(|s| Box::pin(s.async_stream()));
            if let Some(signal) = self
                .pass(
                    records,
                    stream.as_mut(),
                    &mut controller_moves,
                    &mut errors_ms,
                )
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
                        Some(Ok((m, _))) = s.next() => { controller_moves.entry(m.step).or_insert(m.r#move); }
                    }
                }
            }
            if !self.config.repeat {
                break "end of bag".to_string();
            }
        };
        self.summary.stopped_by = stopped;
        if !errors_ms.is_empty() {
            errors_ms.sort_by(f64::total_cmp);
            self.summary.pacing = Some(Pacing {
                gaps: errors_ms.len(),
                median_abs_error_ms: errors_ms[errors_ms.len() / 2],
                p95_abs_error_ms: errors_ms[(errors_ms.len() * 95 / 100).min(errors_ms.len() - 1)],
            });
        }
        if self.config.compare {
            self.summary.compare = Some(agreement_of(&recorded_moves(self.bag), &controller_moves));
        }
    }

    /// One pass over the records; the signal that interrupted it, if one did.
    async fn pass(
        &mut self,
        records: &[(&Record, &'static str)],
        mut moves: Option<&mut impl MoveStream>,
        controller_moves: &mut BTreeMap<u64, u8>,
        errors_ms: &mut Vec<f64>,
    ) -> Option<&'static str> {
        let start = Instant::now();
        let base = records[0].0.log_time;
        let mut last: Option<(u64, Instant)> = None;
        // How far the schedule has moved on for writer renewals.
        let mut paused = Duration::ZERO;
        for &(record, path) in records {
            let due = self.config.rate.map(|rate| {
                start
                    + paused
                    + Duration::from_secs_f64((record.log_time - base) as f64 / 1e9 / rate)
            });
            if let Some(due) = due {
                // While waiting, collect the controller's moves and watch for a signal.
                loop {
                    tokio::select! {
                        _ = tokio::time::sleep_until(due.into()) => break,
                        signal = self.shutdown.recv() => return Some(signal),
                        Some(m) = async { match moves.as_mut() { Some(s) => s.next().await, None => std::future::pending().await } } => {
                            if let Ok((m, _)) = m { controller_moves.entry(m.step).or_insert(m.r#move); }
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
                    // The recorded pace goes on from here, the pause not caught up on: that would
                    // send what fell due meanwhile (0.6 s of the bag) in one burst.
                    let resumed = Instant::now();
                    if let Some(due) = due {
                        paused += resumed.saturating_duration_since(due);
                    }
                    (written, resumed)
                }
            };
            if !written {
                continue;
            }
            self.count(path);
            if let (Some(rate), Some((t, at))) = (self.config.rate, last) {
                let want = (record.log_time - t) as f64 / 1e9 / rate;
                errors_ms.push(((now - at).as_secs_f64() - want).abs() * 1e3);
            }
            last = Some((record.log_time, at));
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

    /// One more message published on `path`.
    fn count(&mut self, path: &str) {
        *self.summary.published.entry(path.to_string()).or_default() += 1;
    }
}

fn recorded_moves(bag: &Bag) -> BTreeMap<u64, u8> {
    let mut out = BTreeMap::new();
    for r in bag.on(topics::CMD_MOVE) {
        if let Ok(m) = decode::<Move>(&r.data) {
            out.entry(m.step).or_insert(m.r#move);
        }
    }
    out
}

fn agreement_of(recorded: &BTreeMap<u64, u8>, live: &BTreeMap<u64, u8>) -> Agreement {
    let mut a = Agreement::default();
    for (step, mv) in recorded {
        match live.get(step) {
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

/// One recorded step as the driver published it.
#[derive(Default)]
struct StepMessages<'a> {
    readings: [Option<&'a [u8]>; 3],
    /// The outcome of this step's move.
    outcome: Option<&'a [u8]>,
}

/// One step of the recorded driver, as lockstep publishes it again.
#[derive(Clone, Copy)]
struct ScriptStep<'a> {
    step: u64,
    /// The outcome of the step before (none before the first move).
    outcome_before: Option<&'a [u8]>,
    readings: [&'a [u8]; 3],
}

/// The recorded run as lockstep plays it: the steps the recorded controller answered, then the
/// end: the last outcome (nothing answers it), after it the readings of the step no recorded
/// move answered, if the bag has them.
struct Script<'a> {
    recorded: BTreeMap<u64, u8>,
    steps: Vec<ScriptStep<'a>>,
    last_outcome: Option<&'a [u8]>,
    unanswered: Option<[&'a [u8]; 3]>,
}

impl<'a> Script<'a> {
    fn of(bag: &'a Bag, warnings: &mut Warnings) -> Script<'a> {
        let mut by_step: BTreeMap<u64, StepMessages<'a>> = BTreeMap::new();
        for (k, path) in topics::SENSORS.iter().enumerate() {
            for r in bag.on(path) {
                match decode::<SensorReading>(&r.data) {
                    Ok(m) => {
                        by_step.entry(m.step).or_default().readings[k].get_or_insert(&r.data);
                    }
                    Err(_) => warnings.count("undecodable_reading"),
                }
            }
        }
        for r in bag.on(topics::OUTCOME) {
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

/// How a step in lockstep ended.
enum StepEnd {
    /// Its move came, or the move timeout passed without it.
    Done,
    Signal(&'static str),
    /// The moves' stream ended.
    NoMoves,
}

/// Re-send a lockstep step without its move after this long, as the simulator does.
const RESEND_AFTER: Duration = Duration::from_millis(200);
/// How often the mission's last outcome goes out again (every [`RESEND_AFTER`]): a single
/// sample can still be in flight when the replay shuts its writer down, and a controller that
/// never sees the mission's end waits for it forever.
const LAST_OUTCOME_RESENDS: u64 = 5;

impl Replay<'_> {
    /// The recorded driver's steps one at a time, each published until the live controller's
    /// move for it comes (re-sent and given up on by a [`StepDriver`]), then the mission's end.
    async fn lockstep(&mut self, moves: &Subscription<Move>) {
        // The latched world first, as a simulator would have it up before step 0.
        let bag = self.bag;
        for path in [topics::MAP, topics::TARGETS] {
            if let Some(r) = bag.on(path).next()
                && self.publish(path, &r.data)
            {
                self.count(path);
            }
        }
        let script = Script::of(self.bag, &mut self.warnings);
        let mut stream = pin!(moves.async_stream());
        let mut live: BTreeMap<u64, u8> = BTreeMap::new();
        let mut driver = StepDriver::new(0, RESEND_AFTER, Instant::now())
            .give_up_after(self.config.move_timeout);
        // An interrupted run ends with the outcome it had reached and re-sends nothing.
        let mut end = (script.last_outcome, script.unanswered, "end of bag");
        for s in &script.steps {
            match self.play_step(s, &mut driver, &mut stream, &mut live).await {
                StepEnd::Done => {}
                StepEnd::Signal(signal) => {
                    end = (s.outcome_before, None, signal);
                    break;
                }
                StepEnd::NoMoves => {
                    end = (s.outcome_before, None, "end of bag");
                    break;
                }
            }
        }
        let (last_outcome, unanswered, stopped) = end;
        let stopped = self.end(last_outcome, unanswered, stopped).await;
        self.summary.compare = Some(agreement_of(&script.recorded, &live));
        self.summary.passes = 1;
        self.summary.stopped_by = stopped.to_string();
    }

    /// Publishes step `s` until its move comes or the move timeout passes; each move seen is
    /// kept in `live` (the first for each step).
    async fn play_step(
        &mut self,
        s: &ScriptStep<'_>,
        driver: &mut StepDriver,
        moves: &mut impl MoveStream,
        live: &mut BTreeMap<u64, u8>,
    ) -> StepEnd {
        driver.begin(s.step, Instant::now());
        self.publish_step(s);
        loop {
            let resend_at = driver.resend_at().unwrap_or_else(Instant::now);
            tokio::select! {
                _ = tokio::time::sleep_until(resend_at.into()) => match driver.due(Instant::now()) {
                    StepDue::Wait => {}
                    StepDue::Resend => self.publish_step(s),
                    StepDue::GiveUp => {
                        self.warnings.warn(
                            "missing_move",
                            format_args!("no move for step {} within {:?}", s.step, self.config.move_timeout),
                        );
                        break;
                    }
                },
                signal = self.shutdown.recv() => return StepEnd::Signal(signal),
                item = moves.next() => match item {
                    Some(Ok((m, _))) => {
                        live.entry(m.step).or_insert(m.r#move);
                        if driver.answers(m.step, &mut self.warnings) {
                            break;
                        }
                    }
                    Some(Err(e)) => { self.warnings.warn("bad_move", format_args!("{e:?}")); }
                    None => return StepEnd::NoMoves,
                }
            }
        }
        // Counted once per step, however often it went out.
        for path in topics::SENSORS {
            self.count(path);
        }
        if s.outcome_before.is_some() {
            self.count(topics::OUTCOME);
        }
        StepEnd::Done
    }

    /// The outcome of step k−1 (if any) and the readings of step k.
    fn publish_step(&mut self, s: &ScriptStep<'_>) {
        if let Some(o) = s.outcome_before {
            self.publish(topics::OUTCOME, o);
        }
        for (path, data) in topics::SENSORS.iter().zip(s.readings) {
            self.publish(path, data);
        }
    }

    /// The mission's end: its last outcome and the unanswered readings once, then (unless
    /// stopped by a signal) the outcome again; returns what stopped the replay.
    async fn end(
        &mut self,
        last_outcome: Option<&[u8]>,
        unanswered: Option<[&[u8]; 3]>,
        stopped: &'static str,
    ) -> &'static str {
        if let Some(o) = last_outcome {
            self.publish(topics::OUTCOME, o);
            self.count(topics::OUTCOME);
        }
        for (path, data) in topics::SENSORS.iter().zip(unanswered.into_iter().flatten()) {
            self.publish(path, data);
            self.count(path);
        }
        let Some(o) = last_outcome.filter(|_| stopped == "end of bag") else {
            return stopped;
        };
        // Nothing answers it: a driver without a give-up re-sends it every RESEND_AFTER.
        let mut driver = StepDriver::new(0, RESEND_AFTER, Instant::now());
        while driver.resends() < LAST_OUTCOME_RESENDS {
            let resend_at = driver.resend_at().unwrap_or_else(Instant::now);
            tokio::select! {
                _ = tokio::time::sleep_until(resend_at.into()) => {
                    if driver.due(Instant::now()) == StepDue::Resend {
                        self.publish(topics::OUTCOME, o);
                    }
                }
                signal = self.shutdown.recv() => return signal,
            }
        }
        stopped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bag_with(topic: &str, yaml: &str) -> Bag {
        Bag {
            mcap_path: "x.mcap".into(),
            records: Vec::new(),
            offered_qos: [(topic.to_string(), yaml.to_string())].into(),
        }
    }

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

    #[test]
    fn recorded_qos_overrides_the_protocol() {
        let map = topics::ALL.iter().find(|s| s.path == topics::MAP).unwrap();
        let pose = topics::ALL.iter().find(|s| s.path == topics::POSE).unwrap();
        let yaml = "- history: keep_last\n  depth: 7\n  reliability: best_effort\n  durability: volatile\n";
        let q = recorded_qos(&bag_with("/ns/robot/pose", yaml), pose);
        assert_eq!(q.history, History::KeepLast { depth: 7 });
        assert_eq!(q.durability, Durability::Volatile);
        assert!(matches!(
            q.reliability,
            ros2_client::qos::Reliability::BestEffort
        ));
        // What DDS discovery reports (no depth) keeps the protocol's depth.
        let seen = "- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: transient_local\n";
        let q = recorded_qos(&bag_with(topics::MAP, seen), map);
        assert_eq!(q.history, History::KeepLast { depth: 1 });
        assert_eq!(q.durability, Durability::TransientLocal);
        // Nothing recorded: the protocol's profile.
        assert_eq!(
            recorded_qos(&bag_with("/other", yaml), pose),
            kohonav_node::qos::profile(pose.qos)
        );
    }
}
