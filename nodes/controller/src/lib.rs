//! kohonav_controller: the learner side of the step protocol (docs/protocol.md). It joins each
//! step's three readings, gives the learner the outcome of its last move, chooses a move with
//! an [`AnyPolicy`] and publishes it; it raises the beacons (MISSION_COMPLETE, STUCK,
//! SENSOR_TIMEOUT, FAULT) and obeys OPERATOR_HALT. The step logic is in [`core`].

pub mod core;

use std::path::PathBuf;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::Parser;
use futures::StreamExt;
use kohonav_msgs::{Beacon, Move as MoveMsg, Outcome as OutcomeMsg, SensorReading};
use kohonav_node::beacons::BeaconReaders;
use kohonav_node::convert::move_msg;
use kohonav_node::params::{IntRange, POSITIVE_SECS, SECS};
use kohonav_node::peers::{Peer, PeerWatch};
use kohonav_node::shell::{self, StopReason, secs};
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{
    DdsArgs, DdsConfig, Parameters, RenewingPublisher, RosNode, WarnTotals, fsutil, topics,
};
use kohonav_protocol::beacon::{self, Reason};
use learners::kohonen::ReadingPreset;
use learners::{AnyPolicy, KohonenParams, PolicyKind, PolicyParams, PolicySpec, RuleSet};
use ros2_client::{MessageInfo, Publisher, ReadResult, Subscription};
use serde::Serialize;
use sim_world::rng::robot_seed;
use sim_world::{Move, RunSeeds};

use crate::core::{Core, Halt, ReadingEffect};

const NODE: &str = "controller";

/// `--robot`: robot r1 .. r`MAX_ROBOTS` of a fleet.
pub const ROBOT: IntRange = IntRange::new(1, sim_world::MAX_ROBOTS as i64);

/// The binary's name: the start of its log and error lines.
pub const BINARY: &str = "kohonav_controller";

fn parse_policy(s: &str) -> Result<PolicySpec, String> {
    s.parse::<PolicySpec>().map_err(|e| match e {
        learners::Error::UnknownPolicy(_) => {
            format!(
                "unknown policy {s:?}; expected {} or rules:FILE",
                PolicyKind::names()
            )
        }
        e => e.to_string(),
    })
}

fn parse_reading(s: &str) -> Result<ReadingPreset, String> {
    s.parse::<ReadingPreset>().map_err(|e| e.to_string())
}

#[derive(Debug, Parser)]
#[command(
    name = "kohonav_controller",
    version,
    allow_negative_numbers = true,
    about = "The learning controller of the kohonav node stack (docs/protocol.md)"
)]
pub struct Args {
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Seed: the policy is seeded as run 0 of `kohonav experiment --seed S`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot rK of a fleet (`kohonav run --robots N`): the learner's seed is robot K's,
    /// robot_seed(run 0's policy seed, K - 1) (docs/algorithm.md); 1: a lone robot's.
    #[arg(long, value_name = "K", default_value_t = 1, add = ROBOT)]
    pub robot: u32,
    /// kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed or rules:FILE (rules read
    /// from a network by `kohonav network rules`) [default: kohonen, or the policy of the
    /// --resume state].
    #[arg(long, value_parser = parse_policy)]
    pub policy: Option<PolicySpec>,
    /// The Kohonen learner's reading of the paper (docs/algorithm.md): corrected or spec.
    /// A --resume state keeps the reading it was saved with.
    #[arg(long, value_parser = parse_reading, default_value = "corrected")]
    pub reading: ReadingPreset,
    /// Raise STUCK and halt after this many steps without a capture (0: never).
    #[arg(long, value_name = "N", default_value_t = 20_000)]
    pub stuck_steps: u64,
    /// Raise SENSOR_TIMEOUT after this many seconds without a reading.
    #[arg(long, value_name = "SECS", default_value_t = 2.0, add = POSITIVE_SECS)]
    pub sensor_timeout: f64,
    /// Save the learned state to --state every N moves (0: only at exit). A save is written and
    /// synced before the next move, so a crash loses at most N moves of learning.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub save_every: u64,
    /// Learned-state file, written atomically every --save-every moves and at exit.
    #[arg(long, value_name = "FILE")]
    pub state: Option<PathBuf>,
    /// Start from the learned state in --state (and at the driver's current step).
    #[arg(long, requires = "state")]
    pub resume: bool,
    /// Also write the summary as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Seconds to stay up after raising a halting beacon, so that it is delivered.
    #[arg(long, value_name = "SECS", default_value_t = 1.0, add = SECS)]
    pub linger: f64,
    /// Before following a driver, wait (up to 10 s) until the move topic has N matched
    /// subscribers, e.g. 2 for a simulator and a recorder (0: do not wait).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub wait_for_subscribers: u64,
    /// TEST ONLY (tests/tests/crash.rs): before each save's rename, once its `.tmp` is written
    /// and synced, log that and pause this long, so a test's kill certainly lands mid-save.
    #[arg(long, value_name = "SECS", hide = true)]
    pub test_pause_before_rename: Option<f64>,
}

impl kohonav_node::shell::NodeArgs for Args {
    fn dds_mut(&mut self) -> &mut DdsArgs {
        &mut self.dds
    }
}

/// Everything a controller run needs.
#[derive(Debug, Clone)]
pub struct Config {
    pub dds: DdsConfig,
    pub seed: u64,
    /// Robot rK of a fleet (1: a lone robot).
    pub robot: u32,
    /// None: kohonen, or the resumed state's policy.
    pub policy: Option<PolicyKind>,
    pub params: PolicyParams,
    pub stuck_steps: u64,
    pub sensor_timeout: Duration,
    pub save_every: u64,
    pub state: Option<PathBuf>,
    pub resume: bool,
    pub summary: Option<PathBuf>,
    pub linger: Duration,
    pub wait_for_subscribers: u64,
    /// Test only: a pause between each save's complete `.tmp` and its rename.
    pub test_pause_before_rename: Option<Duration>,
    /// The options as ROS parameters (see [`Config::parameters`]).
    pub parameters: Parameters,
}

impl Config {
    /// The configuration the command line gives (its defaults are clap's). Reads the rules
    /// file of `--policy rules:FILE`.
    pub fn from_args(args: Args) -> anyhow::Result<Config> {
        let sensor_timeout = secs("sensor-timeout", args.sensor_timeout)?;
        let rules = match &args.policy {
            Some(PolicySpec::Rules(path)) => {
                let text = std::fs::read_to_string(path).with_context(|| {
                    format!("--policy rules: reading the rules file {}", path.display())
                })?;
                Some(
                    RuleSet::parse(&text)
                        .with_context(|| format!("--policy rules: in {}", path.display()))?,
                )
            }
            _ => None,
        };
        Ok(Config {
            dds: args.dds.resolve()?,
            seed: args.seed,
            robot: args.robot,
            policy: args.policy.as_ref().map(PolicySpec::kind),
            params: PolicyParams {
                kohonen: KohonenParams::preset(args.reading),
                rules,
                ..PolicyParams::default()
            },
            stuck_steps: args.stuck_steps,
            sensor_timeout,
            save_every: args.save_every,
            state: args.state,
            resume: args.resume,
            summary: args.summary,
            linger: secs("linger", args.linger)?,
            wait_for_subscribers: args.wait_for_subscribers,
            test_pause_before_rename: args
                .test_pause_before_rename
                .map(|v| secs("test-pause-before-rename", v))
                .transpose()?,
            parameters: args.dds.parameters,
        })
    }

    /// Checks everything and builds (or loads) the policy, before any DDS traffic.
    pub fn validate(&self) -> anyhow::Result<AnyPolicy> {
        self.dds.validate()?;
        if let Some(p) = &self.summary {
            fsutil::check_writable_location(p).context("--summary")?;
        }
        self.params.validate()?;
        if self.resume {
            let Some(path) = &self.state else {
                bail!("--resume needs --state FILE");
            };
            return learners::state::load(path, self.policy).context("--resume");
        }
        if let Some(p) = &self.state {
            fsutil::check_writable_location(p).context("--state")?;
        }
        let kind = self.policy.unwrap_or(PolicyKind::Kohonen);
        Ok(AnyPolicy::new(kind, &self.params, self.policy_seed())?)
    }

    /// The learner's seed: run 0's policy seed of `--seed`, robot `--robot`'s own
    /// (`robot_seed(policy, K - 1)`, the seed `kohonav run --robots N` gives robot rK).
    pub fn policy_seed(&self) -> u64 {
        let k = self.robot.saturating_sub(1) as usize;
        robot_seed(RunSeeds::new(self.seed, 0).policy, k)
    }

    /// Every option as a read-only ROS parameter, with the values the run uses: `policy` and
    /// `reading` are a resumed state's, if any.
    pub fn parameters(&self, policy: &str, reading: &str) -> Parameters {
        self.dds
            .parameters(self.parameters.clone())
            .derived("policy", policy)
            .derived("reading", reading)
    }
}

/// What a controller run did.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub policy: PolicyKind,
    /// The Kohonen learner's reading (docs/algorithm.md), "-" for the other policies.
    pub reading: &'static str,
    pub seed: u64,
    pub resumed: bool,
    /// Moves published (not counting re-sends).
    pub acts: u64,
    pub outcomes_applied: u64,
    pub captures: u64,
    pub collisions: u64,
    /// The driver's step at which the controller first followed it.
    pub first_step: Option<u64>,
    pub last_step: u64,
    /// Times it (re)synced to the driver's step numbers.
    pub syncs: u64,
    pub sensor_timeouts: u64,
    /// Beacons raised, in order (reason names).
    pub beacons: Vec<&'static str>,
    pub state_saves: u64,
    pub messages: WarnTotals,
    pub stop_reason: StopReason,
    pub elapsed_s: f64,
}

impl shell::Summary for Summary {
    fn text(&self) -> String {
        format!(
            "controller stopped ({}) after {} moves (steps {}..={}), {} captures, beacons [{}], {} state saves",
            self.stop_reason.as_str(),
            self.acts,
            self.first_step.unwrap_or(0),
            self.last_step,
            self.captures,
            self.beacons.join(", "),
            self.state_saves
        )
    }
}

/// Periodic state saves. Each save (write, fsync, rename, fsync of the directory) is awaited
/// before the next move, so a `kill -9` loses at most `every - 1` moves of learning: a save
/// running in the background while moves go on cannot keep that bound when fsync is slow
/// (seen: up to 76 ms, i.e. hundreds of lockstep steps). The file I/O runs on a blocking
/// thread so the DDS tasks keep running meanwhile.
struct Saver {
    /// The node's name, for the log lines.
    name: String,
    path: Option<PathBuf>,
    every: u64,
    acts_since: u64,
    saves: u64,
    /// Longest save so far (reported at exit: it is what a save costs a step).
    longest: Duration,
    /// Test only: pause before each rename (`--test-pause-before-rename`).
    pause_before_rename: Option<Duration>,
}

impl Saver {
    fn new(
        name: &str,
        path: Option<PathBuf>,
        every: u64,
        pause_before_rename: Option<Duration>,
    ) -> Saver {
        Saver {
            name: name.to_string(),
            path,
            every,
            acts_since: 0,
            saves: 0,
            longest: Duration::ZERO,
            pause_before_rename,
        }
    }

    async fn write(&mut self, policy: &AnyPolicy) -> anyhow::Result<()> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        let t0 = Instant::now();
        let bytes = learners::state::to_bytes(policy);
        let p = path.clone();
        let pause = self.pause_before_rename;
        let steps = learner_steps(policy);
        let name = self.name.clone();
        tokio::task::spawn_blocking(move || {
            fsutil::atomic_write_with(&p, &bytes, || {
                if let Some(pause) = pause {
                    log::warn!(
                        "{name}: test pause before the rename: {} holds the save of {steps} \
                         learner steps; renaming in {:.1} s",
                        fsutil::tmp_path(&p).display(),
                        pause.as_secs_f64()
                    );
                    std::thread::sleep(pause);
                }
            })
        })
        .await
        .context("state save task")?
        .with_context(|| format!("saving the learned state to {}", path.display()))?;
        self.saves += 1;
        self.longest = self.longest.max(t0.elapsed());
        Ok(())
    }

    /// Saves if `every` moves were made since the last save. A failed save is a counted,
    /// rate-limited warning (the run goes on; the next save tries again).
    async fn maybe_save(&mut self, policy: &AnyPolicy, warnings: &mut kohonav_node::Warnings) {
        if self.path.is_none() || self.every == 0 || self.acts_since < self.every {
            return;
        }
        self.acts_since = 0;
        if let Err(e) = self.write(policy).await {
            warnings.warn("save_failed", format!("{e:#}"));
        }
    }

    /// The exit save: the final state.
    async fn finish(&mut self, policy: &AnyPolicy) -> anyhow::Result<()> {
        self.write(policy).await?;
        if let Some(path) = &self.path {
            log::info!(
                "{}: learned state saved to {} ({} saves, longest {:.1} ms)",
                self.name,
                path.display(),
                self.saves,
                self.longest.as_secs_f64() * 1e3
            );
        }
        Ok(())
    }
}

async fn publish_beacon(
    name: &str,
    publisher: &Publisher<Beacon>,
    beacons: &mut Vec<&'static str>,
    reason: u8,
    step: u64,
    detail: String,
) {
    log::info!(
        "{name}: raising {} at step {step}: {detail}",
        beacon::name(reason).unwrap_or("UNKNOWN")
    );
    beacons.push(beacon::key(reason).unwrap_or("unknown"));
    let b = Beacon {
        header: kohonav_node::header(""),
        step,
        reason,
        detail,
    };
    if let Err(e) = publisher.async_publish(b).await {
        log::error!("{name}: publishing a beacon failed: {e}");
    }
}

/// The Kohonen learner's steps ("-" for the other policies), for the test pause's log line.
fn learner_steps(policy: &AnyPolicy) -> String {
    match policy {
        AnyPolicy::Kohonen(k) => k.steps().to_string(),
        _ => "-".into(),
    }
}

/// The Kohonen reading the policy runs ("custom" for none of the presets, "-" for the other
/// policies): that of the --resume state when resuming.
fn reading_of(policy: &AnyPolicy) -> &'static str {
    match policy {
        AnyPolicy::Kohonen(k) => k.params().preset_name().unwrap_or("custom"),
        _ => "-",
    }
}

/// Validates `config` (before any DDS traffic), then runs the controller until it halts;
/// prints the summary and writes it to `config.summary`. [`shell::main`] runs it.
pub async fn run(config: Config, mut shutdown: Shutdown) -> anyhow::Result<Summary> {
    let policy = config.validate()?;
    let kind = policy.kind();
    let reading = reading_of(&policy);
    let (pubs, subs) = open(&config, kind, reading)?;
    let mut peers = pubs.node.peer_watch();
    // A driver writes all four; one line names those that have no writer.
    let mut needed: Vec<String> = topics::SENSORS
        .iter()
        .map(|t| pubs.node.resolve(t.path))
        .collect();
    needed.push(pubs.node.resolve(topics::OUTCOME.path));
    peers.need(
        needed,
        Peer::Publisher,
        "a driver, the simulator or a robot",
        Instant::now(),
    );
    if config.wait_for_subscribers > 0 {
        let wanted = usize::try_from(config.wait_for_subscribers).unwrap_or(usize::MAX);
        let counts = || vec![(pubs.moves.subscription_count(&pubs.node), wanted)];
        if !kohonav_node::wait_for_subscribers(counts, &pubs.node, &mut peers).await {
            log::warn!(
                "{}: --wait-for-subscribers {wanted}: the move topic does not have them after {} s; starting anyway",
                pubs.node.name(),
                kohonav_node::SUBSCRIBER_WAIT.as_secs()
            );
        }
    }
    log::info!(
        "{}: policy {kind}{}, stuck after {} steps, sensor timeout {:?}",
        pubs.node.name(),
        if config.resume {
            format!(
                " resumed from {}",
                config.state.as_ref().expect("validated").display()
            )
        } else {
            match config.robot {
                1 => format!(", seed {}", config.seed),
                k => format!(", seed {} as robot r{k}", config.seed),
            }
        },
        config.stuck_steps,
        config.sensor_timeout
    );
    let mut core = Core::new(policy, config.stuck_steps);
    core.set_name(pubs.node.name());
    let mut steps = Steps {
        core,
        saver: Saver::new(
            pubs.node.name(),
            config.state.clone(),
            config.save_every,
            config.test_pause_before_rename,
        ),
        pubs,
        peers,
        beacons: Vec::new(),
        sensor_timeouts: 0,
        last_fresh: None,
        last_tick: None,
        timed_out: false,
        last_resend: None,
    };
    let start = Instant::now();
    let stop = steps
        .follow(&subs, &mut shutdown, config.sensor_timeout)
        .await;
    let summary = steps
        .finish(subs, stop, &mut shutdown, &config, start)
        .await?;
    shell::report(&summary, config.summary.as_deref())?;
    Ok(summary)
}

/// The controller's writers, on its node.
struct Pubs {
    node: RosNode,
    // Renewing: a killed simulator or recorder would stall it 8192 moves later until its lease ends.
    moves: RenewingPublisher<MoveMsg>,
    beacon: Publisher<Beacon>,
}

/// The controller's readers.
struct Subs {
    sensors: [Subscription<SensorReading>; topics::SENSOR_COUNT],
    outcome: Subscription<OutcomeMsg>,
    beacon: BeaconReaders,
}

fn open(config: &Config, kind: PolicyKind, reading: &str) -> anyhow::Result<(Pubs, Subs)> {
    let mut node = RosNode::new(&config.dds, NODE, config.parameters(kind.name(), reading))
        .context("creating the controller node")?;
    let moves = RenewingPublisher::new(&mut node, &topics::CMD_MOVE)?;
    let beacon = node.publisher(&topics::BEACON)?;
    let subs = Subs {
        sensors: node.subscriptions(&topics::SENSORS)?,
        outcome: node.subscription(&topics::OUTCOME)?,
        beacon: BeaconReaders::new(&mut node)?,
    };
    Ok((
        Pubs {
            node,
            moves,
            beacon,
        },
        subs,
    ))
}

/// One message (or tick) the step loop takes in.
enum Event {
    Beacon(ReadResult<(Beacon, MessageInfo)>),
    Outcome(ReadResult<(OutcomeMsg, MessageInfo)>),
    Reading(usize, ReadResult<(SensorReading, MessageInfo)>),
    /// Time to check for a sensor timeout.
    Tick,
}

/// The controller while it follows the driver: the step logic ([`Core`]), the saves, the
/// writers and what the summary counts besides the core.
struct Steps {
    core: Core,
    saver: Saver,
    pubs: Pubs,
    /// Says when the sensors or the outcome have no writer.
    peers: PeerWatch,
    /// Beacons raised, in order (reason names).
    beacons: Vec<&'static str>,
    sensor_timeouts: u64,
    /// Armed by the first reading: no timeout before a driver has ever been seen.
    last_fresh: Option<Instant>,
    /// When the sensor timeout was last checked (every tick of the loop).
    last_tick: Option<Instant>,
    timed_out: bool,
    last_resend: Option<Instant>,
}

impl Steps {
    /// Follows the driver's steps until a stop: the messages in, the moves and beacons out.
    async fn follow(
        &mut self,
        subs: &Subs,
        shutdown: &mut Shutdown,
        sensor_timeout: Duration,
    ) -> StopReason {
        // Every sensor's readings as one stream of (sensor index, reading).
        let mut readings = futures::stream::select_all(
            subs.sensors
                .iter()
                .enumerate()
                .map(|(i, s)| Box::pin(s.async_stream().map(move |r| (i, r)))),
        );
        let mut outcomes = pin!(subs.outcome.async_stream());
        let mut beacon_in = pin!(subs.beacon.stream());
        let tick =
            (sensor_timeout / 10).clamp(Duration::from_millis(10), Duration::from_millis(100));
        let mut house = tokio::time::interval(tick);
        house.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            let event = tokio::select! {
                biased;
                sig = shutdown.recv() => {
                    log::info!("{}: {sig}, stopping", self.pubs.node.name());
                    return StopReason::from_signal(sig);
                }
                Some(r) = beacon_in.next() => Event::Beacon(r),
                Some(r) = outcomes.next() => Event::Outcome(r),
                Some((i, r)) = readings.next() => Event::Reading(i, r),
                _ = house.tick() => Event::Tick,
            };
            if let Some(stop) = self.on_event(event, sensor_timeout).await {
                return stop;
            }
        }
    }

    /// Takes in one event, then moves if the step is complete.
    async fn on_event(&mut self, event: Event, sensor_timeout: Duration) -> Option<StopReason> {
        let mut halt: Option<Halt> = None;
        match event {
            Event::Beacon(Ok((b, _))) if b.reason == Beacon::OPERATOR_HALT => {
                let name = self.pubs.node.name();
                log::info!(
                    "{name}: {} ({:?}); no more moves",
                    Reason::OperatorHalt.name(),
                    b.detail
                );
                return Some(StopReason::OperatorHalt);
            }
            Event::Beacon(Ok(_)) => {}
            Event::Beacon(Err(e)) => {
                self.core.warnings.warn("undecodable_beacon", e);
            }
            Event::Outcome(Ok((o, _))) => halt = self.core.on_outcome(&o),
            Event::Outcome(Err(e)) => {
                self.core.warnings.warn("undecodable_outcome", e);
            }
            Event::Reading(_, Err(e)) => {
                self.core.warnings.warn("undecodable_reading", e);
            }
            Event::Reading(sensor, Ok((msg, _))) => self.on_reading(sensor, &msg),
            Event::Tick => {
                self.peers.check(self.pubs.node.node());
                self.check_sensor_timeout(sensor_timeout).await;
            }
        }
        if let Some(Halt::MissionComplete { step }) = halt {
            let detail = format!("every target captured (outcome of step {step})");
            self.beacon(Beacon::MISSION_COMPLETE, step, detail).await;
            return Some(StopReason::MissionComplete);
        }
        if !self.core.ready() {
            return None;
        }
        let (policy, warnings) = self.core.policy_and_warnings();
        self.saver.maybe_save(policy, warnings).await;
        match self.core.act() {
            Some(Ok((step, mv))) => {
                self.saver.acts_since += 1;
                self.publish_move(step, mv);
            }
            Some(Err(Halt::Stuck { step, steps })) => {
                let detail = format!("no capture for {steps} steps (at step {step})");
                self.beacon(Beacon::STUCK, self.core.last_step(), detail)
                    .await;
                return Some(StopReason::Stuck);
            }
            Some(Err(Halt::MissionComplete { .. })) | None => {}
        }
        None
    }

    fn on_reading(&mut self, sensor: usize, msg: &SensorReading) {
        let effect = self.core.on_reading(sensor, msg);
        if effect != ReadingEffect::Dropped {
            self.last_fresh = Some(Instant::now());
            if self.timed_out {
                self.timed_out = false;
                log::info!(
                    "{}: readings are back (step {}); carrying on",
                    self.pubs.node.name(),
                    msg.step
                );
            }
        }
        if let ReadingEffect::Resend { step, mv } = effect
            && self
                .last_resend
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(50))
        {
            self.last_resend = Some(Instant::now());
            self.core.warnings.count("move_resent");
            self.publish_move(step, mv);
        }
    }

    /// Raises SENSOR_TIMEOUT once the readings have stopped for `timeout`. A time in which the
    /// controller itself did not run (a check later than `timeout` after the last one: the
    /// process was stopped, e.g. SIGSTOP, or suspended) is not silence of the sensors: the
    /// readings get a fresh `timeout` from then (docs/protocol.md).
    async fn check_sensor_timeout(&mut self, timeout: Duration) {
        let now = Instant::now();
        if self.last_tick.is_some_and(|t| now - t > timeout)
            && let Some(fresh) = &mut self.last_fresh
        {
            *fresh = now;
        }
        self.last_tick = Some(now);
        if let Some(t) = self.last_fresh
            && !self.timed_out
            && t.elapsed() >= timeout
        {
            self.timed_out = true;
            self.sensor_timeouts += 1;
            self.core.unsync();
            let detail = format!("no sensor reading for {:.1} s", t.elapsed().as_secs_f64());
            self.beacon(Beacon::SENSOR_TIMEOUT, self.core.last_step(), detail)
                .await;
        }
    }

    fn publish_move(&mut self, step: u64, mv: Move) {
        let msg = move_msg(mv, step, kohonav_node::now());
        let Pubs { node, moves, .. } = &mut self.pubs;
        moves.publish(node, msg, &mut self.core.warnings);
    }

    async fn beacon(&mut self, reason: u8, step: u64, detail: String) {
        let name = self.pubs.node.name();
        publish_beacon(
            name,
            &self.pubs.beacon,
            &mut self.beacons,
            reason,
            step,
            detail,
        )
        .await;
    }

    /// After the stop: lingers so a halting beacon is delivered, saves the final state (a
    /// failed save raises FAULT), tears DDS down and sums up.
    async fn finish(
        mut self,
        subs: Subs,
        stop: StopReason,
        shutdown: &mut Shutdown,
        config: &Config,
        start: Instant,
    ) -> anyhow::Result<Summary> {
        // A halting beacon must reach the others before this participant goes away.
        if matches!(stop, StopReason::MissionComplete | StopReason::Stuck)
            && !config.linger.is_zero()
        {
            tokio::select! {
                _ = tokio::time::sleep(config.linger) => {}
                _ = shutdown.recv() => {}
            }
        }
        let save = self.saver.finish(self.core.policy()).await;
        if let Err(e) = &save {
            let detail = format!("{e:#}");
            self.beacon(Beacon::FAULT, self.core.last_step(), detail)
                .await;
            tokio::time::sleep(config.linger.min(Duration::from_secs(1))).await;
        }
        let elapsed = start.elapsed().as_secs_f64();
        let Pubs {
            node,
            moves,
            beacon,
        } = self.pubs;
        drop((moves, beacon));
        drop(subs);
        node.shutdown(Duration::from_secs(2)).await;
        self.core.warnings.flush();
        save?;
        let core = &self.core;
        Ok(Summary {
            policy: core.policy().kind(),
            reading: reading_of(core.policy()),
            seed: config.seed,
            resumed: config.resume,
            acts: core.stats.acts,
            outcomes_applied: core.stats.outcomes_applied,
            captures: core.stats.captures,
            collisions: core.stats.collisions,
            first_step: core.stats.first_step,
            last_step: core.last_step(),
            syncs: core.stats.syncs,
            sensor_timeouts: self.sensor_timeouts,
            beacons: self.beacons,
            state_saves: self.saver.saves,
            messages: core.warnings.totals(),
            stop_reason: stop,
            elapsed_s: elapsed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_node::params::{Range, Value};

    /// The options as the node parses them (`--ros-args` and the range checks included).
    fn config(args: &[&str]) -> anyhow::Result<Config> {
        let argv = std::iter::once(BINARY).chain(args.iter().copied());
        Config::from_args(shell::try_parse_from::<Args>(NODE, argv)?)
    }

    #[test]
    fn every_option_is_a_described_parameter() {
        let p = config(&["--domain", "0"])
            .unwrap()
            .parameters("kohonen", "corrected");
        p.check_documented().unwrap();
        assert!(p.declared().all(|d| !d.description.is_empty()));
        // Test-only options are not parameters.
        assert!(p.value("test_pause_before_rename").is_none());
        let d = p.declaration("sensor_timeout").unwrap();
        assert_eq!(d.range, Some(Range::Float(POSITIVE_SECS)));
        // A resumed state's policy, not the option's.
        let p = config(&["--domain", "0", "--policy", "lion"])
            .unwrap()
            .parameters("fixed", "spec");
        assert_eq!(p.value("policy"), Some(&Value::from("fixed")));
        assert_eq!(p.value("reading"), Some(&Value::from("spec")));
    }

    #[test]
    fn the_defaults_are_claps() {
        let c = config(&["--domain", "0"]).unwrap();
        assert_eq!(c.dds, DdsConfig::local(0));
        assert_eq!((c.seed, c.policy, c.resume), (1, None, false));
        assert_eq!(c.robot, 1);
        assert_eq!(
            c.policy_seed(),
            RunSeeds::new(1, 0).policy,
            "a lone robot's"
        );
        assert_eq!((c.stuck_steps, c.save_every), (20_000, 1000));
        assert_eq!(c.sensor_timeout, Duration::from_secs(2));
        assert_eq!(c.linger, Duration::from_secs(1));
        assert_eq!(
            c.params.kohonen,
            KohonenParams::preset(ReadingPreset::Corrected)
        );
        assert_eq!(c.validate().unwrap().kind(), PolicyKind::Kohonen);
    }

    #[test]
    fn robot_k_is_seeded_as_robot_k_of_the_headless_fleet() {
        for (robot, kind) in [(1, "kohonen"), (2, "kohonen"), (3, "lion")] {
            let c = config(&[
                "--domain",
                "0",
                "--seed",
                "5",
                "--robot",
                &robot.to_string(),
                "--policy",
                kind,
            ])
            .unwrap();
            let k = robot as usize - 1;
            let seed = robot_seed(RunSeeds::new(5, 0).policy, k);
            assert_eq!(c.policy_seed(), seed);
            let kind: PolicyKind = kind.parse().unwrap();
            let want = AnyPolicy::new(kind, &c.params, seed).unwrap();
            assert_eq!(
                learners::state::to_bytes(&c.validate().unwrap()),
                learners::state::to_bytes(&want),
                "robot {robot}"
            );
        }
        let one = config(&["--domain", "0", "--seed", "5"]).unwrap();
        let two = config(&["--domain", "0", "--seed", "5", "--robot", "2"]).unwrap();
        assert_ne!(one.policy_seed(), two.policy_seed());
    }

    #[test]
    fn bad_options_are_refused_before_dds() {
        // Out of its range: a usage error, as clap's.
        for (args, needle) in [
            (
                &["--linger=-1"][..],
                "invalid value '-1' for '--linger <SECS>': must be in [0, 1000000]",
            ),
            (
                &["--seed", "18446744073709551615"][..],
                "invalid value '18446744073709551615' for '--seed <SEED>': must be in 0..=9223372036854775807",
            ),
            (
                &["--sensor-timeout", "0"][..],
                "invalid value '0' for '--sensor-timeout <SECS>': must be in (0, 1000000]",
            ),
            (
                &["--stuck-steps", "9223372036854775808"][..],
                "'--stuck-steps <N>'",
            ),
            (
                &["--robot", "0"][..],
                "invalid value '0' for '--robot <K>': must be in 1..=1024",
            ),
        ] {
            let e = config(args).unwrap_err();
            let e = e.downcast_ref::<shell::ParseError>().unwrap().to_string();
            assert!(e.contains(needle), "{args:?}: {e}");
        }
        let c = config(&["--domain", "0", "--summary", "/no/such/dir/s.json"]).unwrap();
        let e = format!("{:#}", c.validate().unwrap_err());
        assert!(e.contains("--summary"), "{e}");
        let dir = std::env::temp_dir().join(format!("controller_args_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let state = dir.join("lion.state");
        let lion = AnyPolicy::new(PolicyKind::Lion, &PolicyParams::default(), 1).unwrap();
        std::fs::write(&state, learners::state::to_bytes(&lion)).unwrap();
        let s = state.to_str().unwrap();
        let c = config(&["--domain", "0", "--resume", "--state", s]).unwrap();
        assert_eq!(c.validate().unwrap().kind(), PolicyKind::Lion);
        let c = config(&[
            "--domain", "0", "--resume", "--state", s, "--policy", "fixed",
        ])
        .unwrap();
        let e = format!("{:#}", c.validate().unwrap_err());
        assert_eq!(e, format!("--resume: {s} holds a lion learner, not fixed"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
