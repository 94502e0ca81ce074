//! `kohonav_bench fleet`: the scale curve. For each fleet size N it runs N robots, in
//! lockstep, for `--steps` steps each, on one domain, and reports how the cost per robot
//! grows with N:
//!
//!   cargo run --release -p kohonav_bench -- fleet [--robots 1,4,16,64] [--steps 1000]
//!
//! * `stacks`: N independent stacks, a simulator and a controller per robot, under
//!   `--ros-args -r __ns:=/rK` (2N participants). RTPS gives a host at most 120 participant
//!   ids per domain, so N > 60 is reported as not run, with that reason.
//! * `fleet`: one `kohonav_simulator --robots N` (one participant, robot K's topics under
//!   `rK/`) and N controllers under `/rK` (N + 1 participants).
//!
//! Per run: the time from the first spawn until every robot has made its first move (from
//! each simulator's summary: its elapsed time less the stepping time) and until the last robot
//! is done; the aggregate steps/s (robot steps over the stepping time) and the median robot's;
//! CPU seconds (user + system of every process, `getrusage(RUSAGE_CHILDREN)` around the run)
//! per robot and per 1000 robot-steps; peak resident memory (the sum of `VmRSS` over the
//! run's processes, sampled every 0.2 s) per robot; and the messages a robot lost or got
//! late: the simulators' re-sends (a step published again for want of its move) and the
//! moves they dropped as stale. A robot that does not finish its steps fails the run.
//!
//! The cost per robot (CPU per 1000 robot-steps, RSS per robot) must not grow with N beyond
//! noise: the report prints each N's ratio to N = 1's.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use kohonav_supervisor::Child;
use serde_json::{Value, json};

/// Participant ids RTPS's port mapping allows per domain on one host (spec 9.6.2.3).
const MAX_PARTICIPANTS: usize = 120;

#[derive(Args, Debug, Clone)]
pub struct FleetArgs {
    /// Fleet sizes to run, in order.
    #[arg(long, value_delimiter = ',', default_value = "1,4,16,64")]
    robots: Vec<usize>,
    /// Lockstep steps per robot.
    #[arg(long, default_value_t = 1000)]
    steps: u64,
    /// Side of each (square torus) world: big enough that a fleet of 64 moves freely and
    /// does not clear it within `--steps`.
    #[arg(long, default_value_t = 200)]
    size: u32,
    /// Targets of each world (64 robots capture about 600 in 1000 steps of a 200x200 world).
    #[arg(long, default_value_t = 1500)]
    targets: u32,
    /// Which set-ups: `stacks` (a simulator per robot), `fleet` (one simulator for all).
    #[arg(long, value_delimiter = ',', default_value = "fleet,stacks")]
    modes: Vec<Mode>,
    /// Give up on a run after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
    /// ROS domain id of the runs.
    #[arg(long, default_value_t = 121)]
    domain: u16,
    /// Where to keep logs and summaries (default: target/bench-fleet).
    #[arg(long)]
    work_dir: Option<PathBuf>,
    /// Also write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Directory of the kohonav_* binaries (default: this binary's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Fleet,
    Stacks,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Fleet => "fleet",
            Mode::Stacks => "stacks",
        }
    }

    fn participants(self, robots: usize) -> usize {
        match self {
            Mode::Fleet => robots + 1,
            Mode::Stacks => 2 * robots,
        }
    }
}

impl FleetArgs {
    pub fn check(&self) -> Result<()> {
        crate::check_bin_dir(&self.bin_dir)?;
        if self.robots.is_empty() || self.robots.contains(&0) {
            bail!("--robots: fleet sizes of at least 1");
        }
        if self.steps == 0 {
            bail!("--steps must be at least 1");
        }
        if !(self.timeout.is_finite() && self.timeout > 0.0) {
            bail!("--timeout must be a positive number of seconds");
        }
        if self.modes.is_empty() {
            bail!("--modes: fleet, stacks or both");
        }
        Ok(())
    }
}

/// CPU seconds (user + system) of this process's reaped children so far.
fn children_cpu_s() -> f64 {
    // SAFETY: getrusage writes the struct it is given.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut r) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    tv(r.ru_utime) + tv(r.ru_stime)
}

/// `VmRSS` of process `pid`, KiB (0 once it is gone).
fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.split_whitespace().next()?.parse().ok())
        })
        .unwrap_or(0)
}

struct Proc {
    name: String,
    child: Child,
}

fn spawn(bins: &Path, work: &Path, name: String, binary: &str, args: &[String]) -> Result<Proc> {
    let mut cmd = Command::new(bins.join(binary));
    cmd.args(args)
        .env("ROS_DISTRO", "kilted")
        .env_remove("ROS_DOMAIN_ID")
        .stdout(Stdio::null());
    let log = work.join(format!("{name}.log"));
    kohonav_supervisor::log_to(&mut cmd, Some(&log), None)?;
    let child = Child::spawn(&name, &mut cmd)?;
    Ok(Proc { name, child })
}

/// One robot's numbers from its simulator's summary.
#[derive(Clone, Copy)]
struct RobotRun {
    /// Seconds from the run's start to its first move.
    first_move_s: f64,
    /// Seconds from the run's start to its last step.
    done_s: f64,
    steps_per_s: f64,
}

/// A robot's numbers from the summary `s` of its simulator (started `offset_s` into the
/// run); a fleet simulator's are those of each of its robots, which step together.
fn robot_run(s: &Value, offset_s: f64, steps: u64, who: &str) -> Result<RobotRun> {
    let got = s["steps"].as_u64().unwrap_or(0);
    if got != steps || s["stop_reason"] != "max_steps" {
        bail!("{who}: {got} of {steps} steps ({})", s["stop_reason"]);
    }
    let elapsed = s["elapsed_s"].as_f64().context("elapsed_s")?;
    let rate = s["steps_per_s"].as_f64().context("steps_per_s")?;
    let stepping = if rate > 0.0 { steps as f64 / rate } else { 0.0 };
    Ok(RobotRun {
        first_move_s: offset_s + (elapsed - stepping).max(0.0),
        done_s: offset_s + elapsed,
        steps_per_s: rate,
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// Runs `n` robots in `mode`; their results as JSON.
fn run_one(args: &FleetArgs, mode: Mode, n: usize, work: &Path, bins: &Path) -> Result<Value> {
    let dir = work.join(format!("{}-{n}", mode.name()));
    std::fs::create_dir_all(&dir)?;
    let domain = args.domain.to_string();
    let steps = args.steps.to_string();
    let (size, targets) = (args.size.to_string(), args.targets.to_string());
    // A simulator's arguments: `own` (seed, robots), then the run's domain, steps and world.
    let world_args = |own: &[&str], summary: &Path| -> Vec<String> {
        own.iter()
            .chain(&[
                "--domain",
                domain.as_str(),
                "--max-steps",
                steps.as_str(),
                "--size",
                size.as_str(),
                "--targets",
                targets.as_str(),
                "--summary",
            ])
            .map(|s| s.to_string())
            .chain([summary.display().to_string()])
            .collect()
    };
    let cpu0 = children_cpu_s();
    let start = Instant::now();
    let mut controllers = Vec::new();
    // (process, summary file, seconds into the run it started)
    let mut sims: Vec<(Proc, PathBuf, f64)> = Vec::new();
    for k in 1..=n {
        let ns = format!("__ns:=/r{k}");
        let mut ctl_args: Vec<String> = ["--domain", &domain]
            .iter()
            .map(|s| s.to_string())
            .collect();
        match mode {
            // Robot rK of the fleet: its learner seeded as `kohonav run --robots N` seeds it.
            Mode::Fleet => ctl_args.extend(["--seed".into(), "1".into()]),
            Mode::Stacks => ctl_args.extend(["--seed".into(), k.to_string()]),
        }
        if mode == Mode::Fleet && n > 1 {
            ctl_args.extend(["--robot".into(), k.to_string()]);
        }
        // A fleet of one is today's single robot, topics without `r1/`.
        if mode == Mode::Stacks || n > 1 {
            ctl_args.extend(["--ros-args", "-r", &ns].map(String::from));
        }
        controllers.push(spawn(
            bins,
            &dir,
            format!("ctl{k}"),
            "kohonav_controller",
            &ctl_args,
        )?);
        if mode == Mode::Stacks {
            let summary = dir.join(format!("sim{k}.json"));
            let mut sim_args = world_args(&["--seed", &k.to_string()], &summary);
            sim_args.extend(["--ros-args", "-r", &ns].map(String::from));
            let offset = start.elapsed().as_secs_f64();
            let p = spawn(
                bins,
                &dir,
                format!("sim{k}"),
                "kohonav_simulator",
                &sim_args,
            )?;
            sims.push((p, summary, offset));
        }
    }
    if mode == Mode::Fleet {
        let summary = dir.join("sim.json");
        let sim_args = world_args(&["--seed", "1", "--robots", &n.to_string()], &summary);
        let offset = start.elapsed().as_secs_f64();
        let p = spawn(bins, &dir, "sim".into(), "kohonav_simulator", &sim_args)?;
        sims.push((p, summary, offset));
    }
    let deadline = start + Duration::from_secs_f64(args.timeout);
    let mut peak_rss_kib = 0u64;
    loop {
        let rss: u64 = sims
            .iter()
            .map(|(p, ..)| p.child.pid())
            .chain(controllers.iter().map(|p| p.child.pid()))
            .map(rss_kib)
            .sum();
        peak_rss_kib = peak_rss_kib.max(rss);
        let mut running = 0;
        for (p, ..) in &mut sims {
            running += usize::from(p.child.running());
        }
        if running == 0 {
            break;
        }
        if Instant::now() > deadline {
            bail!(
                "{} {n}: {running} simulators still running after {} s (logs in {})",
                mode.name(),
                args.timeout,
                dir.display()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let wall_s = start.elapsed().as_secs_f64();
    for c in &mut controllers {
        if c.child.interrupt(Duration::from_secs(10)).is_none() {
            c.child.kill();
        }
    }
    let mut robots = Vec::new();
    let (mut resends, mut stale_moves) = (0, 0);
    for (p, summary, offset) in &mut sims {
        let status = p.child.wait_timeout(Duration::from_secs(1));
        if !status.is_some_and(|s| s.success()) {
            bail!(
                "{} exited badly: {status:?} (log in {})",
                p.name,
                dir.display()
            );
        }
        let text = std::fs::read_to_string(&*summary)
            .with_context(|| format!("reading {}", summary.display()))?;
        let s: Value = serde_json::from_str(&text)?;
        resends += s["resends"].as_u64().unwrap_or(0);
        stale_moves += s["messages"]["stale_move"].as_u64().unwrap_or(0);
        match mode {
            Mode::Stacks => robots.push(robot_run(&s, *offset, args.steps, &p.name)?),
            Mode::Fleet => {
                // A world step is every robot's step: the fleet's numbers are each robot's.
                // One robot runs today's simulator, whose summary has no `robots`.
                if s["robots"].as_u64().unwrap_or(1) != n as u64 {
                    bail!("the fleet simulator ran {} robots, not {n}", s["robots"]);
                }
                let fleet = robot_run(&s, *offset, args.steps, &p.name)?;
                robots.extend(std::iter::repeat_n(fleet, n));
            }
        }
    }
    let cpu_s = children_cpu_s() - cpu0;
    let all_stepped_s = robots.iter().map(|r| r.first_move_s).fold(0.0, f64::max);
    let first = robots
        .iter()
        .map(|r| r.first_move_s)
        .fold(f64::MAX, f64::min);
    let done = robots.iter().map(|r| r.done_s).fold(0.0, f64::max);
    let robot_steps = n as f64 * args.steps as f64;
    let stepping = (done - first).max(1e-9);
    Ok(json!({
        "mode": mode.name(),
        "robots": n,
        "participants": mode.participants(n),
        "steps_per_robot": args.steps,
        "until_every_robot_stepped_s": all_stepped_s,
        "until_done_s": done,
        "wall_s": wall_s,
        "aggregate_steps_per_s": robot_steps / stepping,
        "median_robot_steps_per_s": median(robots.iter().map(|r| r.steps_per_s).collect()),
        "cpu_s_per_robot": cpu_s / n as f64,
        "cpu_s_per_1000_robot_steps": cpu_s / robot_steps * 1000.0,
        "peak_rss_mib_per_robot": peak_rss_kib as f64 / 1024.0 / n as f64,
        "resends": resends,
        "stale_moves": stale_moves,
    }))
}

pub fn run(args: FleetArgs) -> Result<()> {
    let (work, bins) = crate::work_and_bins(&args.work_dir, "bench-fleet", &args.bin_dir)?;
    let mut results = Vec::new();
    for &mode in &args.modes {
        for &n in &args.robots {
            let participants = mode.participants(n);
            if participants > MAX_PARTICIPANTS {
                let why = format!(
                    "{participants} participants: RTPS allows {MAX_PARTICIPANTS} per domain on one host"
                );
                eprintln!("{} {n}: not run ({why})", mode.name());
                results.push(json!({"mode": mode.name(), "robots": n, "not_run": why}));
                continue;
            }
            eprintln!(
                "{} {n}: running {} steps per robot",
                mode.name(),
                args.steps
            );
            let r = run_one(&args, mode, n, &work, &bins)?;
            eprintln!("{} {n}: {r}", mode.name());
            results.push(r);
        }
    }
    print_table(&results);
    if let Some(path) = &args.json {
        std::fs::write(
            path,
            serde_json::to_string_pretty(&json!({"runs": results}))?,
        )
        .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// One row per run; the per-robot costs also as ratios to the mode's smallest fleet.
fn print_table(results: &[Value]) {
    println!(
        "| set-up | robots | participants | until every robot stepped (s) | done (s) | aggregate steps/s | median robot steps/s | CPU s per 1000 robot-steps (× smallest) | peak RSS MiB per robot (× smallest) | re-sends | stale moves |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for r in results {
        if let Some(why) = r["not_run"].as_str() {
            println!(
                "| {} | {} | not run: {why} |||||||||",
                r["mode"].as_str().unwrap_or(""),
                r["robots"]
            );
            continue;
        }
        let base = results
            .iter()
            .find(|b| b["mode"] == r["mode"] && b["not_run"].is_null())
            .unwrap_or(r);
        let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        let ratio = |k: &str| f(r, k) / f(base, k);
        println!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.0} | {:.0} | {:.3} ({:.2}) | {:.1} ({:.2}) | {} | {} |",
            r["mode"].as_str().unwrap_or(""),
            r["robots"],
            r["participants"],
            f(r, "until_every_robot_stepped_s"),
            f(r, "until_done_s"),
            f(r, "aggregate_steps_per_s"),
            f(r, "median_robot_steps_per_s"),
            f(r, "cpu_s_per_1000_robot_steps"),
            ratio("cpu_s_per_1000_robot_steps"),
            f(r, "peak_rss_mib_per_robot"),
            ratio("peak_rss_mib_per_robot"),
            r["resends"],
            r["stale_moves"],
        );
    }
}
