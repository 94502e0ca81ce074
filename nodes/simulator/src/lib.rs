//! kohonav_simulator: the simulated robot driver. It owns a sim_world [`World`] (the world of
//! run 0 of seed S, as `kohonav experiment --runs 1 --seed S` draws it) and serves it through
//! the step protocol of docs/protocol.md.
//!
//! Per step `k`: `Outcome{k-1}` (not for k = 0), then the three `SensorReading{k}`, then
//! `/robot/pose`; `/world/map` and `/world/targets` are latched, the targets republished after
//! every capture. Clocks: lockstep (wait for `Move{k}`) or real time (`--rate HZ`: a step every
//! 1/HZ s; no move by then = stand still, outcome NOTHING; a later move is stale).
//!
//! Decisions the protocol leaves open (see the crate's README section in the report):
//! * lockstep re-send: when `Move{k}` has not come [`Config::resend_after`] (0.2 s) after step
//!   `k` was published, the outcome and readings of step `k` are published again (same step
//!   numbers), so that samples lost before the controller matched, or a controller that
//!   restarted, do not stall the run;
//! * a move for a step the driver has not published yet (ahead by <= 1000) is dropped and
//!   counted as `early_move`; more than 1000 ahead is `far_future_move`;
//! * once every target is captured the simulator executes no more moves and waits up to
//!   [`Config::finish_timeout`] for the MISSION_COMPLETE beacon, then stops anyway;
//! * `--max-steps N`: after move N-1 it publishes that move's outcome and stops;
//! * `--sensor-noise`: the readings of each step are drawn once, when the step begins
//!   ([`World::observe`], the noise stream of the world's seed, as `kohonav experiment` draws
//!   them), and a re-send publishes the same readings again, so re-sends never move the noise
//!   stream; pose, map and targets are the truth.

use std::path::PathBuf;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use futures::StreamExt;
use kohonav_msgs::{Beacon, Move as MoveMsg, SensorReading};
use kohonav_node::convert::{
    map_msg, move_from_msg, outcome_msg, pose_msg, reading_msg, targets_msg,
};
use kohonav_node::shutdown::Shutdown;
use kohonav_node::steps::{StepClass, classify};
use kohonav_node::{
    DdsArgs, DdsConfig, RenewingPublisher, RosNode, WarnTotals, Warnings, fsutil, qos,
    read_only_parameters, topics,
};
pub use kohonav_protocol::WorldArgs;
use kohonav_protocol::beacon::Reason;
use ros2_client::{NodeOptions, ParameterValue};
use serde::Serialize;
use sim_world::rng::rng_from_seed;
use sim_world::{
    Move, Outcome, Readings, RunSeeds, SensorNoise, StepsPerTarget, World, WorldConfig,
};

const NODE: &str = "simulator";

#[derive(Debug, Parser)]
#[command(
    name = "kohonav_simulator",
    version,
    about = "The simulated robot of the kohonav node stack (the driver side of docs/protocol.md)"
)]
pub struct Cli {
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Seed of the run: the world is that of `kohonav experiment --runs 1 --seed S`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Wait for each step's move before the next step (the default).
    #[arg(long, conflicts_with = "rate")]
    pub lockstep: bool,
    /// Real time instead: start a step every 1/HZ seconds.
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Stop after this many steps.
    #[arg(long)]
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
    #[arg(long, value_name = "SECS", default_value_t = 1.0)]
    pub progress_interval: f64,
    /// Lockstep: publish the current step again after SECS without its move.
    #[arg(long, value_name = "SECS", default_value_t = 0.2)]
    pub resend_after: f64,
    /// After the last capture, wait up to SECS for the MISSION_COMPLETE beacon.
    #[arg(long, value_name = "SECS", default_value_t = 5.0)]
    pub finish_timeout: f64,
}

fn secs(name: &str, v: f64) -> anyhow::Result<Duration> {
    kohonav_node::seconds_arg(name, v).map_err(anyhow::Error::msg)
}

impl Cli {
    pub fn into_config(self) -> anyhow::Result<Config> {
        let mut world = WorldConfig::default();
        self.world.apply(&mut world);
        Ok(Config {
            dds: self.dds.resolve()?,
            seed: self.seed,
            world,
            sensor_noise: self.sensor_noise,
            clock: match self.rate {
                Some(rate_hz) => Clock::RealTime { rate_hz },
                None => Clock::Lockstep,
            },
            max_steps: self.max_steps,
            summary: self.summary,
            progress_every: self.progress_every,
            progress_interval: secs("progress-interval", self.progress_interval)?,
            resend_after: secs("resend-after", self.resend_after)?,
            finish_timeout: secs("finish-timeout", self.finish_timeout)?,
        })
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
}

impl Config {
    /// Defaults of the command line (lockstep, seed `seed`, the calibrated world).
    pub fn new(dds: DdsConfig, seed: u64) -> Config {
        Config {
            dds,
            seed,
            world: WorldConfig::default(),
            sensor_noise: SensorNoise::NONE,
            clock: Clock::Lockstep,
            max_steps: None,
            summary: None,
            progress_every: 0,
            progress_interval: Duration::from_secs(1),
            resend_after: Duration::from_millis(200),
            finish_timeout: Duration::from_secs(5),
        }
    }

    /// Checks everything and draws the world, before any DDS traffic.
    pub fn validate(&self) -> anyhow::Result<World> {
        self.dds.validate()?;
        if i64::try_from(self.seed).is_err() {
            bail!(
                "--seed {} is too large: it must fit a ROS integer parameter (at most {})",
                self.seed,
                i64::MAX
            );
        }
        if let Clock::RealTime { rate_hz } = self.clock
            && !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0)
        {
            bail!("--rate must be in (0, 100000] Hz, got {rate_hz}");
        }
        if self.max_steps == Some(0) {
            bail!("--max-steps must be at least 1");
        }
        if self.max_steps.is_some_and(|m| i64::try_from(m).is_err()) {
            bail!("--max-steps is too large");
        }
        if let Some(p) = &self.summary {
            fsutil::check_writable_location(p).context("--summary")?;
        }
        let world_seed = RunSeeds::new(self.seed, 0).world;
        let mut world = World::generate(&self.world, &mut rng_from_seed(world_seed))
            .context("drawing the world")?;
        world
            .set_sensor_noise(self.sensor_noise, world_seed)
            .context("--sensor-noise")?;
        Ok(world)
    }

    fn parameters(&self) -> NodeOptions {
        let int = |v: u64| ParameterValue::Integer(i64::try_from(v).unwrap_or(i64::MAX));
        let w = &self.world;
        let rate_hz = match self.clock {
            Clock::Lockstep => 0.0,
            Clock::RealTime { rate_hz } => rate_hz,
        };
        read_only_parameters(
            NODE,
            vec![
                ("seed", int(self.seed)),
                (
                    "lockstep",
                    ParameterValue::Boolean(self.clock == Clock::Lockstep),
                ),
                ("rate_hz", ParameterValue::Double(rate_hz)),
                ("max_steps", int(self.max_steps.unwrap_or(0))),
                ("width", int(w.width.into())),
                ("height", int(w.height.into())),
                ("targets", int(w.targets.into())),
                ("sensor_range", int(w.sensor_range.into())),
                ("walls", int(w.walls.count.into())),
                ("wall_min", int(w.walls.min_len.into())),
                ("wall_max", int(w.walls.max_len.into())),
                (
                    "sensor_noise",
                    ParameterValue::String(self.sensor_noise.to_string()),
                ),
            ],
        )
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// A MISSION_COMPLETE beacon.
    MissionComplete,
    /// A STUCK beacon.
    Stuck,
    /// An OPERATOR_HALT beacon.
    OperatorHalt,
    /// A FAULT beacon.
    Fault,
    Sigint,
    Sigterm,
    MaxSteps,
    /// Every target captured but no MISSION_COMPLETE within the finish timeout.
    WorldEmpty,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::MissionComplete => Reason::MissionComplete.key(),
            StopReason::Stuck => Reason::Stuck.key(),
            StopReason::OperatorHalt => Reason::OperatorHalt.key(),
            StopReason::Fault => Reason::Fault.key(),
            StopReason::Sigint => "sigint",
            StopReason::Sigterm => "sigterm",
            StopReason::MaxSteps => "max_steps",
            StopReason::WorldEmpty => "world_empty",
        }
    }

    /// The stop a halting beacon asks for (none for SENSOR_TIMEOUT).
    fn from_beacon(code: u8) -> Option<StopReason> {
        match Reason::from_code(code)? {
            Reason::MissionComplete => Some(StopReason::MissionComplete),
            Reason::Stuck => Some(StopReason::Stuck),
            Reason::OperatorHalt => Some(StopReason::OperatorHalt),
            Reason::Fault => Some(StopReason::Fault),
            Reason::SensorTimeout => None,
        }
    }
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

impl Summary {
    /// The human-readable form printed to stderr.
    pub fn text(&self) -> String {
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

/// The simulated robot between steps.
struct Sim {
    world: World,
    /// What the sensors report for `step`, drawn once when the step began.
    readings: Readings,
    max_range: f32,
    /// The step whose readings are out and whose move is awaited.
    step: u64,
    steps_per_target: StepsPerTarget,
    collisions: u64,
    stand_stills: u64,
    resends: u64,
    /// Outcome of move `step - 1`.
    last_outcome: Option<Outcome>,
    /// Real time: the move received for `step`.
    pending: Option<Move>,
    /// When the current step was (last) published.
    published_at: Instant,
    /// Every target captured: no more moves.
    finished_at: Option<Instant>,
    first_move_at: Option<Instant>,
    warnings: Warnings,
}

impl Sim {
    /// Applies the move of the current step (None: stand still) and advances.
    fn execute(&mut self, mv: Option<Move>) -> Outcome {
        self.first_move_at.get_or_insert_with(Instant::now);
        let outcome = match mv {
            Some(m) => self.world.apply(m),
            None => {
                self.stand_stills += 1;
                Outcome::Nothing
            }
        };
        match outcome {
            Outcome::Capture => self.steps_per_target.capture(self.step),
            Outcome::Collision => self.collisions += 1,
            Outcome::Nothing => {}
        }
        self.step += 1;
        self.readings = self.world.observe();
        self.last_outcome = Some(outcome);
        outcome
    }

    /// Checks an incoming move; the move if it is the one for the current step.
    fn check_move(&mut self, r: ros2_client::ReadResult<MoveMsg>) -> Option<Move> {
        let msg = match r {
            Ok(m) => m,
            Err(e) => {
                self.warnings.warn("undecodable_move", e);
                return None;
            }
        };
        let mv = match move_from_msg(&msg) {
            Ok(mv) => mv,
            Err(e) => {
                self.warnings
                    .warn("bad_move", format_args!("step {}: {e}", msg.step));
                return None;
            }
        };
        let step = self.step;
        match classify(msg.step, step) {
            StepClass::Current if self.finished_at.is_some() => {
                self.warnings.count("move_after_last_target");
                None
            }
            StepClass::Current => Some(mv),
            StepClass::Stale => {
                self.warnings.warn(
                    "stale_move",
                    format_args!("move for step {} arrived at step {step}", msg.step),
                );
                None
            }
            StepClass::Ahead => {
                self.warnings.warn(
                    "early_move",
                    format_args!(
                        "move for step {} arrived at step {step}, before its readings",
                        msg.step
                    ),
                );
                None
            }
            StepClass::FarFuture => {
                self.warnings.warn(
                    "far_future_move",
                    format_args!("move for step {} at step {step}", msg.step),
                );
                None
            }
        }
    }

    fn targets_remaining(&self) -> i32 {
        i32::try_from(self.world.targets_remaining()).unwrap_or(i32::MAX)
    }
}

/// The simulator's writers. Renewing: a killed controller or recorder would otherwise stall
/// them 8192 messages later until its lease ends (see [`RenewingPublisher`]).
struct Pubs {
    sensors: [RenewingPublisher<SensorReading>; 3],
    outcome: RenewingPublisher<kohonav_msgs::Outcome>,
    pose: RenewingPublisher<kohonav_msgs::geometry_msgs::PoseStamped>,
    targets: RenewingPublisher<kohonav_msgs::geometry_msgs::PoseArray>,
}

impl Pubs {
    fn new(node: &mut RosNode) -> kohonav_node::Result<Pubs> {
        let step_qos = qos::step();
        Ok(Pubs {
            sensors: [
                RenewingPublisher::new(node, topics::SENSOR_LEFT, step_qos.clone())?,
                RenewingPublisher::new(node, topics::SENSOR_AHEAD, step_qos.clone())?,
                RenewingPublisher::new(node, topics::SENSOR_RIGHT, step_qos.clone())?,
            ],
            outcome: RenewingPublisher::new(node, topics::OUTCOME, step_qos.clone())?,
            pose: RenewingPublisher::new(node, topics::POSE, step_qos)?,
            targets: RenewingPublisher::new(node, topics::TARGETS, qos::latched())?,
        })
    }

    /// `Outcome{k-1}` (if any), the readings of step k, and (unless a re-send) the pose.
    fn step(&mut self, node: &mut RosNode, sim: &mut Sim, with_pose: bool) {
        let stamp = kohonav_node::now();
        let k = sim.step;
        if let Some(o) = sim.last_outcome {
            let msg = outcome_msg(o, k - 1, sim.targets_remaining(), stamp);
            self.outcome.publish(node, msg, &mut sim.warnings);
        }
        for (i, publisher) in self.sensors.iter_mut().enumerate() {
            let msg = reading_msg(sim.readings[i], i, k, sim.max_range, stamp);
            publisher.publish(node, msg, &mut sim.warnings);
        }
        if with_pose {
            let msg = pose_msg(&sim.world, stamp);
            self.pose.publish(node, msg, &mut sim.warnings);
        }
        sim.published_at = Instant::now();
    }

    /// The final outcome only (max steps reached).
    fn last_outcome(&mut self, node: &mut RosNode, sim: &mut Sim) {
        if let Some(o) = sim.last_outcome {
            let msg = outcome_msg(
                o,
                sim.step - 1,
                sim.targets_remaining(),
                kohonav_node::now(),
            );
            self.outcome.publish(node, msg, &mut sim.warnings);
        }
    }

    fn targets(&mut self, node: &mut RosNode, sim: &mut Sim) {
        let msg = targets_msg(&sim.world, kohonav_node::now());
        self.targets.publish(node, msg, &mut sim.warnings);
    }
}

/// Validates `config`, then runs the simulator until it stops; prints the summary to stderr
/// and writes it to `config.summary`. Builds its own tokio runtime.
pub fn run(config: Config) -> anyhow::Result<Summary> {
    let world = config.validate()?;
    let rt = kohonav_node::runtime().context("starting the tokio runtime")?;
    rt.block_on(run_world(config, world))
}

/// [`run`] inside a running tokio runtime (validates first, too).
pub async fn run_async(config: Config) -> anyhow::Result<Summary> {
    let world = config.validate()?;
    run_world(config, world).await
}

async fn run_world(config: Config, mut world: World) -> anyhow::Result<Summary> {
    let mut shutdown = Shutdown::install()?;
    let mut node = RosNode::new(&config.dds, NODE, config.parameters())
        .context("creating the simulator node")?;
    let mut pubs = Pubs::new(&mut node)?;
    let map_pub =
        node.publisher::<kohonav_msgs::nav_msgs::OccupancyGrid>(topics::MAP, qos::latched())?;
    let move_sub = node.subscription::<MoveMsg>(topics::CMD_MOVE, qos::step())?;
    let beacon_sub = node.subscription::<Beacon>(topics::BEACON, qos::latched())?;

    let max_range = world.sensor_range() as f32;
    let targets_total = world.targets_remaining();
    let mut sim = Sim {
        readings: world.observe(),
        world,
        max_range,
        step: 0,
        steps_per_target: StepsPerTarget::with_capacity(targets_total as usize),
        collisions: 0,
        stand_stills: 0,
        resends: 0,
        last_outcome: None,
        pending: None,
        published_at: Instant::now(),
        finished_at: None,
        first_move_at: None,
        warnings: Warnings::new(NODE),
    };
    let lockstep = config.clock == Clock::Lockstep;
    log::info!(
        "{}: seed {}, {}x{} world, {} targets, {} walls, {}, sensor noise {}",
        node.name(),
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

    let start = Instant::now();
    let stop = {
        let mut moves = pin!(move_sub.async_stream());
        let mut beacons = pin!(beacon_sub.async_stream());
        let period = match config.clock {
            Clock::RealTime { rate_hz } => Duration::from_secs_f64(1.0 / rate_hz),
            Clock::Lockstep => Duration::from_secs(3600),
        };
        let mut step_tick = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
        step_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut house = tokio::time::interval(Duration::from_millis(50));
        house.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut last_progress = (Instant::now(), 0u64);

        if let Err(e) = map_pub
            .async_publish(map_msg(&sim.world, kohonav_node::now()))
            .await
        {
            sim.warnings.warn("publish_failed", e);
        }
        pubs.targets(&mut node, &mut sim);
        pubs.step(&mut node, &mut sim, true);

        loop {
            // What happened this round: a move to execute (lockstep) or a tick (real time).
            let mut execute: Option<Option<Move>> = None;
            tokio::select! {
                biased;
                sig = shutdown.recv() => {
                    log::info!("{}: {sig}, stopping", node.name());
                    break if sig == "SIGINT" { StopReason::Sigint } else { StopReason::Sigterm };
                }
                Some(r) = beacons.next() => match r {
                    Ok((b, _)) => {
                        if let Err(e) = b.validate() {
                            sim.warnings.warn("bad_beacon", e);
                        } else if let Some(reason) = StopReason::from_beacon(b.reason) {
                            log::info!(
                                "{}: beacon {} (step {}, {:?}), stopping",
                                node.name(), reason.as_str(), b.step, b.detail
                            );
                            break reason;
                        } else {
                            log::info!("{}: beacon {} from the controller ({:?})", node.name(), Reason::SensorTimeout.name(), b.detail);
                        }
                    }
                    Err(e) => { sim.warnings.warn("undecodable_beacon", e); }
                },
                Some(r) = moves.next() => {
                    if let Some(mv) = sim.check_move(r.map(|(m, _)| m)) {
                        if lockstep {
                            execute = Some(Some(mv));
                        } else if sim.pending.is_none() {
                            sim.pending = Some(mv);
                        } else {
                            sim.warnings.count("duplicate_move");
                        }
                    }
                }
                _ = step_tick.tick(), if !lockstep && sim.finished_at.is_none() => {
                    execute = Some(sim.pending.take());
                }
                _ = house.tick() => {
                    if let Some(t) = sim.finished_at {
                        if t.elapsed() >= config.finish_timeout {
                            log::warn!(
                                "{}: every target captured but no {} beacon within {:?}; stopping",
                                node.name(), Reason::MissionComplete.name(), config.finish_timeout
                            );
                            break StopReason::WorldEmpty;
                        }
                    } else if lockstep
                        && !config.resend_after.is_zero()
                        && sim.published_at.elapsed() >= config.resend_after
                    {
                        sim.resends += 1;
                        log::debug!("{}: no move for step {} yet, publishing it again", node.name(), sim.step);
                        pubs.step(&mut node, &mut sim, false);
                    }
                    if !config.progress_interval.is_zero()
                        && last_progress.0.elapsed() >= config.progress_interval
                    {
                        progress(&sim, targets_total, &mut last_progress);
                    }
                }
            }
            if let Some(mv) = execute {
                let outcome = sim.execute(mv);
                if outcome == Outcome::Capture {
                    pubs.targets(&mut node, &mut sim);
                }
                if config.progress_every > 0 && sim.step.is_multiple_of(config.progress_every) {
                    progress(&sim, targets_total, &mut last_progress);
                }
                if config.max_steps.is_some_and(|m| sim.step >= m) {
                    pubs.last_outcome(&mut node, &mut sim);
                    log::info!("{}: --max-steps {} reached", node.name(), sim.step);
                    break StopReason::MaxSteps;
                }
                if sim.world.targets_remaining() == 0 && sim.finished_at.is_none() {
                    sim.finished_at = Some(Instant::now());
                    log::info!(
                        "{}: every target captured at step {}; waiting for {}",
                        node.name(),
                        sim.step,
                        Reason::MissionComplete.name()
                    );
                }
                pubs.step(&mut node, &mut sim, true);
            }
        }
    };
    let elapsed = start.elapsed().as_secs_f64();
    let moving = sim.first_move_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
    drop(pubs);
    drop(map_pub);
    drop((move_sub, beacon_sub));
    node.shutdown(Duration::from_secs(2)).await;
    sim.warnings.flush();
    let messages = sim.warnings.totals();

    let summary = Summary {
        seed: config.seed,
        clock: if lockstep { "lockstep" } else { "realtime" },
        rate_hz: match config.clock {
            Clock::RealTime { rate_hz } => Some(rate_hz),
            Clock::Lockstep => None,
        },
        world: config.world,
        sensor_noise: config.sensor_noise,
        steps: sim.step,
        targets_total,
        targets_captured: targets_total - sim.world.targets_remaining(),
        steps_per_target: sim.steps_per_target.into_vec(),
        collisions: sim.collisions,
        stand_stills: sim.stand_stills,
        resends: sim.resends,
        // RenewingPublisher counts each renewal as a `publisher_renewed` warning.
        writer_renewals: messages.get("publisher_renewed").copied().unwrap_or(0),
        messages,
        stop_reason: stop,
        elapsed_s: elapsed,
        steps_per_s: if moving > 0.0 {
            sim.step as f64 / moving
        } else {
            0.0
        },
    };
    eprintln!("{}", summary.text());
    if let Some(path) = &config.summary {
        let json = serde_json::to_vec_pretty(&summary).context("serialising the summary")?;
        fsutil::atomic_write(path, &json).context("writing the summary")?;
    }
    Ok(summary)
}

fn progress(sim: &Sim, targets_total: u32, last: &mut (Instant, u64)) {
    let dt = last.0.elapsed().as_secs_f64();
    let rate = if dt > 0.0 {
        (sim.step - last.1) as f64 / dt
    } else {
        0.0
    };
    log::info!(
        "progress: step {}, targets {}/{}, {:.0} steps/s",
        sim.step,
        targets_total - sim.world.targets_remaining(),
        targets_total,
        rate
    );
    *last = (Instant::now(), sim.step);
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_msgs::std_msgs::Header;

    fn sim(config: &Config) -> Sim {
        let mut world = config.validate().unwrap();
        Sim {
            readings: world.observe(),
            max_range: world.sensor_range() as f32,
            world,
            step: 0,
            steps_per_target: StepsPerTarget::default(),
            collisions: 0,
            stand_stills: 0,
            resends: 0,
            last_outcome: None,
            pending: None,
            published_at: Instant::now(),
            finished_at: None,
            first_move_at: None,
            warnings: Warnings::new("test"),
        }
    }

    fn mv(step: u64, code: u8) -> ros2_client::ReadResult<MoveMsg> {
        Ok(MoveMsg {
            header: Header::default(),
            step,
            r#move: code,
        })
    }

    #[test]
    fn config_is_checked_before_dds() {
        let ok = Config::new(DdsConfig::local(0), 1);
        assert!(ok.validate().is_ok());
        let mut c = ok.clone();
        c.clock = Clock::RealTime { rate_hz: 0.0 };
        assert!(c.validate().is_err());
        let mut c = ok.clone();
        c.clock = Clock::RealTime { rate_hz: f64::NAN };
        assert!(c.validate().is_err());
        let mut c = ok.clone();
        c.max_steps = Some(0);
        assert!(c.validate().is_err());
        let mut c = ok.clone();
        c.seed = u64::MAX;
        assert!(c.validate().is_err());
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
    fn moves_are_checked_and_counted() {
        let mut s = sim(&Config::new(DdsConfig::local(0), 1));
        assert_eq!(s.check_move(mv(0, 7)), None);
        assert_eq!(s.check_move(mv(5000, 1)), None);
        assert_eq!(s.check_move(mv(3, 1)), None);
        assert_eq!(
            s.check_move(Err(ros2_client::ReadError::Deserialization {
                reason: "short".into()
            })),
            None
        );
        assert_eq!(s.check_move(mv(0, 1)), Some(Move::Ahead));
        s.execute(Some(Move::Ahead));
        assert_eq!(s.check_move(mv(0, 1)), None);
        s.execute(None);
        assert_eq!((s.step, s.stand_stills), (2, 1));
        for (kind, n) in [
            ("bad_move", 1),
            ("far_future_move", 1),
            ("early_move", 1),
            ("undecodable_move", 1),
            ("stale_move", 1),
        ] {
            assert_eq!(s.warnings.total(kind), n, "{kind}");
        }
    }

    /// With noise, the readings the simulator publishes (drawn once per step) are those
    /// `run_in` gives the policy in the same noisy world, step for step.
    #[test]
    fn noisy_readings_are_those_of_run_in() {
        use learners::training::run_observed;
        use learners::{AnyPolicy, Policy, PolicyKind, PolicyParams};
        let mut config = Config::new(DdsConfig::local(0), 5);
        config.sensor_noise = "sigma=1,miss=0.1,swap=0.02".parse().unwrap();
        let mut s = sim(&config);
        let seeds = RunSeeds::new(5, 0);
        let mut p =
            AnyPolicy::new(PolicyKind::Kohonen, &PolicyParams::default(), seeds.policy).unwrap();
        let mut q = p.clone();
        let mut seen = Vec::new();
        let expected = run_observed(&mut config.validate().unwrap(), &mut q, 100_000, |st, _| {
            seen.push(format!("{:?}", st.readings))
        });
        let mut truth_differs = 0;
        while s.world.targets_remaining() > 0 {
            assert_eq!(
                format!("{:?}", s.readings),
                seen[s.step as usize],
                "step {}",
                s.step
            );
            truth_differs += usize::from(format!("{:?}", s.world.sense()) != seen[s.step as usize]);
            let m = p.act(&s.readings);
            let o = s.execute(Some(m));
            p.outcome(o);
        }
        assert_eq!(s.steps_per_target.as_slice(), expected.steps_per_target);
        assert!(truth_differs > 100, "the noise is on: {truth_differs}");
    }

    #[test]
    fn bad_sensor_noise_is_refused_before_dds() {
        let mut c = Config::new(DdsConfig::local(0), 1);
        c.sensor_noise.miss = 1.5;
        let e = format!("{:#}", c.validate().unwrap_err());
        assert!(
            e.contains("--sensor-noise") && e.contains("miss must be a probability"),
            "{e}"
        );
        let e = Cli::try_parse_from(["kohonav_simulator", "--sensor-noise", "sigma=1,fog=2"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("unknown key \"fog\""), "{e}");
    }
}
