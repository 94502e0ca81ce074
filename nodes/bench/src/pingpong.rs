//! Rust↔Rust exchanges over DDS, the floors a lockstep step is measured against.
//!
//! `client` publishes `Move{step: k}`; `server` answers it and the client waits for every
//! answer before it sends `k+1`. Two shapes:
//!
//! * [`Shape::Fan`]`(n)`: `n` `SensorReading{step: k}`, one on each of `/bench/reply0..n`, to a
//!   `Move` on `/bench/cmd`. `Fan(1)` is the plain ping-pong of one small message each way;
//!   the slope over `n` is what each extra message of an exchange costs.
//! * [`Shape::Step`]: a lockstep step with no work in it. The server plays the simulator: to
//!   `Move{k}` on `/robot/cmd_move` it publishes `Outcome{k}`, the three
//!   `SensorReading{k+1}` and the `PoseStamped`, in the simulator's order, on the protocol's
//!   topics. The client plays the controller: it reads the outcome and the three readings (not
//!   the pose, as the controller does not) and sends `Move{k+1}`.
//!
//! Both peers are set up as a kohonav node is, so the floor is what a node pays: a
//! [`RosNode`] (the nodes' loopback-only context, rosout on), [`qos::step`] for every topic,
//! the nodes' [`RenewingPublisher`] (a blocking write) on both sides, one pinned
//! `async_stream()` per subscription, on [`kohonav_node::runtime`] (started in `main.rs`).
//!
//! Secured (`--secure`), both peers are secured as a node is, from the environment
//! (`ROS_SECURITY_*`, [`kohonav_node::security`]: rustdds's builtin DDS Security with the
//! SROS2 files of the enclaves `/kohonav/bench_ping` and `/kohonav/bench_pong`), and the fan
//! shape moves to topics the enclaves' roles grant (the client's a controller's, the server's
//! a simulator's): `/robot/cmd_move` for the command, the three sensor topics for replies
//! 0..3. A topic's name costs nothing; the grant is what the keystore tool can give.

use std::pin::Pin;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use futures::{Stream, StreamExt};
use kohonav_msgs::geometry_msgs::PoseStamped;
use kohonav_msgs::{Move, Outcome, SensorReading};
use kohonav_node::convert::{move_msg, outcome_msg, pose_msg, reading_msg};
use kohonav_node::shutdown::Shutdown;
use kohonav_node::topics::{QosClass, Topic};
use kohonav_node::{DdsConfig, RenewingPublisher, RosNode, Warnings, security, topics};
use ros2_client::Subscription;
use sim_world::{Readings, World, WorldConfig};

pub const STOP: u64 = u64::MAX;

/// What one request is answered with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// `n` SensorReadings on `/bench/reply0..n`.
    Fan(usize),
    /// A lockstep step's messages on the protocol's topics.
    Step,
}

impl Shape {
    /// `--step` wins over `--fan`.
    pub fn new(fan: usize, step: bool) -> Result<Shape> {
        match (step, fan) {
            (true, _) => Ok(Shape::Step),
            (false, 0) => bail!("--fan must be at least 1"),
            (false, n) => Ok(Shape::Fan(n)),
        }
    }

    pub fn name(self) -> String {
        match self {
            Shape::Fan(n) => format!("fan{n}"),
            Shape::Step => "step".into(),
        }
    }
}

/// Where a fan shape's messages go: the bench's own topics, or (secured) the protocol's.
#[derive(Debug, Clone, Copy)]
struct FanTopics {
    secured: bool,
}

/// A bench-only topic (step QoS). Its path is leaked: a bench makes a handful of them.
fn bench_topic<T: topics::Stamped>(path: String) -> Topic<T> {
    Topic::new(
        Box::leak(path.into_boxed_str()),
        QosClass::Step,
        "kohonav_bench",
        "",
    )
}

impl FanTopics {
    fn cmd(self) -> Topic<Move> {
        if self.secured {
            topics::CMD_MOVE
        } else {
            bench_topic("/bench/cmd".into())
        }
    }

    fn reply(self, i: usize) -> Result<Topic<SensorReading>> {
        if !self.secured {
            return Ok(bench_topic(format!("/bench/reply{i}")));
        }
        match topics::SENSORS.get(i) {
            Some(t) => Ok(*t),
            None => bail!(
                "a secured fan has at most {} replies (the sensor topics)",
                topics::SENSORS.len()
            ),
        }
    }
}

/// A peer's node, set up as a kohonav node's (secured or not by the environment, as a node);
/// with `secure`, its enclave's name (and an error unless the environment enforces one).
fn ros_node(domain: u16, name: &str, secure: bool) -> Result<(RosNode, Option<String>)> {
    let enclave = security::resolve(|v| std::env::var(v).ok(), None, name)
        .with_context(|| format!("{name}: security"))?;
    let enclave = match (secure, enclave) {
        (false, None) => None,
        (true, Some(e)) if e.strategy == security::Strategy::Enforce => Some(e.name),
        (true, _) => bail!(
            "{name}: --secure needs {}=true, {}=Enforce and {}",
            security::ENABLE_VAR,
            security::STRATEGY_VAR,
            security::KEYSTORE_VAR
        ),
        (false, Some(e)) => bail!("{name}: secured ({}) without --secure", e.name),
    };
    let node = RosNode::new(
        &DdsConfig::local(domain),
        name,
        kohonav_node::Parameters::none("bench peer"),
    )
    .with_context(|| format!("creating the {name} node"))?;
    Ok((node, enclave))
}

/// The server's answer to one `Move`.
enum Replies {
    Fan(Vec<RenewingPublisher<SensorReading>>),
    Step(Box<StepReplies>),
}

/// The simulator's step writers.
struct StepReplies {
    outcome: RenewingPublisher<Outcome>,
    sensors: [RenewingPublisher<SensorReading>; topics::SENSOR_COUNT],
    pose: RenewingPublisher<PoseStamped>,
    /// A real world, so the messages have a real step's content and size.
    world: World,
    readings: Readings,
}

impl Replies {
    fn new(node: &mut RosNode, shape: Shape, fan: FanTopics) -> Result<Replies> {
        Ok(match shape {
            Shape::Fan(n) => Replies::Fan(
                (0..n)
                    .map(|i| Ok(RenewingPublisher::new(node, &fan.reply(i)?)?))
                    .collect::<Result<_>>()?,
            ),
            Shape::Step => {
                let mut world = World::generate(
                    &WorldConfig::default(),
                    &mut sim_world::rng::rng_from_seed(1),
                )?;
                let readings = world.observe();
                Replies::Step(Box::new(StepReplies {
                    outcome: RenewingPublisher::new(node, &topics::OUTCOME)?,
                    sensors: RenewingPublisher::for_each(node, &topics::SENSORS)?,
                    pose: RenewingPublisher::new(node, &topics::POSE)?,
                    world,
                    readings,
                }))
            }
        })
    }

    /// Publishes the answer to `Move{k}`, as the simulator orders a step's messages.
    fn answer(&mut self, node: &mut RosNode, k: u64, warnings: &mut Warnings) {
        let stamp = kohonav_node::now();
        match self {
            Replies::Fan(pubs) => {
                for (i, p) in pubs.iter_mut().enumerate() {
                    let frame = SensorReading::FRAME_IDS[i % 3];
                    let m = SensorReading::seen(stamp, frame, k, SensorReading::WALL, 3.0, 40.0);
                    p.publish(node, m, warnings);
                }
            }
            Replies::Step(r) => {
                let StepReplies {
                    outcome,
                    sensors,
                    pose,
                    world,
                    readings,
                } = &mut **r;
                let range = world.sensor_range() as f32;
                let o = outcome_msg(sim_world::Outcome::Nothing, k, 40, stamp);
                outcome.publish(node, o, warnings);
                for (i, p) in sensors.iter_mut().enumerate() {
                    let m = reading_msg(readings[i], i, k.wrapping_add(1), range, stamp);
                    p.publish(node, m, warnings);
                }
                pose.publish(node, pose_msg(world, stamp), warnings);
            }
        }
    }
}

/// Answers every command until it gets [`STOP`] or a signal.
pub async fn server(domain: u16, shape: Shape, secure: bool) -> Result<()> {
    let mut shutdown = Shutdown::install()?;
    let fan = FanTopics { secured: secure };
    let (mut node, _) = ros_node(domain, "bench_pong", secure)?;
    let cmd_topic = match shape {
        Shape::Fan(_) => fan.cmd(),
        Shape::Step => topics::CMD_MOVE,
    };
    let cmd_sub = node.subscription(&cmd_topic)?;
    let mut replies = Replies::new(&mut node, shape, fan)?;
    let mut warnings = Warnings::new("bench pong");
    {
        let mut cmds = std::pin::pin!(cmd_sub.async_stream());
        loop {
            let m = tokio::select! {
                _ = shutdown.recv() => break,
                m = cmds.next() => match m {
                    Some(Ok((m, _))) => m,
                    Some(Err(err)) => bail!("server read: {err:?}"),
                    None => break,
                },
            };
            replies.answer(&mut node, m.step, &mut warnings);
            if m.step == STOP {
                tokio::time::sleep(Duration::from_millis(200)).await;
                break;
            }
        }
    }
    drop(replies);
    drop(cmd_sub);
    node.shutdown(Duration::from_secs(2)).await;
    if warnings.sum() > 0 {
        bail!("server: {:?}", warnings.totals());
    }
    Ok(())
}

/// The step numbers arriving on one subscription, and the step expected there in answer to
/// `Move{k}`: `k + offset`.
struct Answers<'a> {
    steps: Pin<Box<dyn Stream<Item = Result<u64>> + 'a>>,
    offset: u64,
}

fn answers<'a, M>(sub: &'a Subscription<M>, step_of: fn(&M) -> u64, offset: u64) -> Answers<'a>
where
    M: serde::de::DeserializeOwned + 'static,
{
    Answers {
        steps: Box::pin(sub.async_stream().map(move |r| match r {
            Ok((m, _)) => Ok(step_of(&m)),
            Err(e) => Err(anyhow::anyhow!("client read: {e:?}")),
        })),
        offset,
    }
}

/// The client's subscriptions, kept alive while their streams are read: the outcome (step
/// shape only) answers `Move{k}` with step `k`, the readings with `k + reading_offset`.
struct Inputs {
    outcome: Option<Subscription<Outcome>>,
    readings: Vec<Subscription<SensorReading>>,
    reading_offset: u64,
}

impl Inputs {
    /// The subscriptions of `shape` and the topic its requests go to.
    fn subscribe(
        node: &mut RosNode,
        shape: Shape,
        fan: FanTopics,
    ) -> Result<(Topic<Move>, Inputs)> {
        Ok(match shape {
            Shape::Fan(k) => (
                fan.cmd(),
                Inputs {
                    outcome: None,
                    readings: (0..k)
                        .map(|i| Ok(node.subscription(&fan.reply(i)?)?))
                        .collect::<Result<_>>()?,
                    reading_offset: 0,
                },
            ),
            Shape::Step => (
                topics::CMD_MOVE,
                Inputs {
                    outcome: Some(node.subscription(&topics::OUTCOME)?),
                    readings: topics::SENSORS
                        .iter()
                        .map(|t| node.subscription(t))
                        .collect::<kohonav_node::Result<_>>()?,
                    reading_offset: 1,
                },
            ),
        })
    }

    /// One stream of answers per subscription, the outcome's first.
    fn answers(&self) -> Vec<Answers<'_>> {
        (self.outcome.iter())
            .map(|s| answers(s, |m: &Outcome| m.step, 0))
            .chain(
                self.readings
                    .iter()
                    .map(|s| answers(s, |m: &SensorReading| m.step, self.reading_offset)),
            )
            .collect()
    }
}

/// The client's requests: `Move{step: k}` on the shape's command topic.
struct Requests {
    cmd: RenewingPublisher<Move>,
    warnings: Warnings,
}

impl Requests {
    fn send(&mut self, node: &mut RosNode, k: u64) {
        let m = move_msg(sim_world::Move::Ahead, k, kohonav_node::now());
        self.cmd.publish(node, m, &mut self.warnings);
    }
}

/// Round trips, sorted, in µs, and the client's enclave if secured.
pub async fn client(
    domain: u16,
    shape: Shape,
    secure: bool,
    warmup: usize,
    n: usize,
) -> Result<(Vec<f64>, Option<String>)> {
    let fan = FanTopics { secured: secure };
    let (mut node, enclave) = ros_node(domain, "bench_ping", secure)?;
    let (cmd_topic, inputs) = Inputs::subscribe(&mut node, shape, fan)?;
    let mut requests = Requests {
        cmd: RenewingPublisher::new(&mut node, &cmd_topic)?,
        warnings: Warnings::new("bench ping"),
    };
    let mut rtts = {
        let mut streams = inputs.answers();
        wait_for_match(&mut node, &mut requests, &mut streams).await?;
        drain(&mut streams).await;
        let rtts = round_trips(&mut node, &mut requests, &mut streams, warmup, n).await?;
        requests.send(&mut node, STOP);
        tokio::time::sleep(Duration::from_millis(200)).await;
        rtts
    };
    let Requests { cmd, warnings } = requests;
    drop(cmd);
    drop(inputs);
    node.shutdown(Duration::from_secs(2)).await;
    if warnings.sum() > 0 {
        bail!("client: {:?}", warnings.totals());
    }
    rtts.sort_by(f64::total_cmp);
    Ok((rtts, enclave))
}

/// Publishes step 0 until every answer comes back (the first sample after a match may wait for
/// a heartbeat); gives up after 20 s.
async fn wait_for_match(
    node: &mut RosNode,
    requests: &mut Requests,
    streams: &mut [Answers<'_>],
) -> Result<()> {
    let t_match = Instant::now();
    'first: loop {
        requests.send(node, 0);
        for s in streams.iter_mut() {
            match tokio::time::timeout(Duration::from_millis(100), s.steps.next()).await {
                Ok(Some(r)) => {
                    r?;
                }
                Ok(None) => bail!("stream closed"),
                Err(_) => {
                    if t_match.elapsed() > Duration::from_secs(20) {
                        bail!("no answer from the server within 20 s");
                    }
                    continue 'first;
                }
            }
        }
        return Ok(());
    }
}

/// Drops the duplicate answers of the matching: until each stream is quiet for 150 ms.
async fn drain(streams: &mut [Answers<'_>]) {
    for s in streams.iter_mut() {
        while tokio::time::timeout(Duration::from_millis(150), s.steps.next())
            .await
            .is_ok()
        {}
    }
}

/// Steps `1..=warmup + n`, each sent once every answer to the one before is in; the round trips
/// after the warm-up, in µs, in order.
async fn round_trips(
    node: &mut RosNode,
    requests: &mut Requests,
    streams: &mut [Answers<'_>],
    warmup: usize,
    n: usize,
) -> Result<Vec<f64>> {
    let mut rtts = Vec::with_capacity(n);
    for step in 1..=(warmup + n) as u64 {
        let t0 = Instant::now();
        requests.send(node, step);
        for s in streams.iter_mut() {
            let want = step + s.offset;
            // No timer per read (it would be part of what is measured): a lost answer
            // hangs the client until `dds` gives up on it.
            loop {
                match s.steps.next().await {
                    Some(r) => {
                        if r? == want {
                            break;
                        }
                    }
                    None => bail!("stream closed"),
                }
            }
        }
        if step as usize > warmup {
            rtts.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(rtts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes() {
        assert_eq!(Shape::new(1, false).unwrap(), Shape::Fan(1));
        assert_eq!(Shape::new(4, true).unwrap(), Shape::Step);
        assert!(Shape::new(0, false).is_err());
        assert_eq!(Shape::Fan(3).name(), "fan3");
        assert_eq!(Shape::Step.name(), "step");
    }

    #[test]
    fn secured_fan_uses_granted_topics() {
        let open = FanTopics { secured: false };
        assert_eq!(open.cmd().path, "/bench/cmd");
        assert_eq!(open.reply(4).unwrap().path, "/bench/reply4");
        let secured = FanTopics { secured: true };
        assert_eq!(secured.cmd().path, topics::CMD_MOVE.path);
        assert_eq!(secured.reply(0).unwrap().path, topics::SENSORS[0].path);
        assert!(secured.reply(3).is_err());
    }
}
