//! A launch's plan: the nodes to start, in order, each with its substituted command line
//! (`--ros-args` names, parameters, remaps), environment and stop timeouts.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use serde_yaml_ng::Value;

use super::parse::{Action, NodeDecl, substitute};
use super::{AmentIndex, Error, LaunchFile, Result};

/// ROS launch's defaults: 5 s from SIGINT to SIGTERM, 5 s more to SIGKILL.
const SIGTERM_TIMEOUT_S: f64 = 5.0;
const SIGKILL_TIMEOUT_S: f64 = 5.0;

impl LaunchFile {
    /// The nodes to start, with `overrides` (`name → value`) applied to the arguments, and
    /// `$(find-pkg-share ..)` looked up in the ament index of `AMENT_PREFIX_PATH`.
    pub fn plan(&self, overrides: &[(String, String)]) -> Result<Plan> {
        self.plan_with(overrides, &AmentIndex::from_env())
    }

    /// [`LaunchFile::plan`], with packages looked up in `index`.
    pub fn plan_with(&self, overrides: &[(String, String)], index: &AmentIndex) -> Result<Plan> {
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
                    env.push((
                        substitute(&e.name, &vars, Some(index))?,
                        substitute(&e.value, &vars, Some(index))?,
                    ));
                }
                Action::Node(n) => nodes.push(NodePlan::resolve(n, &vars, &env, index)?),
            }
        }
        let plan = Plan { nodes };
        plan.check_params()?;
        Ok(plan)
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
    /// The executable as installed in the ament index ([`Plan::use_installed`]); when `None`,
    /// `exec` in the caller's binary directory.
    pub installed: Option<PathBuf>,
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
        index: &AmentIndex,
    ) -> Result<NodePlan> {
        let substitute = |t: &str| substitute(t, vars, Some(index));
        let mut params = Vec::new();
        for p in &n.param {
            let value = match &p.value {
                Value::Bool(b) => ParamValue::Switch(*b),
                Value::String(s) => ParamValue::Text(substitute(s)?),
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
            remaps.push((substitute(&r.from)?, substitute(&r.to)?));
        }
        let secs = |t: Option<f64>, d: f64| Duration::from_secs_f64(t.unwrap_or(d));
        Ok(NodePlan {
            name: n.name.clone(),
            pkg: n.pkg.clone(),
            exec: n.exec.clone(),
            installed: None,
            namespace: substitute(n.namespace.as_deref().unwrap_or(""))?,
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

    /// The node as the launch names it (its log files `LABEL.log`, its lines in the report,
    /// `--nodes`): its name after its namespace, dotted as ROS names a node's logger
    /// (`r3.controller` for `/r3/controller`); a node without namespace, its name alone. N
    /// nodes of one name in N namespaces (a fleet's controllers) get N labels.
    pub fn label(&self) -> String {
        let ns = self.namespace.trim_matches('/');
        if ns.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", ns.replace('/', "."), self.name)
        }
    }

    /// Whether `name` names this node: its label, or (as before namespaces were labelled) its
    /// name.
    pub fn is(&self, name: &str) -> bool {
        self.name == name || self.label() == name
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

    /// The installed executable if there is one, else `exec` in `bin_dir`.
    pub fn executable(&self, bin_dir: &Path) -> PathBuf {
        self.installed
            .clone()
            .unwrap_or_else(|| bin_dir.join(&self.exec))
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
    /// Every parameter of a kohonav node is one it declares (protocol/graph.json); an
    /// executable that is not a kohonav node is not checked.
    fn check_params(&self) -> Result<()> {
        for n in &self.nodes {
            let Some(decl) = kohonav_protocol::graph::node_by_executable(&n.exec) else {
                continue;
            };
            if let Some((param, _)) = n.params.iter().find(|(p, _)| !decl.declares(p)) {
                return Err(Error::UnknownParam {
                    node: n.name.clone(),
                    exec: n.exec.clone(),
                    param: param.clone(),
                    known: decl.parameter_names(),
                });
            }
        }
        Ok(())
    }

    fn known(&self) -> String {
        let names: Vec<String> = self.nodes.iter().map(NodePlan::label).collect();
        names.join(", ")
    }

    pub fn node(&self, name: &str) -> Result<&NodePlan> {
        self.nodes
            .iter()
            .find(|n| n.is(name))
            .ok_or_else(|| Error::UnknownNode {
                name: name.to_string(),
                known: self.known(),
            })
    }

    pub fn node_mut(&mut self, name: &str) -> Result<&mut NodePlan> {
        let known = self.known();
        self.nodes
            .iter_mut()
            .find(|n| n.is(name))
            .ok_or_else(|| Error::UnknownNode {
                name: name.to_string(),
                known,
            })
    }

    /// Keeps only the nodes named (by label or name: `controller` keeps every controller of a
    /// fleet, `r2.controller` one), in the file's order.
    pub fn only(mut self, names: &[&str]) -> Result<Plan> {
        for name in names {
            self.node(name)?;
        }
        self.nodes.retain(|n| names.iter().any(|name| n.is(name)));
        Ok(self)
    }

    /// Each node whose package `index` holds with its `exec` runs that executable (as `ros2
    /// run PKG EXEC` would); the others keep the binary directory.
    pub fn use_installed(&mut self, index: &AmentIndex) -> &mut Plan {
        for n in &mut self.nodes {
            n.installed = index.executable(&n.pkg, &n.exec);
        }
        self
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
