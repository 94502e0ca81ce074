//! The `soak` test: one long lockstep run of kohonav_simulator + kohonav_controller +
//! kohonav_recorder for `--minutes M` (or `--seconds S`), watching for leaks and slow-downs.
//!
//!   cargo run --release -p kohonav_bench -- soak --minutes 10
//!
//! The world is big and sparse (300 targets, `--size` growing with the duration) so that one
//! mission lasts longer than the soak; the controller runs with `--stuck-steps 0` (no STUCK halt);
//! the soak ends the run with SIGINT (simulator, then controller, then recorder). Every
//! `--sample-every` seconds it reads each node's resident memory (`VmRSS` in
//! `/proc/PID/status`), how many glibc malloc heaps it has mapped (`heaps`, from
//! `/proc/PID/maps`: the nodes cap glibc at two arenas, the main one and one mapped heap) and
//! the simulator's step count (its progress lines, one a second); the JSON report keeps every
//! sample (`samples`), so that a test can judge them itself.
//!
//! It prints the RSS of every node at the first sample after the warm-up (`--warmup`),
//! mid-way and at the end, the step rate of the first and last thirds of the run, and the recorder's loss (distinct
//! steps recorded vs published on the step topics, as `dds` counts it). It exits non-zero if
//! * a node's RSS grew over the second half of the soak (mid-way sample to the last) by more
//!   than `--max-rss-growth-pct` percent of the mid-way value plus `--max-rss-growth-mib` MiB
//!   (the first half is warm-up: DDS caches, the latched map, the learner; a leak keeps
//!   growing);
//! * the median step rate of the windows in the last third of the run is more than
//!   `--max-rate-decay-pct` percent below that of the first third. The rate is steps per
//!   CPU-second of the three nodes together (utime + stime, `/proc/PID/stat`): what a leak or
//!   a growing structure costs shows there, while another process on the machine, which slows
//!   the wall-clock rate (a 20 s soak beside a build fell from 2598 to 731 steps/s), does not.
//!   The wall-clock rates are reported beside it;
//! * the recorder lost a message, reported one received but not recorded, or exited badly;
//! * a node exited before the end, or the mission ended early (world exhausted).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use kohonav::launch::{LaunchFile, Plan};
use kohonav_msgs::{Move, Outcome, SensorReading};
use kohonav_protocol::topics;
use kohonav_supervisor::Child;
use serde_json::{Value, json};

#[derive(Args, Debug, Clone)]
pub struct SoakArgs {
    /// How long to run, in minutes.
    #[arg(long, conflicts_with = "seconds")]
    minutes: Option<f64>,
    /// How long to run, in seconds (for short checks).
    #[arg(long)]
    seconds: Option<f64>,
    /// Seconds between samples.
    #[arg(long, default_value_t = 5.0)]
    sample_every: f64,
    /// Seconds after the first move before the baseline sample (discovery, first allocations).
    #[arg(long, default_value_t = 3.0)]
    warmup: f64,
    #[arg(long, default_value = "kohonen")]
    policy: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Side of the (square torus) world [default: 300 for a soak of up to a minute, and
    /// 450 × sqrt(minutes) beyond, so that the one mission outlasts the soak: 300 targets in
    /// 300x300 took 330 000 steps (85 s) to clear].
    #[arg(long)]
    size: Option<u32>,
    #[arg(long, default_value_t = 300)]
    targets: u32,
    /// ROS domain id of the run.
    #[arg(long, default_value_t = 120)]
    domain: u16,
    /// RSS bound: growth may be at most this percentage of the baseline ...
    #[arg(long, default_value_t = 20.0)]
    max_rss_growth_pct: f64,
    /// ... plus this many MiB.
    #[arg(long, default_value_t = 8.0)]
    max_rss_growth_mib: f64,
    /// Rate bound: the last windows may be at most this many percent slower than the first
    /// (steps per CPU-second of the three nodes).
    #[arg(long, default_value_t = 30.0)]
    max_rate_decay_pct: f64,
    /// Where to keep logs, summaries and the bag (default: target/bench-soak).
    #[arg(long)]
    work_dir: Option<PathBuf>,
    /// Also write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Directory of the kohonav_* binaries (default: this binary's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

/// A node process (a supervised child: killed if still running when dropped) and its log.
struct Node {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

impl Node {
    fn running(&mut self) -> bool {
        self.child.running()
    }

    fn interrupt(&mut self, timeout: Duration) -> Result<std::process::ExitStatus> {
        self.child
            .interrupt(timeout)
            .ok_or_else(|| anyhow!("{} did not stop within {timeout:?} of SIGINT", self.name))
    }

    /// The glibc heaps of the process's non-main malloc arenas: each is a 64 MiB-aligned
    /// anonymous mapping, read-write up to the arena's top and inaccessible to its 64 MiB end
    /// (glibc's `new_heap`), so thread stacks (guard page below) and big blocks do not count.
    fn heaps(&self) -> Option<u64> {
        const HEAP: u64 = 64 << 20;
        let maps = std::fs::read_to_string(format!("/proc/{}/maps", self.child.pid())).ok()?;
        let rows: Vec<(u64, u64, &str, bool)> = maps
            .lines()
            .filter_map(|l| {
                let mut f = l.split_whitespace();
                let (a, b) = f.next()?.split_once('-')?;
                let perms = f.next()?;
                let anonymous = f.nth(3).is_none_or(|p| p.is_empty());
                Some((
                    u64::from_str_radix(a, 16).ok()?,
                    u64::from_str_radix(b, 16).ok()?,
                    perms,
                    anonymous,
                ))
            })
            .collect();
        let heaps = rows
            .iter()
            .enumerate()
            .filter(|&(i, &(a, b, perms, anonymous))| {
                anonymous
                    && perms == "rw-p"
                    && a % HEAP == 0
                    && (b - a == HEAP
                        || rows.get(i + 1).is_some_and(|&(c, d, p, anon)| {
                            anon && p == "---p" && c == b && d == a + HEAP
                        }))
            })
            .count();
        Some(heaps as u64)
    }

    /// CPU time the process has used so far (user + system), seconds.
    fn cpu_s(&self) -> Option<f64> {
        let s = std::fs::read_to_string(format!("/proc/{}/stat", self.child.pid())).ok()?;
        // After the command name (which may hold spaces, in parentheses): state is field 3,
        // utime and stime fields 14 and 15, in clock ticks.
        let fields: Vec<&str> = s.rsplit_once(')')?.1.split_whitespace().collect();
        let ticks: u64 =
            fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
        // SAFETY: sysconf only reads a system constant.
        let per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        (per_s > 0).then(|| ticks as f64 / per_s as f64)
    }

    fn rss_kib(&self) -> Option<u64> {
        let s = std::fs::read_to_string(format!("/proc/{}/status", self.child.pid())).ok()?;
        s.lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
    }
}

/// Starts `node` of the launch plan with its stderr in `work/NAME.log`.
fn spawn(name: &'static str, plan: &Plan, bins: &Path, work: &Path) -> Result<Node> {
    let log = work.join(format!("{name}.log"));
    let node = plan.node(name)?;
    let mut cmd = node.command(bins);
    cmd.env("ROS_DISTRO", "kilted").stdout(Stdio::null());
    kohonav_supervisor::log_to(&mut cmd, Some(&log), None)?;
    let child = Child::spawn(name, &mut cmd)?;
    Ok(Node { name, child, log })
}

/// The nodes of launch/train.launch.yaml for the soak: its policy and seed, the big world,
/// progress lines every 0.1 s (so that the step read at a sample is at most 0.1 s old), no
/// STUCK halt, and no state file (the soak times the run).
fn stack(args: &SoakArgs, size: u32, work: &Path, bins: &Path) -> Result<Plan> {
    let file = crate::repo_root().join("launch/train.launch.yaml");
    let launch_args = [
        ("domain", args.domain.to_string()),
        ("run_dir", work.display().to_string()),
        ("seed", args.seed.to_string()),
        ("policy", args.policy.clone()),
        ("targets", args.targets.to_string()),
    ]
    .map(|(k, v)| (k.to_string(), v));
    let mut plan = LaunchFile::read(&file)
        .and_then(|f| f.plan(&launch_args))
        .with_context(|| format!("in {}", file.display()))?;
    plan.node_mut("controller")?
        .remove_param("state")
        .args(&["--stuck-steps", "0"]);
    plan.node_mut("simulator")?
        .args(&["--size", &size.to_string()])
        .args(&["--progress-interval", "0.1"]);
    plan.check_executables(bins)?;
    Ok(plan)
}

/// The newest `progress: step N` line of the simulator's log: (seconds since its start, N).
fn last_progress(log: &Path) -> Option<(f64, u64)> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines().rev().find_map(|l| {
        let (head, rest) = l.split_once(" info: progress: step ")?;
        let t: f64 = head.split_whitespace().last()?.parse().ok()?;
        let step: u64 = rest.split(',').next()?.trim().parse().ok()?;
        Some((t, step))
    })
}

/// The distinct steps seen per step topic.
type StepsSeen = BTreeMap<String, BTreeSet<u64>>;

/// Distinct steps per step topic (and message counts) in every .mcap of `dir`.
fn count_bag(dir: &Path) -> Result<(BTreeMap<String, u64>, StepsSeen)> {
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut steps: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    let mut any = false;
    for e in std::fs::read_dir(dir).with_context(|| format!("bag {}", dir.display()))? {
        let p = e?.path();
        if p.extension().is_none_or(|x| x != "mcap") {
            continue;
        }
        any = true;
        let buf = std::fs::read(&p)?;
        for m in mcap::MessageStream::new(&buf)? {
            let m = m.with_context(|| format!("reading {}", p.display()))?;
            let topic = m.channel.topic.clone();
            *counts.entry(topic.clone()).or_insert(0) += 1;
            let step = if topics::SENSORS.iter().any(|t| topic.ends_with(t.path)) {
                kohonav_msgs::decode::<SensorReading>(&m.data)
                    .ok()
                    .map(|x| x.step)
            } else if topic.ends_with(topics::OUTCOME.path) {
                kohonav_msgs::decode::<Outcome>(&m.data)
                    .ok()
                    .map(|x| x.step)
            } else if topic.ends_with(topics::CMD_MOVE.path) {
                kohonav_msgs::decode::<Move>(&m.data).ok().map(|x| x.step)
            } else {
                None
            };
            if let Some(k) = step {
                steps.entry(topic).or_default().insert(k);
            }
        }
    }
    if !any {
        bail!("no .mcap in {}", dir.display());
    }
    Ok((counts, steps))
}

/// The soak's length in seconds: `--minutes`, `--seconds` or a minute.
fn duration_s(args: &SoakArgs) -> Result<f64> {
    let secs = match (args.minutes, args.seconds) {
        (Some(m), None) => m * 60.0,
        (None, Some(s)) => s,
        (None, None) => 60.0,
        (Some(_), Some(_)) => unreachable!("clap: conflicting"),
    };
    if !(secs.is_finite() && secs > 0.0) {
        bail!("the soak's duration (--minutes, --seconds) must be positive, got {secs} s");
    }
    Ok(secs)
}

impl SoakArgs {
    /// What is refused before the namespace and any DDS.
    pub fn check(&self) -> Result<()> {
        duration_s(self)?;
        crate::check_bin_dir(&self.bin_dir)
    }
}

/// The three nodes of the soak.
struct Nodes {
    recorder: Node,
    controller: Node,
    simulator: Node,
}

impl Nodes {
    /// The recorder first, given time for its readers to be discovered, then the others.
    fn start(plan: &Plan, bins: &Path, work: &Path) -> Result<Nodes> {
        let recorder = spawn("recorder", plan, bins, work)?;
        // Let the recorder's readers be discovered before the run starts.
        std::thread::sleep(Duration::from_millis(1500));
        let controller = spawn("controller", plan, bins, work)?;
        let simulator = spawn("simulator", plan, bins, work)?;
        Ok(Nodes {
            recorder,
            controller,
            simulator,
        })
    }

    /// Waits for the simulator's first progress line (the run is moving).
    fn wait_for_progress(&mut self, t_start: Instant, work: &Path) -> Result<()> {
        while last_progress(&self.simulator.log).is_none() {
            if t_start.elapsed() > Duration::from_secs(30) {
                bail!(
                    "the simulator made no progress within 30 s (see {})",
                    work.display()
                );
            }
            for n in [
                &mut self.recorder,
                &mut self.controller,
                &mut self.simulator,
            ] {
                if !n.running() {
                    bail!("{} exited at start-up (see {})", n.name, n.log.display());
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        Ok(())
    }

    /// The nodes that are no longer running.
    fn dead(&mut self) -> Vec<&'static str> {
        [
            &mut self.recorder,
            &mut self.controller,
            &mut self.simulator,
        ]
        .into_iter()
        .filter_map(|n| (!n.running()).then_some(n.name))
        .collect()
    }

    /// SIGINT to the driver first, so that everything it published reaches the recorder;
    /// the exit statuses of simulator, controller and recorder.
    fn stop(&mut self) -> Result<[(&'static str, std::process::ExitStatus); 3]> {
        let sim_status = self.simulator.interrupt(Duration::from_secs(15))?;
        let ctl_status = self.controller.interrupt(Duration::from_secs(15))?;
        std::thread::sleep(Duration::from_millis(700));
        let rec_status = self.recorder.interrupt(Duration::from_secs(60))?;
        Ok([
            ("simulator", sim_status),
            ("controller", ctl_status),
            ("recorder", rec_status),
        ])
    }
}

/// What the soak saw while the nodes ran: every sample, each node's RSS series, the
/// simulator's (time, step) progress points, and why it ended early, if it did.
struct Watch {
    samples: Vec<Value>,
    rss: BTreeMap<&'static str, Vec<u64>>,
    points: Vec<(f64, u64)>,
    /// (CPU seconds of the three nodes, the simulator's step) at each sample with a new step.
    cpu_points: Vec<(f64, u64)>,
    failure: Option<String>,
}

/// Samples the nodes every `sample` until `end` or until one of them exits.
fn watch(
    nodes: &mut Nodes,
    t_start: Instant,
    end: Instant,
    sample: Duration,
    work: &Path,
) -> Watch {
    let mut w = Watch {
        samples: Vec::new(),
        rss: BTreeMap::new(),
        points: Vec::new(),
        cpu_points: Vec::new(),
        failure: None,
    };
    loop {
        let row = sample_row(nodes, t_start, &mut w);
        eprintln!("soak: {row}");
        w.samples.push(row);
        let dead = nodes.dead();
        if !dead.is_empty() {
            w.failure = Some(format!(
                "{} exited before the end of the soak (mission over? see {})",
                dead.join(", "),
                work.display()
            ));
            break;
        }
        if Instant::now() >= end {
            break;
        }
        std::thread::sleep(sample.min(end.saturating_duration_since(Instant::now())));
    }
    w
}

/// One sample: each node's RSS and heaps, the simulator's step and the rate since the last one.
fn sample_row(nodes: &Nodes, t_start: Instant, w: &mut Watch) -> Value {
    let t = t_start.elapsed().as_secs_f64();
    let mut row = json!({"t_s": t, "heaps": {}});
    for n in [&nodes.recorder, &nodes.controller, &nodes.simulator] {
        if let Some(kib) = n.rss_kib() {
            w.rss.entry(n.name).or_default().push(kib);
            row[n.name] = json!(kib);
        }
        if let Some(h) = n.heaps() {
            row["heaps"][n.name] = json!(h);
        }
    }
    let cpu: Option<f64> = [&nodes.recorder, &nodes.controller, &nodes.simulator]
        .iter()
        .map(|n| n.cpu_s())
        .sum();
    let points = &mut w.points;
    if let Some(p) = last_progress(&nodes.simulator.log)
        && points.last().is_none_or(|q| q.0 < p.0)
    {
        points.push(p);
        row["step"] = json!(p.1);
        if let Some(c) = cpu {
            w.cpu_points.push((c, p.1));
            row["cpu_s"] = json!(c);
        }
    }
    if let Some(w) = points
        .len()
        .checked_sub(2)
        .map(|i| (points[i], points[i + 1]))
    {
        let rate = (w.1.1 - w.0.1) as f64 / (w.1.0 - w.0.0);
        row["steps_per_s"] = json!(rate);
    }
    row
}

/// The recorder's loss, as `dds` counts it: distinct steps 0..S-1 of each step topic.
struct Loss {
    expected: u64,
    recorded: u64,
    lost: u64,
    per_topic: BTreeMap<&'static str, Value>,
    counts: BTreeMap<String, u64>,
}

fn recorder_loss(bag: &Path, steps: u64) -> Result<Loss> {
    let (counts, distinct) = count_bag(bag)?;
    let topics = crate::dds::recorder::loss_topics();
    let mut per_topic = BTreeMap::new();
    let (mut expected, mut recorded) = (0u64, 0u64);
    for t in topics {
        let got = distinct
            .get(t)
            .map_or(0, |s| s.range(..steps).count() as u64);
        expected += steps;
        recorded += got;
        per_topic.insert(t, json!({"recorded": got, "published": steps}));
    }
    Ok(Loss {
        expected,
        recorded,
        lost: expected - recorded,
        per_topic,
        counts,
    })
}

/// RSS: start (first sample, after the warm-up), middle and end of each node. The bound applies
/// to the second half: DDS caches, the latched map and the learner are allocated once early on
/// and then stay flat, a leak keeps growing.
fn judge_rss(
    args: &SoakArgs,
    rss: &BTreeMap<&'static str, Vec<u64>>,
    problems: &mut Vec<String>,
) -> BTreeMap<&'static str, Value> {
    let mut rss_out = BTreeMap::new();
    for (name, v) in rss {
        let (first, mid, last) = (v[0], v[v.len() / 2], *v.last().expect("non-empty"));
        let peak = v.iter().copied().max().unwrap_or(0);
        let allowed_kib =
            mid as f64 * args.max_rss_growth_pct / 100.0 + args.max_rss_growth_mib * 1024.0;
        let growth = last as f64 - mid as f64;
        rss_out.insert(
            *name,
            json!({"start_kib": first, "mid_kib": mid, "end_kib": last, "peak_kib": peak, "second_half_growth_kib": growth, "allowed_growth_kib": allowed_kib}),
        );
        if growth > allowed_kib {
            problems.push(format!(
                "{name}: RSS grew {:.1} MiB over the second half ({} → {} KiB), more than the {:.1} MiB allowed",
                growth / 1024.0,
                mid,
                last,
                allowed_kib / 1024.0
            ));
        }
    }
    rss_out
}

/// The step rate of the first and last thirds of the run: steps per CPU-second of the three
/// nodes (judged) and per wall-clock second (reported).
struct RateDecay {
    /// Steps per CPU-second, per window between samples.
    windows: Vec<f64>,
    first: f64,
    last: f64,
    decay_pct: f64,
    wall_windows: Vec<f64>,
    wall_first: f64,
    wall_last: f64,
}

/// The window rates `Δstep / Δx` of (x, step) points.
fn window_rates(points: &[(f64, u64)]) -> Vec<f64> {
    points
        .windows(2)
        .filter(|w| w[1].0 > w[0].0)
        .map(|w| (w[1].1 - w[0].1) as f64 / (w[1].0 - w[0].0))
        .collect()
}

/// The medians of the windows of the first and the last third: one odd window does not
/// decide it.
fn thirds(rates: &[f64]) -> (f64, f64) {
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let third = rates.len() / 3;
    if third >= 1 {
        (
            median(&rates[..third]),
            median(&rates[rates.len() - third..]),
        )
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// The CPU windows of the first third of the run vs those of the last third.
fn judge_rate(
    args: &SoakArgs,
    points: &[(f64, u64)],
    cpu_points: &[(f64, u64)],
    problems: &mut Vec<String>,
) -> RateDecay {
    let rates = window_rates(cpu_points);
    let (first_rate, last_rate) = thirds(&rates);
    let decay_pct = 100.0 * (1.0 - last_rate / first_rate);
    if !decay_pct.is_finite() {
        problems.push("too few step-rate samples: run longer".into());
    } else if decay_pct > args.max_rate_decay_pct {
        problems.push(format!(
            "step rate fell {decay_pct:.1}% ({first_rate:.0} → {last_rate:.0} steps per CPU-second), more than {}%",
            args.max_rate_decay_pct
        ));
    }
    let wall_windows = window_rates(points);
    let (wall_first, wall_last) = thirds(&wall_windows);
    RateDecay {
        windows: rates,
        first: first_rate,
        last: last_rate,
        decay_pct,
        wall_windows,
        wall_first,
        wall_last,
    }
}

/// How the run ended: every node exited cleanly on the soak's SIGINT, the recorder lost nothing.
fn judge_end(
    statuses: &[(&'static str, std::process::ExitStatus)],
    sim: &Value,
    loss: &Loss,
    rec_dropped: bool,
    problems: &mut Vec<String>,
) {
    for (name, st) in statuses {
        if !st.success() {
            problems.push(format!("{name} exited with {st}"));
        }
    }
    if sim["stop_reason"] != "sigint" {
        problems.push(format!(
            "the simulator stopped by itself ({}), not by the soak",
            sim["stop_reason"]
        ));
    }
    if loss.lost > 0 {
        problems.push(format!(
            "the recorder lost {} of {} step messages",
            loss.lost, loss.expected
        ));
    }
    if rec_dropped {
        problems.push("the recorder reports messages received but not recorded".into());
    }
}

pub fn run(args: SoakArgs) -> Result<()> {
    let secs = duration_s(&args)?;
    let size = args
        .size
        .unwrap_or_else(|| (450.0 * (secs / 60.0).sqrt()).clamp(300.0, 20_000.0) as u32);
    let sample = Duration::from_secs_f64(args.sample_every.clamp(0.2, 600.0));
    let (work, bins) = crate::work_and_bins(&args.work_dir, "bench-soak", &args.bin_dir)?;
    let bag = work.join("bag");
    let sim_json = work.join("simulator.json");
    let d = args.domain;
    let plan = stack(&args, size, &work, &bins)?;

    let mut nodes = Nodes::start(&plan, &bins, &work)?;
    eprintln!(
        "soak: {secs:.0} s of lockstep ({} policy, seed {}, {}x{} world, {} targets), domain {d}, logs in {}",
        args.policy,
        args.seed,
        size,
        size,
        args.targets,
        work.display()
    );

    // Wait for the first progress line (the run is moving), then warm up.
    let t_start = Instant::now();
    nodes.wait_for_progress(t_start, &work)?;
    std::thread::sleep(Duration::from_secs_f64(args.warmup.max(0.0)));
    let end =
        Instant::now() + Duration::from_secs_f64((secs - args.warmup).max(sample.as_secs_f64()));
    let watched = watch(&mut nodes, t_start, end, sample, &work);

    let statuses = nodes.stop()?;
    let sim: Value = serde_json::from_str(
        &std::fs::read_to_string(&sim_json)
            .with_context(|| format!("reading {}", sim_json.display()))?,
    )?;
    let steps = sim["steps"].as_u64().unwrap_or(0);
    let loss = recorder_loss(&bag, steps)?;
    let rec_log = std::fs::read_to_string(&nodes.recorder.log).unwrap_or_default();
    let rec_dropped = rec_log.contains("received but NOT recorded");

    let mut problems: Vec<String> = watched.failure.into_iter().collect();
    let rss_out = judge_rss(&args, &watched.rss, &mut problems);
    let rate = judge_rate(&args, &watched.points, &watched.cpu_points, &mut problems);
    judge_end(&statuses, &sim, &loss, rec_dropped, &mut problems);

    let report = json!({
        "duration_s": secs,
        "steps": steps,
        "steps_per_s_whole_run": sim["steps_per_s"],
        "rss": rss_out,
        "rate": {
            "basis": "steps per CPU-second of simulator, controller and recorder",
            "windows": rate.windows,
            "first_steps_per_cpu_s": rate.first,
            "last_steps_per_cpu_s": rate.last,
            "decay_pct": rate.decay_pct,
            "max_decay_pct": args.max_rate_decay_pct,
            "wall_windows": rate.wall_windows,
            "first_steps_per_s": rate.wall_first,
            "last_steps_per_s": rate.wall_last,
        },
        "recorder": {
            "published": loss.expected,
            "recorded": loss.recorded,
            "lost": loss.lost,
            "per_topic": loss.per_topic,
            "messages": loss.counts,
            "dropped_reported": rec_dropped,
        },
        "bounds": {
            "max_rss_growth_pct": args.max_rss_growth_pct,
            "max_rss_growth_mib": args.max_rss_growth_mib,
            "max_rate_decay_pct": args.max_rate_decay_pct,
        },
        "samples": watched.samples,
        "problems": problems,
        "ok": problems.is_empty(),
    });
    print_summary(&args, secs, steps, &report, &rate, &loss, rec_dropped);
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_vec_pretty(&report)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    println!("SOAK {report}");
    if !problems.is_empty() {
        bail!("soak failed:\n  {}", problems.join("\n  "));
    }
    println!("soak: OK");
    Ok(())
}

/// The human-readable lines before the `SOAK {json}` line.
fn print_summary(
    args: &SoakArgs,
    secs: f64,
    steps: u64,
    report: &Value,
    rate: &RateDecay,
    loss: &Loss,
    rec_dropped: bool,
) {
    println!(
        "\nsoak: {steps} steps in {secs:.0} s ({:.0} steps/s over the run)",
        report["steps_per_s_whole_run"].as_f64().unwrap_or(0.0)
    );
    for (name, r) in &report["rss"].as_object().cloned().unwrap_or_default() {
        println!(
            "  {name:<10} RSS {:>7} KiB at start, {:>7} KiB mid-way, {:>7} KiB at the end (peak {}; second half {:+.0} KiB, allowed {:.0})",
            r["start_kib"],
            r["mid_kib"],
            r["end_kib"],
            r["peak_kib"],
            r["second_half_growth_kib"].as_f64().unwrap_or(0.0),
            r["allowed_growth_kib"].as_f64().unwrap_or(0.0)
        );
    }
    println!(
        "  step rate: first third {:.0}, last third {:.0} steps per CPU-second ({:+.1}% decay, bound {}%); wall clock {:.0} and {:.0} steps/s",
        rate.first,
        rate.last,
        rate.decay_pct,
        args.max_rate_decay_pct,
        rate.wall_first,
        rate.wall_last
    );
    println!(
        "  recorder: {} of {} step messages recorded, {} lost{}",
        loss.recorded,
        loss.expected,
        loss.lost,
        if rec_dropped {
            "; it reports drops"
        } else {
            ""
        }
    );
}
