//! `kohonav launch`: a small launcher for node graphs written in ROS 2's YAML launch format
//! (`launch/train.launch.yaml`), so that the stack can be started without a ROS 2 install.
//!
//! What it reads (and nothing else; an unknown key is an error):
//! - `- arg: {name, default?, description?}`: an argument, set on the command line as
//!   `name:=value`; one without `default` must be set.
//! - `- set_env: {name, value}`: an environment variable of every node after it.
//! - `- node: {pkg, exec, name, namespace?, param?, remap?, on_exit?, sigterm_timeout?,
//!   sigkill_timeout?}`, where `exec` is found in the launcher's binary directory (the cargo
//!   target dir of the running `kohonav`) and `pkg` names the cargo package that builds it.
//! - `$(var NAME)` substitutions in any value.
//!
//! A node is configured as `ros2 launch` configures a ROS 2 node, through its `--ros-args`
//! (nodes/kohonav_node/src/ros_args.rs reads them): `name` is `-r __node:=NAME`, `namespace`
//! `-r __ns:=/NS`, each `param:` entry `{name: max_steps, value: 500}` is `-p max_steps:=500`
//! (a YAML boolean `-p name:=true|false`), each `remap:` entry `{from, to}` is `-r from:=to`.
//! A parameter whose value is empty after substitution is left out, so the node keeps its own
//! default. Flags a caller adds ([`NodePlan::args`]) come before `--ros-args`.
//!
//! The rules of a run ([`Launch`]): the nodes start in the file's order. The launch ends when a
//! node marked `on_exit: shutdown` exits (as in ROS launch), when any node fails (exits non-zero
//! or by a signal: train.sh did the same), when every node has exited, or when the caller says it
//! was interrupted. After a normal end the nodes still running get [`Options::linger`] to stop by
//! themselves (the controller and the recorder do on a halting beacon); then the rest are stopped
//! one by one in the reverse of the start order (the driver first, the recorder last, so it
//! records everything): SIGINT, after `sigterm_timeout` SIGTERM, after `sigkill_timeout` SIGKILL.
//! A node is reported as failed unless it exited with status 0 without needing SIGTERM or SIGKILL.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use kohonav_supervisor::{Child, Grace};

use serde::Deserialize;
use serde_yaml_ng::Value;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("reading {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("not a launch file: {0}")]
    Yaml(String),
    #[error("{0}")]
    Invalid(String),
    #[error("unknown launch argument '{name}' (the file declares: {known})")]
    UnknownArg { name: String, known: String },
    #[error("launch argument '{0}' has no default and must be given as {0}:=VALUE")]
    MissingArg(String),
    #[error("'{0}' is not NAME:=VALUE")]
    BadOverride(String),
    #[error("no node named '{name}' in the launch file (it has: {known})")]
    UnknownNode { name: String, known: String },
    #[error("node {node}: {path} is missing (cargo build --release -p {pkg})")]
    MissingExecutable {
        node: String,
        path: PathBuf,
        pkg: String,
    },
    #[error("node {node}: {source}")]
    Spawn {
        node: String,
        source: kohonav_supervisor::Error,
    },
    #[error("node {node}: {what}: {source}")]
    Io {
        node: String,
        what: String,
        source: std::io::Error,
    },
}

pub type Result<T> = std::result::Result<T, Error>;

/// A declared argument.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArgDecl {
    pub name: String,
    #[serde(default)]
    pub default: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SetEnvDecl {
    name: String,
    value: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamDecl {
    name: String,
    value: Value,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RemapDecl {
    from: String,
    to: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeDecl {
    pkg: String,
    exec: String,
    name: String,
    #[serde(default)]
    namespace: Option<String>,
    #[serde(default)]
    param: Vec<ParamDecl>,
    #[serde(default)]
    remap: Vec<RemapDecl>,
    #[serde(default)]
    on_exit: Option<String>,
    #[serde(default)]
    sigterm_timeout: Option<f64>,
    #[serde(default)]
    sigkill_timeout: Option<f64>,
}

#[derive(Debug, Clone)]
enum Action {
    SetEnv(SetEnvDecl),
    Node(NodeDecl),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDecl {
    launch: Vec<BTreeMap<String, Value>>,
}

/// A parsed launch file: its arguments and its actions in order, before substitution.
#[derive(Debug, Clone)]
pub struct LaunchFile {
    args: Vec<ArgDecl>,
    actions: Vec<Action>,
}

/// ROS launch's defaults: 5 s from SIGINT to SIGTERM, 5 s more to SIGKILL.
const SIGTERM_TIMEOUT_S: f64 = 5.0;
const SIGKILL_TIMEOUT_S: f64 = 5.0;

impl LaunchFile {
    pub fn read(path: &Path) -> Result<LaunchFile> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        LaunchFile::parse(&text)
    }

    pub fn parse(text: &str) -> Result<LaunchFile> {
        let file: FileDecl =
            serde_yaml_ng::from_str(text).map_err(|e| Error::Yaml(e.to_string()))?;
        let mut args: Vec<ArgDecl> = Vec::new();
        let mut actions = Vec::new();
        for (i, entry) in file.launch.into_iter().enumerate() {
            let mut entry = entry.into_iter();
            let (Some((kind, body)), None) = (entry.next(), entry.next()) else {
                return Err(Error::Invalid(format!(
                    "launch entry {}: must be a map with one key (arg, set_env or node)",
                    i + 1
                )));
            };
            let bad = |e: serde_yaml_ng::Error| {
                Error::Invalid(format!("launch entry {} ({kind}): {e}", i + 1))
            };
            match kind.as_str() {
                "arg" => {
                    let a: ArgDecl = serde_yaml_ng::from_value(body).map_err(bad)?;
                    if args.iter().any(|b| b.name == a.name) {
                        return Err(Error::Invalid(format!("arg '{}' declared twice", a.name)));
                    }
                    args.push(a);
                }
                "set_env" => actions.push(Action::SetEnv(
                    serde_yaml_ng::from_value(body).map_err(bad)?,
                )),
                "node" => {
                    let n: NodeDecl = serde_yaml_ng::from_value(body).map_err(bad)?;
                    check_node(&n)?;
                    actions.push(Action::Node(n));
                }
                other => {
                    return Err(Error::Invalid(format!(
                        "launch entry {}: unknown action '{other}' (known: arg, set_env, node)",
                        i + 1
                    )));
                }
            }
        }
        let file = LaunchFile { args, actions };
        file.check_vars()?;
        Ok(file)
    }

    pub fn args(&self) -> &[ArgDecl] {
        &self.args
    }

    /// Every `$(var X)` names a declared argument (checked once, whatever is overridden).
    fn check_vars(&self) -> Result<()> {
        let vars: BTreeMap<String, String> = self
            .args
            .iter()
            .map(|a| (a.name.clone(), String::new()))
            .collect();
        let mut texts: Vec<&str> = Vec::new();
        for action in &self.actions {
            match action {
                Action::SetEnv(e) => texts.extend([e.name.as_str(), e.value.as_str()]),
                Action::Node(n) => {
                    texts.extend(n.namespace.as_deref());
                    texts.extend(n.param.iter().filter_map(|p| p.value.as_str()));
                    texts.extend(
                        n.remap
                            .iter()
                            .flat_map(|r| [r.from.as_str(), r.to.as_str()]),
                    );
                }
            }
        }
        for t in texts {
            substitute(t, &vars)?;
        }
        Ok(())
    }

    /// The nodes to start, with `overrides` (`name → value`) applied to the arguments.
    pub fn plan(&self, overrides: &[(String, String)]) -> Result<Plan> {
        let mut vars = BTreeMap::new();
        for (name, value) in overrides {
            if !self.args.iter().any(|a| &a.name == name) {
                return Err(Error::UnknownArg {
                    name: name.clone(),
                    known: self.arg_names(),
                });
            }
            vars.insert(name.clone(), value.clone());
        }
        for a in &self.args {
            if !vars.contains_key(&a.name) {
                let d = a
                    .default
                    .clone()
                    .ok_or_else(|| Error::MissingArg(a.name.clone()))?;
                vars.insert(a.name.clone(), d);
            }
        }
        let mut env = Vec::new();
        let mut nodes = Vec::new();
        for action in &self.actions {
            match action {
                Action::SetEnv(e) => {
                    env.push((substitute(&e.name, &vars)?, substitute(&e.value, &vars)?));
                }
                Action::Node(n) => nodes.push(NodePlan::resolve(n, &vars, &env)?),
            }
        }
        Ok(Plan { nodes })
    }

    fn arg_names(&self) -> String {
        let names: Vec<&str> = self.args.iter().map(|a| a.name.as_str()).collect();
        names.join(", ")
    }
}

/// The checks of a node that need no argument values.
fn check_node(n: &NodeDecl) -> Result<()> {
    let bad = |why: String| Err(Error::Invalid(format!("node {}: {why}", n.name)));
    if let Some(r) = n
        .remap
        .iter()
        .find(|r| r.from.is_empty() || r.to.is_empty())
    {
        return bad(format!(
            "remap '{}' → '{}': both names must be given",
            r.from, r.to
        ));
    }
    if let Some(on_exit) = &n.on_exit
        && on_exit != "shutdown"
    {
        return bad(format!("on_exit must be 'shutdown', not '{on_exit}'"));
    }
    for t in [n.sigterm_timeout, n.sigkill_timeout].into_iter().flatten() {
        if !(t.is_finite() && t >= 0.0) {
            return bad(format!(
                "a timeout must be a number of seconds >= 0, not {t}"
            ));
        }
    }
    if n.exec.is_empty() || n.exec.contains('/') {
        return bad(format!("exec '{}' must be a bare executable name", n.exec));
    }
    for p in &n.param {
        if p.name.is_empty()
            || !p
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return bad(format!(
                "param name '{}' is not a ROS parameter name",
                p.name
            ));
        }
        if !matches!(
            p.value,
            Value::String(_) | Value::Number(_) | Value::Bool(_)
        ) {
            return bad(format!("param {}: the value must be a scalar", p.name));
        }
    }
    Ok(())
}

/// `text` with every `$(var NAME)` replaced; any other `$(...)` is refused.
fn substitute(text: &str, vars: &BTreeMap<String, String>) -> Result<String> {
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find("$(") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after
            .find(')')
            .ok_or_else(|| Error::Invalid(format!("unclosed $( in '{text}'")))?;
        let inner = after[..end].trim();
        let name = inner.strip_prefix("var ").map(str::trim).ok_or_else(|| {
            Error::Invalid(format!(
                "$({inner}) in '{text}': only $(var NAME) substitutions are supported"
            ))
        })?;
        let value = vars.get(name).ok_or_else(|| {
            Error::Invalid(format!(
                "$(var {name}) in '{text}': no such launch argument"
            ))
        })?;
        out.push_str(value);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// `NAME:=VALUE`, as `ros2 launch` takes launch arguments.
pub fn parse_override(s: &str) -> Result<(String, String)> {
    match s.split_once(":=") {
        Some((name, value)) if !name.is_empty() => Ok((name.to_string(), value.to_string())),
        _ => Err(Error::BadOverride(s.to_string())),
    }
}

/// A parameter's value once substituted.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `-p name:=VALUE` (the node types it as YAML); nothing when empty.
    Text(String),
    /// `-p name:=true` or `-p name:=false`.
    Switch(bool),
}

/// One node, ready to start.
#[derive(Debug, Clone)]
pub struct NodePlan {
    pub name: String,
    pub pkg: String,
    pub exec: String,
    pub namespace: String,
    pub env: Vec<(String, String)>,
    pub params: Vec<(String, ParamValue)>,
    /// `remap:` entries, `(from, to)`, substituted.
    pub remaps: Vec<(String, String)>,
    /// Flags before `--ros-args` (for callers that need one the file does not have).
    pub extra_args: Vec<String>,
    pub shutdown_on_exit: bool,
    pub sigterm_timeout: Duration,
    pub sigkill_timeout: Duration,
}

impl NodePlan {
    fn resolve(
        n: &NodeDecl,
        vars: &BTreeMap<String, String>,
        env: &[(String, String)],
    ) -> Result<NodePlan> {
        let mut params = Vec::new();
        for p in &n.param {
            let value = match &p.value {
                Value::Bool(b) => ParamValue::Switch(*b),
                Value::String(s) => ParamValue::Text(substitute(s, vars)?),
                other => ParamValue::Text(
                    serde_yaml_ng::to_string(other)
                        .map_err(|e| Error::Invalid(e.to_string()))?
                        .trim()
                        .to_string(),
                ),
            };
            params.push((p.name.clone(), value));
        }
        let mut remaps = Vec::new();
        for r in &n.remap {
            remaps.push((substitute(&r.from, vars)?, substitute(&r.to, vars)?));
        }
        let secs = |t: Option<f64>, d: f64| Duration::from_secs_f64(t.unwrap_or(d));
        Ok(NodePlan {
            name: n.name.clone(),
            pkg: n.pkg.clone(),
            exec: n.exec.clone(),
            namespace: substitute(n.namespace.as_deref().unwrap_or(""), vars)?,
            env: env.to_vec(),
            params,
            remaps,
            extra_args: Vec::new(),
            shutdown_on_exit: n.on_exit.is_some(),
            sigterm_timeout: secs(n.sigterm_timeout, SIGTERM_TIMEOUT_S),
            sigkill_timeout: secs(n.sigkill_timeout, SIGKILL_TIMEOUT_S),
        })
    }

    /// Sets parameter `name` (replacing the file's value, or adding it).
    pub fn set_param(&mut self, name: &str, value: &str) -> &mut NodePlan {
        let v = ParamValue::Text(value.to_string());
        match self.params.iter_mut().find(|(n, _)| n == name) {
            Some(p) => p.1 = v,
            None => self.params.push((name.to_string(), v)),
        }
        self
    }

    /// Drops parameter `name`: the node keeps its own default.
    pub fn remove_param(&mut self, name: &str) -> &mut NodePlan {
        self.params.retain(|(n, _)| n != name);
        self
    }

    /// Appends command-line flags (before `--ros-args`; a parameter of the same option wins).
    pub fn args<S: AsRef<str>>(&mut self, args: &[S]) -> &mut NodePlan {
        self.extra_args
            .extend(args.iter().map(|a| a.as_ref().to_string()));
        self
    }

    /// The node's command line, without the executable: the extra flags, then `--ros-args`
    /// with the name, namespace (made absolute, as launch_ros does), parameters and remaps.
    pub fn argv(&self) -> Vec<String> {
        let mut argv = self.extra_args.clone();
        argv.push("--ros-args".into());
        let mut ros = |flag: &str, arg: String| argv.extend([flag.to_string(), arg]);
        ros("-r", format!("__node:={}", self.name));
        if !self.namespace.is_empty() {
            let ns = self.namespace.trim_start_matches('/');
            ros("-r", format!("__ns:=/{ns}"));
        }
        for (name, value) in &self.params {
            match value {
                ParamValue::Switch(b) => ros("-p", format!("{name}:={b}")),
                ParamValue::Text(v) if !v.is_empty() => ros("-p", format!("{name}:={v}")),
                ParamValue::Text(_) => {}
            }
        }
        for (from, to) in &self.remaps {
            ros("-r", format!("{from}:={to}"));
        }
        argv
    }

    pub fn executable(&self, bin_dir: &Path) -> PathBuf {
        bin_dir.join(&self.exec)
    }

    /// The command that starts the node: its executable in `bin_dir`, its argv and the env of
    /// the `set_env`s before it; stdin closed.
    pub fn command(&self, bin_dir: &Path) -> Command {
        let mut cmd = Command::new(self.executable(bin_dir));
        cmd.args(self.argv()).stdin(Stdio::null());
        for (k, v) in &self.env {
            cmd.env(k, v);
        }
        cmd
    }

    /// The command line as a shell would show it (for `--dry-run` and messages).
    pub fn display(&self, bin_dir: &Path) -> String {
        let env: Vec<String> = self.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let mut words = env;
        words.push(self.executable(bin_dir).display().to_string());
        words.extend(self.argv());
        words.join(" ")
    }
}

/// The nodes of a launch, in start order.
#[derive(Debug, Clone)]
pub struct Plan {
    pub nodes: Vec<NodePlan>,
}

impl Plan {
    fn known(&self) -> String {
        let names: Vec<&str> = self.nodes.iter().map(|n| n.name.as_str()).collect();
        names.join(", ")
    }

    pub fn node(&self, name: &str) -> Result<&NodePlan> {
        self.nodes
            .iter()
            .find(|n| n.name == name)
            .ok_or_else(|| Error::UnknownNode {
                name: name.to_string(),
                known: self.known(),
            })
    }

    pub fn node_mut(&mut self, name: &str) -> Result<&mut NodePlan> {
        let known = self.known();
        self.nodes
            .iter_mut()
            .find(|n| n.name == name)
            .ok_or_else(|| Error::UnknownNode {
                name: name.to_string(),
                known,
            })
    }

    /// Keeps only the nodes named, in the file's order.
    pub fn only(mut self, names: &[&str]) -> Result<Plan> {
        for name in names {
            self.node(name)?;
        }
        self.nodes.retain(|n| names.contains(&n.name.as_str()));
        Ok(self)
    }

    /// Every executable is there, before anything starts.
    pub fn check_executables(&self, bin_dir: &Path) -> Result<()> {
        for n in &self.nodes {
            let path = n.executable(bin_dir);
            if !path.is_file() {
                return Err(Error::MissingExecutable {
                    node: n.name.clone(),
                    path,
                    pkg: n.pkg.clone(),
                });
            }
        }
        Ok(())
    }
}

/// How a [`Launch`] runs its nodes.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where the executables are.
    pub bin_dir: PathBuf,
    /// Each node's stderr to `DIR/NAME.log` and stdout to `DIR/NAME.out`; else inherited.
    pub log_dir: Option<PathBuf>,
    /// After a normal end, how long the other nodes get to stop by themselves.
    pub linger: Duration,
    /// How often the processes are looked at.
    pub poll: Duration,
}

impl Options {
    pub fn new(bin_dir: PathBuf) -> Options {
        Options {
            bin_dir,
            log_dir: None,
            linger: Duration::from_secs(3),
            poll: Duration::from_millis(50),
        }
    }
}

/// How a node ended.
pub use kohonav_supervisor::Exit as NodeExit;
/// Catches SIGINT and SIGTERM for the rest of the process (for the `kohonav launch` command).
pub use kohonav_supervisor::catch_interrupts;

/// Why a launch ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The named `on_exit: shutdown` node exited successfully.
    Shutdown(String),
    /// The named node failed.
    Failed(String),
    /// Every node exited.
    AllExited,
    Interrupted,
}

impl fmt::Display for End {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            End::Shutdown(n) => write!(f, "{n} exited"),
            End::Failed(n) => write!(f, "{n} failed"),
            End::AllExited => write!(f, "every node exited"),
            End::Interrupted => write!(f, "interrupted"),
        }
    }
}

/// The end of a launch and every node's exit, in start order.
#[derive(Debug, Clone)]
pub struct Report {
    pub end: End,
    pub nodes: Vec<NodeExit>,
}

impl Report {
    pub fn success(&self) -> bool {
        self.nodes.iter().all(NodeExit::ok)
    }

    pub fn node(&self, name: &str) -> Option<&NodeExit> {
        self.nodes.iter().find(|n| n.name == name)
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "launch: ended: {}", self.end)?;
        for n in &self.nodes {
            writeln!(f, "launch: {n}")?;
        }
        Ok(())
    }
}

/// The nodes of a plan, running. Dropping it kills whatever still runs (each [`Child`] does).
#[derive(Debug)]
pub struct Launch {
    processes: Vec<Child>,
    /// Per process, whether its exit ends the launch (`on_exit: shutdown`).
    shutdown_on_exit: Vec<bool>,
    options: Options,
}

impl Launch {
    /// Checks every executable and the log directory, then starts the nodes in order, each in
    /// its own process group (a Ctrl-C on the terminal reaches the launcher alone, which then
    /// stops them in order). If one cannot start, those already started are stopped.
    pub fn start(plan: &Plan, options: Options) -> Result<Launch> {
        plan.check_executables(&options.bin_dir)?;
        if let Some(dir) = &options.log_dir {
            std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                node: "(all)".into(),
                what: format!("creating the log directory {}", dir.display()),
                source,
            })?;
        }
        let mut launch = Launch {
            processes: Vec::new(),
            shutdown_on_exit: Vec::new(),
            options,
        };
        for n in &plan.nodes {
            let p = launch.spawn(n)?;
            launch.processes.push(p);
            launch.shutdown_on_exit.push(n.shutdown_on_exit);
        }
        Ok(launch)
    }

    fn spawn(&self, n: &NodePlan) -> Result<Child> {
        use std::os::unix::process::CommandExt;
        let spawn_error = |source| Error::Spawn {
            node: n.name.clone(),
            source,
        };
        let mut cmd = n.command(&self.options.bin_dir);
        cmd.process_group(0);
        if let Some(dir) = &self.options.log_dir {
            let (log, out) = (
                dir.join(format!("{}.log", n.name)),
                dir.join(format!("{}.out", n.name)),
            );
            kohonav_supervisor::log_to(&mut cmd, Some(&log), Some(&out)).map_err(spawn_error)?;
        }
        let grace = Grace {
            sigterm_after: n.sigterm_timeout,
            sigkill_after: n.sigkill_timeout,
        };
        Ok(Child::spawn(&n.name, &mut cmd)
            .map_err(spawn_error)?
            .with_grace(grace))
    }

    pub fn processes(&mut self) -> &mut [Child] {
        &mut self.processes
    }

    pub fn process(&mut self, name: &str) -> Option<&mut Child> {
        self.processes.iter_mut().find(|p| p.name == name)
    }

    /// Waits for the end of the launch (see the module's rules); `interrupted` is asked on
    /// every look.
    pub fn wait(&mut self, interrupted: &dyn Fn() -> bool) -> End {
        loop {
            if interrupted() {
                return End::Interrupted;
            }
            for (p, &shutdown) in self.processes.iter_mut().zip(&self.shutdown_on_exit) {
                let Some(status) = p.poll() else { continue };
                if !status.success() {
                    return End::Failed(p.name.clone());
                }
                if shutdown {
                    return End::Shutdown(p.name.clone());
                }
            }
            if self.processes.iter_mut().all(|p| p.poll().is_some()) {
                return End::AllExited;
            }
            std::thread::sleep(self.options.poll);
        }
    }

    /// Stops what still runs (after [`Options::linger`] if `end` is normal), last started first.
    pub fn shutdown(mut self, end: End) -> Report {
        if let End::Shutdown(_) = end {
            let until = Instant::now() + self.options.linger;
            while Instant::now() < until && self.processes.iter_mut().any(|p| p.poll().is_none()) {
                std::thread::sleep(self.options.poll);
            }
        }
        kohonav_supervisor::stop_in_order(self.processes.iter_mut().rev());
        Report {
            end,
            nodes: self.processes.iter().map(Child::exit).collect(),
        }
    }

    /// [`Launch::wait`], then [`Launch::shutdown`].
    pub fn run(mut self, interrupted: &dyn Fn() -> bool) -> Report {
        let end = self.wait(interrupted);
        self.shutdown(end)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TRAIN: &str = include_str!("../../launch/train.launch.yaml");

    fn over(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    }

    fn train_plan(pairs: &[(&str, &str)]) -> Plan {
        LaunchFile::parse(TRAIN)
            .unwrap()
            .plan(&over(pairs))
            .unwrap()
    }

    #[test]
    fn the_train_file_shares_seed_and_domain() {
        let plan = train_plan(&[("domain", "42"), ("run_dir", "/r"), ("seed", "7")]);
        let names: Vec<&str> = plan.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(names, ["recorder", "controller", "simulator"]);
        let sim = plan.node("simulator").unwrap();
        assert_eq!(
            sim.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=simulator",
                "-p",
                "seed:=7",
                "-p",
                "summary:=/r/simulator.json"
            ],
            "empty args leave the node's defaults"
        );
        assert!(sim.shutdown_on_exit);
        let ctl = plan.node("controller").unwrap();
        assert_eq!(
            ctl.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=controller",
                "-p",
                "seed:=7",
                "-p",
                "policy:=kohonen",
                "-p",
                "state:=/r/learner.state",
                "-p",
                "summary:=/r/controller.json"
            ]
        );
        assert_eq!(
            plan.node("recorder").unwrap().argv(),
            ["--ros-args", "-r", "__node:=recorder", "-p", "out:=/r/bag"]
        );
        assert_eq!(plan.node("recorder").unwrap().sigterm_timeout.as_secs(), 20);
        for n in &plan.nodes {
            assert_eq!(n.env, [("ROS_DOMAIN_ID".to_string(), "42".to_string())]);
        }
    }

    #[test]
    fn overrides_reach_the_flags() {
        let plan = train_plan(&[
            ("domain", "3"),
            ("run_dir", "r"),
            ("rate", "50"),
            ("max_steps", "500"),
            ("namespace", "robot1"),
        ]);
        let sim = plan.node("simulator").unwrap();
        assert_eq!(
            sim.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=simulator",
                "-r",
                "__ns:=/robot1",
                "-p",
                "seed:=1",
                "-p",
                "rate:=50",
                "-p",
                "max_steps:=500",
                "-p",
                "summary:=r/simulator.json"
            ]
        );
    }

    #[test]
    fn bad_arguments_are_refused_before_anything_starts() {
        let file = LaunchFile::parse(TRAIN).unwrap();
        let e = file.plan(&over(&[("run_dir", "r")])).unwrap_err();
        assert!(matches!(&e, Error::MissingArg(a) if a == "domain"), "{e}");
        let e = file
            .plan(&over(&[("domain", "1"), ("run_dir", "r"), ("sed", "2")]))
            .unwrap_err();
        assert!(
            e.to_string().contains("unknown launch argument 'sed'"),
            "{e}"
        );
        assert!(e.to_string().contains("seed"), "lists the known ones: {e}");
        assert!(parse_override("seed=3").is_err());
        assert_eq!(
            parse_override("policy:=rules:a.rules").unwrap(),
            ("policy".into(), "rules:a.rules".into())
        );
    }

    #[test]
    fn unknown_keys_empty_remaps_and_substitutions_are_refused() {
        let node =
            |extra: &str| format!("launch:\n  - node: {{pkg: p, exec: e, name: n{extra}}}\n");
        let e = LaunchFile::parse(&node(", respawn: true")).unwrap_err();
        assert!(e.to_string().contains("unknown field `respawn`"), "{e}");
        let e = LaunchFile::parse(&node(", remap: [{from: a, to: ''}]")).unwrap_err();
        assert!(e.to_string().contains("both names"), "{e}");
        let e = LaunchFile::parse(&node(", on_exit: restart")).unwrap_err();
        assert!(e.to_string().contains("on_exit"), "{e}");
        let e = LaunchFile::parse(&node(", param: [{name: x, value: $(env HOME)}]")).unwrap_err();
        assert!(e.to_string().contains("only $(var NAME)"), "{e}");
        let e = LaunchFile::parse(&node(", param: [{name: x, value: $(var y)}]")).unwrap_err();
        assert!(e.to_string().contains("no such launch argument"), "{e}");
        let e = LaunchFile::parse("launch:\n  - group: {}\n").unwrap_err();
        assert!(e.to_string().contains("unknown action 'group'"), "{e}");
        let e = LaunchFile::parse("nodes: []\n").unwrap_err();
        assert!(e.to_string().contains("not a launch file"), "{e}");
    }

    #[test]
    fn switches_numbers_and_per_node_changes() {
        let text = "launch:\n  - node:\n      {pkg: p, exec: e, name: n, namespace: /a/b, param: \
                    [{name: lockstep, value: true}, {name: quiet, value: false}, \
                    {name: rate_hz, value: 2.5}, {name: n, value: 3}], \
                    remap: [{from: robot/cmd_move, to: /cmd}]}\n";
        let mut plan = LaunchFile::parse(text).unwrap().plan(&[]).unwrap();
        let ros = |rest: &[&'static str]| {
            let mut v = vec!["--ros-args", "-r", "__node:=n", "-r", "__ns:=/a/b"];
            v.extend(rest);
            v.push("-r");
            v.push("robot/cmd_move:=/cmd");
            v
        };
        assert_eq!(
            plan.node("n").unwrap().argv(),
            ros(&[
                "-p",
                "lockstep:=true",
                "-p",
                "quiet:=false",
                "-p",
                "rate_hz:=2.5",
                "-p",
                "n:=3"
            ])
        );
        plan.node_mut("n")
            .unwrap()
            .set_param("n", "4")
            .remove_param("lockstep")
            .args(&["--extra"]);
        let mut want = vec!["--extra"];
        want.extend(ros(&[
            "-p",
            "quiet:=false",
            "-p",
            "rate_hz:=2.5",
            "-p",
            "n:=4",
        ]));
        assert_eq!(plan.node("n").unwrap().argv(), want);
        assert!(plan.clone().only(&["nope"]).is_err());
        let e = plan
            .check_executables(Path::new("/nonexistent"))
            .unwrap_err();
        assert!(e.to_string().contains("/nonexistent/e is missing"), "{e}");
    }

    /// A directory of shell scripts standing in for nodes.
    fn script_dir(name: &str, scripts: &[(&str, &str)]) -> PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let dir =
            std::env::temp_dir().join(format!("kohonav-launch-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (file, body) in scripts {
            let p = dir.join(file);
            std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        dir
    }

    fn run_scripts(name: &str, nodes: &str, scripts: &[(&str, &str)]) -> Report {
        let dir = script_dir(name, scripts);
        let plan = LaunchFile::parse(&format!("launch:\n{nodes}"))
            .unwrap()
            .plan(&[])
            .unwrap();
        let mut opts = Options::new(dir.clone());
        opts.linger = Duration::from_millis(200);
        opts.poll = Duration::from_millis(10);
        opts.log_dir = Some(dir.join("logs"));
        let report = Launch::start(&plan, opts).unwrap().run(&|| false);
        let _ = std::fs::remove_dir_all(&dir);
        report
    }

    const WAITS_FOR_SIGINT: &str = "trap 'exit 0' INT\nwhile :; do sleep 0.02; done";

    #[test]
    fn the_shutdown_node_ends_the_launch_and_the_rest_stop_in_reverse_order() {
        let nodes = "  - node: {pkg: p, exec: server, name: server}\n  \
                     - node: {pkg: p, exec: quick, name: driver, on_exit: shutdown}\n";
        let report = run_scripts(
            "shutdown",
            nodes,
            &[("server", WAITS_FOR_SIGINT), ("quick", "sleep 0.1")],
        );
        assert_eq!(report.end, End::Shutdown("driver".into()));
        assert!(report.success(), "{report}");
        assert_eq!(report.node("server").unwrap().sent, ["SIGINT"]);
        assert!(report.node("driver").unwrap().sent.is_empty());
    }

    #[test]
    fn a_failing_node_ends_the_launch_and_fails_it() {
        let nodes = "  - node: {pkg: p, exec: server, name: server}\n  \
                     - node: {pkg: p, exec: bad, name: bad}\n";
        let report = run_scripts(
            "failing",
            nodes,
            &[("server", WAITS_FOR_SIGINT), ("bad", "sleep 0.2\nexit 3")],
        );
        assert_eq!(report.end, End::Failed("bad".into()));
        assert!(!report.success());
        assert_eq!(report.node("bad").unwrap().code, Some(3));
        assert!(report.node("server").unwrap().ok(), "{report}");
        assert!(
            report.to_string().contains("bad: FAILED: exit status 3"),
            "{report}"
        );
    }

    #[test]
    fn a_node_deaf_to_sigint_gets_sigterm_and_counts_as_failed() {
        let nodes = "  - node: {pkg: p, exec: deaf, name: deaf, sigterm_timeout: 0.2}\n  \
                     - node: {pkg: p, exec: quick, name: driver, on_exit: shutdown}\n";
        let report = run_scripts(
            "deaf",
            nodes,
            &[
                ("deaf", "trap '' INT\nwhile :; do sleep 0.02; done"),
                ("quick", "sleep 0.2"),
            ],
        );
        let deaf = report.node("deaf").unwrap();
        assert_eq!(deaf.sent, ["SIGINT", "SIGTERM"], "{report}");
        assert_eq!(deaf.signal, Some(libc::SIGTERM));
        assert!(!report.success());
    }
}
