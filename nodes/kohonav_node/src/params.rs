//! A node's options as ROS parameters: the model, without DDS (module `param_services`
//! serves it as the six rcl_interfaces services).
//!
//! Every option of a node's command line is a parameter of the same name (`--stuck-steps` is
//! `stuck_steps`), declared read-only: the options are fixed for the run. Each one is derived
//! from its clap argument ([`declared`]), written once: the type from its value parser
//! (integers are `integer`, `f64` `double`, a switch `boolean`, a list option `string array`,
//! anything else `string`), the description from its help text, the range from its
//! [`IntRange`] / [`FloatRange`] extension (`#[arg(long, add = SECS)]`; an integer without one
//! gets its type's range within ROS's `i64`). The node shell checks every value against that
//! range ([`check_ranges`]) before any DDS traffic, and takes the values from the parsed
//! command line ([`Parameters::from_matches`]: the option's, else its default, else none). What
//! a node derives itself (a resumed state's policy, ...) it sets by name
//! ([`Parameters::derived`]). `use_sim_time` is declared too (false), as on every ROS 2 node.
//!
//! A set request with the value the parameter has succeeds (a parameter file dumped from the
//! node loads back); any other is refused with the reason.

use std::any::TypeId;
use std::collections::BTreeMap;

use clap::{Arg, ArgAction, ArgMatches, Command};

pub use kohonav_protocol::ranges::{COUNT, FloatRange, IntRange, POSITIVE_SECS, SECS, U32};

pub use crate::names::DOMAIN;

/// The parameter every ROS 2 node has; the kohonav nodes run on the system clock.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// A parameter's type (`rcl_interfaces/msg/ParameterType`, the ones the nodes use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    Bool,
    Integer,
    Double,
    String,
    StringArray,
}

impl ParamType {
    /// As `ros2 param describe` names it.
    pub fn name(self) -> &'static str {
        match self {
            ParamType::Bool => "boolean",
            ParamType::Integer => "integer",
            ParamType::Double => "double",
            ParamType::String => "string",
            ParamType::StringArray => "string array",
        }
    }
}

/// A numeric parameter's range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    Int(IntRange),
    Float(FloatRange),
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Range::Int(r) => r.fmt(f),
            Range::Float(r) => r.fmt(f),
        }
    }
}

/// One declared parameter (all are read-only).
#[derive(Debug, Clone, PartialEq)]
pub struct Declared {
    pub name: String,
    pub r#type: ParamType,
    pub range: Option<Range>,
    pub description: String,
}

/// A parameter's value.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Value {
    /// No value (an option not given, without a default): `NOT_SET`, of its declared type.
    #[default]
    NotSet,
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    StringArray(Vec<String>),
}

impl From<bool> for Value {
    fn from(v: bool) -> Value {
        Value::Bool(v)
    }
}

impl From<i64> for Value {
    fn from(v: i64) -> Value {
        Value::Integer(v)
    }
}

impl From<u32> for Value {
    fn from(v: u32) -> Value {
        Value::Integer(v.into())
    }
}

impl From<u16> for Value {
    fn from(v: u16) -> Value {
        Value::Integer(v.into())
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Value {
        Value::Double(v)
    }
}

impl From<&str> for Value {
    fn from(v: &str) -> Value {
        Value::String(v.to_string())
    }
}

impl From<String> for Value {
    fn from(v: String) -> Value {
        Value::String(v)
    }
}

impl<T: Into<Value>> From<Option<T>> for Value {
    fn from(v: Option<T>) -> Value {
        v.map_or(Value::NotSet, Into::into)
    }
}

/// The parameter name of a command-line argument: its long name (its id for a positional
/// one) with `_` for `-`.
pub fn parameter_name(arg: &Arg) -> String {
    arg.get_long()
        .unwrap_or(arg.get_id().as_str())
        .replace('-', "_")
}

/// Whether an argument is one of the node's options (not `--help` / `--version`, not a
/// hidden test-only option).
pub fn is_option(arg: &Arg) -> bool {
    !arg.is_hide_set()
        && !matches!(
            arg.get_action(),
            ArgAction::Help | ArgAction::HelpShort | ArgAction::HelpLong | ArgAction::Version
        )
}

/// The integer types of value parsers, with the range each has as a ROS `i64`.
fn int_type(id: &clap::builder::ValueParser) -> Option<IntRange> {
    let t = id.type_id();
    let of = |from: i128, to: i128| {
        let clamp = |v: i128| v.clamp(i64::MIN.into(), i64::MAX.into()) as i64;
        IntRange::new(clamp(from), clamp(to))
    };
    macro_rules! ints {
        ($($ty:ty),*) => {
            $(if t == TypeId::of::<$ty>() {
                return Some(of(<$ty>::MIN as i128, <$ty>::MAX as i128));
            })*
        };
    }
    ints!(u8, u16, u32, u64, usize, i8, i16, i32, i64, isize);
    None
}

fn is_type<T: 'static>(arg: &Arg) -> bool {
    arg.get_value_parser().type_id() == TypeId::of::<T>()
}

/// The parameter type of an argument.
fn param_type(arg: &Arg) -> ParamType {
    match arg.get_action() {
        ArgAction::Append => ParamType::StringArray,
        ArgAction::SetTrue | ArgAction::SetFalse => ParamType::Bool,
        _ if is_type::<bool>(arg) => ParamType::Bool,
        _ if int_type(arg.get_value_parser()).is_some() => ParamType::Integer,
        _ if is_type::<f64>(arg) || is_type::<f32>(arg) => ParamType::Double,
        _ => ParamType::String,
    }
}

/// The range an argument's values must be in: its extension, else (an integer) its type's.
pub fn range(arg: &Arg) -> Option<Range> {
    if let Some(r) = arg.get::<IntRange>() {
        return Some(Range::Int(*r));
    }
    if let Some(r) = arg.get::<FloatRange>() {
        return Some(Range::Float(*r));
    }
    int_type(arg.get_value_parser()).map(Range::Int)
}

fn declare(arg: &Arg) -> Declared {
    let r#type = param_type(arg);
    Declared {
        name: parameter_name(arg),
        r#type,
        range: range(arg).filter(|_| matches!(r#type, ParamType::Integer | ParamType::Double)),
        description: arg
            .get_long_help()
            .or(arg.get_help())
            .map(|h| h.to_string())
            .unwrap_or_default(),
    }
}

fn use_sim_time() -> Declared {
    Declared {
        name: USE_SIM_TIME.to_string(),
        r#type: ParamType::Bool,
        range: None,
        description: "Use the /clock topic as the node's time source: never, the kohonav nodes \
                      run on the system clock"
            .to_string(),
    }
}

/// The parameters of the node whose command line is `command` (its clap `Args::command()`),
/// by name, `use_sim_time` included: no DDS, no parsing.
pub fn declared(command: &Command) -> Vec<Declared> {
    let mut command = command.clone();
    // Built, clap fills in the actions of arguments that leave them to it.
    command.build();
    let mut out: Vec<Declared> = command
        .get_arguments()
        .filter(|a| is_option(a))
        .map(declare)
        .collect();
    out.push(use_sim_time());
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// The raw values of `arg` in `matches` (the given ones, else the default).
fn raw_values(arg: &Arg, matches: &ArgMatches) -> Vec<String> {
    matches
        .try_get_raw(arg.get_id().as_str())
        .ok()
        .flatten()
        .map(|v| v.map(|s| s.to_string_lossy().into_owned()).collect())
        .unwrap_or_default()
}

/// Every value of an argument with a range is in it: else the message of the first one that
/// is not (`invalid value '-1' for '--linger <SECS>': must be in [0, 1000000]`).
pub fn check_ranges(command: &Command, matches: &ArgMatches) -> Result<(), String> {
    // Built: an argument's usage text (`--linger <SECS>`) needs its number of values.
    let mut command = command.clone();
    command.build();
    for arg in command.get_arguments() {
        let Some(range) = range(arg) else { continue };
        for raw in raw_values(arg, matches) {
            let ok = match range {
                Range::Int(r) => raw.trim().parse::<i128>().is_ok_and(|v| r.contains(v)),
                Range::Float(r) => raw.trim().parse::<f64>().is_ok_and(|v| r.contains(v)),
            };
            if !ok {
                return Err(format!(
                    "invalid value '{raw}' for '{arg}': must be in {range}"
                ));
            }
        }
    }
    Ok(())
}

/// The value of `arg` in `matches`, as its parameter type.
fn value_of(arg: &Arg, r#type: ParamType, matches: &ArgMatches) -> Value {
    let id = arg.get_id().as_str();
    if r#type == ParamType::Bool {
        return matches
            .try_get_one::<bool>(id)
            .ok()
            .flatten()
            .map_or(Value::NotSet, |v| Value::Bool(*v));
    }
    let raw = raw_values(arg, matches);
    let Some(last) = raw.last() else {
        return Value::NotSet;
    };
    match r#type {
        ParamType::Integer => last.trim().parse::<i128>().map_or(Value::NotSet, |v| {
            Value::Integer(v.clamp(i64::MIN.into(), i64::MAX.into()) as i64)
        }),
        ParamType::Double => last
            .trim()
            .parse::<f64>()
            .map_or(Value::NotSet, Value::Double),
        ParamType::StringArray => Value::StringArray(raw),
        // An enum by its value's name, anything else as written.
        _ => Value::String(
            arg.get_possible_values()
                .iter()
                .find(|p| p.matches(last, arg.is_ignore_case_set()))
                .map_or(last.clone(), |p| p.get_name().to_string()),
        ),
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    declared: Declared,
    value: Value,
}

/// A node's declared parameters with their values, given to `RosNode::new` (module `dds`),
/// which serves them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    node: String,
    entries: BTreeMap<String, Entry>,
}

impl Parameters {
    /// The parameters of node `node` (its name in the refusal of a set request) whose command
    /// line is `command`, with the values of `matches` (parsed from that command).
    pub fn from_matches(node: &str, command: &Command, matches: &ArgMatches) -> Parameters {
        let mut command = command.clone();
        command.build();
        let mut entries: BTreeMap<String, Entry> = command
            .get_arguments()
            .filter(|a| is_option(a))
            .map(|arg| {
                let declared = declare(arg);
                let value = value_of(arg, declared.r#type, matches);
                (declared.name.clone(), Entry { declared, value })
            })
            .collect();
        entries.insert(
            USE_SIM_TIME.to_string(),
            Entry {
                declared: use_sim_time(),
                value: Value::Bool(false),
            },
        );
        Parameters {
            node: node.to_string(),
            entries,
        }
    }

    /// `use_sim_time` alone: for the nodes of the test and bench tools.
    pub fn none(node: &str) -> Parameters {
        Parameters::from_matches(node, &Command::new("tool"), &ArgMatches::default())
    }

    /// Sets the value of option `name` to what the node derived (a resumed state's policy,
    /// the world's size where `--size` is not given, ...). A name that is not a parameter is
    /// left alone: parameters not built from a command line (`Default`, a node's `Args`
    /// parsed by clap alone) have none. (The nodes' unit tests check every value they derive,
    /// in their documented tables or by name, so a misspelt name fails there.)
    pub fn derived(mut self, name: &str, value: impl Into<Value>) -> Parameters {
        if let Some(entry) = self.entries.get_mut(name) {
            entry.value = value.into();
        }
        self
    }

    /// The node's name, as the refusals name it.
    pub fn node(&self) -> &str {
        &self.node
    }

    /// Every declared parameter, by name.
    pub fn declared(&self) -> impl Iterator<Item = &Declared> {
        self.entries.values().map(|e| &e.declared)
    }

    /// `name`'s declaration.
    pub fn declaration(&self, name: &str) -> Option<&Declared> {
        self.entries.get(name).map(|e| &e.declared)
    }

    /// `name`'s value (`NotSet` when it has none).
    pub fn value(&self, name: &str) -> Option<&Value> {
        self.entries.get(name).map(|e| &e.value)
    }

    /// The parameters as a markdown table (name, type, value, range, description), for
    /// docs/protocol.md: built from a node's configuration without options, the value column
    /// shows the defaults.
    pub fn markdown(&self) -> String {
        let mut out = String::from(
            "| parameter | type | value with no options | range | description |\n|---|---|---|---|---|\n",
        );
        for (name, Entry { declared: d, value }) in &self.entries {
            let value = match value {
                Value::Bool(v) => v.to_string(),
                Value::Integer(v) => v.to_string(),
                Value::Double(v) => v.to_string(),
                Value::String(v) => format!("`{v}`"),
                Value::StringArray(v) => format!("`{}`", v.join(",")),
                Value::NotSet => String::new(),
            };
            let cell = |s: &str| {
                s.split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
                    .replace('|', "\\|")
            };
            let range = d.range.map(|r| r.to_string()).unwrap_or_default();
            out.push_str(&format!(
                "| `{name}` | {} | {} | {range} | {} |\n",
                d.r#type.name(),
                cell(&value),
                cell(&d.description)
            ));
        }
        out
    }

    /// Checks that the source tree's docs/protocol.md holds [`Parameters::markdown`] between
    /// the lines `<!-- parameters NODE -->` and `<!-- /parameters NODE -->`; with
    /// `KOHONAV_WRITE_DOCS=1` in the environment it writes it there instead. For the nodes'
    /// unit tests, so that the documentation is the code's.
    pub fn check_documented(&self) -> Result<(), String> {
        kohonav_protocol::generated::check_region(
            "docs/protocol.md",
            &format!("<!-- parameters {} -->\n", self.node),
            &format!("<!-- /parameters {} -->", self.node),
            &self.markdown(),
            &format!("the {} parameter table", self.node),
        )
    }

    /// ListParameters, as rclcpp answers it: with no `prefixes` every name with fewer than
    /// `depth` dots (0: any), else the names equal to a prefix or under `prefix.`. Returns the
    /// names and their prefixes.
    pub fn list(&self, prefixes: &[String], depth: u64) -> (Vec<String>, Vec<String>) {
        let shallow = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let names: Vec<String> = self
            .entries
            .keys()
            .filter(|name| {
                if prefixes.is_empty() {
                    return shallow(name);
                }
                prefixes.iter().any(|p| {
                    *name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|r| r.strip_prefix('.'))
                            .is_some_and(shallow)
                })
            })
            .cloned()
            .collect();
        let mut namespaces: Vec<String> = names
            .iter()
            .filter_map(|n| n.rsplit_once('.').map(|(ns, _)| ns.to_string()))
            .collect();
        namespaces.dedup();
        (names, namespaces)
    }

    /// The description of a name that is not a parameter.
    pub fn not_a_parameter(&self, name: &str) -> String {
        format!("{name} is not a parameter of the {}", self.node)
    }

    /// Whether setting `name` to `value` is accepted: only the value it has (`None`: a value
    /// of a type no parameter has).
    pub fn check_set(&self, name: &str, value: Option<&Value>) -> Result<(), String> {
        match self.value(name) {
            None => Err(self.not_a_parameter(name)),
            Some(v) if Some(v) == value => Ok(()),
            Some(_) => Err(format!(
                "{name} is fixed for the run; restart the {} to change it",
                self.node
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[derive(Parser)]
    struct Args {
        /// Seed of the run.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Steps per second.
        ///
        /// Real time: a step every 1/HZ s.
        #[arg(long, add = RATE)]
        rate: Option<f64>,
        /// Also write the summary here.
        #[arg(long)]
        summary: Option<std::path::PathBuf>,
        /// Wait for each move.
        #[arg(long)]
        lockstep: bool,
        /// Topics.
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Zone.
        #[arg(long, add = IntRange::new(1, 9), default_value_t = 3)]
        zone: u8,
        #[arg(long, hide = true)]
        test_only: bool,
    }

    const RATE: FloatRange = FloatRange::above(0.0, 100.0);

    fn params(argv: &[&str]) -> Parameters {
        let cmd = Args::command();
        let m = cmd
            .clone()
            .try_get_matches_from(std::iter::once("x").chain(argv.iter().copied()))
            .unwrap();
        Parameters::from_matches("simulator", &cmd, &m)
    }

    #[test]
    fn declarations_come_from_the_arguments() {
        let d = declared(&Args::command());
        let names: Vec<&str> = d.iter().map(|d| d.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "lockstep",
                "rate",
                "seed",
                "summary",
                "topics",
                "use_sim_time",
                "zone"
            ],
            "hidden options are not parameters"
        );
        let by = |n: &str| d.iter().find(|d| d.name == n).unwrap();
        assert_eq!(by("seed").r#type, ParamType::Integer);
        assert_eq!(by("seed").range, Some(Range::Int(COUNT)), "u64: within i64");
        assert_eq!(by("seed").description, "Seed of the run");
        assert_eq!(by("rate").r#type, ParamType::Double);
        assert_eq!(by("rate").range, Some(Range::Float(RATE)));
        assert_eq!(
            by("rate").description,
            "Steps per second.\n\nReal time: a step every 1/HZ s."
        );
        assert_eq!(by("summary").r#type, ParamType::String);
        assert_eq!(by("summary").range, None);
        assert_eq!(by("lockstep").r#type, ParamType::Bool);
        assert_eq!(by("topics").r#type, ParamType::StringArray);
        assert_eq!(by("zone").range, Some(Range::Int(IntRange::new(1, 9))));
        assert!(d.iter().all(|d| !d.description.is_empty()));
    }

    #[test]
    fn values_are_the_options_else_their_defaults() {
        let p = params(&[]);
        assert_eq!(p.value("seed"), Some(&Value::Integer(1)));
        assert_eq!(p.value("rate"), Some(&Value::NotSet));
        assert_eq!(p.value("summary"), Some(&Value::NotSet));
        assert_eq!(p.value("lockstep"), Some(&Value::Bool(false)));
        assert_eq!(p.value("topics"), Some(&Value::NotSet));
        assert_eq!(p.value("use_sim_time"), Some(&Value::Bool(false)));
        assert_eq!(p.value("test_only"), None);
        let p = params(&[
            "--seed",
            "17",
            "--rate",
            "4",
            "--lockstep",
            "--topics",
            "a,b",
            "--summary",
            "s.json",
        ]);
        assert_eq!(p.value("seed"), Some(&Value::Integer(17)));
        assert_eq!(p.value("rate"), Some(&Value::Double(4.0)));
        assert_eq!(p.value("lockstep"), Some(&Value::Bool(true)));
        assert_eq!(
            p.value("topics"),
            Some(&Value::StringArray(vec!["a".into(), "b".into()]))
        );
        assert_eq!(p.value("summary"), Some(&Value::String("s.json".into())));
        let p = p.derived("lockstep", false).derived("rate", None::<f64>);
        assert_eq!(p.value("lockstep"), Some(&Value::Bool(false)));
        assert_eq!(p.value("rate"), Some(&Value::NotSet));
        assert_eq!(
            p.clone().derived("nope", 1i64),
            p,
            "not a parameter: left alone"
        );
    }

    #[test]
    fn values_outside_their_range_are_refused() {
        let cmd = Args::command();
        let check = |argv: &[&str]| {
            let m = cmd
                .clone()
                .try_get_matches_from(std::iter::once("x").chain(argv.iter().copied()))
                .unwrap();
            check_ranges(&cmd, &m)
        };
        assert_eq!(check(&["--rate", "100", "--zone", "9"]), Ok(()));
        assert_eq!(
            check(&["--rate=0"]),
            Err("invalid value '0' for '--rate <RATE>': must be in (0, 100]".into())
        );
        assert!(check(&["--rate=NaN"]).is_err());
        assert_eq!(
            check(&["--seed", "18446744073709551615"]),
            Err(
                "invalid value '18446744073709551615' for '--seed <SEED>': must be in \
                 0..=9223372036854775807"
                    .into()
            )
        );
        assert!(check(&["--zone", "0"]).unwrap_err().contains("1..=9"));
    }

    #[test]
    fn set_requests_are_refused_with_their_reason() {
        let p = params(&["--seed", "17"]);
        let set = |n: &str, v: Value| p.check_set(n, Some(&v));
        assert_eq!(set("seed", Value::Integer(17)), Ok(()));
        let fixed = Err("seed is fixed for the run; restart the simulator to change it".into());
        assert_eq!(set("seed", Value::Integer(99)), fixed);
        assert_eq!(set("seed", Value::Double(17.0)), fixed);
        assert_eq!(p.check_set("seed", None), fixed);
        assert_eq!(
            set("nope", Value::Integer(1)),
            Err("nope is not a parameter of the simulator".into())
        );
    }

    #[test]
    fn lists_like_rclcpp() {
        let p = params(&[]);
        let (names, prefixes) = p.list(&[], 0);
        assert_eq!(
            names,
            [
                "lockstep",
                "rate",
                "seed",
                "summary",
                "topics",
                "use_sim_time",
                "zone"
            ]
        );
        assert!(prefixes.is_empty());
        assert_eq!(p.list(&["seed".into()], 1).0, ["seed"]);
        assert!(p.list(&["se".into()], 0).0.is_empty());
    }

    #[test]
    fn markdown_rows() {
        let md = params(&[]).markdown();
        assert!(
            md.contains("| `rate` | double |  | (0, 100] | Steps per second. Real time: a step every 1/HZ s. |\n"),
            "{md}"
        );
        assert!(
            md.contains("| `seed` | integer | 1 | 0..=9223372036854775807 | Seed of the run |\n"),
            "{md}"
        );
    }
}
