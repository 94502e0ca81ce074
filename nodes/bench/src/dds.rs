//! The `dds` benchmark: spawns the node binaries, the rclpy controller and its own ping-pong
//! peers as separate processes (all in this loopback-only namespace), and prints medians.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use kohonav::launch::{LaunchFile, Plan};
use kohonav_msgs::{Move, Outcome, SensorReading};
use kohonav_node::security;
use kohonav_protocol::topics;
use kohonav_supervisor::{Child, Signal};
use serde_json::{Value, json};

use crate::pingpong::Shape;
use crate::repo_root;
use crate::stats::median;

#[derive(Args, Debug, Clone)]
pub struct DdsArgs {
    /// Repetitions of every measurement (medians are over these).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Lockstep steps per Rust run.
    #[arg(long, default_value_t = 4000)]
    steps: u64,
    /// Lockstep steps per rclpy-controller run.
    #[arg(long, default_value_t = 2000)]
    rclpy_steps: u64,
    /// Timed round trips per ping-pong run.
    #[arg(long, default_value_t = 2000)]
    pings: usize,
    /// Largest number of replies per request in the fan-out breakdown (1 = skip it).
    #[arg(long, default_value_t = 5)]
    max_fan: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The simulator logs a progress line every this many steps; the steady-state rate is
    /// taken from the first such line to the last.
    #[arg(long, default_value_t = 100)]
    window: u64,
    /// Run only these parts (comma-separated): pingpong (the fan-out breakdown), rust, rclpy,
    /// recorder, probe (the instrumented Rust controller), secure (the ping-pong, the step
    /// exchange and the Rust fixed lockstep loop secured, beside the unsecured ones). The
    /// 1-reply ping-pong and the step exchange always run.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Skip the secured runs.
    #[arg(long)]
    no_secure: bool,
    /// Skip the rclpy-controller runs.
    #[arg(long)]
    no_rclpy: bool,
    /// Skip the recorder runs.
    #[arg(long)]
    no_recorder: bool,
    /// Where to keep logs, summaries and bags (default: target/bench-dds).
    #[arg(long)]
    work_dir: Option<PathBuf>,
    /// Also write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Extra flags for every kohonav_simulator run (e.g. "--size 80 --targets 160" for
    /// longer runs); default: the paper's world.
    #[arg(long, default_value = "", allow_hyphen_values = true)]
    sim_args: String,
    /// Before each run, wait up to this many seconds for the machine to be quiet (other
    /// processes' CPU use below --busy-max); runs that start busy are flagged.
    #[arg(long, default_value_t = 15.0)]
    wait_idle: f64,
    /// Machine-wide CPU busy fraction (0..1) below which the machine counts as quiet.
    #[arg(long, default_value_t = 0.2)]
    busy_max: f64,
    /// Directory of the kohonav_* binaries (default: this binary's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

impl DdsArgs {
    /// What is refused before the namespace and any DDS.
    pub fn check(&self) -> Result<()> {
        crate::check_bin_dir(&self.bin_dir)
    }
}

/// `kid`'s exit status within `timeout`, else an error naming it.
fn exited(kid: &mut Child, timeout: Duration) -> Result<ExitStatus> {
    kid.wait_timeout(timeout)
        .ok_or_else(|| anyhow!("{} did not finish within {timeout:?}", kid.name))
}

/// SIGINT (unless it has exited), then [`exited`].
fn interrupted(kid: &mut Child, timeout: Duration) -> Result<ExitStatus> {
    kid.signal(Signal::Int);
    exited(kid, timeout)
}

struct Bench {
    args: DdsArgs,
    work: PathBuf,
    bins: PathBuf,
    next_domain: u16,
    run_no: usize,
    /// Runs that started while the machine was busy, and the highest busy fraction seen.
    busy_runs: usize,
    max_busy: f64,
    quiet_calls: usize,
    /// The keystore of the secured runs (made once, by [`Bench::make_keystore`]).
    keystore: Option<PathBuf>,
    /// The ping-pong runs that hung and were run again.
    hung: Vec<String>,
}

/// The enclaves of the secured runs: the nodes' defaults (`/kohonav/<node>`) and the
/// ping-pong peers', with the roles whose grants cover the topics they use.
const ENCLAVES: [(&str, &str); 5] = [
    ("/kohonav/simulator", "simulator"),
    ("/kohonav/controller", "controller"),
    ("/kohonav/recorder", "recorder"),
    ("/kohonav/bench_pong", "simulator"),
    ("/kohonav/bench_ping", "controller"),
];

impl Bench {
    fn domain(&mut self) -> u16 {
        // Each run its own domain: a peer of the previous run still leaving cannot interfere.
        self.next_domain = if self.next_domain >= 230 {
            100
        } else {
            self.next_domain + 1
        };
        self.next_domain
    }

    /// Waits (up to --wait-idle) until the machine is quiet; the busy fraction it started at.
    fn quiet(&mut self) -> f64 {
        self.quiet_calls += 1;
        let end = Instant::now() + Duration::from_secs_f64(self.args.wait_idle.max(0.0));
        loop {
            let b = cpu_busy(Duration::from_millis(300));
            if b <= self.args.busy_max || Instant::now() >= end {
                if b > self.args.busy_max {
                    self.busy_runs += 1;
                }
                self.max_busy = self.max_busy.max(b);
                return b;
            }
        }
    }

    /// How many runs (of any kind) were timed.
    fn run_no_runs(&self) -> usize {
        self.quiet_calls
    }

    fn spawn(&mut self, name: &str, mut cmd: Command, domain: u16) -> Result<Child> {
        self.run_no += 1;
        let base = self.work.join(format!("{:03}-{name}", self.run_no));
        cmd.env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .stdin(Stdio::null());
        let (err, out) = (base.with_extension("err"), base.with_extension("out"));
        kohonav_supervisor::log_to(&mut cmd, Some(&err), Some(&out))?;
        Child::spawn(&format!("{name} ({})", base.display()), &mut cmd)
            .with_context(|| name.to_string())
    }

    fn python(&self, script: &str, args: &[String]) -> Result<Command> {
        let root = repo_root();
        let py = root.join(".venv-ros/bin/python");
        if !py.exists() {
            bail!("{} missing: run launch_scripts/setup_ros.sh", py.display());
        }
        let mut c = Command::new(py);
        c.arg(root.join("tests/py").join(script))
            .args(args)
            .env("PYTHONUNBUFFERED", "1")
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
            .env(
                "FASTDDS_DEFAULT_PROFILES_FILE",
                root.join("tests/fastdds/heartbeat_100ms.xml"),
            );
        Ok(c)
    }

    /// A keystore in the work directory with every enclave of [`ENCLAVES`], made with
    /// `kohonav security` (the tool the README tells users to run).
    fn make_keystore(&mut self) -> Result<PathBuf> {
        let dir = self.work.join("keystore");
        let kohonav = self.bins.join("kohonav");
        let run = |args: &[&str]| -> Result<()> {
            let out = Command::new(&kohonav)
                .arg("security")
                .args(args)
                .stdin(Stdio::null())
                .output()
                .with_context(|| format!("running {}", kohonav.display()))?;
            if !out.status.success() {
                bail!(
                    "kohonav security {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                );
            }
            Ok(())
        };
        let d = dir.display().to_string();
        run(&["create-keystore", &d])?;
        for (enclave, role) in ENCLAVES {
            run(&["create-enclave", &d, enclave, "--role", role])?;
        }
        self.keystore = Some(dir.clone());
        Ok(dir)
    }

    fn keystore(&self) -> Result<&Path> {
        self.keystore
            .as_deref()
            .ok_or_else(|| anyhow!("no keystore: a secured run before make_keystore"))
    }

    /// `cmd` runs secured as rcl does it: enforce, the keystore, its node's default enclave
    /// (`/kohonav/<node name>`, [`kohonav_node::security::resolve`]).
    /// Unsecured: none of the variables, whatever this process's environment says.
    fn security(&self, cmd: &mut Command, secure: bool) -> Result<()> {
        cmd.env_remove(security::ENCLAVE_OVERRIDE_VAR);
        if secure {
            cmd.env(security::ENABLE_VAR, "true")
                .env(security::STRATEGY_VAR, "Enforce")
                .env(security::KEYSTORE_VAR, self.keystore()?);
        } else {
            cmd.env_remove(security::ENABLE_VAR)
                .env_remove(security::STRATEGY_VAR)
                .env_remove(security::KEYSTORE_VAR);
        }
        Ok(())
    }

    fn own(&self, args: &[String]) -> Result<Command> {
        let mut c = Command::new(std::env::current_exe()?);
        c.args(args);
        Ok(c)
    }

    /// One ping-pong run of `shape`, secured or not: the client's RTT summary. A run that
    /// hangs (the client waits for an answer that never comes) is run again, up to twice,
    /// and counted in [`Bench::hung`].
    fn pingpong(&mut self, shape: Shape, secure: bool) -> Result<Value> {
        for _ in 0..2 {
            if let Some(r) = self.pingpong_once(shape, secure)? {
                return Ok(r);
            }
        }
        self.pingpong_once(shape, secure)?
            .ok_or_else(|| anyhow!("ping-pong {} hung three times", shape.name()))
    }

    /// One ping-pong run; `None` if the client did not finish in time.
    fn pingpong_once(&mut self, shape: Shape, secure: bool) -> Result<Option<Value>> {
        let busy = self.quiet();
        let d = self.domain();
        let s = |v: &str| v.to_string();
        let how = match shape {
            Shape::Fan(fan) => vec![s("--fan"), fan.to_string()],
            Shape::Step => vec![s("--step")],
        };
        let sec = if secure { "-sec" } else { "" };
        let mut how = how;
        if secure {
            how.push(s("--secure"));
        }
        let mut server = vec![s("pong-server"), s("--domain"), d.to_string()];
        server.extend(how.iter().cloned());
        let mut server = self.own(&server)?;
        self.security(&mut server, secure)?;
        let mut server = self.spawn(&format!("pong-{}{sec}", shape.name()), server, d)?;
        let mut client = vec![s("ping-client"), s("--domain"), d.to_string()];
        client.extend(how);
        client.extend([s("--n"), self.args.pings.to_string()]);
        let mut client = self.own(&client)?;
        self.security(&mut client, secure)?;
        let name = format!("ping-{}{sec}", shape.name());
        let mut client = self.spawn(&name, client, d)?;
        // Start-up, matching and the pings at 5 ms each are far less.
        let limit = Duration::from_secs(30) + Duration::from_millis(5) * self.args.pings as u32;
        let Ok(st) = exited(&mut client, limit) else {
            eprintln!("{} did not finish within {limit:?}: run again", client.name);
            self.hung.push(client.name.clone());
            return Ok(None);
        };
        let r = result_line(&self.work, self.run_no, &name)?;
        if !st.success() {
            bail!("{} failed: {st}", client.name);
        }
        let _ = exited(&mut server, Duration::from_secs(3))
            .or_else(|_| interrupted(&mut server, Duration::from_secs(3)));
        let want = secure.then_some("/kohonav/bench_ping");
        if r["enclave"].as_str() != want {
            bail!(
                "{}: enclave {} where {want:?} was wanted",
                client.name,
                r["enclave"]
            );
        }
        let mut r = r;
        r["busy_before"] = json!(busy);
        Ok(Some(r))
    }

    /// The nodes of launch/train.launch.yaml for one lockstep run on domain `d`, with the
    /// flags this benchmark has always given them: the controller without a state file or
    /// summary (a save every 1000 moves would be timed too), the simulator with the run's step
    /// limit, progress lines every --window steps, its summary at `summary` and --sim-args.
    fn stack(&self, d: u16, steps: u64, policy: &str, summary: &Path, bag: &Path) -> Result<Plan> {
        let file = repo_root().join("launch/train.launch.yaml");
        let args = [
            ("domain", d.to_string()),
            ("run_dir", self.work.display().to_string()),
            ("seed", self.args.seed.to_string()),
            ("policy", policy.to_string()),
            ("max_steps", steps.to_string()),
        ]
        .map(|(k, v)| (k.to_string(), v));
        let mut plan = LaunchFile::read(&file)
            .and_then(|f| f.plan(&args))
            .with_context(|| format!("in {}", file.display()))?;
        plan.node_mut("recorder")?
            .set_param("out", &bag.display().to_string());
        plan.node_mut("controller")?
            .remove_param("state")
            .remove_param("summary");
        let sim_args: Vec<&str> = self.args.sim_args.split_whitespace().collect();
        plan.node_mut("simulator")?
            .set_param("summary", &summary.display().to_string())
            .args(&["--progress-every", &self.args.window.to_string()])
            .args(&["--progress-interval", "0"])
            .args(&sim_args);
        plan.check_executables(&self.bins)?;
        Ok(plan)
    }

    /// The controller of a lockstep run: the file's Rust controller, the rclpy fixed
    /// controller or the instrumented Rust one.
    fn controller(&self, controller: Controller, plan: &Plan, d: u16) -> Result<Command> {
        let seed = self.args.seed.to_string();
        Ok(match controller {
            Controller::Rust(_) => plan.node("controller")?.command(&self.bins),
            Controller::Rclpy => self.python(
                "fixed_controller.py",
                &[
                    "--seed".into(),
                    seed,
                    "--idle".into(),
                    "3".into(),
                    "--timing".into(),
                ],
            )?,
            Controller::Probe => self.own(&[
                "probe-controller".into(),
                "--domain".into(),
                d.to_string(),
                "--seed".into(),
                seed,
            ])?,
        })
    }

    /// One lockstep run: simulator + a controller (Rust with `policy`, or the rclpy fixed
    /// controller), optionally with the recorder, optionally every node secured. Steps/s and
    /// what was published/recorded.
    fn lockstep(&mut self, case: Case) -> Result<Value> {
        let Case {
            controller,
            record,
            secure,
        } = case;
        let busy = self.quiet();
        let d = self.domain();
        let steps = match controller {
            Controller::Rclpy => self.args.rclpy_steps,
            _ => self.args.steps,
        };
        let tag = format!(
            "{}{}{}",
            controller.tag(),
            if record { "-rec" } else { "" },
            if secure { "-sec" } else { "" }
        );
        let summary = self
            .work
            .join(format!("{:03}-{tag}-summary.json", self.run_no + 1));
        let bag = self.work.join(format!("{:03}-{tag}-bag", self.run_no + 1));
        let _ = std::fs::remove_dir_all(&bag);
        let _ = std::fs::remove_file(&summary);
        let plan = self.stack(d, steps, controller.policy(), &summary, &bag)?;

        let mut recorder = None;
        let mut node_logs = Vec::new();
        if record {
            let mut c = plan.node("recorder")?.command(&self.bins);
            self.security(&mut c, secure)?;
            recorder = Some(self.spawn(&format!("{tag}-recorder"), c, d)?);
            node_logs.push(("recorder", self.err_log(&format!("{tag}-recorder"))));
            // Let the recorder's readers be discovered before the run starts.
            std::thread::sleep(Duration::from_millis(1500));
        }
        let ctl_name = format!("{tag}-controller");
        let mut ctl_cmd = self.controller(controller, &plan, d)?;
        if secure && let Controller::Rclpy | Controller::Probe = controller {
            bail!("only the Rust nodes run secured (rclpy's Fast DDS has no security plugins)");
        }
        self.security(&mut ctl_cmd, secure)?;
        let mut ctl = self.spawn(&ctl_name, ctl_cmd, d)?;
        node_logs.push(("controller", self.err_log(&ctl_name)));
        let ctl_run_no = self.run_no;
        let t0 = Instant::now();
        let sim_name = format!("{tag}-simulator");
        let mut sim_cmd = plan.node("simulator")?.command(&self.bins);
        self.security(&mut sim_cmd, secure)?;
        let mut sim = self.spawn(&sim_name, sim_cmd, d)?;
        let sim_err = self.err_log(&sim_name);
        node_logs.push(("simulator", sim_err.clone()));
        let st = exited(&mut sim, Duration::from_secs(300))?;
        let wall = t0.elapsed().as_secs_f64();
        if !st.success() {
            bail!("{} exited with {st}", sim.name);
        }
        let sum: Value = serde_json::from_str(
            &std::fs::read_to_string(&summary)
                .with_context(|| format!("reading {}", summary.display()))?,
        )
        .with_context(|| format!("parsing {}", summary.display()))?;
        let ctl_result = match controller {
            Controller::Rclpy | Controller::Probe => {
                let _ = exited(&mut ctl, Duration::from_secs(10))
                    .or_else(|_| interrupted(&mut ctl, Duration::from_secs(5)))?;
                result_line(&self.work, ctl_run_no, &ctl_name).ok()
            }
            Controller::Rust(_) => {
                let _ = interrupted(&mut ctl, Duration::from_secs(5));
                None
            }
        };
        if secure {
            for (node, log) in &node_logs {
                check_secured(node, log)?;
            }
        }
        let mut out = json!({"summary": sum, "wall_s": wall, "controller_result": ctl_result, "busy_before": busy, "secured": secure});
        if let Some(mut rec) = recorder {
            let st = interrupted(&mut rec, Duration::from_secs(15))?;
            if !st.success() {
                bail!("{} exited with {st}", rec.name);
            }
            out["recorded"] = json!(count_bag(&bag)?);
        }
        add_rates(&mut out, &sim_err, wall, &summary)?;
        Ok(out)
    }
}

impl Bench {
    /// The stderr log of the run just spawned under `name`.
    fn err_log(&self, name: &str) -> PathBuf {
        self.work.join(format!("{:03}-{name}.err", self.run_no))
    }
}

/// A secured run counts only if the node said it ran secured, with its default enclave.
fn check_secured(node: &str, log: &Path) -> Result<()> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let want = format!("security: enclave /kohonav/{node} (enforce)");
    if !text.contains(&want) {
        bail!(
            "the secured run's {node} did not log '{want}' (see {}): it did not run secured",
            log.display()
        );
    }
    Ok(())
}

/// The whole run's and the steady-state steps/s of a lockstep run, into `out`.
fn add_rates(out: &mut Value, sim_err: &Path, wall: f64, summary: &Path) -> Result<()> {
    let log = std::fs::read_to_string(sim_err).unwrap_or_default();
    let points = progress_points(&log);
    let (whole, how) = steps_per_s(&out["summary"], wall)
        .ok_or_else(|| anyhow!("no step count in {}", summary.display()))?;
    out["whole_run_steps_per_s"] = json!(whole);
    if let Some(&(t1, s1)) = points.first() {
        // Start-up: discovery, matching (and, secured, authentication) and the first window.
        out["first_progress_s"] = json!(t1);
        out["first_progress_step"] = json!(s1);
    }
    // Steady state: from the first progress line (discovery, matching and the first
    // window are behind it) to the last.
    match (points.first(), points.last()) {
        (Some(&(t1, s1)), Some(&(t2, s2))) if s2 > s1 && t2 > t1 => {
            out["steps_per_s"] = json!((s2 - s1) as f64 / (t2 - t1));
            out["measured_by"] = json!(format!(
                "simulator log: steps {s1}..{s2} over their timestamps (start-up excluded)"
            ));
        }
        _ => {
            out["steps_per_s"] = json!(whole);
            out["measured_by"] = json!(how);
        }
    }
    Ok(())
}

/// One lockstep case: its controller, with or without the recorder, secured or not.
#[derive(Clone, Copy)]
struct Case {
    controller: Controller,
    record: bool,
    secure: bool,
}

impl Case {
    fn new(controller: Controller, record: bool) -> Case {
        Case {
            controller,
            record,
            secure: false,
        }
    }

    fn label(self) -> String {
        format!(
            "{}{}{}",
            self.controller.tag(),
            if self.record { " + recorder" } else { "" },
            if self.secure { " secured" } else { "" }
        )
    }
}

#[derive(Clone, Copy)]
enum Controller {
    Rust(&'static str),
    Rclpy,
    /// `kohonav_bench probe-controller`: the fixed behaviour, instrumented.
    Probe,
}

impl Controller {
    /// The policy of the launch file's controller (only the Rust one is started from it).
    fn policy(self) -> &'static str {
        match self {
            Controller::Rust(p) => p,
            Controller::Rclpy | Controller::Probe => "fixed",
        }
    }

    fn tag(self) -> String {
        match self {
            Controller::Rust(p) => format!("rust-{p}"),
            Controller::Rclpy => "rclpy-fixed".into(),
            Controller::Probe => "probe-fixed".into(),
        }
    }
}

/// Machine-wide CPU busy fraction (0..1) over `interval`, from /proc/stat.
fn cpu_busy(interval: Duration) -> f64 {
    fn sample() -> Option<(u64, u64)> {
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let v: Vec<u64> = stat
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|x| x.parse().ok())
            .collect();
        let idle = v.get(3)? + v.get(4).copied().unwrap_or(0);
        Some((v.iter().sum(), idle))
    }
    let (Some((t1, i1)), Some((t2, i2))) = (sample(), {
        std::thread::sleep(interval);
        sample()
    }) else {
        return f64::NAN;
    };
    let dt = t2.saturating_sub(t1).max(1) as f64;
    1.0 - i2.saturating_sub(i1) as f64 / dt
}

/// The `RESULT {json}` line of a run's stdout.
fn result_line(work: &Path, run_no: usize, name: &str) -> Result<Value> {
    let path = work.join(format!("{run_no:03}-{name}.out"));
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let line = text
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("RESULT "))
        .ok_or_else(|| anyhow!("no RESULT line in {}", path.display()))?;
    Ok(serde_json::from_str(line)?)
}

/// Looks for a number under any of `keys`, anywhere in `v`.
fn find_number(v: &Value, keys: &[&str]) -> Option<f64> {
    match v {
        Value::Object(m) => {
            for k in keys {
                if let Some(x) = m.get(*k).and_then(Value::as_f64) {
                    return Some(x);
                }
            }
            m.values().find_map(|x| find_number(x, keys))
        }
        _ => None,
    }
}

/// Steps/s from the simulator's summary: its own rate if it reports one, else its steps over
/// its run time, else (marked) over the process's whole wall time, start-up included.
fn steps_per_s(summary: &Value, wall: f64) -> Option<(f64, &'static str)> {
    if let Some(r) = find_number(
        summary,
        &["steps_per_s", "steps_per_sec", "steps_per_second"],
    ) {
        return Some((r, "simulator summary: steps_per_s"));
    }
    let steps = find_number(summary, &["steps", "steps_done", "step_count"])?;
    if let Some(t) = find_number(
        summary,
        &[
            "elapsed_s",
            "run_s",
            "duration_s",
            "wall_s",
            "seconds",
            "loop_s",
        ],
    ) {
        return Some((steps / t, "simulator summary: steps / elapsed"));
    }
    Some((
        steps / wall,
        "steps / process wall time (includes start-up)",
    ))
}

/// `(seconds since start, step)` of the simulator's log lines
/// `kohonav_simulator  0.320 info: progress: step 500, targets 32/40, 1954 steps/s`.
fn progress_points(log: &str) -> Vec<(f64, u64)> {
    log.lines()
        .filter_map(|l| {
            let (head, rest) = l.split_once(" info: progress: step ")?;
            let t: f64 = head.split_whitespace().last()?.parse().ok()?;
            let step: u64 = rest.split(',').next()?.trim().parse().ok()?;
            Some((t, step))
        })
        .collect()
}

/// Per topic of every .mcap in a bag directory: the message count and, for the step topics,
/// the distinct steps (decoded from the recorded CDR) and the undecodable messages.
fn count_bag(dir: &Path) -> Result<Value> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("bag {}", dir.display()))? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "mcap") {
            files.push(p);
        }
    }
    if files.is_empty() {
        bail!("no .mcap in {}", dir.display());
    }
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut steps: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    let mut undecodable = 0u64;
    for f in files {
        let buf = std::fs::read(&f)?;
        for m in mcap::MessageStream::new(&buf)? {
            let m = m.with_context(|| format!("reading {}", f.display()))?;
            let topic = m.channel.topic.clone();
            *counts.entry(topic.clone()).or_insert(0) += 1;
            let step = if topics::SENSORS.iter().any(|t| topic.ends_with(t)) {
                Some(kohonav_msgs::decode::<SensorReading>(&m.data).map(|x| x.step))
            } else if topic.ends_with(topics::OUTCOME) {
                Some(kohonav_msgs::decode::<Outcome>(&m.data).map(|x| x.step))
            } else if topic.ends_with(topics::CMD_MOVE) {
                Some(kohonav_msgs::decode::<Move>(&m.data).map(|x| x.step))
            } else {
                None
            };
            match step {
                Some(Ok(k)) => {
                    steps.entry(topic).or_default().insert(k);
                }
                Some(Err(_)) => undecodable += 1,
                None => {}
            }
        }
    }
    Ok(json!({
        "messages": counts,
        "distinct_steps": steps.iter().map(|(t, s)| (t.clone(), s.len())).collect::<BTreeMap<_, _>>(),
        "undecodable": undecodable,
    }))
}

fn us(x: f64) -> String {
    format!("{x:.0} µs")
}

/// The lockstep case the secured one is compared with: the Rust fixed controller, whose
/// compute is least, so the step is most nearly DDS.
const SECURED_BASE: Case = Case {
    controller: Controller::Rust("fixed"),
    record: false,
    secure: false,
};

/// Whether `--only` and `--no-secure` leave the secured runs.
fn secure_part(args: &DdsArgs) -> bool {
    !args.no_secure && (args.only.is_empty() || args.only.iter().any(|o| o == "secure"))
}

/// The lockstep cases `--only`, `--no-rclpy`, `--no-recorder` and `--no-secure` leave.
fn cases(args: &DdsArgs) -> Vec<Case> {
    let part = |p: &str| args.only.is_empty() || args.only.iter().any(|o| o == p);
    let mut cases: Vec<Case> = Vec::new();
    if part("rust") {
        cases.extend([
            Case::new(Controller::Rust("fixed"), false),
            Case::new(Controller::Rust("kohonen"), false),
        ]);
    }
    if !args.no_rclpy && part("rclpy") {
        cases.push(Case::new(Controller::Rclpy, false));
    }
    if part("probe") {
        cases.push(Case::new(Controller::Probe, false));
    }
    if !args.no_recorder && part("recorder") {
        cases.push(Case::new(Controller::Rust("fixed"), true));
    }
    if secure_part(args) {
        if !part("rust") {
            cases.push(SECURED_BASE);
        }
        cases.push(Case {
            secure: true,
            ..SECURED_BASE
        });
    }
    cases
}

pub fn run(args: DdsArgs) -> Result<()> {
    let (work, bins) = crate::work_and_bins(&args.work_dir, "bench-dds", &args.bin_dir)?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    println!(
        "kohonav_bench dds: {} reps, up to {} Rust / {} rclpy lockstep steps per run{}, {} pings per run; {cores} cores; logs in {}",
        args.reps,
        args.steps,
        args.rclpy_steps,
        if args.sim_args.is_empty() {
            String::from(" (the paper's world)")
        } else {
            format!(" (simulator {})", args.sim_args)
        },
        args.pings,
        work.display()
    );
    let mut b = Bench {
        args: args.clone(),
        work,
        bins,
        next_domain: 99,
        run_no: 0,
        busy_runs: 0,
        max_busy: 0.0,
        quiet_calls: 0,
        keystore: None,
        hung: Vec::new(),
    };
    let secure = secure_part(&args);
    if secure {
        let dir = b.make_keystore()?;
        println!("secured runs: keystore {}", dir.display());
    }
    let mut report = json!({"reps": args.reps, "steps": args.steps, "rclpy_steps": args.rclpy_steps, "cores": cores, "sim_args": args.sim_args});
    let cases = cases(&args);

    // Repetitions interleave the ping-pong floor and every lockstep case, so that a busy or a
    // quiet spell of the machine touches all of them alike.
    let mut rtt_runs: Vec<Value> = Vec::new();
    let mut step_exchange_runs: Vec<Value> = Vec::new();
    let mut secured_floor_runs = SecuredFloors::default();
    let mut case_runs: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for rep in 0..args.reps {
        eprintln!("rep {}/{}", rep + 1, args.reps);
        rtt_runs.push(b.pingpong(Shape::Fan(1), false)?);
        step_exchange_runs.push(b.pingpong(Shape::Step, false)?);
        if secure {
            secured_floor_runs
                .rtt
                .push(b.pingpong(Shape::Fan(1), true)?);
            secured_floor_runs.step.push(b.pingpong(Shape::Step, true)?);
        }
        for &case in &cases {
            let r = b.lockstep(case)?;
            case_runs.entry(case.label()).or_default().push(r);
        }
    }
    let rtt = report_rtt(&rtt_runs, &mut report);
    let floor = report_step_exchange(&step_exchange_runs, &mut report);
    let part = |p: &str| args.only.is_empty() || args.only.iter().any(|o| o == p);
    if part("pingpong") || part("fan") {
        fan_out(&mut b, rtt, &mut report)?;
    }
    let compute = compute_floors(&args, &mut report)?;

    println!();
    let mut rates = BTreeMap::new();
    for &case in &cases {
        if case.secure {
            continue;
        }
        let name = case.label();
        let m = report_case(case, &case_runs[&name], (rtt, floor), &compute, &mut report);
        rates.insert(name, m);
    }
    print_summary(&b, (rtt, floor), &rates, &case_runs, &mut report);
    if secure {
        let unsecured = Floors {
            rtt: &rtt_runs,
            step: &step_exchange_runs,
            lockstep: &case_runs[&SECURED_BASE.label()],
        };
        let secured = Floors {
            rtt: &secured_floor_runs.rtt,
            step: &secured_floor_runs.step,
            lockstep: &case_runs[&Case {
                secure: true,
                ..SECURED_BASE
            }
            .label()],
        };
        report["security"] = report_security(unsecured, secured);
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)?;
        println!("  results written to {}", path.display());
    }
    Ok(())
}

/// (iii): the median of the 1-reply ping-pong runs' median RTTs, printed and into `report`.
fn report_rtt(rtt_runs: &[Value], report: &mut Value) -> f64 {
    let rtt_meds: Vec<f64> = rtt_runs
        .iter()
        .filter_map(|r| r["median_us"].as_f64())
        .collect();
    let rtt = median(&rtt_meds);
    let rtt_p99 = median(
        &rtt_runs
            .iter()
            .filter_map(|r| r["p99_us"].as_f64())
            .collect::<Vec<_>>(),
    );
    println!(
        "\n(iii) ping-pong, Rust <-> Rust, one Move out and one SensorReading back: RTT median {} (runs {}), p99 {}",
        us(rtt),
        join(&rtt_meds, 0),
        us(rtt_p99)
    );
    report["pingpong_rtt_us"] = json!({"median": rtt, "runs": rtt_meds, "p99": rtt_p99});
    rtt
}

/// The step exchange (a step's messages, no work): the median of its runs' median RTTs.
fn report_step_exchange(runs: &[Value], report: &mut Value) -> f64 {
    let meds: Vec<f64> = runs
        .iter()
        .filter_map(|r| r["median_us"].as_f64())
        .collect();
    let floor = median(&meds);
    println!(
        "      a step's exchange with no work in it (outcome, three readings and the pose out on the protocol's topics, one move back): RTT median {} (runs {})",
        us(floor),
        join(&meds, 0)
    );
    report["step_exchange_us"] = json!({"median": floor, "runs": meds});
    floor
}

/// The fan-out breakdown: what each extra message of an exchange costs.
fn fan_out(b: &mut Bench, rtt: f64, report: &mut Value) -> Result<()> {
    let mut fan_medians = BTreeMap::new();
    fan_medians.insert(1usize, rtt);
    for fan in 2..=b.args.max_fan.max(1) {
        let mut med = Vec::new();
        for _ in 0..b.args.reps.clamp(1, 3) {
            med.push(
                b.pingpong(Shape::Fan(fan), false)?["median_us"]
                    .as_f64()
                    .unwrap_or(f64::NAN),
            );
        }
        let m = median(&med);
        println!(
            "      1 request -> {fan} replies: RTT median {} (runs {})",
            us(m),
            join(&med, 0)
        );
        fan_medians.insert(fan, m);
    }
    if fan_medians.len() >= 2 {
        let (xs, ys): (Vec<f64>, Vec<f64>) =
            fan_medians.iter().map(|(f, m)| (*f as f64, *m)).unzip();
        let slope = ols_slope(&xs, &ys);
        println!(
            "      each extra message per exchange: about {} (least-squares slope over 1..{} replies)",
            us(slope),
            b.args.max_fan,
        );
        report["fan_out_us"] = json!(fan_medians);
        report["extra_message_us"] = json!(slope);
    }
    Ok(())
}

/// Compute alone: the same world and policy stepped in-process, no DDS.
fn compute_floors(args: &DdsArgs, report: &mut Value) -> Result<BTreeMap<String, f64>> {
    let mut compute = BTreeMap::new();
    for kind in [learners::PolicyKind::Fixed, learners::PolicyKind::Kohonen] {
        let c = compute_floor(kind, args.seed, args.steps)?;
        compute.insert(kind.name().to_string(), c);
    }
    println!(
        "\ncompute alone (world + policy in one process, no DDS): {}",
        compute
            .iter()
            .map(|(k, v)| format!("{k} {:.1} µs/step", v))
            .collect::<Vec<_>>()
            .join(", ")
    );
    report["compute_us_per_step"] = json!(compute);
    Ok(compute)
}

/// One lockstep case's results, printed and into `report`; its median steady steps/s.
fn report_case(
    case: Case,
    runs: &[Value],
    (rtt, floor): (f64, f64),
    compute: &BTreeMap<String, f64>,
    report: &mut Value,
) -> f64 {
    let name = case.label();
    let of = |f: &dyn Fn(&Value) -> Option<f64>| runs.iter().filter_map(f).collect::<Vec<f64>>();
    let sps = of(&|r| r["steps_per_s"].as_f64());
    let whole = of(&|r| r["whole_run_steps_per_s"].as_f64());
    let steps = of(&|r| r["summary"]["steps"].as_f64());
    let m = median(&sps);
    let step_us = 1e6 / m;
    let what = match (case.controller, case.record) {
        (Controller::Rclpy, _) => "(ii)",
        (Controller::Probe, _) => "(v)",
        (_, true) => "(iv)",
        _ => "(i)",
    };
    println!(
        "{what} lockstep {name}: {m:.0} steps/s steady (runs {}), {} per step = {:.2} x RTT = {:.2} x the step exchange; whole run incl. start-up {:.0} steps/s; {:.0} steps per run",
        join(&sps, 0),
        us(step_us),
        step_us / rtt,
        step_us / floor,
        median(&whole),
        median(&steps)
    );
    if let (Controller::Rust(p), false) = (case.controller, case.record)
        && let Some(c) = compute.get(p)
    {
        println!(
            "      of which world + policy compute {c:.1} µs; the rest, {}, is DDS and the two processes' scheduling",
            us(step_us - c)
        );
    }
    if let Controller::Rclpy | Controller::Probe = case.controller {
        print_step_breakdown(case.controller, runs);
    }
    let mut loss = Vec::new();
    if case.record {
        for r in runs {
            let l = recorder_loss(r);
            println!("      recorder: {}", l["text"].as_str().unwrap_or(""));
            loss.push(l);
        }
    }
    report["lockstep"][&name] = json!({"steps_per_s_median": m, "steps_per_s_runs": sps, "whole_run_steps_per_s_median": median(&whole), "step_us": step_us, "step_over_rtt": step_us / rtt, "step_over_step_exchange": step_us / floor, "recorder": loss, "runs": runs});
    m
}

/// Where a step goes, as the rclpy or the instrumented controller timed it (medians).
fn print_step_breakdown(controller: Controller, runs: &[Value]) {
    let med =
        |f: &dyn Fn(&Value) -> Option<f64>| median(&runs.iter().filter_map(f).collect::<Vec<_>>());
    let t = |k: &str| med(&|r| r["controller_result"]["timing"][k].as_f64());
    println!(
        "      where a step goes, seen by the {} controller (medians): move sent -> first input {} (the simulator's turn and the transport both ways), first -> last of the 4 inputs {}, last input -> move sent {} (of which publish {}); own clock {:.0} steps/s",
        if let Controller::Rclpy = controller {
            "rclpy"
        } else {
            "instrumented Rust"
        },
        us(t("sent_to_first_input_us")),
        us(t("first_to_last_input_us")),
        us(t("last_input_to_sent_us")),
        us(t("publish_call_us")),
        med(&|r| r["controller_result"]["steps_per_s"].as_f64())
    );
}

/// The summary lines: the floor, each case against its targets, the recorder's loss, how
/// busy the machine was.
fn print_summary(
    b: &Bench,
    (rtt, floor): (f64, f64),
    rates: &BTreeMap<String, f64>,
    case_runs: &BTreeMap<String, Vec<Value>>,
    report: &mut Value,
) {
    println!("\nsummary:");
    println!("  ping-pong RTT (the floor of one exchange): {}", us(rtt));
    println!(
        "  step exchange (the floor of a step: its messages, no work): {}",
        us(floor)
    );
    for (name, m) in rates {
        let step_us = 1e6 / m;
        println!(
            "  {name}: {m:.0} steps/s, {}/step; step/RTT {:.2} (target <= 1.5: {}); step / step exchange {:.2}; >= 2000 steps/s: {}",
            us(step_us),
            step_us / rtt,
            if step_us / rtt <= 1.5 {
                "met"
            } else {
                "MISSED"
            },
            step_us / floor,
            if *m >= 2000.0 { "met" } else { "MISSED" }
        );
    }
    if let (Some(r), Some(p)) = (rates.get("rust-fixed"), rates.get("rclpy-fixed")) {
        println!(
            "  Rust controller / rclpy controller (fixed behaviour): {:.2}x the steps/s",
            r / p
        );
        report["rust_over_rclpy"] = json!(r / p);
    }
    if let Some(runs) = case_runs.get("rust-fixed + recorder") {
        let (lost, exp) = runs.iter().map(recorder_loss).fold((0, 0), |(l, e), x| {
            (
                l + x["lost"].as_u64().unwrap_or(0),
                e + x["expected"].as_u64().unwrap_or(0),
            )
        });
        println!(
            "  recorder loss: {lost} of {exp} step messages over {} runs ({:.3}%)",
            runs.len(),
            100.0 * lost as f64 / exp.max(1) as f64
        );
    }
    println!(
        "  machine: {} of {} runs started with other load above {:.0}% CPU (highest {:.0}%){}",
        b.busy_runs,
        b.run_no_runs(),
        100.0 * b.args.busy_max,
        100.0 * b.max_busy,
        if b.busy_runs > 0 {
            "; those numbers are pessimistic"
        } else {
            ""
        }
    );
    if !b.hung.is_empty() {
        println!(
            "  ping-pong runs that hung (an answer never came) and were run again: {}",
            b.hung.join(", ")
        );
    }
    report["hung_pingpong_runs"] = json!(b.hung);
    report["busy_runs"] = json!(b.busy_runs);
    report["max_busy"] = json!(b.max_busy);
}

fn join_u(v: &BTreeSet<u64>) -> String {
    v.iter().map(u64::to_string).collect::<Vec<_>>().join("/")
}

fn join(v: &[f64], decimals: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.decimals$}"))
        .collect::<Vec<_>>()
        .join("/")
}

/// µs per step of `kind` stepping the seed's world in this process (the best of 5 runs of
/// the same run, capped at `cap` steps).
fn compute_floor(kind: learners::PolicyKind, seed: u64, cap: u64) -> Result<f64> {
    let config = sim_world::WorldConfig::default();
    let params = learners::PolicyParams::default();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let r = learners::training::train_run(
            &config,
            kind,
            &params,
            sim_world::RunSeeds::new(seed, 0),
            cap,
        )?;
        let per = t.elapsed().as_secs_f64() * 1e6 / r.total_steps.max(1) as f64;
        best = best.min(per);
    }
    Ok(best)
}

/// Recorded vs published for the step topics of one recorder run. A run of S steps (the
/// summary's `steps`) publishes, once each, the readings of steps 0..S-1 on each sensor, the
/// outcomes of steps 0..S-1, and the controller's moves 0..S-1 (lockstep re-sends publish a
/// step again; those repeats are not counted). Loss = the steps of those ranges missing from
/// the bag.
fn recorder_loss(run: &Value) -> Value {
    let rec = &run["recorded"];
    let steps = run["summary"]["steps"].as_u64().unwrap_or(0);
    let topics = [
        topics::SENSOR_LEFT,
        topics::SENSOR_AHEAD,
        topics::SENSOR_RIGHT,
        topics::OUTCOME,
        topics::CMD_MOVE,
    ];
    let mut expected = 0u64;
    let mut got = 0u64;
    let mut per = Vec::new();
    for t in topics {
        let d = rec["distinct_steps"][t].as_u64().unwrap_or(0).min(steps);
        expected += steps;
        got += d;
        per.push(format!("{} {d}/{steps}", t.rsplit('/').next().unwrap_or(t)));
    }
    let pose = rec["messages"][topics::POSE].as_u64().unwrap_or(0);
    let lost = expected - got;
    json!({
        "expected": expected,
        "recorded": got,
        "lost": lost,
        "loss_fraction": lost as f64 / expected.max(1) as f64,
        "pose_messages": pose,
        "undecodable": rec["undecodable"],
        "text": format!(
            "{got} of {expected} step messages recorded, loss {:.3}% ({}; pose {pose} messages for {steps} steps; {} undecodable)",
            100.0 * lost as f64 / expected.max(1) as f64,
            per.join(", "),
            rec["undecodable"]
        ),
    })
}

fn ols_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let num: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    num / den
}

/// The secured ping-pong and step-exchange runs, one of each per repetition.
#[derive(Default)]
struct SecuredFloors {
    rtt: Vec<Value>,
    step: Vec<Value>,
}

/// One side of the security comparison: its runs of the ping-pong, the step exchange and the
/// lockstep loop.
struct Floors<'a> {
    rtt: &'a [Value],
    step: &'a [Value],
    lockstep: &'a [Value],
}

/// One side's medians: steps/s, the step's time, the two floors and the step over each.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cost {
    steps_per_s: f64,
    step_us: f64,
    rtt_us: f64,
    step_exchange_us: f64,
}

impl Cost {
    fn of(f: &Floors) -> Cost {
        let med = |runs: &[Value], key: &str| {
            median(
                &runs
                    .iter()
                    .filter_map(|r| r[key].as_f64())
                    .collect::<Vec<_>>(),
            )
        };
        let steps_per_s = med(f.lockstep, "steps_per_s");
        Cost {
            steps_per_s,
            step_us: 1e6 / steps_per_s,
            rtt_us: med(f.rtt, "median_us"),
            step_exchange_us: med(f.step, "median_us"),
        }
    }

    fn over_rtt(self) -> f64 {
        self.step_us / self.rtt_us
    }

    fn over_step_exchange(self) -> f64 {
        self.step_us / self.step_exchange_us
    }

    /// The row's numbers in the table's column order.
    fn row(self) -> [f64; 6] {
        [
            self.steps_per_s,
            self.step_us,
            self.rtt_us,
            self.over_rtt(),
            self.step_exchange_us,
            self.over_step_exchange(),
        ]
    }

    fn json(self) -> Value {
        json!({"steps_per_s": self.steps_per_s, "step_us": self.step_us, "pingpong_rtt_us": self.rtt_us, "step_over_rtt": self.over_rtt(), "step_exchange_us": self.step_exchange_us, "step_over_step_exchange": self.over_step_exchange()})
    }
}

/// Secured/unsecured steps/s of each repetition (the two runs of a repetition are neighbours
/// in time, so a busy spell touches both).
fn paired_ratios(unsecured: &[Value], secured: &[Value]) -> Vec<f64> {
    unsecured
        .iter()
        .zip(secured)
        .filter_map(|(u, s)| Some(s["steps_per_s"].as_f64()? / u["steps_per_s"].as_f64()?))
        .collect()
}

/// The security table: the unsecured and the secured loop and floors, and their ratios.
fn report_security(unsecured: Floors, secured: Floors) -> Value {
    let (u, s) = (Cost::of(&unsecured), Cost::of(&secured));
    let paired = paired_ratios(unsecured.lockstep, secured.lockstep);
    let ratio: Vec<f64> = u.row().iter().zip(s.row()).map(|(u, s)| s / u).collect();
    println!(
        "\nsecurity cost: lockstep rust-fixed, ping-pong and step exchange, each unsecured and with every participant secured (DDS Security, enforce), medians of the same repetitions:"
    );
    println!(
        "  {:<18} {:>9} {:>9} {:>14} {:>9} {:>14} {:>14}",
        "", "steps/s", "step", "ping-pong RTT", "step/RTT", "step exchange", "step/exchange"
    );
    for (name, c) in [("unsecured", u), ("secured", s)] {
        let [sps, step, rtt, over_rtt, ex, over_ex] = c.row();
        println!(
            "  {name:<18} {sps:>9.0} {:>9} {:>14} {over_rtt:>9.2} {:>14} {over_ex:>14.2}",
            us(step),
            us(rtt),
            us(ex)
        );
    }
    let r = |i: usize| format!("{:.2}x", ratio[i]);
    println!(
        "  {:<18} {:>9} {:>9} {:>14} {:>9} {:>14} {:>14}",
        "secured/unsecured",
        r(0),
        r(1),
        r(2),
        r(3),
        r(4),
        r(5)
    );
    let of = |runs: &[Value], key: &str| -> Vec<f64> {
        runs.iter().filter_map(|r| r[key].as_f64()).collect()
    };
    let steps_of = |runs: &[Value]| -> BTreeSet<u64> {
        runs.iter()
            .filter_map(|r| r["summary"]["steps"].as_u64())
            .collect()
    };
    let (u_steps, s_steps) = (steps_of(unsecured.lockstep), steps_of(secured.lockstep));
    let same_steps = u_steps == s_steps && u_steps.len() == 1;
    let (u_start, s_start) = (
        median(&of(unsecured.lockstep, "first_progress_s")),
        median(&of(secured.lockstep, "first_progress_s")),
    );
    println!(
        "  secured/unsecured steps/s of each repetition: {} (median {:.2}); steps/s of the runs: unsecured {}, secured {}",
        join(&paired, 2),
        median(&paired),
        join(&of(unsecured.lockstep, "steps_per_s"), 0),
        join(&of(secured.lockstep, "steps_per_s"), 0)
    );
    println!(
        "  start-up (the simulator's first progress line, step {}): unsecured {u_start:.2} s, secured {s_start:.2} s (authentication and key exchange with every peer); steps per run {}",
        median(&of(secured.lockstep, "first_progress_step")),
        if same_steps {
            format!(
                "the same in every run, secured or not ({})",
                join_u(&u_steps)
            )
        } else {
            format!(
                "DIFFER: unsecured {}, secured {}",
                join_u(&u_steps),
                join_u(&s_steps)
            )
        }
    );
    json!({"unsecured": u.json(), "secured": s.json(), "first_progress_s": {"unsecured": u_start, "secured": s_start}, "same_steps": same_steps, "secured_over_unsecured": {"steps_per_s": ratio[0], "step_us": ratio[1], "pingpong_rtt_us": ratio[2], "step_over_rtt": ratio[3], "step_exchange_us": ratio[4], "step_over_step_exchange": ratio[5], "steps_per_s_paired_median": median(&paired), "steps_per_s_paired": paired}})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(key: &str, xs: &[f64]) -> Vec<Value> {
        xs.iter().map(|x| json!({ key: x })).collect()
    }

    #[test]
    fn cost_is_the_medians_and_the_step_over_each_floor() {
        let lockstep = runs("steps_per_s", &[1000.0, 4000.0, 2000.0]);
        let rtt = runs("median_us", &[100.0, 250.0, 200.0]);
        let step = runs("median_us", &[400.0, 250.0, 300.0]);
        let c = Cost::of(&Floors {
            rtt: &rtt,
            step: &step,
            lockstep: &lockstep,
        });
        assert_eq!(c.steps_per_s, 2000.0);
        assert_eq!(c.step_us, 500.0);
        assert_eq!(c.rtt_us, 200.0);
        assert_eq!(c.over_rtt(), 2.5);
        assert_eq!(c.over_step_exchange(), 500.0 / 300.0);
    }

    #[test]
    fn paired_ratios_are_per_repetition() {
        let u = runs("steps_per_s", &[2000.0, 1000.0]);
        let s = runs("steps_per_s", &[1000.0, 1000.0]);
        assert_eq!(paired_ratios(&u, &s), vec![0.5, 1.0]);
    }

    #[test]
    fn a_secured_run_without_its_enclave_line_is_refused() {
        let dir = std::env::temp_dir().join(format!("kohonav-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("sim.err");
        std::fs::write(&log, "kohonav_simulator 0.1 info: progress: step 100\n").unwrap();
        assert!(check_secured("simulator", &log).is_err());
        std::fs::write(
            &log,
            "kohonav_simulator 0.0 info: /simulator: security: enclave /kohonav/simulator (enforce), /k/enclaves/kohonav/simulator\n",
        )
        .unwrap();
        check_secured("simulator", &log).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
