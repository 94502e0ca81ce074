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
use kohonav_node::convert::move_msg;
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{
    DdsArgs, DdsConfig, RenewingPublisher, RosNode, WarnTotals, fsutil, qos, read_only_parameters,
    topics,
};
use kohonav_protocol::beacon::{self, Reason};
use learners::kohonen::ReadingPreset;
use learners::{AnyPolicy, KohonenParams, PolicyKind, PolicyParams, PolicySpec, RuleSet};
use ros2_client::{NodeOptions, ParameterValue, Publisher};
use serde::Serialize;
use sim_world::{Move, RunSeeds};

use crate::core::{Core, Halt, ReadingEffect};

const NODE: &str = "controller";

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
    about = "The learning controller of the kohonav node stack (docs/protocol.md)"
)]
pub struct Cli {
    #[command(flatten)]
    pub dds: DdsArgs,
    /// Seed: the policy is seeded as run 0 of `kohonav experiment --seed S`.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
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
    #[arg(long, value_name = "SECS", default_value_t = 2.0)]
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
    #[arg(long, value_name = "SECS", default_value_t = 1.0)]
    pub linger: f64,
    /// TEST ONLY (tests/tests/crash.rs): before each save's rename, once its `.tmp` is written
    /// and synced, log that and pause this long, so a test's kill certainly lands mid-save.
    #[arg(long, value_name = "SECS", hide = true)]
    pub test_pause_before_rename: Option<f64>,
}

fn secs(name: &str, v: f64) -> anyhow::Result<Duration> {
    kohonav_node::seconds_arg(name, v).map_err(anyhow::Error::msg)
}

impl Cli {
    pub fn into_config(self) -> anyhow::Result<Config> {
        let sensor_timeout = secs("sensor-timeout", self.sensor_timeout)?;
        let rules = match &self.policy {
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
            dds: self.dds.resolve()?,
            seed: self.seed,
            policy: self.policy.as_ref().map(PolicySpec::kind),
            params: PolicyParams {
                kohonen: KohonenParams::preset(self.reading),
                rules,
                ..PolicyParams::default()
            },
            stuck_steps: self.stuck_steps,
            sensor_timeout,
            save_every: self.save_every,
            state: self.state,
            resume: self.resume,
            summary: self.summary,
            linger: secs("linger", self.linger)?,
            test_pause_before_rename: self
                .test_pause_before_rename
                .map(|v| secs("test-pause-before-rename", v))
                .transpose()?,
        })
    }
}

/// Everything a controller run needs.
#[derive(Debug, Clone)]
pub struct Config {
    pub dds: DdsConfig,
    pub seed: u64,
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
    /// Test only: a pause between each save's complete `.tmp` and its rename.
    pub test_pause_before_rename: Option<Duration>,
}

impl Config {
    /// The command line's defaults.
    pub fn new(dds: DdsConfig, seed: u64) -> Config {
        Config {
            dds,
            seed,
            policy: None,
            params: PolicyParams::default(),
            stuck_steps: 20_000,
            sensor_timeout: Duration::from_secs(2),
            save_every: 1000,
            state: None,
            resume: false,
            summary: None,
            linger: Duration::from_secs(1),
            test_pause_before_rename: None,
        }
    }

    /// Checks everything and builds (or loads) the policy, before any DDS traffic.
    pub fn validate(&self) -> anyhow::Result<AnyPolicy> {
        self.dds.validate()?;
        if i64::try_from(self.seed).is_err() {
            bail!(
                "--seed {} is too large: it must fit a ROS integer parameter (at most {})",
                self.seed,
                i64::MAX
            );
        }
        if self.sensor_timeout.is_zero() {
            bail!("--sensor-timeout must be more than 0 s");
        }
        for (name, v) in [
            ("stuck-steps", self.stuck_steps),
            ("save-every", self.save_every),
        ] {
            if i64::try_from(v).is_err() {
                bail!("--{name} is too large");
            }
        }
        if let Some(p) = &self.summary {
            fsutil::check_writable_location(p).context("--summary")?;
        }
        self.params.validate()?;
        if self.resume {
            let Some(path) = &self.state else {
                bail!("--resume needs --state FILE");
            };
            let bytes = std::fs::read(path).with_context(|| {
                format!("--resume: cannot read the state file {}", path.display())
            })?;
            let policy = learners::state::from_bytes(&bytes).with_context(|| {
                format!("--resume: {} is not a usable learner state", path.display())
            })?;
            if let Some(kind) = self.policy
                && kind != policy.kind()
            {
                bail!(
                    "--resume: {} holds a {} policy, but --policy {kind} was given",
                    path.display(),
                    policy.kind()
                );
            }
            return Ok(policy);
        }
        if let Some(p) = &self.state {
            fsutil::check_writable_location(p).context("--state")?;
        }
        let kind = self.policy.unwrap_or(PolicyKind::Kohonen);
        Ok(AnyPolicy::new(
            kind,
            &self.params,
            RunSeeds::new(self.seed, 0).policy,
        )?)
    }

    fn parameters(&self, kind: PolicyKind, reading: &str) -> NodeOptions {
        let int = |v: u64| ParameterValue::Integer(i64::try_from(v).unwrap_or(i64::MAX));
        let state = self
            .state
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        read_only_parameters(
            NODE,
            vec![
                ("seed", int(self.seed)),
                ("policy", ParameterValue::String(kind.name().into())),
                ("reading", ParameterValue::String(reading.into())),
                ("stuck_steps", int(self.stuck_steps)),
                (
                    "sensor_timeout",
                    ParameterValue::Double(self.sensor_timeout.as_secs_f64()),
                ),
                ("save_every", int(self.save_every)),
                ("state", ParameterValue::String(state)),
                ("resume", ParameterValue::Boolean(self.resume)),
            ],
        )
    }
}

/// Why the controller stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// It relayed MISSION_COMPLETE.
    MissionComplete,
    /// It raised STUCK.
    Stuck,
    /// Someone published OPERATOR_HALT.
    OperatorHalt,
    Sigint,
    Sigterm,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::MissionComplete => Reason::MissionComplete.key(),
            StopReason::Stuck => Reason::Stuck.key(),
            StopReason::OperatorHalt => Reason::OperatorHalt.key(),
            StopReason::Sigint => "sigint",
            StopReason::Sigterm => "sigterm",
        }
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

/// Periodic state saves. Each save (write, fsync, rename, fsync of the directory) is awaited
/// before the next move, so a `kill -9` loses at most `every - 1` moves of learning: a save
/// running in the background while moves go on cannot keep that bound when fsync is slow
/// (seen: up to 76 ms, i.e. hundreds of lockstep steps). The file I/O runs on a blocking
/// thread so the DDS tasks keep running meanwhile.
struct Saver {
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
    fn new(path: Option<PathBuf>, every: u64, pause_before_rename: Option<Duration>) -> Saver {
        Saver {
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
        tokio::task::spawn_blocking(move || {
            fsutil::atomic_write_with(&p, &bytes, || {
                if let Some(pause) = pause {
                    log::warn!(
                        "controller: test pause before the rename: {} holds the save of {steps} \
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
                "controller: learned state saved to {} ({} saves, longest {:.1} ms)",
                path.display(),
                self.saves,
                self.longest.as_secs_f64() * 1e3
            );
        }
        Ok(())
    }
}

async fn publish_beacon(
    publisher: &Publisher<Beacon>,
    beacons: &mut Vec<&'static str>,
    reason: u8,
    step: u64,
    detail: String,
) {
    log::info!(
        "controller: raising {} at step {step}: {detail}",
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
        log::error!("controller: publishing a beacon failed: {e}");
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

/// Validates `config`, then runs the controller until it halts; prints and writes the summary.
/// Builds its own tokio runtime.
pub fn run(config: Config) -> anyhow::Result<Summary> {
    let policy = config.validate()?;
    let rt = kohonav_node::runtime().context("starting the tokio runtime")?;
    rt.block_on(run_policy(config, policy))
}

/// [`run`] inside a running tokio runtime.
pub async fn run_async(config: Config) -> anyhow::Result<Summary> {
    let policy = config.validate()?;
    run_policy(config, policy).await
}

async fn run_policy(config: Config, policy: AnyPolicy) -> anyhow::Result<Summary> {
    let kind = policy.kind();
    let reading = reading_of(&policy);
    let mut shutdown = Shutdown::install()?;
    let mut node = RosNode::new(&config.dds, NODE, config.parameters(kind, reading))
        .context("creating the controller node")?;
    let step_qos = qos::step();
    // Renewing: a killed simulator or recorder would stall it 8192 moves later until its lease ends.
    let mut move_pub =
        RenewingPublisher::<MoveMsg>::new(&mut node, topics::CMD_MOVE, step_qos.clone())?;
    let beacon_pub = node.publisher::<Beacon>(topics::BEACON, qos::latched())?;
    let sensor_subs = [
        node.subscription::<SensorReading>(topics::SENSOR_LEFT, step_qos.clone())?,
        node.subscription::<SensorReading>(topics::SENSOR_AHEAD, step_qos.clone())?,
        node.subscription::<SensorReading>(topics::SENSOR_RIGHT, step_qos.clone())?,
    ];
    let outcome_sub = node.subscription::<OutcomeMsg>(topics::OUTCOME, step_qos)?;
    let beacon_sub = node.subscription::<Beacon>(topics::BEACON, qos::latched())?;
    log::info!(
        "{}: policy {kind}{}, stuck after {} steps, sensor timeout {:?}",
        node.name(),
        if config.resume {
            format!(
                " resumed from {}",
                config.state.as_ref().expect("validated").display()
            )
        } else {
            format!(", seed {}", config.seed)
        },
        config.stuck_steps,
        config.sensor_timeout
    );

    let mut core = Core::new(policy, config.stuck_steps);
    let mut saver = Saver::new(
        config.state.clone(),
        config.save_every,
        config.test_pause_before_rename,
    );
    let mut beacons: Vec<&'static str> = Vec::new();
    let mut sensor_timeouts = 0u64;
    let start = Instant::now();

    let stop = {
        let [s0, s1, s2] = &sensor_subs;
        let mut left = pin!(s0.async_stream());
        let mut ahead = pin!(s1.async_stream());
        let mut right = pin!(s2.async_stream());
        let mut outcomes = pin!(outcome_sub.async_stream());
        let mut beacon_in = pin!(beacon_sub.async_stream());
        let tick = (config.sensor_timeout / 10)
            .clamp(Duration::from_millis(10), Duration::from_millis(100));
        let mut house = tokio::time::interval(tick);
        house.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        // Armed by the first reading: no timeout before a driver has ever been seen.
        let mut last_fresh: Option<Instant> = None;
        let mut timed_out = false;
        let mut last_resend: Option<Instant> = None;

        loop {
            let mut reading: Option<(
                usize,
                ros2_client::ReadResult<(SensorReading, ros2_client::MessageInfo)>,
            )> = None;
            let mut halt: Option<Halt> = None;
            tokio::select! {
                biased;
                sig = shutdown.recv() => {
                    log::info!("{}: {sig}, stopping", node.name());
                    break if sig == "SIGINT" { StopReason::Sigint } else { StopReason::Sigterm };
                }
                Some(r) = beacon_in.next() => match r {
                    Ok((b, _)) if b.reason == Beacon::OPERATOR_HALT => {
                        log::info!("{}: {} ({:?}); no more moves", node.name(), Reason::OperatorHalt.name(), b.detail);
                        break StopReason::OperatorHalt;
                    }
                    Ok(_) => {}
                    Err(e) => { core.warnings.warn("undecodable_beacon", e); }
                },
                Some(r) = outcomes.next() => match r {
                    Ok((o, _)) => halt = core.on_outcome(&o),
                    Err(e) => { core.warnings.warn("undecodable_outcome", e); }
                },
                Some(r) = left.next() => reading = Some((0, r)),
                Some(r) = ahead.next() => reading = Some((1, r)),
                Some(r) = right.next() => reading = Some((2, r)),
                _ = house.tick() => {
                    if let Some(t) = last_fresh
                        && !timed_out
                        && t.elapsed() >= config.sensor_timeout
                    {
                        timed_out = true;
                        sensor_timeouts += 1;
                        core.unsync();
                        let detail = format!(
                            "no sensor reading for {:.1} s",
                            t.elapsed().as_secs_f64()
                        );
                        publish_beacon(&beacon_pub, &mut beacons, Beacon::SENSOR_TIMEOUT, core.last_step(), detail).await;
                    }
                }
            }
            if let Some((sensor, r)) = reading {
                match r {
                    Err(e) => {
                        core.warnings.warn("undecodable_reading", e);
                    }
                    Ok((msg, _)) => {
                        let effect = core.on_reading(sensor, &msg);
                        if effect != ReadingEffect::Dropped {
                            last_fresh = Some(Instant::now());
                            if timed_out {
                                timed_out = false;
                                log::info!(
                                    "{}: readings are back (step {}); carrying on",
                                    node.name(),
                                    msg.step
                                );
                            }
                        }
                        if let ReadingEffect::Resend { step, mv } = effect
                            && last_resend.is_none_or(|t| t.elapsed() >= Duration::from_millis(50))
                        {
                            last_resend = Some(Instant::now());
                            core.warnings.count("move_resent");
                            publish_move(&mut move_pub, &mut node, &mut core, step, mv);
                        }
                    }
                }
            }
            if let Some(Halt::MissionComplete { step }) = halt {
                publish_beacon(
                    &beacon_pub,
                    &mut beacons,
                    Beacon::MISSION_COMPLETE,
                    step,
                    format!("every target captured (outcome of step {step})"),
                )
                .await;
                break StopReason::MissionComplete;
            }
            if core.ready() {
                let (policy, warnings) = core.policy_and_warnings();
                saver.maybe_save(policy, warnings).await;
                match core.act() {
                    Some(Ok((step, mv))) => {
                        saver.acts_since += 1;
                        publish_move(&mut move_pub, &mut node, &mut core, step, mv);
                    }
                    Some(Err(Halt::Stuck { step, steps })) => {
                        publish_beacon(
                            &beacon_pub,
                            &mut beacons,
                            Beacon::STUCK,
                            core.last_step(),
                            format!("no capture for {steps} steps (at step {step})"),
                        )
                        .await;
                        break StopReason::Stuck;
                    }
                    Some(Err(Halt::MissionComplete { .. })) | None => {}
                }
            }
        }
    };

    // A halting beacon must reach the others before this participant goes away.
    if matches!(stop, StopReason::MissionComplete | StopReason::Stuck) && !config.linger.is_zero() {
        tokio::select! {
            _ = tokio::time::sleep(config.linger) => {}
            _ = shutdown.recv() => {}
        }
    }
    let save = saver.finish(core.policy()).await;
    if let Err(e) = &save {
        let detail = format!("{e:#}");
        publish_beacon(
            &beacon_pub,
            &mut beacons,
            Beacon::FAULT,
            core.last_step(),
            detail,
        )
        .await;
        tokio::time::sleep(config.linger.min(Duration::from_secs(1))).await;
    }
    let elapsed = start.elapsed().as_secs_f64();
    drop((move_pub, beacon_pub));
    drop(sensor_subs);
    drop((outcome_sub, beacon_sub));
    node.shutdown(Duration::from_secs(2)).await;
    core.warnings.flush();
    save?;

    let summary = Summary {
        policy: kind,
        reading,
        seed: config.seed,
        resumed: config.resume,
        acts: core.stats.acts,
        outcomes_applied: core.stats.outcomes_applied,
        captures: core.stats.captures,
        collisions: core.stats.collisions,
        first_step: core.stats.first_step,
        last_step: core.last_step(),
        syncs: core.stats.syncs,
        sensor_timeouts,
        beacons,
        state_saves: saver.saves,
        messages: core.warnings.totals(),
        stop_reason: stop,
        elapsed_s: elapsed,
    };
    eprintln!(
        "controller stopped ({}) after {} moves (steps {}..={}), {} captures, beacons [{}], {} state saves",
        stop.as_str(),
        summary.acts,
        summary.first_step.unwrap_or(0),
        summary.last_step,
        summary.captures,
        summary.beacons.join(", "),
        summary.state_saves
    );
    if let Some(path) = &config.summary {
        let json = serde_json::to_vec_pretty(&summary).context("serialising the summary")?;
        fsutil::atomic_write(path, &json).context("writing the summary")?;
    }
    Ok(summary)
}

fn publish_move(
    publisher: &mut RenewingPublisher<MoveMsg>,
    node: &mut RosNode,
    core: &mut Core,
    step: u64,
    mv: Move,
) {
    let msg = move_msg(mv, step, kohonav_node::now());
    publisher.publish(node, msg, &mut core.warnings);
}
