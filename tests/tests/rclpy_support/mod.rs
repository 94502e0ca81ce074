//! What the rclpy interop tests share (`#[path]`-included by each `rclpy_*.rs`): the Rust nodes
//! from `launch/train.launch.yaml` and the venv's Python programs in `tests/py/`, each with the
//! test's own ROS domain, their output in a scratch directory, and the `RESULT {json}` line the Python
//! programs print.
//!
//! Every rclpy process gets `FASTDDS_DEFAULT_PROFILES_FILE=tests/fastdds/heartbeat_100ms.xml`:
//! a Fast DDS writer's first sample on a new reliable match to a rustdds reader otherwise waits
//! for Fast DDS's 3 s heartbeat (spike NOTES §9).

#![allow(dead_code)]

use std::fs::File;
use std::path::PathBuf;
use std::process::{Command, ExitStatus, Stdio};
use std::time::Duration;

use kohonav::launch::Plan;
use kohonav_tests::{
    Proc, bin_dir, repo_root, require_loopback_only, scratch_dir, train_plan, venv_python,
};
use serde_json::Value;

/// One test's processes: its domain, its scratch directory, and everything it started (killed
/// on drop, so a failing assertion leaves nothing running).
pub struct Stack {
    pub domain: u16,
    pub dir: PathBuf,
    procs: Vec<(String, Proc)>,
}

impl Stack {
    /// Checks the network namespace first: nothing here may reach a real network.
    pub fn new(test: &str, domain: u16) -> Stack {
        require_loopback_only();
        assert!(
            (31..=49).contains(&domain) || (120..=129).contains(&domain),
            "rclpy tests use ROS domains 31..49 and 120..129"
        );
        Stack {
            domain,
            dir: scratch_dir(test),
            procs: Vec::new(),
        }
    }

    fn out_files(&self, name: &str) -> (File, File) {
        let o = File::create(self.dir.join(format!("{name}.out"))).expect("stdout file");
        let e = File::create(self.dir.join(format!("{name}.err"))).expect("stderr file");
        (o, e)
    }

    /// The nodes `nodes` of `launch/train.launch.yaml` on this test's domain, with the scratch
    /// directory as `run_dir` and `args` for other launch arguments. A test changes one node's
    /// flags through [`Plan::node_mut`] before [`Stack::launch`].
    pub fn plan(&self, nodes: &[&str], args: &[(&str, &str)]) -> Plan {
        train_plan(self.domain, &self.dir, nodes, args)
    }

    /// Starts the plan's nodes in its order, each named after its node, with the command line
    /// `kohonav launch` would give it.
    pub fn launch(&mut self, plan: &Plan) {
        let bins = bin_dir();
        plan.check_executables(&bins)
            .unwrap_or_else(|e| panic!("{e}: run `cargo build --workspace --release` first"));
        for n in &plan.nodes {
            let mut cmd = n.command(&bins);
            self.env(&mut cmd);
            self.spawn(&n.name, cmd);
        }
    }

    /// A command for `tests/py/<script>` under the venv's Python.
    pub fn py_cmd(&self, script: &str, args: &[&str]) -> Command {
        let py_dir = repo_root().join("tests/py");
        let mut c = Command::new(venv_python());
        c.arg(py_dir.join(script)).args(args).current_dir(&py_dir);
        self.env(&mut c);
        c.env("PYTHONUNBUFFERED", "1")
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
            .env("FASTDDS_DEFAULT_PROFILES_FILE", fastdds_profile());
        c
    }

    fn env(&self, c: &mut Command) {
        c.env("ROS_DOMAIN_ID", self.domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .stdin(Stdio::null());
    }

    /// Starts `cmd` with stdout/stderr in `<dir>/<name>.out|.err`.
    pub fn spawn(&mut self, name: &str, mut cmd: Command) {
        let (o, e) = self.out_files(name);
        cmd.stdout(o).stderr(e);
        let p = Proc::spawn(name, &mut cmd);
        self.procs.push((name.to_string(), p));
    }

    pub fn proc(&mut self, name: &str) -> &mut Proc {
        &mut self
            .procs
            .iter_mut()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no process {name}"))
            .1
    }

    /// Waits up to `timeout` for `name` to exit by itself; panics (with every log) if it does not.
    pub fn wait(&mut self, name: &str, timeout: Duration) -> ExitStatus {
        match self.proc(name).wait_timeout(timeout) {
            Some(s) => s,
            None => panic!("{name} did not finish within {timeout:?}\n{}", self.logs()),
        }
    }

    /// SIGINT, then up to `timeout` for the exit.
    pub fn interrupt(&mut self, name: &str, timeout: Duration) -> Option<ExitStatus> {
        self.proc(name).interrupt(timeout)
    }

    /// Whether `name` is still running.
    pub fn running(&mut self, name: &str) -> bool {
        self.proc(name)
            .child
            .try_wait()
            .expect("try_wait")
            .is_none()
    }

    /// Runs a Python program to its end (at most `timeout`) and returns its exit status and
    /// its RESULT json.
    pub fn run_py(
        &mut self,
        name: &str,
        script: &str,
        args: &[&str],
        timeout: Duration,
    ) -> (ExitStatus, Value) {
        self.spawn(name, self.py_cmd(script, args));
        let status = self.wait(name, timeout);
        (status, self.result(name))
    }

    /// The `RESULT {json}` line of `<name>.out`; panics with every log if there is none.
    pub fn result(&self, name: &str) -> Value {
        let text =
            std::fs::read_to_string(self.dir.join(format!("{name}.out"))).unwrap_or_default();
        match text.lines().rev().find_map(|l| l.strip_prefix("RESULT ")) {
            Some(json) => serde_json::from_str(json)
                .unwrap_or_else(|e| panic!("{name}: bad RESULT json: {e}: {json}")),
            None => panic!("{name} printed no RESULT line\n{}", self.logs()),
        }
    }

    /// Every process's stdout and stderr (the tail of each), for failure messages.
    pub fn logs(&self) -> String {
        let mut out = String::new();
        let mut names: Vec<&str> = self.procs.iter().map(|(n, _)| n.as_str()).collect();
        names.sort();
        for n in names {
            for ext in ["out", "err"] {
                let p = self.dir.join(format!("{n}.{ext}"));
                let text = std::fs::read_to_string(&p).unwrap_or_default();
                let tail: String = {
                    let lines: Vec<&str> = text.lines().collect();
                    lines[lines.len().saturating_sub(40)..].join("\n")
                };
                out.push_str(&format!(
                    "----- {} ({} bytes)\n{}\n",
                    p.display(),
                    text.len(),
                    tail
                ));
            }
        }
        out
    }
}

impl Drop for Stack {
    /// SIGINT to everything still running (a node that exits cleanly leaves the DDS graph at
    /// once), up to 3 s for all of them, then `Proc`'s own drop kills what is left.
    fn drop(&mut self) {
        for (_, p) in self.procs.iter_mut() {
            if p.child.try_wait().ok().flatten().is_none() {
                let _ = Command::new("kill")
                    .arg("-INT")
                    .arg(p.child.id().to_string())
                    .status();
            }
        }
        for (_, p) in self.procs.iter_mut() {
            let _ = p.wait_timeout(Duration::from_secs(3));
        }
    }
}

/// The Fast DDS profile every rclpy process loads.
pub fn fastdds_profile() -> PathBuf {
    let p = repo_root().join("tests/fastdds/heartbeat_100ms.xml");
    assert!(p.exists(), "{} missing", p.display());
    p
}

/// `v[key]` as u64 / i64 / f64 / str, panicking with the json when absent.
pub fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} is not a u64 in {v}"))
}
pub fn i(v: &Value, key: &str) -> i64 {
    v[key]
        .as_i64()
        .unwrap_or_else(|| panic!("{key} is not an i64 in {v}"))
}
pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}
pub fn s<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("{key} is not a string in {v}"))
}
