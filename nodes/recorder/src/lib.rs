//! The kohonav `recorder` node: records the robot and world topics of docs/protocol.md into
//! a rosbag2-style bag directory (`metadata.yaml` + one MCAP file, see [`bag`]).
//!
//! Design: it never holds the robot back.
//! * One tokio task per topic takes samples from a ros2-client subscription of
//!   [`raw::RawSample`] (the serialized bytes, no decoding) and only *tries* to push them
//!   into a bounded channel (message count and byte budget). A full channel drops the
//!   sample and counts it. Gaps in a publisher's DDS sequence numbers (samples the DDS layer
//!   lost or overwrote before the recorder took them) are counted too.
//! * A separate thread decodes (for publish_time and to count undecodable messages, which
//!   are recorded anyway) and writes the MCAP file.
//! * It stops on SIGINT, SIGTERM, or (with `stop_on_halt`) a halting beacon plus a short
//!   drain; then it finishes the MCAP file, writes metadata.yaml atomically, and reports every
//!   count and drop (stderr, and metadata.yaml `custom_data`).
//! * Output errors (unwritable directory, full disk) end it with an error, never a hang.

pub mod bag;
pub mod qos;
pub mod raw;
pub mod topics;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use clap::{ArgAction, Parser};
use futures::StreamExt;
use ros2_client::qos::History;
use ros2_client::{MessageInfo, MessageTypeName, Name, Subscription};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::beacons::SeenSamples;
use kohonav_node::params::SECS;
use kohonav_node::shell::secs;
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{DdsArgs, DdsConfig, Parameters, RosNode, Warnings};

use crate::bag::{BagOptions, BagSummary, BagTopic, BagWriter, Decoded};
use crate::qos::QosBook;
use crate::raw::RawSample;
use crate::topics::TopicSpec;

/// What to record and how.
#[derive(Clone, Debug)]
pub struct Config {
    /// Domain, namespace (of the node and the topics), loopback only or every interface.
    pub dds: DdsConfig,
    /// The bag directory (created; if it exists it must be empty).
    pub out: PathBuf,
    /// Topics to record, named without namespace (`/robot/pose`); `None`: all of them.
    pub topics: Option<Vec<String>>,
    /// Stop after a halting beacon (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT) has been
    /// received, once no message has arrived on any topic for `halt_drain` (and at most
    /// [`HALT_DRAIN_LIMIT`] after the beacon).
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
    /// Stop after a halting beacon (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT).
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

/// Counters of one topic.
#[derive(Default, Debug)]
struct TopicStats {
    /// Taken from DDS and queued for writing.
    queued: AtomicU64,
    /// Not recorded: the channel to the writer was full (or the writer had stopped).
    dropped_queue: AtomicU64,
    /// Not recorded: missing sequence numbers of a publisher (lost before the recorder took
    /// them: DDS reader cache overwritten, or the publisher's history overwritten).
    missed: AtomicU64,
    /// Not recorded: samples rustdds could not hand over (e.g. unknown encapsulation).
    receive_errors: AtomicU64,
}

/// The longest the recorder keeps draining after a halting beacon.
pub const HALT_DRAIN_LIMIT: Duration = Duration::from_secs(10);

struct Stats {
    topics: Vec<TopicStats>,
    /// When the last sample on any topic was taken from DDS (ns since the epoch): the halt
    /// drain waits for the topics to fall quiet.
    last_sample_ns: std::sync::atomic::AtomicU64,
    queued_bytes: AtomicUsize,
    queued_messages: AtomicUsize,
    peak_queued_messages: AtomicUsize,
}

/// One received message on its way to the writer.
struct Item {
    topic: usize,
    recv_ns: u64,
    data: Vec<u8>,
}

enum Event {
    Halt(u8),
    WriteFailed,
}

/// Per-topic result.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicReport {
    pub name: String,
    pub type_name: String,
    pub recorded: u64,
    /// Recorded although they did not decode as the topic's type.
    pub undecodable: u64,
    pub dropped_queue_full: u64,
    pub missed_in_dds: u64,
    pub receive_errors: u64,
}

impl TopicReport {
    /// Messages that reached the recorder but are not in the bag.
    pub fn lost(&self) -> u64 {
        self.dropped_queue_full + self.missed_in_dds + self.receive_errors
    }
}

#[derive(Clone, Debug)]
pub struct Report {
    pub stop_reason: String,
    pub bag: BagSummary,
    pub topics: Vec<TopicReport>,
    pub peak_queued_messages: usize,
}

impl Report {
    pub fn lost(&self) -> u64 {
        self.topics.iter().map(TopicReport::lost).sum()
    }

    /// The exit summary (what the binary prints to stderr).
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let b = &self.bag;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "recorder: stopped ({}); {} messages in {:.3} s, {} chunks, {} bytes: {}",
            self.stop_reason,
            b.message_count,
            b.duration_ns as f64 / 1e9,
            b.chunk_count,
            b.file_bytes,
            b.mcap_path.display()
        );
        let w = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        for t in &self.topics {
            let _ = write!(s, "  {:w$}  {:32} {:>8}", t.name, t.type_name, t.recorded);
            if t.undecodable > 0 {
                let _ = write!(s, "  ({} did not decode, recorded anyway)", t.undecodable);
            }
            if t.lost() > 0 {
                let _ = write!(
                    s,
                    "  LOST {} (queue full {}, missed in DDS {}, receive errors {})",
                    t.lost(),
                    t.dropped_queue_full,
                    t.missed_in_dds,
                    t.receive_errors
                );
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "recorder: writer queue peak: {} messages",
            self.peak_queued_messages
        );
        let lost = self.lost();
        if lost > 0 {
            let _ = writeln!(
                s,
                "recorder: WARNING: {lost} messages were received but NOT recorded"
            );
        } else {
            let _ = writeln!(s, "recorder: nothing dropped");
        }
        s
    }
}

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
    let bag_topics: Vec<BagTopic> = specs
        .iter()
        .map(|s| BagTopic {
            // Namespace and --ros-args remaps applied: recorded under the name on DDS.
            name: config.dds.topic_name(node, s.path),
            spec: *s,
        })
        .collect();
    let bag = BagWriter::create(&config.out, bag_topics.clone(), config.bag.clone())?;

    let stats = Arc::new(Stats {
        topics: specs.iter().map(|_| TopicStats::default()).collect(),
        last_sample_ns: std::sync::atomic::AtomicU64::new(now_ns()),
        queued_bytes: AtomicUsize::new(0),
        queued_messages: AtomicUsize::new(0),
        peak_queued_messages: AtomicUsize::new(0),
    });
    let book = Arc::new(Mutex::new(QosBook::new(
        bag_topics.iter().map(|t| format!("rt{}", t.name)).collect(),
    )));
    let (tx, rx) = mpsc::sync_channel::<Item>(config.queue_messages.max(1));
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

/// Waits for the writer (the receive side is gone, and with it every sender: it drains the
/// channel and returns the bag), then finishes the bag with the counts in its metadata.
fn finish(
    writer: std::thread::JoinHandle<anyhow::Result<BagWriter>>,
    stop_reason: String,
    stats: &Stats,
    book: &Mutex<QosBook>,
    bag_topics: &[BagTopic],
) -> anyhow::Result<Report> {
    let written = writer
        .join()
        .map_err(|_| anyhow!("the writer thread panicked"))?;
    let bag = written.with_context(|| {
        let queued: u64 = stats.topics.iter().map(|t| t.queued.load(Relaxed)).sum();
        format!(
            "recording stopped: the bag could not be written ({queued} messages had been received); \
             its MCAP file is incomplete (no summary) and metadata.yaml was not written"
        )
    })?;
    let offered: Vec<_> = {
        let b = book.lock().unwrap_or_else(|e| e.into_inner());
        (0..bag_topics.len()).map(|i| b.profiles(i)).collect()
    };
    let lost_per_topic: Vec<(u64, u64, u64)> = stats
        .topics
        .iter()
        .map(|t| {
            (
                t.dropped_queue.load(Relaxed),
                t.missed.load(Relaxed),
                t.receive_errors.load(Relaxed),
            )
        })
        .collect();
    let custom = custom_data(
        &stop_reason,
        &lost_per_topic,
        &bag.undecodable_counts(),
        bag_topics,
    );
    let summary = bag.finish(&offered, &custom)?;
    // The bag's topics, and any other that lost messages (none can: a message that reached
    // the recorder came from a publisher discovery knew).
    let topics = summary
        .topics
        .iter()
        .zip(&lost_per_topic)
        .filter(|(t, (q, m, r))| t.listed || q + m + r > 0)
        .map(|(t, &(q, m, r))| TopicReport {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            recorded: t.count,
            undecodable: t.undecodable,
            dropped_queue_full: q,
            missed_in_dds: m,
            receive_errors: r,
        })
        .collect();
    Ok(Report {
        stop_reason,
        bag: summary,
        topics,
        peak_queued_messages: stats.peak_queued_messages.load(Relaxed),
    })
}

/// metadata.yaml's `custom_data`: the version, the stop reason and every loss, in total and
/// per topic (dropped, missed and receive errors per topic as `lost_per_topic` counts them).
fn custom_data(
    stop_reason: &str,
    lost_per_topic: &[(u64, u64, u64)],
    undecodable: &[u64],
    bag_topics: &[BagTopic],
) -> Vec<(String, String)> {
    let mut custom: Vec<(String, String)> = vec![
        (
            "kohonav_recorder.version".into(),
            env!("CARGO_PKG_VERSION").into(),
        ),
        ("kohonav_recorder.stop_reason".into(), stop_reason.into()),
    ];
    let sum = |f: fn(&(u64, u64, u64)) -> u64| lost_per_topic.iter().map(f).sum::<u64>();
    let (q, m, r) = (sum(|x| x.0), sum(|x| x.1), sum(|x| x.2));
    custom.push((
        "kohonav_recorder.lost_total".into(),
        (q + m + r).to_string(),
    ));
    custom.push(("kohonav_recorder.dropped_queue_full".into(), q.to_string()));
    custom.push(("kohonav_recorder.missed_in_dds".into(), m.to_string()));
    custom.push(("kohonav_recorder.receive_errors".into(), r.to_string()));
    custom.push((
        "kohonav_recorder.undecodable_recorded".into(),
        undecodable.iter().sum::<u64>().to_string(),
    ));
    for (i, t) in bag_topics.iter().enumerate() {
        let (q, m, r) = lost_per_topic[i];
        for (what, n) in [
            ("dropped_queue_full", q),
            ("missed_in_dds", m),
            ("receive_errors", r),
            ("undecodable_recorded", undecodable[i]),
        ] {
            if n > 0 {
                custom.push((format!("kohonav_recorder.{what}.{}", t.name), n.to_string()));
            }
        }
    }
    custom
}

fn writer_loop(
    mut bag: BagWriter,
    rx: mpsc::Receiver<Item>,
    stats: Arc<Stats>,
    book: Arc<Mutex<QosBook>>,
    ev_tx: tmpsc::UnboundedSender<Event>,
    names: Vec<String>,
    tick: Duration,
) -> anyhow::Result<BagWriter> {
    let mut warnings = Warnings::new("");
    let fail = |e: anyhow::Error| {
        let _ = ev_tx.send(Event::WriteFailed);
        Err(e)
    };
    loop {
        match rx.recv_timeout(tick) {
            Ok(item) => {
                stats.queued_bytes.fetch_sub(item.data.len(), Relaxed);
                stats.queued_messages.fetch_sub(1, Relaxed);
                let offered = || {
                    book.lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .profiles(item.topic)
                };
                match bag.write(item.topic, item.recv_ns, &item.data, offered) {
                    Ok(Decoded::Ok) => {}
                    Ok(Decoded::Undecodable(e)) => {
                        warnings.warn(
                            "undecodable_recorded",
                            format_args!(
                                "a message on {} does not decode ({e}); recorded anyway",
                                names[item.topic]
                            ),
                        );
                    }
                    Err(e) => return fail(e),
                }
                if let Err(e) = bag.maybe_flush() {
                    return fail(e);
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = bag.maybe_flush() {
                    return fail(e);
                }
            }
            Err(RecvTimeoutError::Disconnected) => return Ok(bag),
        }
    }
}

struct Dds<'a> {
    config: &'a Config,
    ns: &'a str,
    topics: &'a [BagTopic],
    tx: SyncSender<Item>,
    stats: Arc<Stats>,
    book: Arc<Mutex<QosBook>>,
    ev_tx: tmpsc::UnboundedSender<Event>,
}

impl Dds<'_> {
    /// Subscribes to every topic, hands their samples to the writer until a stop condition,
    /// and returns why it stopped.
    async fn record(
        self,
        mut ev_rx: tmpsc::UnboundedReceiver<Event>,
        mut shutdown: Shutdown,
    ) -> anyhow::Result<String> {
        let config = self.config;
        let mut node = RosNode::new(
            &config.dds,
            kohonav_node::topics::NODE_RECORDER,
            config.parameters(),
        )
        .with_context(|| {
            format!(
                "cannot create the recorder node on domain {}",
                config.dds.domain
            )
        })?;
        let dp = node.context().domain_participant();
        let subs = subscribe(&mut node, self.topics)?;
        let tasks = self.spawn_receivers(subs, &dp);
        let Dds {
            ns,
            topics,
            tx,
            stats,
            book,
            ev_tx,
            ..
        } = self;
        drop(tx);
        drop(ev_tx);
        log_start(config, ns, topics.len());

        let (reason, signalled) =
            wait_for_stop(config, &stats, &book, &dp, &mut ev_rx, &mut shutdown).await;
        // A second signal while the bag is being finished ends the process at once. After a
        // halting beacon the first signal (a launcher stopping the nodes it started) only
        // says what the beacon said already: the bag is finished all the same.
        tokio::spawn(async move {
            if !signalled {
                let sig = shutdown.recv().await;
                log::info!("{sig} while finishing the bag: finishing it (a second signal exits)");
            }
            shutdown.recv().await;
            eprintln!("recorder: second signal: exiting without finishing the bag");
            std::process::exit(130);
        });

        let w = dp.discovered_writers();
        book.lock().unwrap_or_else(|e| e.into_inner()).refresh(&w);
        for t in &tasks {
            t.abort();
        }
        for t in tasks {
            let _ = t.await;
        }
        drop(dp);
        node.shutdown(Duration::from_secs(2)).await;
        Ok(reason)
    }

    /// One [`receive`] task per subscription (in the order of `self.topics`).
    fn spawn_receivers(
        &self,
        subs: Vec<Vec<Subscription<RawSample>>>,
        dp: &rustdds::DomainParticipant,
    ) -> Vec<tokio::task::JoinHandle<()>> {
        let config = self.config;
        let mut tasks = Vec::new();
        for (i, sub) in subs.into_iter().enumerate() {
            let is_beacon = self.topics[i].spec.path == topics::BEACON;
            tasks.push(tokio::spawn(receive(Receiver {
                topic: i,
                name: self.topics[i].name.clone(),
                subs: sub,
                tx: self.tx.clone(),
                stats: self.stats.clone(),
                book: self.book.clone(),
                dp: dp.clone(),
                halt: (is_beacon && config.stop_on_halt).then(|| self.ev_tx.clone()),
                max_bytes: config.queue_bytes,
            })));
        }
        tasks
    }
}

/// The raw subscriptions of each topic, with the protocol's QoS (a deeper history on the
/// volatile topics); the beacon gets a second, volatile reader so that a volatile writer's
/// beacons (`ros2 topic pub`'s default) are recorded too.
fn subscribe(
    node: &mut RosNode,
    bag_topics: &[BagTopic],
) -> anyhow::Result<Vec<Vec<Subscription<RawSample>>>> {
    let mut subs = Vec::new();
    for t in bag_topics {
        let spec = t.spec;
        let qos = if spec.latched() {
            kohonav_node::qos::latched()
        } else {
            // The protocol's profile with a deeper reader history (depth does not take
            // part in matching).
            kohonav_node::qos::step().history(History::KeepLast {
                depth: topics::VOLATILE_READER_DEPTH,
            })
        };
        let name = Name::parse(&t.name).map_err(|e| anyhow!("topic name {}: {e:?}", t.name))?;
        let topic = node
            .node()
            .create_topic(
                &name,
                // With the hash, as every kohonav endpoint announces it in discovery.
                MessageTypeName::new(spec.package, spec.name).with_type_hash(spec.type_hash),
                &qos,
            )
            .map_err(|e| anyhow!("cannot create topic {}: {e:?}", t.name))?;
        let mut profiles = vec![qos];
        if spec.path == topics::BEACON {
            profiles.push(kohonav_node::qos::beacon_volatile());
        }
        let mut readers = Vec::new();
        for qos in profiles {
            // A peer whose QoS cannot match it is warned about, as the other nodes do.
            node.watch_reader(&topic, &qos);
            readers.push(
                node.node_mut()
                    .create_subscription::<RawSample>(&topic, Some(qos))
                    .map_err(|e| anyhow!("cannot subscribe to {}: {e:?}", t.name))?,
            );
        }
        subs.push(readers);
    }
    Ok(subs)
}

fn log_start(config: &Config, ns: &str, topics: usize) {
    log::info!(
        "node {}/recorder on domain {}{}: recording {} topics into {}",
        ns,
        config.dds.domain,
        if config.dds.open_network {
            " (all networks)"
        } else {
            " (loopback only)"
        },
        topics,
        config.out.display()
    );
}

/// Waits for a signal, a halting beacon (then for the topics to fall quiet) or a write
/// error, keeping the offered-QoS book up to date meanwhile; returns the stop's description.
async fn wait_for_stop(
    config: &Config,
    stats: &Stats,
    book: &Mutex<QosBook>,
    dp: &rustdds::DomainParticipant,
    ev_rx: &mut tmpsc::UnboundedReceiver<Event>,
    shutdown: &mut Shutdown,
) -> (String, bool) {
    let mut refresh = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            sig = shutdown.recv() => break (sig.to_owned(), true),
            ev = ev_rx.recv() => match ev {
                Some(Event::Halt(r)) => {
                    let name = kohonav_protocol::beacon::name(r)
                        .map_or_else(|| format!("reason {r}"), str::to_string);
                    log::info!(
                        "halting beacon {name} received; stopping once the topics have been quiet for {:?}",
                        config.halt_drain
                    );
                    let signalled = drain(stats, config.halt_drain, shutdown).await;
                    break (format!("halting beacon {name}"), signalled);
                }
                Some(Event::WriteFailed) => break ("write error".to_owned(), false),
                // Every sender gone (cannot happen while the tasks run).
                None => break ("internal: event channel closed".to_owned(), false),
            },
            _ = refresh.tick() => {
                let w = dp.discovered_writers();
                book.lock().unwrap_or_else(|e| e.into_inner()).refresh(&w);
            }
        }
    }
}

/// After a halting beacon: the robot's last steps can still be on their way (or in the
/// readers' caches, behind a busy machine), so wait for the topics to have been quiet for
/// `quiet`, not a fixed time (at most [`HALT_DRAIN_LIMIT`]; a signal cuts it short, and then
/// it returns true).
async fn drain(stats: &Stats, quiet: Duration, shutdown: &mut Shutdown) -> bool {
    let started = tokio::time::Instant::now();
    let quiet_ns = quiet.as_nanos() as u64;
    loop {
        let last = stats.last_sample_ns.load(Relaxed);
        if now_ns().saturating_sub(last) >= quiet_ns {
            return false;
        }
        if started.elapsed() >= HALT_DRAIN_LIMIT {
            log::warn!("topics still busy {HALT_DRAIN_LIMIT:?} after the halting beacon: stopping");
            return false;
        }
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_millis(20)) => {}
            _ = shutdown.recv() => return true,
        }
    }
}

/// Now, in nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

struct Receiver {
    topic: usize,
    name: String,
    /// One reader, or the beacon's two ([`kohonav_node::beacons`]).
    subs: Vec<Subscription<RawSample>>,
    tx: SyncSender<Item>,
    stats: Arc<Stats>,
    book: Arc<Mutex<QosBook>>,
    dp: rustdds::DomainParticipant,
    halt: Option<tmpsc::UnboundedSender<Event>>,
    max_bytes: usize,
}

/// Takes one topic's samples and queues them for the writer, counting what is lost on the way
/// (and, on the beacon topic with `stop_on_halt`, reporting the first halting beacon).
async fn receive(r: Receiver) {
    let st = &r.stats.topics[r.topic];
    let mut warnings = Warnings::new("");
    let mut last_seq: HashMap<ros2_client::Gid, i64> = HashMap::new();
    let mut halted = false;
    let mut seen = SeenSamples::default();
    let dedup = r.subs.len() > 1;
    let mut stream = futures::stream::select_all(r.subs.iter().map(|s| s.async_stream().boxed()));
    while let Some(sample) = stream.next().await {
        let (RawSample(data), info) = match sample {
            // A writer both beacon readers match delivers each sample twice.
            Ok((_, info)) if dedup && !seen.first(&info) => continue,
            Ok(s) => s,
            Err(e) => {
                st.receive_errors.fetch_add(1, Relaxed);
                warnings.warn(
                    "receive_error",
                    format_args!("a sample on {} could not be received: {e:?}", r.name),
                );
                continue;
            }
        };
        r.stats.last_sample_ns.store(now_ns(), Relaxed);
        let recv_ns = info
            .received_timestamp()
            .map(|t| t.to_nanos())
            .filter(|&t| t > 0)
            .map(|t| t as u64)
            .unwrap_or_else(now_ns);
        r.check_sequence(&mut last_seq, &info, &mut warnings);
        if !halted {
            halted = r.report_halt(&data);
        }
        r.enqueue(recv_ns, data, &mut warnings);
    }
}

impl Receiver {
    /// Counts the gaps in a publisher's sequence numbers (messages DDS lost before the
    /// recorder took them); on a publisher's first message, makes sure its offered QoS is
    /// known before that message reaches the writer (which names the channel's offers).
    fn check_sequence(
        &self,
        last_seq: &mut HashMap<ros2_client::Gid, i64>,
        info: &MessageInfo,
        warnings: &mut Warnings,
    ) {
        let seq = info.sequence_number();
        let gid = info.publisher_gid();
        match last_seq.insert(gid, seq) {
            None => {
                let guid = rustdds::GUID::from(gid);
                let known = self
                    .book
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .knows(self.topic, guid);
                if !known {
                    let w = self.dp.discovered_writers();
                    self.book
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .refresh(&w);
                }
            }
            Some(prev) if seq > prev + 1 => {
                let n = (seq - prev - 1) as u64;
                self.stats.topics[self.topic].missed.fetch_add(n, Relaxed);
                warnings.warn(
                    "missed_in_dds",
                    format_args!(
                        "{n} messages on {} were lost before the recorder got them",
                        self.name
                    ),
                );
            }
            Some(_) => {}
        }
    }

    /// On the beacon topic (with `stop_on_halt`): whether `data` is a halting beacon, which
    /// is then reported to the recording loop.
    fn report_halt(&self, data: &[u8]) -> bool {
        if let Some(h) = &self.halt
            && let Ok(b) = kohonav_msgs::decode::<kohonav_msgs::Beacon>(data)
            && kohonav_protocol::beacon::halts(b.reason)
        {
            let _ = h.send(Event::Halt(b.reason));
            return true;
        }
        false
    }

    /// Queues a message for the writer unless that would exceed the byte budget or the
    /// channel is full (the message is then dropped and counted).
    fn enqueue(&self, recv_ns: u64, data: Vec<u8>, warnings: &mut Warnings) {
        let st = &self.stats.topics[self.topic];
        let len = data.len();
        let before = self.stats.queued_bytes.fetch_add(len, Relaxed);
        if before + len > self.max_bytes && before > 0 {
            self.stats.queued_bytes.fetch_sub(len, Relaxed);
            st.dropped_queue.fetch_add(1, Relaxed);
            warnings.warn(
                "dropped_queue_full",
                format_args!(
                    "writer queue over its byte budget: a message on {} was dropped",
                    self.name
                ),
            );
            return;
        }
        let queued = self.stats.queued_messages.fetch_add(1, Relaxed) + 1;
        match self.tx.try_send(Item {
            topic: self.topic,
            recv_ns,
            data,
        }) {
            Ok(()) => {
                st.queued.fetch_add(1, Relaxed);
                self.stats.peak_queued_messages.fetch_max(queued, Relaxed);
            }
            Err(e) => {
                self.stats.queued_bytes.fetch_sub(len, Relaxed);
                self.stats.queued_messages.fetch_sub(1, Relaxed);
                st.dropped_queue.fetch_add(1, Relaxed);
                let why = match e {
                    TrySendError::Full(_) => "writer queue full",
                    TrySendError::Disconnected(_) => "writer stopped",
                };
                warnings.warn(
                    "dropped_queue_full",
                    format_args!("{why}: a message on {} was dropped", self.name),
                );
            }
        }
    }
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
