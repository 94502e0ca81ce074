//! Reading a launch file: its YAML as serde structs (an unknown key is an error), the checks
//! that need no argument values, `$(var NAME)` substitution and `NAME:=VALUE` overrides.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use serde_yaml_ng::Value;

use super::{AmentIndex, Error, Result};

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
pub(super) struct SetEnvDecl {
    pub(super) name: String,
    pub(super) value: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ParamDecl {
    pub(super) name: String,
    pub(super) value: Value,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RemapDecl {
    pub(super) from: String,
    pub(super) to: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NodeDecl {
    pub(super) pkg: String,
    pub(super) exec: String,
    pub(super) name: String,
    #[serde(default)]
    pub(super) namespace: Option<String>,
    #[serde(default)]
    pub(super) param: Vec<ParamDecl>,
    #[serde(default)]
    pub(super) remap: Vec<RemapDecl>,
    #[serde(default)]
    pub(super) on_exit: Option<String>,
    #[serde(default)]
    pub(super) sigterm_timeout: Option<f64>,
    #[serde(default)]
    pub(super) sigkill_timeout: Option<f64>,
}

#[derive(Debug, Clone)]
pub(super) enum Action {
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
    pub(super) args: Vec<ArgDecl>,
    pub(super) actions: Vec<Action>,
}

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
            substitute(t, &vars, None)?;
        }
        Ok(())
    }

    pub(super) fn arg_names(&self) -> String {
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

/// `text` with every `$(var NAME)` replaced by the argument's value and every
/// `$(find-pkg-share PKG)` by the package's share directory in `index` (with no index, as when
/// the file is checked before any argument is known, by nothing); any other `$(...)` is refused.
pub(super) fn substitute(
    text: &str,
    vars: &BTreeMap<String, String>,
    index: Option<&AmentIndex>,
) -> Result<String> {
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find("$(") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after
            .find(')')
            .ok_or_else(|| Error::Invalid(format!("unclosed $( in '{text}'")))?;
        let inner = after[..end].trim();
        let (kind, name) = inner
            .split_once(' ')
            .map_or((inner, ""), |(k, n)| (k, n.trim()));
        match kind {
            "var" => {
                let value = vars.get(name).ok_or_else(|| {
                    Error::Invalid(format!(
                        "$(var {name}) in '{text}': no such launch argument"
                    ))
                })?;
                out.push_str(value);
            }
            "find-pkg-share" if !name.is_empty() && !name.contains(' ') => {
                if let Some(index) = index {
                    let share = index.share(name).ok_or_else(|| {
                        Error::Invalid(format!(
                            "$(find-pkg-share {name}) in '{text}': package '{name}' is not in the ament index (AMENT_PREFIX_PATH: {}; after colcon build, source install/setup.bash)",
                            if index.prefixes().is_empty() { "unset".to_string() } else {
                                std::env::join_paths(index.prefixes()).map_or_else(|_| "?".into(), |p| p.to_string_lossy().into_owned())
                            }
                        ))
                    })?;
                    out.push_str(&share.to_string_lossy());
                }
            }
            _ => {
                return Err(Error::Invalid(format!(
                    "$({inner}) in '{text}': only $(var NAME) and $(find-pkg-share PKG) substitutions are supported"
                )));
            }
        }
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
