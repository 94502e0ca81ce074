//! `kohonav_recorder_selftest_pub`: publishes a known number of every message type the
//! recorder records (for tests/tests/bags.rs), or floods one topic (to measure the recorder).
//!
//! 1. Publishes the latched topics at once (one map, one target list, one SENSOR_TIMEOUT
//!    beacon), so a recorder started later must get them through transient local.
//! 2. Waits until every publisher has a matched subscription.
//! 3. Publishes `--count` rounds of Outcome, 3 × SensorReading, Move, PoseStamped at
//!    `--rate` rounds per second; then `--garbage` undecodable messages on /robot/cmd_move;
//!    then a halting beacon if `--halt REASON`; or, with `--flood-rate`, PoseStamped
//!    messages at that rate for `--flood-seconds`.
//! 4. Lingers (`--linger` seconds, for reliable repair), prints a JSON summary on stdout:
//!    `{"published": {topic: count}, "undecodable": {topic: count}, "flood": {...}}`.
//!
//! Exit status 0; 1 when an option's value is refused (before any DDS traffic) or no
//! subscriber showed up within `--wait-timeout` seconds; 2 when the command line does not
//! parse.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Parser;
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::geometry_msgs::{Point, Pose, PoseArray, PoseStamped, Quaternion};
use kohonav_msgs::nav_msgs::{MapMetaData, OccupancyGrid};
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading};
use kohonav_node::shell;
use kohonav_node::topics::Topic;
use kohonav_protocol::beacon::Reason;
use kohonav_protocol::topics;
use ros2_client::{Name, Node, NodeName, NodeOptions, Publisher};
use serde::{Serialize, Serializer, ser::SerializeTuple};

#[derive(Parser, Debug)]
#[command(name = "kohonav_recorder_selftest_pub", allow_negative_numbers = true)]
struct Args {
    #[arg(long)]
    domain: u16,
    #[arg(long, default_value = "")]
    namespace: String,
    /// Rounds of step messages.
    #[arg(long, default_value_t = 100)]
    count: u64,
    /// Rounds per second (0: as fast as possible).
    #[arg(long, default_value_t = 500.0)]
    rate: f64,
    /// Undecodable messages to publish on /robot/cmd_move.
    #[arg(long, default_value_t = 0)]
    garbage: u64,
    /// Publish this halting beacon at the end (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT).
    #[arg(long)]
    halt: Option<String>,
    /// Flood /robot/pose at this many messages per second instead of the rounds.
    #[arg(long)]
    flood_rate: Option<f64>,
    #[arg(long, default_value_t = 3.0)]
    flood_seconds: f64,
    /// Seconds to wait for the recorder's subscriptions.
    #[arg(long, default_value_t = 20.0)]
    wait_timeout: f64,
    /// Seconds to stay up after the last message.
    #[arg(long, default_value_t = 1.0)]
    linger: f64,
}

/// Raw bytes published as a message body (serialized as a tuple: no length prefix).
#[derive(Debug)]
struct Garbage(Vec<u8>);

impl Serialize for Garbage {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

fn now() -> Time {
    kohonav_node::now()
}

fn header(frame: &str) -> Header {
    Header::new(now(), frame)
}

struct Pubs {
    node: Node,
    ns: String,
    published: BTreeMap<String, u64>,
}

impl Pubs {
    fn create<T: RosMessage>(&mut self, topic: &Topic<T>) -> anyhow::Result<Publisher<T>> {
        self.create_as::<T, T>(topic)
    }

    /// A publisher of `M` values on a topic registered with type `T`.
    fn create_as<T: RosMessage, M: Serialize>(
        &mut self,
        topic: &Topic<T>,
    ) -> anyhow::Result<Publisher<M>> {
        let qos = kohonav_node::qos::profile(topic.qos);
        let full = format!("{}{}", self.ns, topic.path);
        let name = Name::parse(&full).map_err(|e| anyhow::anyhow!("{full}: {e:?}"))?;
        let t = self
            .node
            .create_topic(&name, kohonav_node::dds::type_name::<T>(), &qos)
            .map_err(|e| anyhow::anyhow!("topic {full}: {e:?}"))?;
        self.node
            .create_publisher::<M>(&t, Some(qos))
            .map_err(|e| anyhow::anyhow!("publisher {full}: {e:?}"))
    }

    async fn publish<M: Serialize + std::fmt::Debug>(
        &mut self,
        p: &Publisher<M>,
        topic: &str,
        m: M,
    ) -> anyhow::Result<()> {
        p.async_publish(m)
            .await
            .map_err(|e| anyhow::anyhow!("publish on {topic}: {e:?}"))?;
        *self
            .published
            .entry(format!("{}{topic}", self.ns))
            .or_default() += 1;
        Ok(())
    }
}

/// The code of a reason given by its `Beacon.msg` name.
fn halting_reason(name: &str) -> anyhow::Result<u8> {
    Reason::ALL
        .into_iter()
        .find(|r| r.name() == name)
        .map(Reason::code)
        .ok_or_else(|| anyhow::anyhow!("unknown beacon reason {name}"))
}

async fn run(args: Args) -> anyhow::Result<serde_json::Value> {
    let ns = args.namespace.trim_end_matches('/').to_owned();
    let ns = if ns.is_empty() || ns.starts_with('/') {
        ns
    } else {
        format!("/{ns}")
    };
    let ctx = kohonav_node::loopback_context(args.domain, false)
        .map_err(|e| anyhow::anyhow!("context: {e:?}"))?;
    let node = ctx
        .new_node(
            NodeName::new(if ns.is_empty() { "/" } else { &ns }, "selftest_pub")
                .map_err(|e| anyhow::anyhow!("{e:?}"))?,
            NodeOptions::new(),
        )
        .map_err(|e| anyhow::anyhow!("node: {e:?}"))?;
    let mut p = Pubs {
        node,
        ns,
        published: BTreeMap::new(),
    };
    let map = p.create(&topics::MAP)?;
    let targets = p.create(&topics::TARGETS)?;
    let beacon = p.create(&topics::BEACON)?;
    let mut sensors = Vec::new();
    for topic in &topics::SENSORS {
        sensors.push((topic.path, p.create(topic)?));
    }
    let outcome = p.create(&topics::OUTCOME)?;
    let moves = p.create(&topics::CMD_MOVE)?;
    let garbage = p.create_as::<Move, Garbage>(&topics::CMD_MOVE)?;
    let pose = p.create(&topics::POSE)?;
    let spinner = tokio::spawn(
        p.node
            .spinner()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?
            .spin(),
    );

    // 1. Latched topics first: the recorder may not be there yet.
    let (w, h) = (20u32, 10u32);
    let grid = OccupancyGrid {
        header: header("map"),
        info: MapMetaData {
            map_load_time: now(),
            resolution: 1.0,
            width: w,
            height: h,
            origin: Pose::default(),
        },
        data: (0..w * h)
            .map(|i| if i % 7 == 0 { 100 } else { 0 })
            .collect(),
    };
    p.publish(&map, topics::MAP.path, grid).await?;
    let poses = (0..3)
        .map(|i| Pose {
            position: Point {
                x: i as f64 + 0.5,
                y: 2.5,
                z: 0.0,
            },
            orientation: Quaternion::IDENTITY,
        })
        .collect();
    p.publish(
        &targets,
        topics::TARGETS.path,
        PoseArray {
            header: header("map"),
            poses,
        },
    )
    .await?;
    let b = Beacon {
        header: header(""),
        step: 0,
        reason: Beacon::SENSOR_TIMEOUT,
        detail: "selftest: not a halting beacon".into(),
    };
    p.publish(&beacon, topics::BEACON.path, b).await?;

    // 2. Wait for the recorder.
    let wait = async {
        for (_, s) in &sensors {
            s.wait_for_subscription(&p.node).await;
        }
        outcome.wait_for_subscription(&p.node).await;
        moves.wait_for_subscription(&p.node).await;
        garbage.wait_for_subscription(&p.node).await;
        pose.wait_for_subscription(&p.node).await;
        map.wait_for_subscription(&p.node).await;
        targets.wait_for_subscription(&p.node).await;
        beacon.wait_for_subscription(&p.node).await;
    };
    if tokio::time::timeout(Duration::from_secs_f64(args.wait_timeout), wait)
        .await
        .is_err()
    {
        anyhow::bail!("no recorder subscribed within {} s", args.wait_timeout);
    }
    // Let the other side finish matching us too (its reader must know our writers).
    tokio::time::sleep(Duration::from_millis(300)).await;

    let mut flood = serde_json::Value::Null;
    if let Some(rate) = args.flood_rate {
        // Ticks of 1 ms, each publishing what the schedule says is due.
        let start = Instant::now();
        let total = (rate * args.flood_seconds).round() as u64;
        let mut sent = 0u64;
        let mut tick = tokio::time::interval(Duration::from_millis(1));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        while sent < total {
            tick.tick().await;
            let due = ((start.elapsed().as_secs_f64() * rate) as u64).min(total);
            while sent < due {
                let m = PoseStamped {
                    header: header("map"),
                    pose: Pose {
                        position: Point {
                            x: sent as f64,
                            y: 0.0,
                            z: 0.0,
                        },
                        orientation: Quaternion::IDENTITY,
                    },
                };
                p.publish(&pose, topics::POSE.path, m).await?;
                sent += 1;
            }
        }
        let secs = start.elapsed().as_secs_f64();
        flood = serde_json::json!({"topic": format!("{}{}", p.ns, topics::POSE.path), "messages": sent,
                                   "seconds": secs, "rate": sent as f64 / secs});
    } else {
        let period = (args.rate > 0.0).then(|| Duration::from_secs_f64(1.0 / args.rate));
        let start = Instant::now();
        for k in 0..args.count {
            let o = Outcome {
                header: header(""),
                step: k,
                result: (k % 3) as u8,
                targets_remaining: 3,
            };
            p.publish(&outcome, topics::OUTCOME.path, o).await?;
            for (i, (topic, s)) in sensors.iter().enumerate() {
                let frame = SensorReading::FRAME_IDS[i];
                let r = match (k + i as u64) % 3 {
                    0 => SensorReading::empty(now(), frame, k, 40.0),
                    n => SensorReading::seen(now(), frame, k, n as u8, (k % 40) as f32, 40.0),
                };
                p.publish(s, topic, r).await?;
            }
            let m = Move {
                header: header(""),
                step: k,
                r#move: (k % 3) as u8,
            };
            p.publish(&moves, topics::CMD_MOVE.path, m).await?;
            let ps = PoseStamped {
                header: header("map"),
                pose: Pose {
                    position: Point {
                        x: k as f64 + 0.5,
                        y: 0.5,
                        z: 0.0,
                    },
                    orientation: Quaternion::from_yaw(0.0),
                },
            };
            p.publish(&pose, topics::POSE.path, ps).await?;
            if let Some(period) = period {
                let due = start + period * (k as u32 + 1);
                tokio::time::sleep_until(due.into()).await;
            }
        }
    }
    let mut undecodable = BTreeMap::new();
    for _ in 0..args.garbage {
        // Too short for a Move: decoding fails, the recorder must still record it.
        p.publish(&garbage, topics::CMD_MOVE.path, Garbage(vec![1, 2, 3]))
            .await?;
        *undecodable
            .entry(format!("{}{}", p.ns, topics::CMD_MOVE.path))
            .or_insert(0u64) += 1;
    }
    if let Some(h) = &args.halt {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let b = Beacon {
            header: header(""),
            step: args.count,
            reason: halting_reason(h)?,
            detail: "selftest".into(),
        };
        p.publish(&beacon, topics::BEACON.path, b).await?;
    }
    tokio::time::sleep(Duration::from_secs_f64(args.linger)).await;

    let summary = serde_json::json!({
        "published": p.published,
        "undecodable": undecodable,
        "flood": flood,
    });
    drop((map, targets, beacon, sensors, outcome, moves, garbage, pose));
    drop(p.node);
    let _ = tokio::time::timeout(Duration::from_secs(2), spinner).await;
    drop(ctx);
    Ok(summary)
}

/// The options' values, before DDS.
fn check(args: &Args) -> anyhow::Result<()> {
    if !(args.rate.is_finite() && args.rate >= 0.0) {
        anyhow::bail!(
            "--rate must be a number of rounds per second >= 0, got {}",
            args.rate
        );
    }
    if let Some(r) = args.flood_rate
        && !(r.is_finite() && r > 0.0)
    {
        anyhow::bail!("--flood-rate must be a positive number of messages per second, got {r}");
    }
    shell::secs("flood-seconds", args.flood_seconds)?;
    shell::secs("wait-timeout", args.wait_timeout)?;
    shell::secs("linger", args.linger)?;
    if let Some(h) = &args.halt {
        halting_reason(h).context("--halt")?;
    }
    Ok(())
}

fn start(args: Args) -> anyhow::Result<()> {
    check(&args)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    println!("{}", rt.block_on(run(args))?);
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    kohonav_node::logging::init("selftest_pub");
    kohonav_protocol::exit::status(start(args))
}
