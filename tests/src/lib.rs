//! Helpers for the system tests: where the built binaries and the ROS 2 venv are, processes
//! that are killed when a test ends (`kohonav_supervisor`'s children, as `kohonav launch` runs
//! them), the node stack of `launch/train.launch.yaml` (started through the `kohonav launch`
//! library, node by node, so a test can still kill or restart one), and the network-safety
//! check every DDS test makes first.
//!
//! The tests run inside `launch_scripts/netns.sh` (the README's test command does that), so
//! every DDS participant they start sees only loopback. Each test uses its own ROS domain id so
//! tests running in parallel in that namespace never see each other.

use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use kohonav::launch::{LaunchFile, Plan};
use kohonav_supervisor::Child;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repo")
        .to_path_buf()
}

/// Where the release binaries of the workspace are.
pub fn bin_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("target"));
    target.join("release")
}

/// The launch file of the node stack.
pub fn train_launch_file() -> PathBuf {
    repo_root().join("launch/train.launch.yaml")
}

/// The nodes `nodes` of `launch/train.launch.yaml` with launch arguments `domain` and `run_dir`
/// given, and `args` for the others; panics if the file or a name is wrong.
pub fn train_plan(domain: u16, run_dir: &Path, nodes: &[&str], args: &[(&str, &str)]) -> Plan {
    let mut all = vec![
        ("domain".to_string(), domain.to_string()),
        ("run_dir".to_string(), run_dir.display().to_string()),
    ];
    all.extend(args.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    LaunchFile::read(&train_launch_file())
        .and_then(|f| f.plan(&all))
        .and_then(|p| p.only(nodes))
        .unwrap_or_else(|e| panic!("launch/train.launch.yaml: {e}"))
}

/// The nodes of `launch/train.launch.yaml`, in the file's order: the stack the tests start
/// (the one list of them; a test that needs all of them iterates over this).
pub fn stack_nodes() -> Vec<String> {
    let args =
        [("domain", "0"), ("run_dir", "/nonexistent")].map(|(k, v)| (k.to_string(), v.to_string()));
    LaunchFile::read(&train_launch_file())
        .and_then(|f| f.plan(&args))
        .unwrap_or_else(|e| panic!("launch/train.launch.yaml: {e}"))
        .nodes
        .into_iter()
        .map(|n| n.name)
        .collect()
}

/// A release binary of the workspace (`launch_scripts/test.sh` builds them all before the tests).
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo build --workspace --release` first",
        path.display()
    );
    path
}

/// `kohonav experiment --policy kohonen --runs 1 --seed S --json`: run 0's steps per target,
/// what `kohonav run --seed S` and a lockstep stack of seed S take. Panics unless the run is
/// complete (no capped run).
pub fn experiment_steps(seed: u64) -> Vec<u64> {
    let out = std::process::Command::new(bin("kohonav"))
        .args(["experiment", "--policy", "kohonen", "--runs", "1", "--json"])
        .args(["--seed", &seed.to_string()])
        .stderr(std::process::Stdio::null())
        .output()
        .expect("running kohonav experiment");
    assert!(out.status.success(), "kohonav experiment failed");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("experiment JSON");
    let p = &v["policies"]["kohonen"];
    assert_eq!(p["capped_runs"], 0, "seed {seed} must be a complete run");
    p["per_run_steps"][0]
        .as_array()
        .expect("run 0's steps")
        .iter()
        .map(|x| x.as_u64().expect("a count"))
        .collect()
}

/// `kohonav run --robots N`'s result: what a fleet run over DDS of the same seed must give.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeadlessFleet {
    /// World steps (each robot moved once in each).
    pub world_steps: u64,
    /// Per robot: its steps per target and its collisions.
    pub robots: Vec<(Vec<u64>, u64)>,
    /// The fleet's robot steps per target.
    pub fleet: Vec<u64>,
}

/// `kohonav run --robots ROBOTS --seed SEED EXTRA..`, parsed.
pub fn headless_fleet(robots: u32, seed: u64, extra: &[&str]) -> HeadlessFleet {
    let out = std::process::Command::new(bin("kohonav"))
        .args([
            "run",
            "--robots",
            &robots.to_string(),
            "--seed",
            &seed.to_string(),
        ])
        .args(extra)
        .output()
        .expect("running kohonav run");
    assert!(out.status.success(), "kohonav run --robots {robots} failed");
    let text = String::from_utf8(out.stdout).expect("UTF-8");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), robots as usize + 2, "{text}");
    // `world: S world steps ...`
    let world_steps = lines[0]
        .split(": ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    let list = |line: &str| -> Vec<u64> {
        serde_json::from_str(line.rsplit_once(": ").expect("a list").1).expect("a list")
    };
    let per_robot = lines[1..=robots as usize]
        .iter()
        .map(|l| {
            // `rK: S steps, T targets, C collisions; steps per target: [..]`
            let collisions = l
                .split(", ")
                .find(|p| p.contains(" collisions;"))
                .and_then(|p| p.split(' ').next())
                .and_then(|c| c.parse().ok())
                .unwrap_or_else(|| panic!("{l}"));
            (list(l), collisions)
        })
        .collect();
    HeadlessFleet {
        world_steps,
        robots: per_robot,
        fleet: list(lines[robots as usize + 1]),
    }
}

/// A JSON file (a node's summary); panics naming the file if it is missing or not JSON.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The Python of the ROS 2 venv (`launch_scripts/setup_ros.sh` makes it).
pub fn venv_python() -> PathBuf {
    let p = repo_root().join(".venv-ros/bin/python");
    assert!(
        p.exists(),
        "{} missing: run launch_scripts/setup_ros.sh",
        p.display()
    );
    p
}

/// Panics unless this process's network namespace has no interface but loopback. Every test
/// that opens DDS calls this first: nothing a test starts may reach a real network.
pub fn require_loopback_only() {
    let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev readable");
    let others: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .filter(|name| *name != "lo")
        .collect();
    assert!(
        others.is_empty(),
        "refusing to start DDS: this network namespace has interfaces {others:?}; run the tests through \
         launch_scripts/test.sh (or launch_scripts/netns.sh cargo test ...)"
    );
}

/// A process of a test: the supervisor's [`Child`] (its `name`, its `child`, `wait_timeout`,
/// `interrupt`, ...), killed and reaped when dropped, so a failing test leaves nothing behind.
pub struct Proc(Child);

impl Proc {
    /// Starts `cmd`; a test that cannot start its process fails here.
    pub fn spawn(name: &str, cmd: &mut Command) -> Proc {
        Proc(Child::spawn(name, cmd).unwrap_or_else(|e| panic!("{name}: {e}")))
    }
}

impl Deref for Proc {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl DerefMut for Proc {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

/// A fresh scratch directory under the target directory, removed and recreated.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = repo_root().join("target").join("test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The processes of one system test, with a scratch directory for their logs and summaries.
/// Every process is started as `binary --domain D args...` with stderr to `<log>.log` and stdout
/// to `<log>.out`; they are killed when the run is dropped.
pub struct Run {
    pub dir: PathBuf,
    pub domain: u16,
    pub procs: Vec<Proc>,
}

impl Run {
    /// Refuses to start outside a loopback-only network namespace.
    pub fn new(name: &str, domain: u16) -> Run {
        require_loopback_only();
        Run {
            dir: scratch_dir(name),
            domain,
            procs: Vec::new(),
        }
    }

    /// A run in the namespace of launch_scripts/hosts.sh's bridge (which has the bridge and
    /// its veths besides loopback, and nothing that leaves the machine): checked by the
    /// interfaces being only those.
    pub fn new_beside_hosts(name: &str) -> Run {
        let dev = std::fs::read_to_string("/proc/net/dev").expect("/proc/net/dev readable");
        for iface in dev.lines().skip(2).filter_map(|l| l.split(':').next()) {
            let iface = iface.trim();
            let ours = iface == "lo"
                || iface == "br0"
                || iface
                    .strip_prefix('h')
                    .is_some_and(|k| k.parse::<u32>().is_ok());
            assert!(
                ours,
                "refusing to start DDS beside interface {iface}: not hosts.sh's"
            );
        }
        Run {
            dir: scratch_dir(name),
            domain: 0,
            procs: Vec::new(),
        }
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Starts `binary` on the run's domain; returns its index in [`Run::procs`].
    pub fn spawn(&mut self, log: &str, binary: &str, args: &[&str]) -> usize {
        let mut cmd = Command::new(bin(binary));
        cmd.arg("--domain")
            .arg(self.domain.to_string())
            .args(args)
            .env("ROS_DISTRO", "kilted")
            .env_remove("ROS_DOMAIN_ID")
            .stdin(std::process::Stdio::null());
        self.log_to(&mut cmd, log);
        self.procs.push(Proc::spawn(log, &mut cmd));
        self.procs.len() - 1
    }

    /// Starts `cmd` as it is (another program, or a binary under `nsenter` on one of
    /// launch_scripts/hosts.sh's hosts), logging like [`Run::spawn`]; its index.
    pub fn spawn_command(&mut self, log: &str, cmd: &mut Command) -> usize {
        cmd.stdin(std::process::Stdio::null());
        self.log_to(cmd, log);
        self.procs.push(Proc::spawn(log, cmd));
        self.procs.len() - 1
    }

    /// The nodes `nodes` of `launch/train.launch.yaml` on this run: `domain` and `run_dir` are
    /// the run's (so summaries land in [`Run::path`]), `args` sets other launch arguments.
    /// Change a node's flags through [`Plan::node_mut`] before [`Run::launch`].
    pub fn stack(&self, nodes: &[&str], args: &[(&str, &str)]) -> Plan {
        train_plan(self.domain, &self.dir, nodes, args)
    }

    /// Starts the plan's nodes in its order, each as a process of the run named after its node's
    /// label (its name, or `r2.controller` in a namespace; its index: [`Run::node`]), with the
    /// command line `kohonav launch` would give it.
    pub fn launch(&mut self, plan: &Plan) {
        let bins = bin_dir();
        plan.check_executables(&bins)
            .unwrap_or_else(|e| panic!("{e}: run `cargo build --workspace --release` first"));
        for n in &plan.nodes {
            let mut cmd = n.command(&bins);
            cmd.env("ROS_DISTRO", "kilted");
            let label = n.label();
            self.log_to(&mut cmd, &label);
            self.procs.push(Proc::spawn(&label, &mut cmd));
        }
    }

    /// The index in [`Run::procs`] of the process named `name` (the last one, if several).
    pub fn node(&self, name: &str) -> usize {
        self.procs
            .iter()
            .rposition(|p| p.name == name)
            .unwrap_or_else(|| panic!("no process {name} in this run"))
    }

    /// `cmd`'s stderr to `<log>.log` and its stdout to `<log>.out` in the run's directory.
    fn log_to(&self, cmd: &mut Command, log: &str) {
        let (err, out) = (
            self.path(&format!("{log}.log")),
            self.path(&format!("{log}.out")),
        );
        kohonav_supervisor::log_to(cmd, Some(&err), Some(&out)).unwrap_or_else(|e| panic!("{e}"));
    }

    /// What process `name` wrote to stderr so far.
    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.path(&format!("{name}.log"))).unwrap_or_default()
    }

    /// What process `name` wrote to stdout so far.
    pub fn out(&self, name: &str) -> String {
        std::fs::read_to_string(self.path(&format!("{name}.out"))).unwrap_or_default()
    }

    /// The tail of every log of the run, for assertion messages.
    pub fn logs(&self) -> String {
        let mut s = String::new();
        for p in &self.procs {
            let log = self.log(&p.name);
            let tail: String = log
                .chars()
                .rev()
                .take(4000)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            s += &format!("--- {}.log (tail)\n{tail}\n", p.name);
        }
        s
    }

    /// Waits for process `i` to exit; panics (with the logs) if it does not, fails or panicked.
    pub fn expect_exit_ok(&mut self, i: usize, timeout: Duration) {
        let status = self.procs[i].wait_timeout(timeout);
        let name = self.procs[i].name.clone();
        match status {
            Some(s) => assert!(s.success(), "{name} exited with {s}\n{}", self.logs()),
            None => panic!("{name} still running after {timeout:?}\n{}", self.logs()),
        }
        let log = self.log(&name);
        assert!(!log.contains("panicked"), "{name} panicked:\n{log}");
    }

    /// SIGINT, and a clean exit within 10 s.
    pub fn interrupt_ok(&mut self, i: usize) {
        let status = self.procs[i].interrupt(Duration::from_secs(10));
        let name = self.procs[i].name.clone();
        match status {
            Some(s) => assert!(
                s.success(),
                "{name} exited with {s} on SIGINT\n{}",
                self.logs()
            ),
            None => panic!("{name} did not stop on SIGINT\n{}", self.logs()),
        }
    }

    /// SIGKILL (`kill -9`): no handler runs, nothing is flushed or finished.
    pub fn kill9(&mut self, i: usize) {
        let s = self.procs[i]
            .kill()
            .unwrap_or_else(|| panic!("reaping {}", self.procs[i].name));
        assert!(
            !s.success() && s.code().is_none(),
            "{} was not killed by the signal: {s}",
            self.procs[i].name
        );
    }

    /// A JSON file of the run (a node's `--summary`).
    pub fn json(&self, file: &str) -> serde_json::Value {
        let p = self.path(file);
        let text = std::fs::read_to_string(&p)
            .unwrap_or_else(|e| panic!("{}: {e}\n{}", p.display(), self.logs()));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    }

    /// Polls until `f` gives a value; panics with the logs after `timeout`.
    pub fn wait_for<T>(&self, what: &str, timeout: Duration, f: impl Fn(&Run) -> Option<T>) -> T {
        let end = Instant::now() + timeout;
        loop {
            if let Some(v) = f(self) {
                return v;
            }
            assert!(
                Instant::now() < end,
                "timed out after {timeout:?} waiting for {what}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(3));
        }
    }

    /// Polls until `f` holds; panics with the logs after `timeout`.
    pub fn wait_until(&self, what: &str, timeout: Duration, f: impl Fn(&Run) -> bool) {
        self.wait_for(what, timeout, |r| f(r).then_some(()))
    }

    /// Waits until `name`'s log contains `what`.
    pub fn wait_for_log(&self, name: &str, what: &str, timeout: Duration) {
        self.wait_until(&format!("{what:?} in {name}.log"), timeout, |r| {
            r.log(name).contains(what)
        })
    }
}
