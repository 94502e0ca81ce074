//! `--ros-args` as rcl reads them, pure (no DDS, no clap): the split of a command line into
//! the node's own arguments and ROS arguments, the ROS arguments themselves, parameter files,
//! and the name resolution the node needs from them. The shell's `parse` puts it to work;
//! docs/protocol.md ("Node options and `--ros-args`") is the user's side.
//!
//! Forms (between `--ros-args` and a lone `--` or the end; several sections allowed):
//!
//! * `-r/--remap [node:]from:=to`: a topic remap (`from` and `to` relative to the node's
//!   namespace unless absolute, `~` is the node's private namespace; an optional
//!   `rostopic://` prefix), or `__ns:=/ns`, `__node:=name` (`__name:=` is the same).
//! * `-p/--param name:=value`: `value` is YAML, typed as rcl types it.
//! * `--params-file FILE`: ROS 2 parameter YAML; keys `/**`, `/ns/node`, `node`, with `*` one
//!   name token and `**` any number of them.
//! * `--log-level LEVEL` and `--log-level logger:=LEVEL`.
//! * `-e/--enclave PATH`: checked and kept (security is another issue).
//!
//! rcl's log-routing flags (`--disable-rosout-logs`, `--enable-stdout-logs`, ...,
//! `--log-file-name`, `--log-config-file`) are refused with a reason, as is anything else.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use log::LevelFilter;
use serde_yaml_ng::Value;
use thiserror::Error;

use crate::names::Namespace;

/// What is wrong with the ROS arguments.
#[derive(Debug, Error)]
pub enum Error {
    #[error("a ROS argument is not UTF-8: {0:?}")]
    NotUtf8(OsString),
    #[error(
        "unknown ROS argument '{0}' (kohonav nodes take -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave)"
    )]
    Unknown(String),
    #[error(
        "ROS argument '{0}' is not supported by kohonav nodes: they log to stderr only (--log-level sets the level)"
    )]
    Unsupported(String),
    #[error("ROS argument '{0}' needs a value")]
    MissingValue(String),
    #[error("{flag} {arg}: {why}")]
    Malformed {
        flag: String,
        arg: String,
        why: String,
    },
    #[error("parameter file {path}: {why}")]
    ParamsFile { path: PathBuf, why: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// The ROS argument sections of `argv` (without the program name) apart from the rest: what
/// lies between `--ros-args` and a lone `--` (or the end) is ROS arguments; the `--` that
/// closes a section is dropped, any other `--` stays with the node's own arguments.
pub fn split(argv: impl IntoIterator<Item = OsString>) -> Result<(Vec<OsString>, Vec<String>)> {
    let mut own = Vec::new();
    let mut ros = Vec::new();
    let mut in_ros = false;
    for arg in argv {
        if in_ros {
            if arg == "--" {
                in_ros = false;
            } else if arg != "--ros-args" {
                ros.push(arg.into_string().map_err(Error::NotUtf8)?);
            }
        } else if arg == "--ros-args" {
            in_ros = true;
        } else {
            own.push(arg);
        }
    }
    Ok((own, ros))
}

/// A parameter value, typed as rcl types a YAML value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Int(i64),
    Double(f64),
    String(String),
    Array(Vec<ParamValue>),
}

/// rcl's unquoted YAML 1.1 booleans.
const TRUE_WORDS: [&str; 11] = [
    "Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON",
];
const FALSE_WORDS: [&str; 11] = [
    "N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF",
];

fn bool_word(s: &str) -> Option<bool> {
    if TRUE_WORDS.contains(&s) {
        Some(true)
    } else if FALSE_WORDS.contains(&s) {
        Some(false)
    } else {
        None
    }
}

/// An integer as C's `strtol(s, _, 0)` reads the whole of it: decimal, `0x` hex, `0` octal.
fn c_integer(s: &str) -> Option<i64> {
    let (neg, digits) = match s.as_bytes().first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let (radix, body) = if let Some(h) = digits
        .strip_prefix("0x")
        .or_else(|| digits.strip_prefix("0X"))
    {
        (16, h)
    } else if digits.len() > 1 && digits.starts_with('0') {
        (8, &digits[1..])
    } else {
        (10, digits)
    };
    if body.is_empty() || !body.chars().all(|c| c.is_digit(radix)) {
        return None;
    }
    let v = i64::from_str_radix(body, radix).ok()?;
    Some(if neg { -v } else { v })
}

impl ParamValue {
    /// An unquoted scalar as rcl's `get_value` types it: bool word, integer, double, else
    /// string.
    pub fn plain(s: &str) -> ParamValue {
        if let Some(b) = bool_word(s) {
            return ParamValue::Bool(b);
        }
        if let Some(i) = c_integer(s) {
            return ParamValue::Int(i);
        }
        let special = match s {
            ".nan" | ".NaN" | ".NAN" => Some(f64::NAN),
            ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" | "+.INF" => Some(f64::INFINITY),
            "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
            _ => None,
        };
        if let Some(d) = special.or_else(|| s.parse::<f64>().ok()) {
            return ParamValue::Double(d);
        }
        ParamValue::String(s.to_string())
    }

    /// The value of `-p name:=value`: YAML, as rcl parses it (a quoted scalar is a string, an
    /// unquoted one is typed by [`ParamValue::plain`], `[a, b]` is an array).
    pub fn from_arg(text: &str) -> std::result::Result<ParamValue, String> {
        let t = text.trim();
        if t.is_empty() {
            return Err("no value".into());
        }
        if t.starts_with('\'') || t.starts_with('"') || t.starts_with('[') || t.starts_with('{') {
            let v: Value = serde_yaml_ng::from_str(t).map_err(|e| format!("not YAML: {e}"))?;
            return match v {
                // Quoted: a string whatever it looks like.
                Value::String(s) if !t.starts_with('[') => Ok(ParamValue::String(s)),
                other => ParamValue::from_yaml(&other),
            };
        }
        Ok(ParamValue::plain(t))
    }

    /// A value of a parameter file. serde_yaml_ng does not say whether a string was quoted;
    /// a string that is one of rcl's unquoted booleans (`yes`, `off`, ...) is taken as rcl
    /// takes it unquoted.
    pub fn from_yaml(v: &Value) -> std::result::Result<ParamValue, String> {
        Ok(match v {
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Number(n) => match n.as_i64() {
                Some(i) => ParamValue::Int(i),
                None => ParamValue::Double(n.as_f64().unwrap_or(f64::NAN)),
            },
            Value::String(s) => {
                bool_word(s).map_or_else(|| ParamValue::String(s.clone()), ParamValue::Bool)
            }
            Value::Sequence(items) => ParamValue::Array(
                items
                    .iter()
                    .map(|i| match ParamValue::from_yaml(i)? {
                        ParamValue::Array(_) => {
                            Err("arrays of arrays are not parameters".to_string())
                        }
                        scalar => Ok(scalar),
                    })
                    .collect::<std::result::Result<_, _>>()?,
            ),
            Value::Null => return Err("no value".into()),
            Value::Mapping(_) | Value::Tagged(_) => {
                return Err("a mapping or tagged value is not a parameter value".into());
            }
        })
    }

    /// The value as a command-line word.
    pub fn text(&self) -> String {
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Int(i) => i.to_string(),
            ParamValue::Double(d) => d.to_string(),
            ParamValue::String(s) => s.clone(),
            ParamValue::Array(items) => {
                let words: Vec<String> = items.iter().map(ParamValue::text).collect();
                format!("[{}]", words.join(", "))
            }
        }
    }
}

/// A parameter for the node, from a file or `-p`.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    pub value: ParamValue,
    /// What an option with a value gets: the value's text, but a boolean word as written
    /// (`sensor_noise:=off` is `--sensor-noise=off`, not `false`).
    pub text: String,
    /// From a file key with a wildcard (`/**`, `/*/sim`): meant for many nodes, so a node
    /// without this parameter skips it (as rclcpp ignores overrides it does not declare).
    pub shared: bool,
}

/// One `-r [node:]from:=to` rule, `rostopic://` dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// The rule applies to this node only.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

impl Remap {
    fn is_node_name(&self) -> bool {
        self.from == "__node" || self.from == "__name"
    }

    fn is_namespace(&self) -> bool {
        self.from == "__ns"
    }

    fn applies_to(&self, node: &str) -> bool {
        self.node.as_deref().is_none_or(|n| n == node)
    }
}

/// What a node keeps of its ROS arguments once the shell's `parse` has turned the parameters
/// into its options: `DdsArgs::ros` carries it to `DdsConfig` (module `options`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosSettings {
    /// `-r __node:=` (for this node), if given.
    pub node_name: Option<String>,
    /// `-r __ns:=` (for this node), if given.
    pub namespace: Option<Namespace>,
    /// The topic rules, in order.
    pub remaps: Vec<Remap>,
    pub enclave: Option<String>,
    /// `--log-level` for this node's logger.
    pub log_level: Option<LevelFilter>,
}

/// The ROS arguments of a command line, as given.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Every `-r` rule in order (`__node`, `__ns` and topic rules); the first match wins.
    pub remaps: Vec<Remap>,
    /// `-p` in order; a later one wins.
    pub params: Vec<Param>,
    /// `--params-file` in order, applied before every `-p`.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL`.
    pub log_level: Option<LevelFilter>,
    /// `--log-level logger:=LEVEL`.
    pub logger_levels: Vec<(String, LevelFilter)>,
    pub enclave: Option<String>,
}

fn malformed(flag: &str, arg: &str, why: impl Into<String>) -> Error {
    Error::Malformed {
        flag: flag.to_string(),
        arg: arg.to_string(),
        why: why.into(),
    }
}

/// `debug`, `info`, `warn`, `error`, `fatal`, any case (`fatal` is `error`: the `log` crate has
/// nothing above it).
fn parse_level(s: &str) -> Option<LevelFilter> {
    match s.to_ascii_lowercase().as_str() {
        "debug" => Some(LevelFilter::Debug),
        "info" => Some(LevelFilter::Info),
        "warn" => Some(LevelFilter::Warn),
        "error" | "fatal" => Some(LevelFilter::Error),
        _ => None,
    }
}

/// Why `name` is not a ROS name token (letters, digits, `_`; not a digit first; no `__`).
fn token_problem(token: &str) -> Option<&'static str> {
    match token.chars().next() {
        None => Some("it has an empty part"),
        Some(c) if c.is_ascii_digit() => Some("a part starts with a digit"),
        _ if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => {
            Some("only letters, digits, '_' and '/' are allowed")
        }
        _ if token.contains("__") => Some("ROS names must not contain '__'"),
        _ => None,
    }
}

/// Why `name` is not a topic name rcl would accept (`/a/b`, `a/b`, `~`, `~/a`), if it is not.
fn topic_problem(name: &str) -> Option<&'static str> {
    let rest = if name == "~" {
        return None;
    } else if let Some(r) = name.strip_prefix("~/") {
        r
    } else {
        name.strip_prefix('/').unwrap_or(name)
    };
    if name.contains('{') {
        return Some("substitutions ({node}, {ns}) are not supported");
    }
    if rest.is_empty() {
        return Some("it is empty");
    }
    rest.split('/').find_map(token_problem)
}

/// A node name: one token.
pub fn node_name_problem(name: &str) -> Option<&'static str> {
    if name.contains('/') {
        Some("a node name has no '/'")
    } else {
        token_problem(name)
    }
}

/// An absolute namespace or enclave (`/`, `/a`, `/a/b`).
fn absolute_namespace(flag: &str, arg: &str, value: &str) -> Result<Namespace> {
    if !value.starts_with('/') {
        return Err(malformed(
            flag,
            arg,
            format!("'{value}' must be absolute (start with '/')"),
        ));
    }
    Namespace::parse(value).map_err(|e| malformed(flag, arg, e.to_string()))
}

fn parse_remap(arg: &str) -> Result<Remap> {
    let flag = "-r";
    let (lhs, to) = arg
        .split_once(":=")
        .ok_or_else(|| malformed(flag, arg, "expected [node:]from:=to"))?;
    // `node:` unless the colon is that of `rostopic://`.
    let (node, from) = match lhs.find(':') {
        Some(i) if !lhs[i..].starts_with("://") => (Some(&lhs[..i]), &lhs[i + 1..]),
        _ => (None, lhs),
    };
    if let Some(n) = node
        && let Some(why) = node_name_problem(n)
    {
        return Err(malformed(flag, arg, format!("node name '{n}': {why}")));
    }
    if from.starts_with("rosservice://") {
        return Err(malformed(
            flag,
            arg,
            "service names cannot be remapped here",
        ));
    }
    let from = from.strip_prefix("rostopic://").unwrap_or(from);
    let rule = Remap {
        node: node.map(str::to_string),
        from: from.to_string(),
        to: to.to_string(),
    };
    if rule.is_node_name() {
        if let Some(why) = node_name_problem(to) {
            return Err(malformed(flag, arg, format!("node name '{to}': {why}")));
        }
    } else if rule.is_namespace() {
        absolute_namespace(flag, arg, to)?;
    } else {
        for name in [from, to] {
            if let Some(why) = topic_problem(name) {
                return Err(malformed(flag, arg, format!("topic name '{name}': {why}")));
            }
        }
    }
    Ok(rule)
}

fn parse_param(arg: &str) -> Result<Param> {
    let (name, value_text) = arg
        .split_once(":=")
        .ok_or_else(|| malformed("-p", arg, "expected name:=value"))?;
    if name.is_empty()
        || !name
            .split('.')
            .all(|t| !t.is_empty() && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
    {
        return Err(malformed(
            "-p",
            arg,
            format!("'{name}' is not a parameter name"),
        ));
    }
    let value = ParamValue::from_arg(value_text).map_err(|why| malformed("-p", arg, why))?;
    let written = value_text.trim();
    let text = match value {
        ParamValue::Bool(_) if bool_word(written).is_some() => written.to_string(),
        ref v => v.text(),
    };
    Ok(Param {
        name: name.to_string(),
        value,
        text,
        shared: false,
    })
}

impl RosArgs {
    /// The ROS arguments (from [`split`]) checked and sorted.
    pub fn parse(args: &[String]) -> Result<RosArgs> {
        let mut out = RosArgs::default();
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            let mut value = || {
                it.next()
                    .map(String::as_str)
                    .ok_or_else(|| Error::MissingValue(flag.clone()))
            };
            match flag.as_str() {
                "-r" | "--remap" => out.remaps.push(parse_remap(value()?)?),
                "-p" | "--param" => out.params.push(parse_param(value()?)?),
                "--params-file" => out.params_files.push(PathBuf::from(value()?)),
                "--log-level" => {
                    let v = value()?;
                    let bad = || malformed(flag, v, "levels are debug, info, warn, error, fatal");
                    match v.split_once(":=") {
                        Some((logger, level)) => out
                            .logger_levels
                            .push((logger.to_string(), parse_level(level).ok_or_else(bad)?)),
                        None => out.log_level = Some(parse_level(v).ok_or_else(bad)?),
                    }
                }
                "-e" | "--enclave" => {
                    let v = value()?;
                    absolute_namespace(flag, v, v)?;
                    out.enclave = Some(v.to_string());
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs"
                | "--log-file-name"
                | "--log-config-file" => return Err(Error::Unsupported(flag.clone())),
                _ => return Err(Error::Unknown(flag.clone())),
            }
        }
        Ok(out)
    }

    fn first_rule(&self, node: &str, pick: fn(&Remap) -> bool) -> Option<&str> {
        self.remaps
            .iter()
            .find(|r| pick(r) && r.applies_to(node))
            .map(|r| r.to.as_str())
    }

    /// The `__node` rule for the node that calls itself `node` (its name otherwise).
    pub fn node_name(&self, node: &str) -> String {
        self.first_rule(node, Remap::is_node_name)
            .unwrap_or(node)
            .to_string()
    }

    /// The `__ns` rule for the node that calls itself `node`, if any.
    pub fn namespace(&self, node: &str) -> Option<Namespace> {
        self.first_rule(node, Remap::is_namespace)
            .and_then(|ns| Namespace::parse(ns).ok())
    }

    /// The topic rules (neither `__node` nor `__ns`).
    pub fn topic_remaps(&self) -> Vec<Remap> {
        self.remaps
            .iter()
            .filter(|r| !r.is_node_name() && !r.is_namespace())
            .cloned()
            .collect()
    }

    /// The level for logger `logger` (`--log-level logger:=L`, else `--log-level L`).
    pub fn log_level_for(&self, logger: &str) -> Option<LevelFilter> {
        self.logger_levels
            .iter()
            .rev()
            .find(|(l, _)| l == logger)
            .map(|(_, level)| *level)
            .or(self.log_level)
    }

    /// The parameters for the node `fqn` (`/ns/name`): the matching entries of every file in
    /// order, then every `-p` in order; a later value of a name replaces an earlier one.
    pub fn parameters(&self, fqn: &str) -> Result<Vec<Param>> {
        let mut all = Vec::new();
        for path in &self.params_files {
            let text =
                std::fs::read_to_string(path).map_err(|e| params_file(path, e.to_string()))?;
            all.extend(params_for(&text, fqn).map_err(|why| params_file(path, why))?);
        }
        all.extend(self.params.iter().cloned());
        let mut out: Vec<Param> = Vec::new();
        for p in all {
            out.retain(|q| q.name != p.name);
            out.push(p);
        }
        Ok(out)
    }
}

fn params_file(path: &Path, why: String) -> Error {
    Error::ParamsFile {
        path: path.to_path_buf(),
        why,
    }
}

/// The node's logger name as rcl names it: `/r1/ctl` → `r1.ctl`.
pub fn logger_name(fqn: &str) -> String {
    fqn.trim_start_matches('/').replace('/', ".")
}

/// Whether parameter-file key `key` (`/**`, `/ns/node`, `node`, `/**/node`, `/*/node`)
/// names the node `fqn`: as rclcpp matches them, `*` is one name token, `**` any number.
pub fn node_key_matches(key: &str, fqn: &str) -> bool {
    fn tokens(s: &str) -> Vec<&str> {
        s.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn matches(pat: &[&str], name: &[&str]) -> bool {
        match pat.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|i| matches(rest, &name[i..])),
            Some((&p, rest)) => name
                .split_first()
                .is_some_and(|(&n, tail)| (p == "*" || p == n) && matches(rest, tail)),
        }
    }
    matches(&tokens(key), &tokens(fqn))
}

/// The parameters a ROS 2 parameter file gives the node `fqn`, in the file's order. Keys
/// above `ros__parameters` make the node's name (`/r1: {ctl: {ros__parameters: ...}}` is
/// `/r1/ctl`); mappings under it make dotted names (`a: {b: 1}` is `a.b`).
pub fn params_for(text: &str, fqn: &str) -> std::result::Result<Vec<Param>, String> {
    let doc: Value = serde_yaml_ng::from_str(text).map_err(|e| format!("not YAML: {e}"))?;
    let mut out = Vec::new();
    nodes(&doc, "", fqn, &mut out)?;
    Ok(out)
}

fn key_text(k: &Value) -> std::result::Result<&str, String> {
    k.as_str()
        .ok_or_else(|| format!("key {k:?} is not a string"))
}

fn nodes(
    v: &Value,
    path: &str,
    fqn: &str,
    out: &mut Vec<Param>,
) -> std::result::Result<(), String> {
    let map = v.as_mapping().ok_or_else(|| {
        format!(
            "'{}' must be a mapping of node names to 'ros__parameters:'",
            if path.is_empty() { "the file" } else { path }
        )
    })?;
    for (k, v) in map {
        let key = key_text(k)?;
        if key == "ros__parameters" {
            if path.is_empty() {
                return Err("'ros__parameters' needs a node name above it (e.g. '/**:')".into());
            }
            if node_key_matches(path, fqn) {
                params(v, "", path, out)?;
            }
        } else {
            let sub = if path.is_empty() {
                key.to_string()
            } else {
                format!(
                    "{}/{}",
                    path.trim_end_matches('/'),
                    key.trim_start_matches('/')
                )
            };
            nodes(v, &sub, fqn, out)?;
        }
    }
    Ok(())
}

fn params(
    v: &Value,
    prefix: &str,
    node: &str,
    out: &mut Vec<Param>,
) -> std::result::Result<(), String> {
    let map = v
        .as_mapping()
        .ok_or_else(|| format!("{node}: 'ros__parameters' must be a mapping of names to values"))?;
    for (k, v) in map {
        let name = if prefix.is_empty() {
            key_text(k)?.to_string()
        } else {
            format!("{prefix}.{}", key_text(k)?)
        };
        if v.is_mapping() {
            params(v, &name, node, out)?;
        } else {
            let value = ParamValue::from_yaml(v).map_err(|why| format!("{node}: {name}: {why}"))?;
            let text = match v {
                Value::String(s) => s.clone(),
                _ => value.text(),
            };
            out.push(Param {
                name,
                value,
                text,
                shared: node.contains('*'),
            });
        }
    }
    Ok(())
}

/// `name` (a remap's `from` or `to`) as a fully qualified topic name of the node `node` in
/// `ns`: absolute as it is, `~` under `ns/node`, relative under `ns`.
fn expand(name: &str, ns: &Namespace, node: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else if name == "~" {
        format!("{}/{node}", ns.as_str())
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{}/{node}/{rest}", ns.as_str())
    } else {
        format!("{}/{name}", ns.as_str())
    }
}

/// The topic name of protocol path `path` (e.g. `/robot/cmd_move`, a name relative to the
/// namespace, see [`Namespace::topic`]) for node `node` in `ns` after `remaps`: the first rule
/// (for every node, or for `node`) whose expanded `from` equals the name gives its expanded
/// `to`, as rcl does.
pub fn resolve_topic(remaps: &[Remap], ns: &Namespace, node: &str, path: &str) -> String {
    let full = ns.topic(path);
    remaps
        .iter()
        .filter(|r| r.applies_to(node))
        .find(|r| expand(&r.from, ns, node) == full)
        .map_or(full, |r| expand(&r.to, ns, node))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| s.to_string()).collect()
    }

    fn os(a: &[&str]) -> Vec<OsString> {
        a.iter().map(OsString::from).collect()
    }

    fn ros(a: &[&str]) -> Result<RosArgs> {
        RosArgs::parse(&strings(a))
    }

    #[test]
    fn sections_are_split_as_rcl_splits_them() {
        let (own, r) = split(os(&[
            "--seed",
            "1",
            "--ros-args",
            "-p",
            "a:=1",
            "--",
            "--rate",
            "2",
            "--ros-args",
            "-r",
            "x:=y",
        ]))
        .unwrap();
        assert_eq!(own, os(&["--seed", "1", "--rate", "2"]));
        assert_eq!(r, strings(&["-p", "a:=1", "-r", "x:=y"]));
        // A `--` outside a section is the node's own.
        let (own, r) = split(os(&["--", "b", "--ros-args"])).unwrap();
        assert_eq!(own, os(&["--", "b"]));
        assert!(r.is_empty());
    }

    #[test]
    fn every_form_parses() {
        let a = ros(&[
            "-r",
            "__ns:=/r1",
            "--remap",
            "__node:=ctl",
            "-r",
            "ctl:robot/cmd_move:=/cmd",
            "-r",
            "rostopic://a:=~/b",
            "-p",
            "seed:=3",
            "--param",
            "policy:=lion",
            "--params-file",
            "f.yaml",
            "--log-level",
            "DEBUG",
            "--log-level",
            "r1.ctl:=warn",
            "-e",
            "/kohonav/ctl",
        ])
        .unwrap();
        assert_eq!(a.node_name("controller"), "ctl");
        assert_eq!(a.namespace("controller").unwrap().as_str(), "/r1");
        assert_eq!(
            a.topic_remaps(),
            [
                Remap {
                    node: Some("ctl".into()),
                    from: "robot/cmd_move".into(),
                    to: "/cmd".into()
                },
                Remap {
                    node: None,
                    from: "a".into(),
                    to: "~/b".into()
                }
            ]
        );
        let p: Vec<(&str, &ParamValue, &str)> = a
            .params
            .iter()
            .map(|p| (p.name.as_str(), &p.value, p.text.as_str()))
            .collect();
        assert_eq!(
            p,
            [
                ("seed", &ParamValue::Int(3), "3"),
                ("policy", &ParamValue::String("lion".into()), "lion")
            ]
        );
        let off = &ros(&["-p", "noise:=off", "-p", "n:=0x10"]).unwrap().params;
        assert_eq!(
            (&off[0].value, off[0].text.as_str()),
            (&ParamValue::Bool(false), "off")
        );
        assert_eq!(off[1].text, "16");
        assert_eq!(a.params_files, [PathBuf::from("f.yaml")]);
        assert_eq!(a.log_level_for("r1.ctl"), Some(LevelFilter::Warn));
        assert_eq!(a.log_level_for("other"), Some(LevelFilter::Debug));
        assert_eq!(a.enclave.as_deref(), Some("/kohonav/ctl"));
        assert_eq!(
            ros(&["--log-level", "Fatal"]).unwrap().log_level,
            Some(LevelFilter::Error)
        );
        assert_eq!(ros(&["-r", "__name:=n"]).unwrap().node_name("x"), "n");
    }

    #[test]
    fn node_specific_name_rules_match_the_original_name_and_the_first_rule_wins() {
        let a = ros(&[
            "-r",
            "simulator:__node:=sim",
            "-r",
            "__node:=a",
            "-r",
            "__node:=b",
        ])
        .unwrap();
        assert_eq!(a.node_name("simulator"), "sim");
        assert_eq!(a.node_name("controller"), "a");
        let a = ros(&["-r", "controller:__ns:=/c"]).unwrap();
        assert!(a.namespace("simulator").is_none());
        assert_eq!(a.namespace("controller").unwrap().as_str(), "/c");
    }

    #[test]
    fn errors_name_the_argument() {
        let e = |a: &[&str]| ros(a).unwrap_err().to_string();
        let m = e(&["--bogus"]);
        assert!(m.contains("unknown ROS argument '--bogus'"), "{m}");
        assert!(e(&["--disable-rosout-logs"]).contains("not supported"));
        assert!(e(&["-p"]).contains("'-p' needs a value"));
        for (args, what) in [
            (&["-p", "seed=3"][..], "expected name:=value"),
            (&["-p", "seed:="], "no value"),
            (&["-p", "a-b:=1"], "not a parameter name"),
            (&["-p", "a:=[1"], "not YAML"),
            (&["-r", "a=b"], "expected [node:]from:=to"),
            (&["-r", "__ns:=r1"], "must be absolute"),
            (&["-r", "__ns:=/r 1"], "invalid namespace"),
            (&["-r", "__node:=a/b"], "no '/'"),
            (&["-r", "__node:=1a"], "digit"),
            (&["-r", "a:=b c"], "topic name 'b c'"),
            (&["-r", "a:={node}/x"], "substitutions"),
            (&["-r", "rosservice://a:=b"], "service"),
            (&["-r", "1n:a:=b"], "node name '1n'"),
            (&["--log-level", "loud"], "levels are"),
            (&["--log-level", "n:=loud"], "levels are"),
            (&["-e", "relative"], "must be absolute"),
        ] {
            let m = e(args);
            assert!(m.contains(what), "{args:?}: {m}");
            assert!(m.contains(args[args.len() - 1]), "names the argument: {m}");
        }
    }

    #[test]
    fn values_are_typed_as_rcl_types_them() {
        let v = |s: &str| ParamValue::from_arg(s).unwrap();
        assert_eq!(v("3"), ParamValue::Int(3));
        assert_eq!(v("-3"), ParamValue::Int(-3));
        assert_eq!(v("0x10"), ParamValue::Int(16));
        assert_eq!(v("010"), ParamValue::Int(8), "strtol base 0");
        assert_eq!(v("2.5"), ParamValue::Double(2.5));
        assert_eq!(v("1e3"), ParamValue::Double(1000.0));
        assert_eq!(v("-.inf"), ParamValue::Double(f64::NEG_INFINITY));
        for t in ["true", "True", "yes", "on", "Y"] {
            assert_eq!(v(t), ParamValue::Bool(true), "{t}");
        }
        for f in ["false", "NO", "off", "n"] {
            assert_eq!(v(f), ParamValue::Bool(false), "{f}");
        }
        assert_eq!(v("lion"), ParamValue::String("lion".into()));
        assert_eq!(
            v("rules:a.rules"),
            ParamValue::String("rules:a.rules".into())
        );
        assert_eq!(v("'3'"), ParamValue::String("3".into()));
        assert_eq!(v("\"yes\""), ParamValue::String("yes".into()));
        assert_eq!(
            v("[1, 2]"),
            ParamValue::Array(vec![ParamValue::Int(1), ParamValue::Int(2)])
        );
        assert_eq!(ParamValue::Double(2.0).text(), "2");
        assert_eq!(ParamValue::Double(0.25).text(), "0.25");
        assert_eq!(ParamValue::Bool(false).text(), "false");
    }

    #[test]
    fn parameter_file_keys_match_as_rclcpp_matches_them() {
        for (key, fqn, yes) in [
            ("/**", "/ctl", true),
            ("/**", "/r1/ctl", true),
            ("/r1/ctl", "/r1/ctl", true),
            ("r1/ctl", "/r1/ctl", true),
            ("ctl", "/ctl", true),
            ("ctl", "/r1/ctl", false),
            ("/**/ctl", "/ctl", true),
            ("/**/ctl", "/a/b/ctl", true),
            ("/**/ctl", "/a/b/sim", false),
            ("/*/ctl", "/r1/ctl", true),
            ("/*/ctl", "/ctl", false),
            ("/r1/*", "/r1/sim", true),
            ("/r1/*", "/r2/sim", false),
            ("/r1/**", "/r1/a/b", true),
        ] {
            assert_eq!(node_key_matches(key, fqn), yes, "{key} ~ {fqn}");
        }
    }

    #[test]
    fn parameter_files_apply_in_order_then_the_command_line() {
        let text = "/**:\n  ros__parameters:\n    seed: 5\n    sensor_timeout: 3.5\n    use_sim_time: false\n\
                    /r1/ctl:\n  ros__parameters:\n    stuck_steps: 77\n    seed: 6\n\
                    /r2/ctl:\n  ros__parameters:\n    policy: lion\n\
                    r1:\n  ctl:\n    ros__parameters:\n      nested: {a: 'yes', b: [ab, cd]}\n";
        let p = params_for(text, "/r1/ctl").unwrap();
        assert!(p[0].shared && !p[3].shared, "{p:?}");
        let p: Vec<(String, ParamValue)> = p.into_iter().map(|p| (p.name, p.value)).collect();
        assert_eq!(
            p,
            [
                ("seed".to_string(), ParamValue::Int(5)),
                ("sensor_timeout".to_string(), ParamValue::Double(3.5)),
                ("use_sim_time".to_string(), ParamValue::Bool(false)),
                ("stuck_steps".to_string(), ParamValue::Int(77)),
                ("seed".to_string(), ParamValue::Int(6)),
                ("nested.a".to_string(), ParamValue::Bool(true)),
                (
                    "nested.b".to_string(),
                    ParamValue::Array(vec![
                        ParamValue::String("ab".into()),
                        ParamValue::String("cd".into())
                    ])
                ),
            ]
        );
        let dir = std::env::temp_dir().join(format!("kohonav_ros_args_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.yaml");
        std::fs::write(&f, text).unwrap();
        let mut a = ros(&["-p", "seed:=9", "--params-file", f.to_str().unwrap()]).unwrap();
        let p = a.parameters("/r1/ctl").unwrap();
        let seed: Vec<&Param> = p.iter().filter(|p| p.name == "seed").collect();
        assert_eq!(seed.len(), 1);
        assert_eq!(seed[0].value, ParamValue::Int(9), "-p last");
        assert!(!seed[0].shared);
        let p = a.parameters("/ctl").unwrap();
        assert!(p.iter().all(|p| p.name != "stuck_steps"));

        a.params_files.push(dir.join("missing.yaml"));
        let m = a.parameters("/ctl").unwrap_err().to_string();
        assert!(m.contains("missing.yaml"), "{m}");
        for (bad, what) in [
            ("[1, 2]", "must be a mapping"),
            ("ros__parameters: {a: 1}", "needs a node name"),
            ("/**: {ros__parameters: [1]}", "must be a mapping of names"),
            ("/**: {ros__parameters: {a: ~}}", "a: no value"),
            ("/**: {ros__parameters: {a: [[1]]}}", "arrays of arrays"),
            ("/**: {ros__parameters: {a: 1}", "not YAML"),
        ] {
            let m = params_for(bad, "/ctl").unwrap_err();
            assert!(m.contains(what), "{bad}: {m}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn topics_are_remapped_as_rcl_remaps_them() {
        let rules = ros(&[
            "-r",
            "robot/cmd_move:=robot/cmd",
            "-r",
            "/robot/pose:=/abs/pose",
            "-r",
            "sim:robot/outcome:=o",
            "-r",
            "robot/beacon:=~/beacon",
            "-r",
            "robot/beacon:=never",
        ])
        .unwrap()
        .topic_remaps();
        let r1 = Namespace::parse("/r1").unwrap();
        let root = Namespace::root();
        let t = |ns: &Namespace, node: &str, path: &str| resolve_topic(&rules, ns, node, path);
        assert_eq!(t(&r1, "ctl", "/robot/cmd_move"), "/r1/robot/cmd");
        assert_eq!(t(&root, "ctl", "/robot/cmd_move"), "/robot/cmd");
        // An absolute `from` is not under the namespace.
        assert_eq!(t(&r1, "ctl", "/robot/pose"), "/r1/robot/pose");
        assert_eq!(t(&root, "ctl", "/robot/pose"), "/abs/pose");
        // Node-specific rules only for that node; the first match wins.
        assert_eq!(t(&r1, "sim", "/robot/outcome"), "/r1/o");
        assert_eq!(t(&r1, "ctl", "/robot/outcome"), "/r1/robot/outcome");
        assert_eq!(t(&r1, "ctl", "/robot/beacon"), "/r1/ctl/beacon");
        assert_eq!(t(&root, "ctl", "/world/map"), "/world/map");
        assert_eq!(logger_name("/r1/ctl"), "r1.ctl");
        assert_eq!(logger_name("/ctl"), "ctl");
    }
}
