//! `kohonav_simulator --robots N` (N > 1): N robots in one world, one participant, lockstep
//! (docs/algorithm.md, "Many robots in one world"; docs/protocol.md, "A fleet").
//!
//! Robot rK (K = 1 … N, world index K − 1) speaks the step protocol on the node's topics under
//! `rK/` (`rK/robot/sensors/left`, `rK/robot/outcome`, `rK/robot/pose`, `rK/robot/cmd_move`,
//! `rK/robot/beacon`), so a controller started with `--ros-args -r __ns:=/rK` (and
//! `--robot K`) meets them with its usual names; `/world/map` and `/world/targets` are the
//! fleet's. Rules ([`FleetCore`], tested without DDS):
//! * World step `k` goes out to every robot (`Outcome{k-1}`, the readings of step `k`, the
//!   pose), every robot's readings drawn once when the step begins ([`World::observe_all`]).
//! * A robot's move for step `k` is kept until every robot's is in (a second one for the same
//!   step is `duplicate_move`; stale, early and bad moves as for one robot); then the moves are
//!   applied in robot order ([`World::apply_all`]) and step `k + 1` goes out.
//! * Each robot has its own re-send clock: a robot whose move for the step out has not come
//!   `resend_after` after the step went out (to it) gets the step again.
//! * After the last capture no more moves are taken; MISSION_COMPLETE (any robot's) is awaited
//!   for `finish_timeout`, and stops the fleet. `--max-steps` stops it too.
//! * A robot's own halting beacon (STUCK, OPERATOR_HALT, FAULT on `rK/robot/beacon`) halts that
//!   robot alone: it takes no more steps, stays in its cell (an obstacle to the others), gets
//!   no more step messages, and the world steps go on with the others (the last one to halt
//!   stops the fleet). A halting beacon on the node's own `robot/beacon` (`/robot/beacon`, no
//!   robot's namespace) is the fleet's: it stops the fleet.
//! * Lockstep only: `--rate` with `--robots` above 1 is refused; `--wait-for-subscribers N`
//!   waits for N subscribers of every robot's step topics, as for one robot;
//!   a fleet publishes no viewer markers; its progress lines are timed only
//!   (`--progress-interval`, in world steps: `progress: world step N, targets k/T, R world
//!   steps/s`), not every `--progress-every` steps.

use std::fmt::Display;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::Context;
use futures::StreamExt;
use futures::stream::{BoxStream, select_all};
use kohonav_msgs::{Beacon, Move as MoveMsg, SensorReading};
use kohonav_node::beacons::BeaconReaders;
use kohonav_node::convert::{
    map_msg, move_from_msg, outcome_msg, reading_msg, robot_pose_msg, targets_msg,
};
use kohonav_node::driver::{StepDriver, StepDue};
use kohonav_node::peers::Peer;
use kohonav_node::shell;
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{RenewingPublisher, RosNode, WarnTotals, Warnings, topics};
use kohonav_protocol::beacon::Reason;
use serde::Serialize;
use sim_world::{Move, Outcome, Readings, SensorNoise, StepsPerTarget, World, WorldConfig};

use crate::core::Rules;
use crate::{Clock, Config, END_LINGER, NODE, StopReason};

pub use kohonav_protocol::topics::robot_name;

/// What the shell does after an event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FleetDecision {
    Wait,
    /// These robots have had no move for `resend_after`: publish their outcome and readings
    /// again.
    Resend(Vec<usize>),
    /// A new world step is out: the targets first if `targets`, then every robot's outcome of
    /// the step before, readings and pose.
    Step {
        targets: bool,
    },
    /// `--max-steps` reached: the targets if `targets`, every robot's last outcome, then stop.
    LastOutcome {
        targets: bool,
    },
    Stop(StopReason),
}

/// One robot's counters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RobotStats {
    /// Its own steps for each of its captures.
    pub steps_per_target: StepsPerTarget,
    pub collisions: u64,
}

/// The fleet's step logic without DDS (see the module docs).
pub struct FleetCore {
    world: World,
    readings: Vec<Readings>,
    drivers: Vec<StepDriver>,
    moves: Vec<Option<Move>>,
    /// Each robot halted by its own beacon: why, and at which world step.
    halted: Vec<Option<(StopReason, u64)>>,
    rules: Rules,
    last_outcomes: Option<Vec<Outcome>>,
    finished_at: Option<Instant>,
    pub robots: Vec<RobotStats>,
    /// The fleet in robot steps (step s, robot k: s·N + k), as `kohonav run --robots N`.
    pub fleet: StepsPerTarget,
    pub first_move_at: Option<Instant>,
    pub warnings: Warnings,
}

impl FleetCore {
    pub fn new(mut world: World, rules: Rules) -> FleetCore {
        let n = world.robot_count();
        let targets = world.targets_remaining() as usize;
        let now = Instant::now();
        FleetCore {
            readings: world.observe_all(),
            world,
            drivers: vec![StepDriver::new(0, rules.resend_after, now); n],
            moves: vec![None; n],
            halted: vec![None; n],
            rules,
            last_outcomes: None,
            finished_at: None,
            robots: vec![
                RobotStats {
                    steps_per_target: StepsPerTarget::with_capacity(targets),
                    collisions: 0,
                };
                n
            ],
            fleet: StepsPerTarget::with_capacity(targets),
            first_move_at: None,
            warnings: Warnings::new(NODE),
        }
    }

    pub fn set_name(&mut self, name: &str) {
        self.warnings.set_prefix(name);
    }

    /// World step 0 goes out at `now`.
    pub fn start(&mut self, now: Instant) -> FleetDecision {
        for d in &mut self.drivers {
            d.begin(0, now);
        }
        FleetDecision::Step { targets: true }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world step out (= world steps played).
    pub fn step(&self) -> u64 {
        self.drivers[0].step()
    }

    pub fn readings(&self, robot: usize) -> &Readings {
        &self.readings[robot]
    }

    pub fn last_outcome(&self, robot: usize) -> Option<Outcome> {
        self.last_outcomes.as_ref().map(|o| o[robot])
    }

    /// Why robot `robot` was halted by its own beacon, and at which world step; `None` while it
    /// runs.
    pub fn halted(&self, robot: usize) -> Option<(StopReason, u64)> {
        self.halted[robot]
    }

    /// Re-sends, over every robot.
    pub fn resends(&self) -> u64 {
        self.drivers.iter().map(StepDriver::resends).sum()
    }

    /// Robot `robot`'s move (or what could not be read of one) arrived at `now`.
    pub fn on_move<E: Display>(
        &mut self,
        robot: usize,
        r: Result<MoveMsg, E>,
        now: Instant,
    ) -> FleetDecision {
        let msg = match r {
            Ok(m) => m,
            Err(e) => {
                self.warnings.warn("undecodable_move", e);
                return FleetDecision::Wait;
            }
        };
        let mv = match move_from_msg(&msg) {
            Ok(mv) => mv,
            Err(e) => {
                let name = robot_name(robot);
                self.warnings
                    .warn("bad_move", format_args!("{name} step {}: {e}", msg.step));
                return FleetDecision::Wait;
            }
        };
        if self.halted[robot].is_some() {
            self.warnings.count("move_of_halted_robot");
            return FleetDecision::Wait;
        }
        if !self.drivers[robot].answers(msg.step, &mut self.warnings) {
            return FleetDecision::Wait;
        }
        if self.finished_at.is_some() {
            self.warnings.count("move_after_last_target");
            return FleetDecision::Wait;
        }
        if self.moves[robot].is_some() {
            // The controller answering a re-send of a step whose move is already in.
            self.warnings.count("duplicate_move");
            return FleetDecision::Wait;
        }
        self.moves[robot] = Some(mv);
        if self.all_moves_in() {
            return self.play(now);
        }
        FleetDecision::Wait
    }

    /// Every robot still running has its move for the step out in.
    fn all_moves_in(&self) -> bool {
        self.moves
            .iter()
            .zip(&self.halted)
            .all(|(m, h)| m.is_some() || h.is_some())
    }

    /// What is due at `now` without a message: re-sends, or the end of the finish timeout.
    pub fn poll(&mut self, now: Instant) -> FleetDecision {
        if let Some(t) = self.finished_at {
            if now.duration_since(t) >= self.rules.finish_timeout {
                log::warn!(
                    "{}: every target captured but no {} beacon within {:?}; stopping",
                    self.warnings.prefix(),
                    Reason::MissionComplete.name(),
                    self.rules.finish_timeout
                );
                return FleetDecision::Stop(StopReason::WorldEmpty);
            }
            return FleetDecision::Wait;
        }
        let due: Vec<usize> = (0..self.drivers.len())
            .filter(|&k| {
                self.moves[k].is_none()
                    && self.halted[k].is_none()
                    && self.drivers[k].due(now) == StepDue::Resend
            })
            .collect();
        if due.is_empty() {
            FleetDecision::Wait
        } else {
            FleetDecision::Resend(due)
        }
    }

    /// A valid beacon on robot `robot`'s topic (`None`: the fleet's own, `/robot/beacon`):
    /// MISSION_COMPLETE, and any halting beacon of the fleet's, stop the fleet; another
    /// halting beacon of a robot halts that robot (the fleet stops when none runs any more).
    pub fn on_beacon(&mut self, robot: Option<usize>, b: &Beacon, now: Instant) -> FleetDecision {
        if let Err(e) = b.validate() {
            self.warnings.warn("bad_beacon", e);
            return FleetDecision::Wait;
        }
        let name = robot.map_or_else(|| "the fleet's beacon topic".to_owned(), robot_name);
        let Some(reason) = StopReason::from_beacon(b.reason) else {
            log::info!(
                "{}: beacon {} from {name} ({:?})",
                self.warnings.prefix(),
                Reason::SensorTimeout.name(),
                b.detail
            );
            return FleetDecision::Wait;
        };
        let k = match robot {
            Some(k) if reason != StopReason::MissionComplete => k,
            _ => {
                log::info!(
                    "{}: beacon {} from {name} (step {}, {:?}), stopping the fleet",
                    self.warnings.prefix(),
                    reason.as_str(),
                    b.step,
                    b.detail
                );
                return FleetDecision::Stop(reason);
            }
        };
        if self.halted[k].is_some() {
            return FleetDecision::Wait;
        }
        let step = self.step();
        self.halted[k] = Some((reason, step));
        self.moves[k] = None;
        let running = self.halted.iter().filter(|h| h.is_none()).count();
        log::info!(
            "{}: beacon {} from {name} (step {}, {:?}): {name} halted at world step {step}, {running} of {} robots still running",
            self.warnings.prefix(),
            reason.as_str(),
            b.step,
            b.detail,
            self.halted.len()
        );
        if running == 0 {
            return FleetDecision::Stop(reason);
        }
        if self.finished_at.is_none() && self.all_moves_in() {
            // The halted robot was the last one owing a move for this step.
            return self.play(now);
        }
        FleetDecision::Wait
    }

    /// Every move of the step is in: apply them in robot order, send the next step.
    fn play(&mut self, now: Instant) -> FleetDecision {
        self.first_move_at.get_or_insert(now);
        let outcomes = if self.halted.iter().all(Option::is_none) {
            let moves: Vec<Move> = self.moves.iter_mut().filter_map(Option::take).collect();
            self.world.apply_all(&moves)
        } else {
            // The robots still running, in robot order; a halted one stands still.
            let mut outcomes = vec![Outcome::Nothing; self.moves.len()];
            let mut result = Ok(());
            for (k, mv) in self.moves.iter_mut().enumerate() {
                if let Some(mv) = mv.take() {
                    match self.world.apply_robot(k, mv) {
                        Ok(o) => outcomes[k] = o,
                        Err(e) => result = Err(e),
                    }
                }
            }
            result.map(|()| outcomes)
        };
        let outcomes = match outcomes {
            Ok(o) => o,
            Err(e) => {
                // Not reachable: one move per robot is kept, but never a panic.
                self.warnings.warn("fleet_step", e);
                return FleetDecision::Stop(StopReason::Fault);
            }
        };
        let played = self.step();
        let n = self.drivers.len() as u64;
        for (k, &o) in outcomes.iter().enumerate() {
            match o {
                Outcome::Capture => {
                    self.robots[k].steps_per_target.capture(played);
                    self.fleet.capture(played * n + k as u64);
                }
                Outcome::Collision => self.robots[k].collisions += 1,
                Outcome::Nothing => {}
            }
        }
        let targets = outcomes.contains(&Outcome::Capture);
        self.last_outcomes = Some(outcomes);
        let step = played + 1;
        for d in &mut self.drivers {
            d.begin(step, now);
        }
        self.readings = self.world.observe_all();
        if self.rules.max_steps.is_some_and(|m| step >= m) {
            return FleetDecision::LastOutcome { targets };
        }
        if self.world.targets_remaining() == 0 && self.finished_at.is_none() {
            self.finished_at = Some(now);
            log::info!(
                "{}: every target captured at step {step}; waiting for {}",
                self.warnings.prefix(),
                Reason::MissionComplete.name()
            );
        }
        FleetDecision::Step { targets }
    }
}

/// One robot's writers.
struct RobotPubs {
    sensors: [RenewingPublisher<SensorReading>; topics::SENSOR_COUNT],
    outcome: RenewingPublisher<kohonav_msgs::Outcome>,
    pose: RenewingPublisher<kohonav_msgs::geometry_msgs::PoseStamped>,
}

/// One robot's readers.
struct RobotReaders {
    moves: ros2_client::Subscription<MoveMsg>,
    beacons: BeaconReaders,
}

/// `/rK`: robot `k`'s topics are the protocol's under it.
fn prefix(k: usize) -> String {
    format!("/{}", robot_name(k))
}

impl RobotPubs {
    fn new(node: &mut RosNode, k: usize) -> anyhow::Result<RobotPubs> {
        let prefix = prefix(k);
        let sensors = topics::SENSORS.map(|t| t.under(&prefix));
        Ok(RobotPubs {
            sensors: RenewingPublisher::for_each(node, &sensors)?,
            outcome: RenewingPublisher::new(node, &topics::OUTCOME.under(&prefix))?,
            pose: RenewingPublisher::new(node, &topics::POSE.under(&prefix))?,
        })
    }

    /// Robot `k`'s outcome of the step before (if any), readings, and (unless a re-send) pose.
    fn step(&mut self, node: &mut RosNode, core: &mut FleetCore, k: usize, with_pose: bool) {
        let stamp = kohonav_node::now();
        self.outcome_only(node, core, k);
        let (step, max_range) = (core.step(), core.world().sensor_range() as f32);
        for (i, publisher) in self.sensors.iter_mut().enumerate() {
            let msg = reading_msg(core.readings(k)[i], i, step, max_range, stamp);
            publisher.publish(node, msg, &mut core.warnings);
        }
        if with_pose {
            let msg = robot_pose_msg(core.world(), core.world().robots()[k], stamp);
            self.pose.publish(node, msg, &mut core.warnings);
        }
    }

    fn outcome_only(&mut self, node: &mut RosNode, core: &mut FleetCore, k: usize) {
        if let Some(o) = core.last_outcome(k) {
            let remaining = i32::try_from(core.world().targets_remaining()).unwrap_or(i32::MAX);
            let msg = outcome_msg(o, core.step() - 1, remaining, kohonav_node::now());
            self.outcome.publish(node, msg, &mut core.warnings);
        }
    }
}

impl RobotReaders {
    fn new(node: &mut RosNode, k: usize) -> anyhow::Result<RobotReaders> {
        let prefix = prefix(k);
        Ok(RobotReaders {
            moves: node.subscription(&topics::CMD_MOVE.under(&prefix))?,
            beacons: BeaconReaders::on(node, &topics::BEACON.under(&prefix))?,
        })
    }
}

/// Publishes what the core decided; the reason to stop, if it is one.
fn carry_out(
    decision: FleetDecision,
    node: &mut RosNode,
    pubs: &mut [RobotPubs],
    targets: &mut RenewingPublisher<kohonav_msgs::geometry_msgs::PoseArray>,
    core: &mut FleetCore,
) -> Option<StopReason> {
    let mut publish_targets = |node: &mut RosNode, core: &mut FleetCore| {
        let msg = targets_msg(core.world(), kohonav_node::now());
        targets.publish(node, msg, &mut core.warnings);
    };
    match decision {
        FleetDecision::Wait => {}
        FleetDecision::Resend(robots) => {
            for k in robots {
                pubs[k].step(node, core, k, false);
            }
        }
        FleetDecision::Step { targets } => {
            if targets {
                publish_targets(node, core);
            }
            for (k, p) in pubs.iter_mut().enumerate() {
                if core.halted(k).is_none() {
                    p.step(node, core, k, true);
                }
            }
        }
        FleetDecision::LastOutcome { targets } => {
            if targets {
                publish_targets(node, core);
            }
            for (k, p) in pubs.iter_mut().enumerate() {
                if core.halted(k).is_none() {
                    p.outcome_only(node, core, k);
                }
            }
            log::info!("{}: --max-steps {} reached", node.name(), core.step());
            return Some(StopReason::MaxSteps);
        }
        FleetDecision::Stop(reason) => return Some(reason),
    }
    None
}

/// One robot in the fleet's summary.
#[derive(Debug, Clone, Serialize)]
pub struct RobotSummary {
    pub name: String,
    pub steps_per_target: Vec<u64>,
    pub captures: usize,
    pub collisions: u64,
    /// The world steps it took (the fleet's, or fewer if it was halted).
    pub steps: u64,
    /// Why its own beacon halted it (`stuck`, `operator_halt`, `fault`); `null` if it ran to
    /// the fleet's end.
    pub halted: Option<StopReason>,
}

/// What a fleet run did (printed at exit, written by `--summary`).
#[derive(Debug, Clone, Serialize)]
pub struct FleetSummary {
    pub seed: u64,
    pub robots: u32,
    pub clock: &'static str,
    pub world: WorldConfig,
    pub sensor_noise: SensorNoise,
    /// World steps played (each robot moved once in each).
    pub steps: u64,
    pub targets_total: u32,
    pub targets_captured: u32,
    pub per_robot: Vec<RobotSummary>,
    /// The fleet's robot steps per target, as `kohonav run --robots N` counts them.
    pub fleet_steps_per_target: Vec<u64>,
    pub collisions: u64,
    pub resends: u64,
    pub messages: WarnTotals,
    pub stop_reason: StopReason,
    pub elapsed_s: f64,
    pub steps_per_s: f64,
}

impl shell::Summary for FleetSummary {
    fn text(&self) -> String {
        let mut s = format!(
            "simulator stopped ({}) after {} world steps of {} robots in {:.2} s ({:.0} steps/s): {}/{} targets, {} collisions",
            self.stop_reason.as_str(),
            self.steps,
            self.robots,
            self.elapsed_s,
            self.steps_per_s,
            self.targets_captured,
            self.targets_total,
            self.collisions
        );
        if self.resends > 0 {
            s += &format!(", {} re-sends", self.resends);
        }
        if !self.messages.is_empty() {
            let m: Vec<String> = self
                .messages
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            s += &format!("; messages dropped/odd: {}", m.join(", "));
        }
        for r in &self.per_robot {
            let halted = r
                .halted
                .map_or_else(String::new, |h| format!(", halted ({})", h.as_str()));
            s += &format!(
                "\n{}: {} steps{halted}, {} targets, {} collisions; steps per target: {:?}",
                r.name, r.steps, r.captures, r.collisions, r.steps_per_target
            );
        }
        s += &format!(
            "\nfleet: robot steps per target: {:?}",
            self.fleet_steps_per_target
        );
        s
    }
}

/// Validates `config` (`--robots` above 1), then serves the fleet until it (or `shutdown`)
/// stops it; prints the summary and writes it to `config.summary`.
pub async fn run(config: Config, mut shutdown: Shutdown) -> anyhow::Result<FleetSummary> {
    anyhow::ensure!(
        config.clock == Clock::Lockstep,
        "--rate: a fleet (--robots {}) runs in lockstep only",
        config.robots
    );
    let world = config.validate()?;
    let mut node = RosNode::new(&config.dds, NODE, config.parameters())
        .context("creating the simulator node")?;
    let n = world.robot_count();
    let mut pubs = (0..n)
        .map(|k| RobotPubs::new(&mut node, k))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let readers = (0..n)
        .map(|k| RobotReaders::new(&mut node, k))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // The fleet's own beacon topic (`/robot/beacon`): a halt there halts every robot.
    let fleet_beacons = BeaconReaders::on(&mut node, &topics::BEACON)?;
    let mut targets = RenewingPublisher::new(&mut node, &topics::TARGETS)?;
    let map = node.publisher(&topics::MAP)?;
    let targets_total = world.targets_remaining();
    let mut core = FleetCore::new(world, config.rules());
    core.set_name(node.name());
    log::info!(
        "{}: seed {}, {} robots (r1..r{}), {}x{} world, {} targets, lockstep",
        node.name(),
        config.seed,
        config.robots,
        config.robots,
        config.world.width,
        config.world.height,
        targets_total
    );
    if let Err(e) = map
        .async_publish(map_msg(core.world(), kohonav_node::now()))
        .await
    {
        core.warnings.warn("publish_failed", e);
    }
    let mut peers = node.peer_watch();
    peers.need(
        (0..n)
            .map(|k| node.resolve(topics::CMD_MOVE.under(&prefix(k)).path))
            .collect(),
        Peer::Publisher,
        "the controllers' moves",
        Instant::now(),
    );
    if config.wait_for_subscribers > 0 {
        let wanted = usize::try_from(config.wait_for_subscribers).unwrap_or(usize::MAX);
        // As a lone robot's: each robot's sensors and outcome `wanted` subscribers (its
        // controller and, say, the recorder), its pose one fewer (a controller does not read it).
        let counts = || {
            let mut c = Vec::new();
            for p in &pubs {
                c.extend(
                    p.sensors
                        .iter()
                        .map(|s| (s.subscription_count(&node), wanted)),
                );
                c.push((p.outcome.subscription_count(&node), wanted));
                c.push((p.pose.subscription_count(&node), wanted - 1));
            }
            c
        };
        if !kohonav_node::wait_for_subscribers(counts, &node, &mut peers).await {
            let short = counts().iter().filter(|(h, w)| h < w).count();
            log::warn!(
                "{}: --wait-for-subscribers {wanted}: after {} s {short} of the robots' step topics have fewer subscribers; starting anyway",
                node.name(),
                kohonav_node::SUBSCRIBER_WAIT.as_secs(),
            );
        }
    }
    log::info!("{}: world step 0 out to r1..r{n}; stepping", node.name());
    let start = Instant::now();
    let stop = {
        let move_streams: Vec<BoxStream<'_, _>> = readers
            .iter()
            .enumerate()
            .map(|(k, r)| r.moves.async_stream().map(move |m| (k, m)).boxed())
            .collect();
        let mut beacon_streams: Vec<BoxStream<'_, _>> = readers
            .iter()
            .enumerate()
            .map(|(k, r)| r.beacons.stream().map(move |b| (Some(k), b)).boxed())
            .collect();
        beacon_streams.push(fleet_beacons.stream().map(|b| (None, b)).boxed());
        let mut moves = pin!(select_all(move_streams));
        let mut beacons = pin!(select_all(beacon_streams));
        let mut house = tokio::time::interval(Duration::from_millis(50));
        house.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut decision = core.start(Instant::now());
        let mut progress = (Instant::now(), 0u64);
        loop {
            if let Some(stop) = carry_out(decision, &mut node, &mut pubs, &mut targets, &mut core) {
                break stop;
            }
            decision = tokio::select! {
                biased;
                sig = shutdown.recv() => {
                    log::info!("{}: {sig}, stopping", node.name());
                    FleetDecision::Stop(StopReason::from_signal(sig))
                }
                Some((k, r)) = beacons.next() => match r {
                    Ok((b, _)) => core.on_beacon(k, &b, Instant::now()),
                    Err(e) => {
                        core.warnings.warn("undecodable_beacon", e);
                        FleetDecision::Wait
                    }
                },
                Some((k, r)) = moves.next() => core.on_move(k, r.map(|(m, _)| m), Instant::now()),
                _ = house.tick() => {
                    peers.check(node.node());
                    let interval = config.progress_interval;
                    if !interval.is_zero() && progress.0.elapsed() >= interval {
                        let rate = (core.step() - progress.1) as f64
                            / progress.0.elapsed().as_secs_f64();
                        log::info!(
                            "progress: world step {}, targets {}/{targets_total}, {rate:.0} world steps/s",
                            core.step(),
                            targets_total - core.world().targets_remaining(),
                        );
                        progress = (Instant::now(), core.step());
                    }
                    core.poll(Instant::now())
                }
            };
        }
    };
    let elapsed = start.elapsed().as_secs_f64();
    let moving = core
        .first_move_at
        .map_or(0.0, |t| t.elapsed().as_secs_f64());
    tokio::time::sleep(END_LINGER).await;
    drop((pubs, readers, fleet_beacons, targets, map));
    node.shutdown(Duration::from_secs(2)).await;
    core.warnings.flush();
    let summary = summary(&config, core, targets_total, stop, elapsed, moving);
    shell::report(&summary, config.summary.as_deref())?;
    Ok(summary)
}

fn summary(
    config: &Config,
    core: FleetCore,
    targets_total: u32,
    stop: StopReason,
    elapsed: f64,
    moving: f64,
) -> FleetSummary {
    let steps = core.step();
    let per_robot: Vec<RobotSummary> = core
        .robots
        .iter()
        .enumerate()
        .map(|(k, r)| RobotSummary {
            name: robot_name(k),
            captures: r.steps_per_target.captured(),
            steps_per_target: r.steps_per_target.as_slice().to_vec(),
            collisions: r.collisions,
            steps: core.halted(k).map_or(steps, |(_, at)| at),
            halted: core.halted(k).map(|(reason, _)| reason),
        })
        .collect();
    FleetSummary {
        seed: config.seed,
        robots: config.robots,
        clock: "lockstep",
        world: config.world,
        sensor_noise: config.sensor_noise,
        steps,
        targets_total,
        targets_captured: targets_total - core.world().targets_remaining(),
        collisions: per_robot.iter().map(|r| r.collisions).sum(),
        per_robot,
        fleet_steps_per_target: core.fleet.as_slice().to_vec(),
        resends: core.resends(),
        messages: core.warnings.totals(),
        stop_reason: stop,
        elapsed_s: elapsed,
        steps_per_s: if moving > 0.0 {
            steps as f64 / moving
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_msgs::std_msgs::Header;
    use sim_world::{Heading, Pose};

    const MS: Duration = Duration::from_millis(1);

    fn rules() -> Rules {
        Rules {
            clock: Clock::Lockstep,
            max_steps: None,
            resend_after: 200 * MS,
            finish_timeout: Duration::from_secs(5),
        }
    }

    /// Robot 0 at (1,2) facing east, the one target at (2,2), robot 1 at (3,2) facing west.
    fn two_robots(rules: Rules) -> FleetCore {
        let mut w = World::from_text(".....\n.....\n.>o..\n.....\n.....\n", 5).unwrap();
        w.add_robot(Pose {
            x: 3,
            y: 2,
            heading: Heading::W,
        })
        .unwrap();
        FleetCore::new(w, rules)
    }

    fn mv(step: u64, code: u8) -> Result<MoveMsg, &'static str> {
        Ok(MoveMsg {
            header: Header::default(),
            step,
            r#move: code,
        })
    }

    #[test]
    fn a_step_is_played_once_every_robot_has_moved_in_robot_order() {
        let mut c = two_robots(rules());
        let t0 = Instant::now();
        assert_eq!(c.start(t0), FleetDecision::Step { targets: true });
        assert_eq!(c.readings(1)[1], sim_world::Reading::target(0));
        // Robot 1's move first: kept, nothing played.
        assert_eq!(c.on_move(1, mv(0, MoveMsg::AHEAD), t0), FleetDecision::Wait);
        assert_eq!(c.step(), 0);
        // Its answer to a re-send of the same step: counted, not a second move.
        assert_eq!(c.on_move(1, mv(0, MoveMsg::LEFT), t0), FleetDecision::Wait);
        assert_eq!(c.warnings.total("duplicate_move"), 1);
        // Robot 0's move completes the step: robot 0 moves first and captures, robot 1 bumps.
        let d = c.on_move(0, mv(0, MoveMsg::AHEAD), t0 + 5 * MS);
        assert_eq!(d, FleetDecision::Step { targets: true });
        assert_eq!(c.step(), 1);
        assert_eq!(c.last_outcome(0), Some(Outcome::Capture));
        assert_eq!(c.last_outcome(1), Some(Outcome::Collision));
        assert_eq!(c.robots[0].steps_per_target.as_slice(), [1]);
        assert_eq!(c.robots[1].collisions, 1);
        assert_eq!(c.fleet.as_slice(), [1], "robot step 0·2 + 0");
        // The world is empty: no more moves, then the finish timeout.
        assert_eq!(c.on_move(0, mv(1, MoveMsg::AHEAD), t0), FleetDecision::Wait);
        assert_eq!(c.warnings.total("move_after_last_target"), 1);
        assert_eq!(
            c.poll(t0 + 5 * MS + Duration::from_secs(5)),
            FleetDecision::Stop(StopReason::WorldEmpty)
        );
    }

    #[test]
    fn only_the_robots_still_owing_a_move_get_the_step_again() {
        let mut c = two_robots(rules());
        let t0 = Instant::now();
        c.start(t0);
        assert_eq!(c.poll(t0 + 100 * MS), FleetDecision::Wait);
        assert_eq!(c.on_move(0, mv(0, MoveMsg::RIGHT), t0), FleetDecision::Wait);
        assert_eq!(c.poll(t0 + 250 * MS), FleetDecision::Resend(vec![1]));
        assert_eq!(c.resends(), 1);
        // Stale, early and bad moves of a robot are dropped, as for one robot.
        assert_eq!(c.on_move(1, mv(0, 9), t0), FleetDecision::Wait);
        assert_eq!(c.on_move(1, mv(3, MoveMsg::AHEAD), t0), FleetDecision::Wait);
        assert_eq!(c.on_move(1, Err("short"), t0), FleetDecision::Wait);
        for kind in ["bad_move", "early_move", "undecodable_move"] {
            assert_eq!(c.warnings.total(kind), 1, "{kind}");
        }
        let d = c.on_move(1, mv(0, MoveMsg::LEFT), t0 + 300 * MS);
        assert_eq!(d, FleetDecision::Step { targets: false });
        assert_eq!(c.on_move(1, mv(0, MoveMsg::LEFT), t0), FleetDecision::Wait);
        assert_eq!(c.warnings.total("stale_move"), 1);
    }

    fn beacon(reason: u8) -> Beacon {
        Beacon {
            header: Header::default(),
            step: 3,
            reason,
            detail: String::new(),
        }
    }

    #[test]
    fn max_steps_stops_the_fleet_and_the_last_robot_to_halt_too() {
        let mut c = two_robots(Rules {
            max_steps: Some(1),
            ..rules()
        });
        let t0 = Instant::now();
        c.start(t0);
        c.on_move(0, mv(0, MoveMsg::LEFT), t0);
        let d = c.on_move(1, mv(0, MoveMsg::LEFT), t0);
        assert_eq!(d, FleetDecision::LastOutcome { targets: false });
        // A robot's STUCK halts that robot; the last one halting stops the fleet.
        assert_eq!(
            c.on_beacon(Some(1), &beacon(Beacon::STUCK), t0),
            FleetDecision::Wait
        );
        assert_eq!(c.halted(1), Some((StopReason::Stuck, 1)));
        assert_eq!(
            c.on_beacon(Some(0), &beacon(Beacon::SENSOR_TIMEOUT), t0),
            FleetDecision::Wait
        );
        assert_eq!(c.on_beacon(Some(0), &beacon(200), t0), FleetDecision::Wait);
        assert_eq!(c.warnings.total("bad_beacon"), 1);
        assert_eq!(c.halted(0), None);
        assert_eq!(
            c.on_beacon(Some(0), &beacon(Beacon::OPERATOR_HALT), t0),
            FleetDecision::Stop(StopReason::OperatorHalt)
        );
        assert_eq!(robot_name(0), "r1");
    }

    #[test]
    fn a_robots_operator_halt_halts_it_alone_and_the_others_step_on() {
        let mut c = two_robots(rules());
        let t0 = Instant::now();
        c.start(t0);
        // Robot 0's move is in; robot 1 halted: the step is played with robot 0's move alone.
        assert_eq!(c.on_move(0, mv(0, MoveMsg::LEFT), t0), FleetDecision::Wait);
        let d = c.on_beacon(Some(1), &beacon(Beacon::OPERATOR_HALT), t0);
        assert_eq!(d, FleetDecision::Step { targets: false });
        assert_eq!(c.step(), 1);
        assert_eq!(c.halted(1), Some((StopReason::OperatorHalt, 0)));
        assert_eq!(c.last_outcome(1), Some(Outcome::Nothing));
        let stays = c.world().robots()[1];
        // A halted robot's moves are not taken; the next step needs robot 0's only.
        assert_eq!(c.on_move(1, mv(1, MoveMsg::AHEAD), t0), FleetDecision::Wait);
        assert_eq!(c.warnings.total("move_of_halted_robot"), 1);
        assert_eq!(c.poll(t0 + 250 * MS), FleetDecision::Resend(vec![0]));
        let d = c.on_move(0, mv(1, MoveMsg::LEFT), t0);
        assert_eq!(d, FleetDecision::Step { targets: false });
        assert_eq!(c.step(), 2);
        assert_eq!(c.world().robots()[1], stays, "a halted robot stands still");
        // Its halt again changes nothing; MISSION_COMPLETE of a robot stops the fleet.
        let again = c.on_beacon(Some(1), &beacon(Beacon::OPERATOR_HALT), t0);
        assert_eq!(again, FleetDecision::Wait);
        assert_eq!(
            c.on_beacon(Some(0), &beacon(Beacon::MISSION_COMPLETE), t0),
            FleetDecision::Stop(StopReason::MissionComplete)
        );
    }

    #[test]
    fn a_halt_on_the_fleets_beacon_topic_stops_every_robot() {
        let mut c = two_robots(rules());
        let t0 = Instant::now();
        c.start(t0);
        assert_eq!(
            c.on_beacon(None, &beacon(Beacon::SENSOR_TIMEOUT), t0),
            FleetDecision::Wait
        );
        assert_eq!(
            c.on_beacon(None, &beacon(Beacon::OPERATOR_HALT), t0),
            FleetDecision::Stop(StopReason::OperatorHalt)
        );
    }
}
