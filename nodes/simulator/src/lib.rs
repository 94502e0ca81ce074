//! kohonav_simulator: the simulated robot driver. It owns a sim_world [`World`] (the world of
//! run 0 of seed S, as `kohonav experiment --runs 1 --seed S` draws it) and serves it through
//! the step protocol of docs/protocol.md.
//!
//! Per step `k`: `Outcome{k-1}` (not for k = 0), then the three `SensorReading{k}`, then
//! `/robot/pose` and the viewer markers `/robot/sensor_rays` ([`rays`]); `/world/map` and
//! `/world/targets` are latched, the targets republished after every capture. Clocks:
//! lockstep (wait for `Move{k}`) or real time (`--rate HZ`: a step every 1/HZ s; no move by
//! then = stand still, outcome NOTHING; a later move is stale).
//!
//! Every step-protocol decision (re-send, stale and early moves, the real-time pending move,
//! the finish timeout, `--max-steps`, halting beacons) is made by [`core::Core`], whose rules
//! are written at its top and tested without DDS; this file is the shell that moves messages
//! between DDS and the core and publishes what it decides.

use std::path::PathBuf;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use futures::StreamExt;
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::{Move as MoveMsg, SensorReading};
use kohonav_node::beacons::BeaconReaders;
use kohonav_node::convert::{map_msg, outcome_msg, pose_msg, reading_msg, targets_msg};
use kohonav_node::params::{FloatRange, IntRange, SECS};
use kohonav_node::peers::{Peer, PeerWatch};
pub use kohonav_node::shell::StopReason;
use kohonav_node::shell::{self, secs};
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{
    DdsArgs, DdsConfig, Parameters, RenewingPublisher, RosNode, WarnTotals, fsutil, topics,
};
pub use kohonav_protocol::WorldArgs;
use serde::Serialize;
use sim_world::rng::rng_from_seed;
use sim_world::{RunSeeds, SensorNoise, World, WorldConfig};

pub mod core;
pub mod fleet;
pub mod rays;

use crate::core::{Core, Decision, Rules};

const NODE: &str = "simulator";

/// `--rate`, in Hz.
pub const RATE: FloatRange = FloatRange::above(0.0, 100_000.0);
/// `--max-steps`.
pub const MAX_STEPS: IntRange = IntRange::new(1, i64::MAX);
/// `--robots`: one world's robots.
pub const ROBOTS: IntRange = IntRange::new(1, sim_world::MAX_ROBOTS as i64);
/// `--rays-rate`: 0 (every step) or a rate up to the simulator's own limit.
pub const RAYS_RATE: FloatRange = FloatRange::closed(0.0, 100_000.0);

/// The binary's name: the start of its log and error lines.
pub const BINARY: &str = "kohonav_simulator";
/// After the run, the writers stay up this long before they are dropped: a reader still
/// missing the last samples (a datagram lost a few steps before the end) gets them by
/// reliable repair, which rustdds heartbeats every 100 ms while a reader is behind.
pub(crate) const END_LINGER: Duration = Duration::from_millis(500);

#[derive(Debug, Parser)]
#[command(
    name = "kohonav_simulator",
    version,
    allow_negative_numbers = true,
    about = "The simulated robot of the kohonav node stack (the driver side of docs/protocol.md)"
)]
pub struct Args {
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Seed of the run: the world is that of `kohonav experiment --runs 1 --seed S`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robots in the world (`kohonav run --robots N`): above 1, robot rK's topics are under
    /// rK/ (lockstep only; docs/protocol.md, "A fleet").
    #[arg(long, value_name = "N", default_value_t = 1, add = ROBOTS)]
    pub robots: u32,
    /// Wait for each step's move before the next step (the default).
    #[arg(long, conflicts_with = "rate")]
    pub lockstep: bool,
    /// Real time instead: start a step every 1/HZ seconds.
    #[arg(long, value_name = "HZ", add = RATE)]
    pub rate: Option<f64>,
    /// Stop after this many steps.
    #[arg(long, add = MAX_STEPS)]
    pub max_steps: Option<u64>,
    #[command(flatten)]
    pub world: WorldArgs,
    /// Unreliable sensors, as `kohonav experiment --sensor-noise` takes them:
    /// `sigma=CELLS,miss=P,swap=Q` (any subset; distance noise, missed detections, wall/target
    /// swapped), or `off`. Applies to the readings published, never to the world.
    #[arg(long, value_name = "SPEC", default_value = "off")]
    pub sensor_noise: SensorNoise,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// A progress line every N steps (0: none), besides the timed ones.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub progress_every: u64,
    /// A progress line every SECS seconds (0: none).
    #[arg(long, value_name = "SECS", default_value_t = 1.0, add = SECS)]
    pub progress_interval: f64,
    /// Lockstep: publish the current step again after SECS without its move.
    #[arg(long, value_name = "SECS", default_value_t = 0.2, add = SECS)]
    pub resend_after: f64,
    /// Publish the viewer markers (/robot/sensor_rays) at most HZ times a second of wall
    /// time (0: every step). A viewer needs no more, and at lockstep speed every step's
    /// markers cost the simulator about 150 MiB of DDS history.
    #[arg(long, value_name = "HZ", default_value_t = 30.0, add = RAYS_RATE)]
    pub rays_rate: f64,
    /// After the last capture, wait up to SECS for the MISSION_COMPLETE beacon.
    #[arg(long, value_name = "SECS", default_value_t = 5.0, add = SECS)]
    pub finish_timeout: f64,
    /// Before the first step, wait (up to 10 s) until the sensor and outcome topics have N
    /// matched subscribers and the pose N - 1 (a controller does not read it), e.g. 2 for a
    /// controller and a recorder (0: do not wait).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub wait_for_subscribers: u64,
}

impl kohonav_node::shell::NodeArgs for Args {
    fn dds_mut(&mut self) -> &mut DdsArgs {
        &mut self.dds
    }
}

/// How steps are paced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Each step waits for its move.
    Lockstep,
    /// A step every `1 / rate_hz` seconds.
    RealTime { rate_hz: f64 },
}

/// Everything a simulator run needs.
#[derive(Debug, Clone)]
pub struct Config {
    pub dds: DdsConfig,
    pub seed: u64,
    /// Robots in the world (1: the one robot of the protocol's own topics).
    pub robots: u32,
    pub world: WorldConfig,
    /// Noise on the published readings (none by default).
    pub sensor_noise: SensorNoise,
    pub clock: Clock,
    pub max_steps: Option<u64>,
    pub summary: Option<PathBuf>,
    pub progress_every: u64,
    /// Zero: no timed progress lines.
    pub progress_interval: Duration,
    /// Zero: never re-send.
    pub resend_after: Duration,
    pub finish_timeout: Duration,
    pub wait_for_subscribers: u64,
    /// Markers at most once per this wall time; zero: every step.
    pub rays_every: Duration,
    /// `--rays-rate` as given.
    pub rays_rate: f64,
    /// The options as ROS parameters (see [`Config::parameters`]).
    pub parameters: Parameters,
}

impl Config {
    /// The configuration the command line gives (its defaults are clap's).
    pub fn from_args(args: Args) -> anyhow::Result<Config> {
        let mut world = WorldConfig::default();
        args.world.apply(&mut world);
        Ok(Config {
            dds: args.dds.resolve()?,
            seed: args.seed,
            robots: args.robots,
            world,
            sensor_noise: args.sensor_noise,
            clock: match args.rate {
                Some(rate_hz) => Clock::RealTime { rate_hz },
                None => Clock::Lockstep,
            },
            max_steps: args.max_steps,
            summary: args.summary,
            progress_every: args.progress_every,
            progress_interval: secs("progress-interval", args.progress_interval)?,
            resend_after: secs("resend-after", args.resend_after)?,
            finish_timeout: secs("finish-timeout", args.finish_timeout)?,
            wait_for_subscribers: args.wait_for_subscribers,
            rays_every: rays_every(args.rays_rate)?,
            rays_rate: args.rays_rate,
            parameters: args.dds.parameters,
        })
    }

    /// Checks everything and draws the world, before any DDS traffic.
    pub fn validate(&self) -> anyhow::Result<World> {
        self.dds.validate()?;
        if let Some(p) = &self.summary {
            fsutil::check_writable_location(p).context("--summary")?;
        }
        let world_seed = RunSeeds::new(self.seed, 0).world;
        let mut world =
            World::generate_fleet(&self.world, self.robots, &mut rng_from_seed(world_seed))
                .context("drawing the world")?;
        world
            .set_sensor_noise(self.sensor_noise, world_seed)
            .context("--sensor-noise")?;
        Ok(world)
    }

    /// The step protocol's clock and limits, for the [`Core`].
    pub fn rules(&self) -> Rules {
        Rules {
            clock: self.clock,
            max_steps: self.max_steps,
            resend_after: self.resend_after,
            finish_timeout: self.finish_timeout,
        }
    }

    /// Every option as a read-only ROS parameter, with the values the run uses: `lockstep`
    /// true unless `--rate`, the noise in its written form, the world's where an option was
    /// not given.
    pub fn parameters(&self) -> Parameters {
        let w = &self.world;
        self.dds
            .parameters(self.parameters.clone())
            .derived("lockstep", self.clock == Clock::Lockstep)
            .derived("sensor_noise", self.sensor_noise.to_string())
            .derived("walls", w.walls.count)
            .derived("wall_min", w.walls.min_len)
            .derived("wall_max", w.walls.max_len)
            .derived("size", w.width)
            .derived("targets", w.targets)
    }
}

fn rays_every(hz: f64) -> anyhow::Result<Duration> {
    if !RAYS_RATE.contains(hz) {
        bail!("--rays-rate must be in {RAYS_RATE} Hz (0: every step), got {hz}");
    }
    Ok(if hz == 0.0 {
        Duration::ZERO
    } else {
        Duration::from_secs_f64(1.0 / hz)
    })
}

/// What a run did (printed at exit, written by `--summary`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub seed: u64,
    /// `lockstep` or `realtime`.
    pub clock: &'static str,
    pub rate_hz: Option<f64>,
    pub world: WorldConfig,
    /// The readings' noise, as `--sensor-noise` writes it (`sigma=0,miss=0,swap=0`: none).
    pub sensor_noise: SensorNoise,
    /// Steps executed (moves, and in real time the steps stood still).
    pub steps: u64,
    pub targets_total: u32,
    pub targets_captured: u32,
    /// Steps taken for each target, in capture order ([`StepsPerTarget`], as training runs
    /// count them).
    pub steps_per_target: Vec<u64>,
    pub collisions: u64,
    /// Real time: steps whose move did not arrive in time.
    pub stand_stills: u64,
    /// Lockstep: how often a step was published again for want of its move.
    pub resends: u64,
    /// Writers replaced because a matched reader stopped acknowledging (a killed peer).
    pub writer_renewals: u64,
    /// Dropped and odd messages by kind (stale_move, early_move, far_future_move, bad_move,
    /// undecodable_move, bad_beacon, ...).
    pub messages: WarnTotals,
    pub stop_reason: StopReason,
    /// From start-up to the stop.
    pub elapsed_s: f64,
    /// Steps per second from the first move executed to the stop (start-up and discovery
    /// excluded).
    pub steps_per_s: f64,
}

impl shell::Summary for Summary {
    /// The human-readable form printed to stderr.
    fn text(&self) -> String {
        let mut s = format!(
            "simulator stopped ({}) after {} steps in {:.2} s ({:.0} steps/s): {}/{} targets, {} collisions",
            self.stop_reason.as_str(),
            self.steps,
            self.elapsed_s,
            self.steps_per_s,
            self.targets_captured,
            self.targets_total,
            self.collisions
        );
        if !self.sensor_noise.is_off() {
            s += &format!(", sensor noise {}", self.sensor_noise);
        }
        if self.clock == "realtime" {
            s += &format!(", {} steps stood still", self.stand_stills);
        }
        if self.resends > 0 {
            s += &format!(", {} re-sends", self.resends);
        }
        if self.writer_renewals > 0 {
            s += &format!(", {} writers renewed", self.writer_renewals);
        }
        if !self.messages.is_empty() {
            let m: Vec<String> = self
                .messages
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            s += &format!("; messages dropped/odd: {}", m.join(", "));
        }
        s += "\nsteps per target:";
        for (i, n) in self.steps_per_target.iter().enumerate() {
            if i % 20 == 0 {
                s += "\n ";
            }
            s += &format!(" {n}");
        }
        s
    }
}

/// The simulator's writers. Renewing: a killed controller or recorder would otherwise stall
/// them 8192 messages later until its lease ends (see [`RenewingPublisher`]).
struct Pubs {
    sensors: [RenewingPublisher<SensorReading>; topics::SENSOR_COUNT],
    outcome: RenewingPublisher<kohonav_msgs::Outcome>,
    pose: RenewingPublisher<kohonav_msgs::geometry_msgs::PoseStamped>,
    targets: RenewingPublisher<kohonav_msgs::geometry_msgs::PoseArray>,
    rays: RenewingPublisher<kohonav_msgs::visualization_msgs::MarkerArray>,
    rays_every: Duration,
    rays_last: Option<std::time::Instant>,
}

impl Pubs {
    fn new(node: &mut RosNode, rays_every: Duration) -> kohonav_node::Result<Pubs> {
        Ok(Pubs {
            sensors: RenewingPublisher::for_each(node, &topics::SENSORS)?,
            outcome: RenewingPublisher::new(node, &topics::OUTCOME)?,
            pose: RenewingPublisher::new(node, &topics::POSE)?,
            targets: RenewingPublisher::new(node, &topics::TARGETS)?,
            rays: RenewingPublisher::new(node, &topics::SENSOR_RAYS)?,
            rays_every,
            rays_last: None,
        })
    }

    /// `Outcome{k-1}` (if any), the readings of the step out, and (unless a re-send) the pose
    /// and the viewer markers.
    fn step(&mut self, node: &mut RosNode, core: &mut Core, with_pose: bool) {
        let stamp = kohonav_node::now();
        self.publish_outcome(node, core, stamp);
        let (k, max_range) = (core.step(), core.world().sensor_range() as f32);
        for (i, publisher) in self.sensors.iter_mut().enumerate() {
            let msg = reading_msg(core.readings()[i], i, k, max_range, stamp);
            publisher.publish(node, msg, &mut core.warnings);
        }
        if with_pose {
            let msg = pose_msg(core.world(), stamp);
            self.pose.publish(node, msg, &mut core.warnings);
            let now = std::time::Instant::now();
            if self
                .rays_last
                .is_none_or(|t| now.duration_since(t) >= self.rays_every)
            {
                self.rays_last = Some(now);
                let msg = rays::sensor_rays(core.world(), core.readings(), stamp);
                self.rays.publish(node, msg, &mut core.warnings);
            }
        }
    }

    /// `--max-steps` reached: the outcome of the last step only.
    fn last_outcome(&mut self, node: &mut RosNode, core: &mut Core) {
        self.publish_outcome(node, core, kohonav_node::now());
    }

    /// The outcome of the step before the one out, if any.
    fn publish_outcome(&mut self, node: &mut RosNode, core: &mut Core, stamp: Time) {
        if let Some(o) = core.last_outcome() {
            let remaining = i32::try_from(core.world().targets_remaining()).unwrap_or(i32::MAX);
            let msg = outcome_msg(o, core.step() - 1, remaining, stamp);
            self.outcome.publish(node, msg, &mut core.warnings);
        }
    }

    fn targets(&mut self, node: &mut RosNode, core: &mut Core) {
        let msg = targets_msg(core.world(), kohonav_node::now());
        self.targets.publish(node, msg, &mut core.warnings);
    }
}

/// The simulator on DDS: its node, writers and readers.
struct Dds {
    node: RosNode,
    pubs: Pubs,
    map: ros2_client::Publisher<kohonav_msgs::nav_msgs::OccupancyGrid>,
    moves: ros2_client::Subscription<MoveMsg>,
    beacons: BeaconReaders,
}

impl Dds {
    fn new(config: &Config) -> anyhow::Result<Dds> {
        let mut node = RosNode::new(&config.dds, NODE, config.parameters())
            .context("creating the simulator node")?;
        Ok(Dds {
            pubs: Pubs::new(&mut node, config.rays_every)?,
            map: node.publisher(&topics::MAP)?,
            moves: node.subscription(&topics::CMD_MOVE)?,
            beacons: BeaconReaders::new(&mut node)?,
            node,
        })
    }

    async fn shutdown(self) {
        let Dds {
            node,
            pubs,
            map,
            moves,
            beacons,
        } = self;
        drop(pubs);
        drop(map);
        drop((moves, beacons));
        node.shutdown(Duration::from_secs(2)).await;
    }
}

/// The binary's run: [`run`], or [`fleet::run`] with `--robots` above 1.
pub async fn start(config: Config, shutdown: Shutdown) -> anyhow::Result<()> {
    if config.robots > 1 {
        fleet::run(config, shutdown).await.map(drop)
    } else {
        run(config, shutdown).await.map(drop)
    }
}

/// Validates `config`, then runs the simulator until it (or `shutdown`) stops it; prints the
/// summary to stderr and writes it to `config.summary`. [`shell::main`] runs it.
pub async fn run(config: Config, mut shutdown: Shutdown) -> anyhow::Result<Summary> {
    let world = config.validate()?;
    let mut dds = Dds::new(&config)?;
    let targets_total = world.targets_remaining();
    let mut core = Core::new(world, config.rules());
    core.set_name(dds.node.name());
    log_start(dds.node.name(), &config, targets_total);
    let mut peers = dds.node.peer_watch();
    peers.need(
        vec![dds.node.resolve(topics::CMD_MOVE.path)],
        Peer::Publisher,
        "a controller's moves",
        Instant::now(),
    );

    if config.wait_for_subscribers > 0 {
        let wanted = usize::try_from(config.wait_for_subscribers).unwrap_or(usize::MAX);
        let pubs = &dds.pubs;
        let node = &dds.node;
        // A controller reads the sensors and the outcome, not the pose: one subscriber fewer.
        let counts = || {
            let mut c: Vec<(usize, usize)> = pubs
                .sensors
                .iter()
                .map(|p| (p.subscription_count(node), wanted))
                .collect();
            c.push((pubs.outcome.subscription_count(node), wanted));
            c.push((pubs.pose.subscription_count(node), wanted - 1));
            c
        };
        if !kohonav_node::wait_for_subscribers(counts, node, &mut peers).await {
            let have: Vec<String> = counts().iter().map(|(h, w)| format!("{h}/{w}")).collect();
            log::warn!(
                "{}: --wait-for-subscribers {wanted}: after {} s the sensors, outcome and pose have {} subscribers; starting anyway",
                node.name(),
                kohonav_node::SUBSCRIBER_WAIT.as_secs(),
                have.join(" ")
            );
        }
    }
    let start = Instant::now();
    let stop = serve(&mut dds, &mut core, &config, &mut shutdown, &mut peers).await;
    let elapsed = start.elapsed().as_secs_f64();
    let moving = core
        .stats
        .first_move_at
        .map_or(0.0, |t| t.elapsed().as_secs_f64());
    tokio::time::sleep(END_LINGER).await;
    dds.shutdown().await;
    core.warnings.flush();

    let summary = summary(&config, core, targets_total, stop, elapsed, moving);
    shell::report(&summary, config.summary.as_deref())?;
    Ok(summary)
}

fn log_start(name: &str, config: &Config, targets_total: u32) {
    log::info!(
        "{name}: seed {}, {}x{} world, {} targets, {} walls, {}, sensor noise {}",
        config.seed,
        config.world.width,
        config.world.height,
        targets_total,
        config.world.walls.count,
        match config.clock {
            Clock::Lockstep => "lockstep".to_string(),
            Clock::RealTime { rate_hz } => format!("real time at {rate_hz} Hz"),
        },
        if config.sensor_noise.is_off() {
            "off".to_string()
        } else {
            config.sensor_noise.to_string()
        }
    );
}

/// Moves messages between DDS and the core until it (or a signal) stops the run.
async fn serve(
    dds: &mut Dds,
    core: &mut Core,
    config: &Config,
    shutdown: &mut Shutdown,
    peers: &mut PeerWatch,
) -> StopReason {
    let mut moves = pin!(dds.moves.async_stream());
    let mut beacons = pin!(dds.beacons.stream());
    let period = match config.clock {
        Clock::RealTime { rate_hz } => Duration::from_secs_f64(1.0 / rate_hz),
        Clock::Lockstep => Duration::from_secs(3600),
    };
    let mut step_tick = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
    step_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut house = tokio::time::interval(Duration::from_millis(50));
    house.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut progress = Progress::new(config, core);

    if let Err(e) = dds
        .map
        .async_publish(map_msg(core.world(), kohonav_node::now()))
        .await
    {
        core.warnings.warn("publish_failed", e);
    }
    let mut decision = core.start(Instant::now());
    loop {
        if let Some(stop) = carry_out(decision, &mut dds.node, &mut dds.pubs, core, &mut progress) {
            return stop;
        }
        decision = tokio::select! {
            biased;
            sig = shutdown.recv() => {
                log::info!("{}: {sig}, stopping", dds.node.name());
                Decision::Stop(StopReason::from_signal(sig))
            }
            Some(r) = beacons.next() => match r {
                Ok((b, _)) => core.on_beacon(&b),
                Err(e) => {
                    core.warnings.warn("undecodable_beacon", e);
                    Decision::Wait
                }
            },
            Some(r) = moves.next() => core.on_move(r.map(|(m, _)| m), Instant::now()),
            _ = step_tick.tick(), if core.ticking() => core.on_tick(Instant::now()),
            _ = house.tick() => {
                let d = core.poll(Instant::now());
                progress.timed(core);
                peers.check(dds.node.node());
                d
            }
        };
    }
}

/// Publishes what the core decided; the reason to stop, if it is one.
fn carry_out(
    decision: Decision,
    node: &mut RosNode,
    pubs: &mut Pubs,
    core: &mut Core,
    progress: &mut Progress,
) -> Option<StopReason> {
    match decision {
        Decision::Wait => {}
        Decision::Resend => {
            log::debug!(
                "{}: no move for step {} yet, publishing it again",
                node.name(),
                core.step()
            );
            pubs.step(node, core, false);
        }
        Decision::Step { targets } => {
            if targets {
                pubs.targets(node, core);
            }
            progress.every(core);
            pubs.step(node, core, true);
        }
        Decision::LastOutcome { targets } => {
            if targets {
                pubs.targets(node, core);
            }
            progress.every(core);
            pubs.last_outcome(node, core);
            log::info!("{}: --max-steps {} reached", node.name(), core.step());
            return Some(StopReason::MaxSteps);
        }
        Decision::Stop(reason) => return Some(reason),
    }
    None
}

fn summary(
    config: &Config,
    core: Core,
    targets_total: u32,
    stop: StopReason,
    elapsed: f64,
    moving: f64,
) -> Summary {
    let messages = core.warnings.totals();
    let steps = core.step();
    Summary {
        seed: config.seed,
        clock: match config.clock {
            Clock::Lockstep => "lockstep",
            Clock::RealTime { .. } => "realtime",
        },
        rate_hz: match config.clock {
            Clock::RealTime { rate_hz } => Some(rate_hz),
            Clock::Lockstep => None,
        },
        world: config.world,
        sensor_noise: config.sensor_noise,
        steps,
        targets_total,
        targets_captured: targets_total - core.world().targets_remaining(),
        resends: core.resends(),
        steps_per_target: core.stats.steps_per_target.into_vec(),
        collisions: core.stats.collisions,
        stand_stills: core.stats.stand_stills,
        // RenewingPublisher counts each renewal as a `publisher_renewed` warning.
        writer_renewals: messages.get("publisher_renewed").copied().unwrap_or(0),
        messages,
        stop_reason: stop,
        elapsed_s: elapsed,
        steps_per_s: if moving > 0.0 {
            steps as f64 / moving
        } else {
            0.0
        },
    }
}

/// Progress lines: every `--progress-every` steps and every `--progress-interval`.
struct Progress {
    every: u64,
    interval: Duration,
    targets_total: u32,
    /// When the last line went out, and at which step.
    last: (Instant, u64),
}

impl Progress {
    fn new(config: &Config, core: &Core) -> Progress {
        Progress {
            every: config.progress_every,
            interval: config.progress_interval,
            targets_total: core.world().targets_remaining(),
            last: (Instant::now(), 0),
        }
    }

    /// After a step was played (not when step 0 first goes out: no step has been played, and
    /// a line then would start the bench's steady-rate window before the controller is found).
    fn every(&mut self, core: &Core) {
        if self.every > 0 && core.step() > 0 && core.step().is_multiple_of(self.every) {
            self.line(core);
        }
    }

    /// At a housekeeping tick.
    fn timed(&mut self, core: &Core) {
        if !self.interval.is_zero() && self.last.0.elapsed() >= self.interval {
            self.line(core);
        }
    }

    fn line(&mut self, core: &Core) {
        let dt = self.last.0.elapsed().as_secs_f64();
        let rate = if dt > 0.0 {
            (core.step() - self.last.1) as f64 / dt
        } else {
            0.0
        };
        log::info!(
            "progress: step {}, targets {}/{}, {:.0} steps/s",
            core.step(),
            self.targets_total - core.world().targets_remaining(),
            self.targets_total,
            rate
        );
        self.last = (Instant::now(), core.step());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_node::params::{Range, Value};
    use sim_world::{Move, Outcome};

    /// The configuration of the command line `kohonav_simulator --domain 0 ARGS..`.
    pub(crate) fn config(args: &[&str]) -> Config {
        Config::from_args(parse(args).unwrap()).unwrap()
    }

    /// The command line as the node parses it (`--ros-args` and the range checks included).
    fn parse(args: &[&str]) -> Result<Args, shell::ParseError> {
        let argv = [BINARY, "--domain", "0"]
            .into_iter()
            .chain(args.iter().copied());
        shell::try_parse_from::<Args>(NODE, argv)
    }

    #[test]
    fn every_option_is_a_described_parameter() {
        let p = config(&[]).parameters();
        p.check_documented().unwrap();
        assert!(p.declared().all(|d| !d.description.is_empty()));
        assert_eq!(p.value("lockstep"), Some(&Value::Bool(true)));
        assert_eq!(p.value("rate"), Some(&Value::NotSet));
        assert_eq!(p.value("walls"), Some(&Value::Integer(9)), "the world's");
        let p = config(&["--rate", "4", "--size", "30", "--sensor-noise", "miss=0.1"]).parameters();
        assert_eq!(p.value("rate"), Some(&Value::Double(4.0)));
        assert_eq!(p.value("lockstep"), Some(&Value::Bool(false)));
        assert_eq!(p.value("size"), Some(&Value::Integer(30)));
        assert_eq!(
            p.value("sensor_noise"),
            Some(&Value::from("sigma=0,miss=0.1,swap=0"))
        );
        assert_eq!(
            p.declaration("rate").unwrap().range,
            Some(Range::Float(RATE))
        );
        assert_eq!(
            p.declaration("size").unwrap().range,
            Some(Range::Int(kohonav_protocol::SIZE))
        );
    }

    /// A lockstep core on `config`'s world, and a way to play a move in it.
    fn core(config: &Config) -> Core {
        let mut c = Core::new(config.validate().unwrap(), config.rules());
        c.start(Instant::now());
        c
    }

    fn play(c: &mut Core, m: Move) -> Outcome {
        let msg = kohonav_node::convert::move_msg(m, c.step(), Default::default());
        let d = c.on_move(Ok::<_, &str>(msg), Instant::now());
        assert!(matches!(d, core::Decision::Step { .. }), "{d:?}");
        c.last_outcome().unwrap()
    }

    #[test]
    fn config_is_checked_before_dds() {
        let ok = config(&[]);
        assert_eq!(ok.dds, DdsConfig::local(0));
        assert_eq!(
            (ok.seed, ok.clock, ok.max_steps),
            (1, Clock::Lockstep, None)
        );
        assert_eq!(ok.sensor_noise, SensorNoise::NONE);
        assert_eq!(ok.progress_interval, Duration::from_secs(1));
        assert_eq!(ok.resend_after, Duration::from_millis(200));
        assert_eq!(ok.finish_timeout, Duration::from_secs(5));
        assert!(ok.validate().is_ok());
        // Out of their ranges: usage errors, before the Config.
        for (args, needle) in [
            (
                &["--rate", "0"][..],
                "for '--rate <HZ>': must be in (0, 100000]",
            ),
            (&["--rate", "NaN"][..], "invalid value 'NaN'"),
            (
                &["--max-steps", "0"][..],
                "must be in 1..=9223372036854775807",
            ),
            (
                &["--seed", "18446744073709551615"][..],
                "for '--seed <SEED>'",
            ),
            (
                &["--size", "2"][..],
                "for '--size <SIZE>': must be in 3..=4096",
            ),
            (&["--rays-rate", "-1"][..], "must be in [0, 100000]"),
        ] {
            let e = parse(args).unwrap_err().to_string();
            assert!(e.contains(needle), "{args:?}: {e}");
        }
        let mut c = ok.clone();
        WorldArgs {
            walls: Some(2000),
            wall_max: Some(40),
            ..WorldArgs::default()
        }
        .apply(&mut c.world);
        let e = format!("{:#}", c.validate().unwrap_err());
        assert!(e.contains("world too small"), "{e}");
        let mut c = ok;
        c.dds.domain = 233;
        assert!(c.validate().is_err());
    }

    #[test]
    fn counts_steps_per_target_as_run_in() {
        use learners::training::run_in;
        use learners::{AnyPolicy, Policy, PolicyKind, PolicyParams};
        let config = config(&["--seed", "5"]);
        let mut s = core(&config);
        let seeds = RunSeeds::new(5, 0);
        let mut p =
            AnyPolicy::new(PolicyKind::Fixed, &PolicyParams::default(), seeds.policy).unwrap();
        let mut q = p.clone();
        let expected = run_in(&mut config.validate().unwrap(), &mut q, 100_000);
        while s.world().targets_remaining() > 0 {
            let m = p.act(&s.world().sense());
            let o = play(&mut s, m);
            p.outcome(o);
        }
        assert_eq!(
            s.stats.steps_per_target.as_slice(),
            expected.steps_per_target
        );
        assert_eq!(s.stats.collisions, expected.collisions);
    }

    /// With noise, the readings the simulator publishes (drawn once per step) are those
    /// `run_in` gives the policy in the same noisy world, step for step.
    #[test]
    fn noisy_readings_are_those_of_run_in() {
        use learners::training::run_observed;
        use learners::{AnyPolicy, Policy, PolicyKind, PolicyParams};
        let config = config(&[
            "--seed",
            "5",
            "--sensor-noise",
            "sigma=1,miss=0.1,swap=0.02",
        ]);
        let mut s = core(&config);
        let seeds = RunSeeds::new(5, 0);
        let mut p =
            AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), seeds.policy).unwrap();
        let mut q = p.clone();
        let mut seen = Vec::new();
        let expected = run_observed(&mut config.validate().unwrap(), &mut q, 100_000, |st, _| {
            seen.push(format!("{:?}", st.readings))
        });
        let mut truth_differs = 0;
        while s.world().targets_remaining() > 0 {
            let k = s.step() as usize;
            assert_eq!(format!("{:?}", s.readings()), seen[k], "step {k}");
            truth_differs += usize::from(format!("{:?}", s.world().sense()) != seen[k]);
            let m = p.act(s.readings());
            let o = play(&mut s, m);
            p.outcome(o);
        }
        assert_eq!(
            s.stats.steps_per_target.as_slice(),
            expected.steps_per_target
        );
        assert!(truth_differs > 100, "the noise is on: {truth_differs}");
    }

    #[test]
    fn bad_sensor_noise_is_refused_before_dds() {
        let mut c = config(&[]);
        c.sensor_noise.miss = 1.5;
        let e = format!("{:#}", c.validate().unwrap_err());
        assert!(
            e.contains("--sensor-noise") && e.contains("miss must be a probability"),
            "{e}"
        );
        let e = Args::try_parse_from(["kohonav_simulator", "--sensor-noise", "sigma=1,fog=2"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("unknown key \"fog\""), "{e}");
    }
}
