//! The kohonav `recorder` node: records the robot and world topics of docs/protocol.md into
//! a rosbag2-style bag directory (`metadata.yaml` + one MCAP file, see [`bag`]).
//!
//! Design: it never holds the robot back.
//! * Tokio tasks take samples from ros2-client subscriptions of [`raw::RawSample`] (the
//!   serialized bytes, no decoding): one task per latched topic, woken for every sample, and
//!   one task for all the step topics, which takes what their deep readers hold every 5 ms.
//!   They only *try* to queue them for the writer, in batches (bounded in message count and
//!   bytes). A full queue drops the sample and counts it. Gaps in a publisher's DDS sequence numbers (samples the DDS layer
//!   lost or overwrote before the recorder took them) are counted too.
//! * A separate thread decodes (for publish_time and to count undecodable messages, which
//!   are recorded anyway) and writes the MCAP file.
//! * It stops on SIGINT, SIGTERM, or (with `stop_on_halt`) a halting beacon plus a short
//!   drain (a fleet's: MISSION_COMPLETE only); then it finishes the MCAP file, writes metadata.yaml atomically, and reports every
//!   count and drop (stderr, and metadata.yaml `custom_data`).
//! * Output errors (unwritable directory, full disk) end it with an error, never a hang.
//!
//! Files: this one holds the command line, the configuration and [`run`], which sets the
//! pieces up and joins them; `receive.rs` the receive tasks and their counters, `record.rs`
//! the node, its subscriptions and the wait for a stop, `writer.rs` the writer thread, the
//! finished bag's counts and the [`Report`].

pub mod bag;
pub mod qos;
pub mod raw;
mod receive;
mod record;
pub mod topics;
mod writer;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use clap::{ArgAction, Parser};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::params::{IntRange, SECS};
use kohonav_node::shell::secs;
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{DdsArgs, DdsConfig, Parameters};

use crate::bag::{BagOptions, BagTopic, BagWriter};
use crate::qos::QosBook;
use crate::receive::{Event, Item, Stats, TopicStats};
use crate::record::Dds;
use crate::topics::TopicSpec;
pub use crate::writer::{Report, TopicReport};
use crate::writer::{finish, writer_loop};

/// What to record and how.
#[derive(Clone, Debug)]
pub struct Config {
    /// Domain, namespace (of the node and the topics), loopback only or every interface.
    pub dds: DdsConfig,
    /// The bag directory (created; if it exists it must be empty).
    pub out: PathBuf,
    /// Topics to record, named without namespace (`/robot/pose`); `None`: all of them.
    pub topics: Option<Vec<String>>,
    /// The robots of a fleet (`kohonav_simulator --robots N`): above 1, each robot topic is
    /// recorded for every robot, under `rK/`; the world's topics once.
    pub robots: u32,
    /// Stop after a halting beacon (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT) has been
    /// received, once no message has arrived on any topic for `halt_drain` (and at most
    /// [`HALT_DRAIN_LIMIT`] after the beacon). In a fleet (`robots` above 1) only
    /// MISSION_COMPLETE: a robot's other halting beacons halt that robot alone.
    pub stop_on_halt: bool,
    pub halt_drain: Duration,
    /// Bound of the receive → writer channel, in messages...
    pub queue_messages: usize,
    /// ... and in bytes.
    pub queue_bytes: usize,
    pub bag: BagOptions,
    /// The options as ROS parameters (see [`Config::parameters`]).
    pub parameters: Parameters,
}

/// The recorder's command line (`kohonav_recorder recover` is parsed apart, in main.rs).
#[derive(Parser, Debug)]
#[command(
    name = "kohonav_recorder",
    version,
    about,
    allow_negative_numbers = true
)]
pub struct Args {
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Bag directory to create (may exist if empty).
    #[arg(long, value_name = "BAGDIR")]
    pub out: PathBuf,
    /// Topics to record, without namespace (default: every topic of docs/protocol.md).
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    pub topics: Option<Vec<String>>,
    /// Record a fleet of N robots (`kohonav_simulator --robots N`): above 1, each robot
    /// topic once per robot, under rK/ (`r1/robot/cmd_move`, ...), the world's topics once.
    #[arg(long, value_name = "N", default_value_t = 1, add = ROBOTS)]
    pub robots: u32,
    /// Stop after a halting beacon (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT); of a
    /// fleet (--robots above 1) after MISSION_COMPLETE only, the others halt one robot.
    #[arg(long, default_value_t = true, action = ArgAction::Set, value_name = "BOOL")]
    pub stop_on_halt: bool,
    /// After a halting beacon, stop once no message has arrived for this many seconds (at
    /// most 10 s after the beacon).
    #[arg(long, default_value_t = 0.5, value_name = "SECONDS", add = SECS)]
    pub halt_drain: f64,
    /// Target uncompressed size of an MCAP chunk (a crash loses at most the open chunk).
    #[arg(long, default_value_t = 1 << 20, value_name = "BYTES")]
    pub chunk_size: u64,
    /// Close and flush the open chunk after this long.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS", add = SECS)]
    pub flush_interval: f64,
    /// zstd level of the chunks (0: zstd's default).
    #[arg(long, default_value_t = 0)]
    pub zstd_level: u32,
    /// Capacity of the receive → writer queue, in messages.
    #[arg(long, default_value_t = 100_000)]
    pub queue_messages: usize,
    /// Capacity of the receive → writer queue, in MiB.
    #[arg(long, default_value_t = 256)]
    pub queue_mib: usize,
}

impl kohonav_node::shell::NodeArgs for Args {
    fn dds_mut(&mut self) -> &mut DdsArgs {
        &mut self.dds
    }
}

impl Config {
    /// The configuration the command line gives (its defaults are clap's).
    pub fn from_args(args: Args) -> anyhow::Result<Config> {
        Ok(Config {
            dds: args.dds.resolve()?,
            out: args.out,
            topics: args.topics,
            robots: args.robots,
            stop_on_halt: args.stop_on_halt,
            halt_drain: secs("halt-drain", args.halt_drain)?,
            queue_messages: args.queue_messages,
            queue_bytes: args.queue_mib.saturating_mul(1 << 20),
            bag: BagOptions {
                chunk_size: args.chunk_size,
                compression_level: args.zstd_level,
                flush_interval: secs("flush-interval", args.flush_interval)?,
                ..BagOptions::default()
            },
            parameters: args.dds.parameters,
        })
    }
}

impl Config {
    /// Every option as a read-only ROS parameter (`topics` not set: every topic).
    pub fn parameters(&self) -> Parameters {
        self.dds.parameters(self.parameters.clone())
    }
}

/// `--robots`: a fleet's robots.
pub const ROBOTS: IntRange = IntRange::new(1, topics::MAX_ROBOTS as i64);

/// The topics of the bag for `specs` and `robots` robots: names as on DDS (namespace and
/// `--ros-args` remaps applied); in a fleet, robot topics once per robot under `rK/`.
fn bag_topics(dds: &DdsConfig, node: &str, specs: &[TopicSpec], robots: u32) -> Vec<BagTopic> {
    let mut out = Vec::new();
    for spec in specs {
        let per_robot = robots > 1 && spec.path.starts_with("/robot/");
        if per_robot {
            for k in 0..robots as usize {
                let path = format!("/{}{}", topics::robot_name(k), spec.path);
                out.push(BagTopic {
                    name: dds.topic_name(node, &path),
                    spec: *spec,
                });
            }
        } else {
            out.push(BagTopic {
                name: dds.topic_name(node, spec.path),
                spec: *spec,
            });
        }
    }
    out
}

/// The longest the recorder keeps draining after a halting beacon.
pub const HALT_DRAIN_LIMIT: Duration = Duration::from_secs(10);

fn select_topics(names: &Option<Vec<String>>) -> anyhow::Result<Vec<TopicSpec>> {
    let Some(names) = names else {
        return Ok(topics::ALL.to_vec());
    };
    let mut out: Vec<TopicSpec> = Vec::new();
    for n in names
        .iter()
        .flat_map(|n| n.split(','))
        .filter(|n| !n.trim().is_empty())
    {
        let spec = topics::find(n).ok_or_else(|| {
            let known: Vec<&str> = topics::ALL.iter().map(|t| t.path).collect();
            anyhow!(
                "unknown topic {n:?}; the recorder knows {}",
                known.join(", ")
            )
        })?;
        if !out.iter().any(|t| t.path == spec.path) {
            out.push(*spec);
        }
    }
    if out.is_empty() {
        anyhow::bail!("no topic to record");
    }
    Ok(out)
}

/// Records until a stop condition; prints the report of the finished bag to stderr and
/// returns it. Errors: the bag could not be created or written, or DDS could not be set up
/// (the bag is then still finished with what it has). [`kohonav_node::shell::main`] runs it.
pub async fn run(config: Config, shutdown: Shutdown) -> anyhow::Result<Report> {
    config.dds.validate()?;
    let ns = config.dds.namespace.as_str().to_owned();
    let specs = select_topics(&config.topics)?;
    let node = config.dds.node_name(kohonav_node::topics::NODE_RECORDER);
    let bag_topics = bag_topics(&config.dds, node, &specs, config.robots);
    let bag = BagWriter::create(&config.out, bag_topics.clone(), config.bag.clone())?;

    let stats = Arc::new(Stats {
        topics: bag_topics.iter().map(|_| TopicStats::default()).collect(),
        last_sample_ns: AtomicU64::new(now_ns()),
        queued_bytes: AtomicUsize::new(0),
        queued_messages: AtomicUsize::new(0),
        peak_queued_messages: AtomicUsize::new(0),
    });
    let book = Arc::new(Mutex::new(QosBook::new(
        bag_topics.iter().map(|t| format!("rt{}", t.name)).collect(),
    )));
    // Bounded in messages and bytes by the receive side's counts (`Receiver::enqueue`).
    let (tx, rx) = mpsc::channel::<Vec<Item>>();
    let (ev_tx, ev_rx) = tmpsc::unbounded_channel::<Event>();

    let writer = {
        let stats = stats.clone();
        let book = book.clone();
        let ev_tx = ev_tx.clone();
        let names: Vec<String> = bag_topics.iter().map(|t| t.name.clone()).collect();
        let tick = (config.bag.flush_interval / 2)
            .clamp(Duration::from_millis(10), Duration::from_millis(500));
        std::thread::Builder::new()
            .name("bag-writer".into())
            .spawn(move || writer_loop(bag, rx, stats, book, ev_tx, names, tick))
            .context("cannot start the writer thread")?
    };

    let dds = Dds {
        config: &config,
        ns: &ns,
        topics: &bag_topics,
        tx,
        stats: stats.clone(),
        book: book.clone(),
        ev_tx,
    };
    let outcome = dds.record(ev_rx, shutdown).await;
    // Off the runtime's threads: the second-signal exit (see `Dds::record`) stays live while
    // the writer drains and the bag is finished.
    let stop_reason = match &outcome {
        Ok(r) => r.clone(),
        Err(e) => format!("error: {e:#}"),
    };
    let report = tokio::task::spawn_blocking(move || {
        finish(writer, stop_reason, &stats, &book, &bag_topics)
    })
    .await
    .context("the task finishing the bag")??;
    eprint!("{}", report.text());
    // The bag is complete either way; a DDS failure is still an error of the run.
    outcome.map(|_| report)
}

/// Now, in nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_node::params::Value;

    fn config(args: &[&str]) -> anyhow::Result<Config> {
        let argv = ["kohonav_recorder", "--out", "bag"].into_iter();
        let argv = argv.chain(args.iter().copied());
        Config::from_args(kohonav_node::shell::try_parse_from::<Args>(
            "recorder", argv,
        )?)
    }

    #[test]
    fn the_defaults_are_claps() {
        let c = config(&["--domain", "3"]).unwrap();
        assert_eq!(c.dds, DdsConfig::local(3));
        assert_eq!(c.out, PathBuf::from("bag"));
        assert_eq!(c.topics, None);
        assert!(c.stop_on_halt);
        assert_eq!(c.halt_drain, Duration::from_millis(500));
        assert_eq!((c.queue_messages, c.queue_bytes), (100_000, 256 << 20));
        assert_eq!(c.bag.chunk_size, 1 << 20);
        assert_eq!(c.bag.flush_interval, Duration::from_secs(1));
        assert_eq!(c.bag.compression_level, 0);
        assert_eq!(select_topics(&c.topics).unwrap().len(), topics::ALL.len());
    }

    #[test]
    fn every_option_is_a_described_parameter() {
        let p = config(&["--domain", "0"]).unwrap().parameters();
        p.check_documented().unwrap();
        assert!(p.declared().all(|d| !d.description.is_empty()));
        assert_eq!(p.value("queue_mib"), Some(&Value::Integer(256)));
        assert_eq!(p.value("out"), Some(&Value::from("bag")));
        assert_eq!(p.value("topics"), Some(&Value::NotSet));
        assert_eq!(p.value("stop_on_halt"), Some(&Value::Bool(true)));
        let p = config(&[
            "--topics",
            "/robot/pose",
            "/world/map",
            "--stop-on-halt",
            "false",
        ])
        .unwrap()
        .parameters();
        assert_eq!(
            p.value("topics"),
            Some(&Value::StringArray(vec![
                "/robot/pose".into(),
                "/world/map".into()
            ]))
        );
        assert_eq!(p.value("stop_on_halt"), Some(&Value::Bool(false)));
    }

    #[test]
    fn bad_options_are_refused() {
        let e = config(&["--halt-drain=-1"]).unwrap_err().to_string();
        assert!(
            e.contains("invalid value '-1' for '--halt-drain <SECONDS>': must be in [0, 1000000]"),
            "{e}"
        );
        let e = config(&["--flush-interval", "nan"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("invalid value 'nan' for '--flush-interval"),
            "{e}"
        );
        let e = config(&["--queue-mib", "9223372036854775808"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be in 0..=9223372036854775807"), "{e}");
        let c = config(&["--topics", "/robot/nowhere"]).unwrap();
        let e = select_topics(&c.topics).unwrap_err().to_string();
        assert!(e.contains("unknown topic \"/robot/nowhere\""), "{e}");
    }
}
