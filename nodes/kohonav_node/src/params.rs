//! A node's configuration as ROS parameters, and the six rcl_interfaces parameter services that
//! serve them (`/<node>/list_parameters`, `get_parameters`, `get_parameter_types`,
//! `describe_parameters`, `set_parameters`, `set_parameters_atomically`).
//!
//! Every option of a node's command line is a parameter of the same name (`--stuck-steps` is
//! `stuck_steps`), declared read-only: the options are fixed for the run. Its description is
//! the option's own help text (the clap doc comment), its range the one the node's option check
//! enforces ([`IntRange`], [`FloatRange`]). A set request with the value the parameter has
//! succeeds (a parameter file dumped from the node loads back); any other is refused with the
//! reason. `use_sim_time` is declared too (false), as on every ROS 2 node.
//!
//! ros2-client's own parameter services describe every parameter as "(description missing,
//! not implemented)" and writable, so the nodes turn them off and [`RosNode`](crate::RosNode)
//! serves these instead.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use clap::{ArgAction, Command};
use futures::StreamExt;
use ros2_client::parameters::raw;
use ros2_client::qos::History;
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, ListParametersResult, SetParametersAtomicallyResponse,
    SetParametersRequest, SetParametersResponse,
};
use ros2_client::{
    Message, Name, Node, ParameterValue, QosProfile, Server, ServiceMapping, ServiceTypeName,
};

use crate::dds::MAX_DOMAIN;
use crate::{DdsConfig, Error, Result};

/// The parameter every ROS 2 node has; the kohonav nodes run on the system clock.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// An inclusive integer range, as `rcl_interfaces/msg/IntegerRange` states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntRange {
    pub from: i64,
    pub to: i64,
}

impl IntRange {
    pub const fn new(from: i64, to: i64) -> IntRange {
        IntRange { from, to }
    }

    pub fn contains(&self, v: u64) -> bool {
        i64::try_from(v).is_ok_and(|v| (self.from..=self.to).contains(&v))
    }
}

impl fmt::Display for IntRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..={}", self.from, self.to)
    }
}

/// An unsigned count that must fit a ROS integer parameter.
pub const COUNT: IntRange = IntRange::new(0, i64::MAX);
/// A ROS domain id (see [`crate::dds::parse_domain`]).
pub const DOMAIN: IntRange = IntRange::new(0, MAX_DOMAIN as i64);
/// A `u32` option.
pub const U32: IntRange = IntRange::new(0, u32::MAX as i64);

/// A floating-point range, closed at both ends or open at `from` (`(0, 100000]`). ROS's
/// `FloatingPointRange` is closed; an open `from` is stated as the next double above it, which
/// admits exactly the values the open range does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatRange {
    pub from: f64,
    pub to: f64,
    pub from_open: bool,
}

impl FloatRange {
    /// `[from, to]`.
    pub const fn closed(from: f64, to: f64) -> FloatRange {
        FloatRange {
            from,
            to,
            from_open: false,
        }
    }

    /// `(from, to]`.
    pub const fn above(from: f64, to: f64) -> FloatRange {
        FloatRange {
            from,
            to,
            from_open: true,
        }
    }

    /// False for NaN.
    pub fn contains(&self, v: f64) -> bool {
        let above_from = if self.from_open {
            v > self.from
        } else {
            v >= self.from
        };
        above_from && v <= self.to
    }

    fn ros(&self) -> raw::FloatingPointRange {
        raw::FloatingPointRange {
            from_value: if self.from_open {
                self.from.next_up()
            } else {
                self.from
            },
            to_value: self.to,
            step: 0.0,
        }
    }
}

impl fmt::Display for FloatRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Plain digits, but not the 309 of f64::MAX.
        let num = |v: f64| {
            if v.abs() < 1e15 {
                v.to_string()
            } else {
                format!("{v:e}")
            }
        };
        let open = if self.from_open { '(' } else { '[' };
        write!(f, "{open}{}, {}]", num(self.from), num(self.to))
    }
}

/// A duration option in seconds (see [`crate::shell::secs`]).
pub const SECS: FloatRange = FloatRange::closed(0.0, 1e6);
/// A duration option that must be more than 0 s.
pub const POSITIVE_SECS: FloatRange = FloatRange::above(0.0, 1e6);

/// A parameter type as `ros2 param describe` names it.
fn type_name(t: u8) -> &'static str {
    match t {
        raw::ParameterType::BOOL => "boolean",
        raw::ParameterType::INTEGER => "integer",
        raw::ParameterType::DOUBLE => "double",
        raw::ParameterType::STRING => "string",
        raw::ParameterType::STRING_ARRAY => "string array",
        _ => "other",
    }
}

/// The parameter name of a command-line argument: its long name (its id for a positional
/// one) with `_` for `-`.
pub(crate) fn parameter_name(arg: &clap::Arg) -> String {
    arg.get_long()
        .unwrap_or(arg.get_id().as_str())
        .replace('-', "_")
}

/// Whether an argument is one of the node's options (not `--help` / `--version`, not a
/// hidden test-only option).
pub(crate) fn is_option(arg: &clap::Arg) -> bool {
    !arg.is_hide_set()
        && !matches!(
            arg.get_action(),
            ArgAction::Help | ArgAction::HelpShort | ArgAction::HelpLong | ArgAction::Version
        )
}

#[derive(Debug, Clone)]
struct Declared {
    value: ParameterValue,
    descriptor: raw::ParameterDescriptor,
    /// The range as the documentation writes it (`[0, 1000000]`), if any.
    range: String,
}

/// A node's declared parameters: built from its configuration with one call per option
/// (`int`, `double`, `string`, `path`, `boolean`, `strings`), given to
/// [`RosNode::new`](crate::RosNode::new), which serves them.
#[derive(Debug, Clone)]
pub struct Parameters {
    node: &'static str,
    options: Command,
    declared: BTreeMap<String, Declared>,
}

impl Parameters {
    /// The parameters of the node whose command line is `options` (its clap `Args::command()`,
    /// where the descriptions come from); `node` names it in the refusal of a set request.
    /// Declares `use_sim_time` (false).
    pub fn new(node: &'static str, mut options: Command) -> Parameters {
        // Built, clap fills in the defaults of flags (`false`).
        options.build();
        Parameters {
            node,
            options,
            declared: BTreeMap::new(),
        }
        .declare(
            USE_SIM_TIME,
            raw::ParameterType::BOOL,
            ParameterValue::Boolean(false),
            "Use the /clock topic as the node's time source: never, the kohonav nodes run on \
             the system clock"
                .to_string(),
            String::new(),
            |_| {},
        )
    }

    /// `use_sim_time` alone: for the nodes of the test and bench tools.
    pub fn none(node: &'static str) -> Parameters {
        Parameters::new(node, Command::new(node))
    }

    /// An integer option (`None`: not given and no default).
    pub fn int(self, name: &str, value: impl Into<Option<u64>>, range: IntRange) -> Parameters {
        // A value outside the range was refused by the node's option check before DDS; should
        // one get here it is declared as the nearest bound.
        let value = value
            .into()
            .map(|v| ParameterValue::Integer(i64::try_from(v).unwrap_or(i64::MAX).min(range.to)));
        self.declare_option(
            name,
            raw::ParameterType::INTEGER,
            value,
            range.to_string(),
            |d| {
                d.integer_range = vec![raw::IntegerRange {
                    from_value: range.from,
                    to_value: range.to,
                    step: 1,
                }];
            },
        )
    }

    pub fn double(
        self,
        name: &str,
        value: impl Into<Option<f64>>,
        range: FloatRange,
    ) -> Parameters {
        let value = value.into().map(ParameterValue::Double);
        self.declare_option(
            name,
            raw::ParameterType::DOUBLE,
            value,
            range.to_string(),
            |d| {
                d.floating_point_range = vec![range.ros()];
                if range.from_open {
                    d.additional_constraints = format!("in {range}: more than {}", range.from);
                }
            },
        )
    }

    pub fn string(self, name: &str, value: impl Into<Option<String>>) -> Parameters {
        let value = value.into().map(ParameterValue::String);
        self.declare_option(
            name,
            raw::ParameterType::STRING,
            value,
            String::new(),
            |_| {},
        )
    }

    /// A file or directory option, as its path's text.
    pub fn path(self, name: &str, value: Option<&Path>) -> Parameters {
        self.string(name, value.map(|p| p.display().to_string()))
    }

    pub fn boolean(self, name: &str, value: bool) -> Parameters {
        let value = Some(ParameterValue::Boolean(value));
        self.declare_option(name, raw::ParameterType::BOOL, value, String::new(), |_| {})
    }

    pub fn strings(self, name: &str, value: Option<Vec<String>>) -> Parameters {
        let value = value.map(ParameterValue::StringArray);
        self.declare_option(
            name,
            raw::ParameterType::STRING_ARRAY,
            value,
            String::new(),
            |_| {},
        )
    }

    /// The DDS options every node takes ([`crate::DdsArgs`]): `domain`, `namespace` (none:
    /// not set), `network`.
    pub fn dds(self, config: &DdsConfig) -> Parameters {
        let ns = &config.namespace;
        self.int("domain", u64::from(config.domain), DOMAIN)
            .string(
                "namespace",
                (!ns.is_root()).then(|| ns.as_str().to_string()),
            )
            .boolean("network", config.open_network)
    }

    /// Declares option `name` with its help text as the description. A parameter without a
    /// value has type NOT_SET in `get_parameters`, its declared type in `describe_parameters`
    /// (ROS 2's statically typed parameter without a default).
    fn declare_option(
        self,
        name: &str,
        r#type: u8,
        value: Option<ParameterValue>,
        range: String,
        constrain: impl FnOnce(&mut raw::ParameterDescriptor),
    ) -> Parameters {
        let description = self
            .options
            .get_arguments()
            .find(|a| parameter_name(a) == name)
            .and_then(|a| a.get_long_help().or(a.get_help()))
            .map(|h| h.to_string())
            .unwrap_or_default();
        let value = value.unwrap_or(ParameterValue::NotSet);
        self.declare(name, r#type, value, description, range, constrain)
    }

    fn declare(
        mut self,
        name: &str,
        r#type: u8,
        value: ParameterValue,
        description: String,
        range: String,
        constrain: impl FnOnce(&mut raw::ParameterDescriptor),
    ) -> Parameters {
        let mut descriptor = raw::ParameterDescriptor {
            name: name.to_string(),
            r#type,
            description,
            additional_constraints: String::new(),
            read_only: true,
            dynamic_typing: false,
            floating_point_range: Vec::new(),
            integer_range: Vec::new(),
        };
        constrain(&mut descriptor);
        self.declared.insert(
            name.to_string(),
            Declared {
                value,
                descriptor,
                range,
            },
        );
        self
    }

    /// What does not match between the declared parameters and the node's options: each
    /// option (not hidden) that is not declared, each declared name that is no option, each
    /// parameter without a description. Empty when they agree (every node's unit tests check).
    pub fn mismatches(&self) -> Vec<String> {
        let options: Vec<String> = self
            .options
            .get_arguments()
            .filter(|a| is_option(a))
            .map(parameter_name)
            .collect();
        let mut out: Vec<String> = options
            .iter()
            .filter(|o| !self.declared.contains_key(*o))
            .map(|o| format!("option {o} is not a declared parameter"))
            .collect();
        for (name, d) in &self.declared {
            if name != USE_SIM_TIME && !options.contains(name) {
                out.push(format!("parameter {name} is not an option"));
            }
            if d.descriptor.description.trim().is_empty() {
                out.push(format!("parameter {name} has no description"));
            }
        }
        out
    }

    /// The parameters as a markdown table (name, type, value, range, description), for
    /// docs/protocol.md: built from a node's configuration without options, the value column
    /// shows the defaults.
    pub fn markdown(&self) -> String {
        let mut out = String::from(
            "| parameter | type | value with no options | range | description |\n|---|---|---|---|---|\n",
        );
        for (
            name,
            Declared {
                value,
                descriptor: d,
                range,
            },
        ) in &self.declared
        {
            let value = match value {
                ParameterValue::Boolean(v) => v.to_string(),
                ParameterValue::Integer(v) => v.to_string(),
                ParameterValue::Double(v) => v.to_string(),
                ParameterValue::String(v) => format!("`{v}`"),
                ParameterValue::StringArray(v) => format!("`{}`", v.join(",")),
                _ => String::new(),
            };
            let cell = |s: &str| {
                s.split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
                    .replace('|', "\\|")
            };
            out.push_str(&format!(
                "| `{name}` | {} | {} | {} | {} |\n",
                type_name(d.r#type),
                cell(&value),
                range,
                cell(&d.description)
            ));
        }
        out
    }

    /// Checks that the source tree's docs/protocol.md holds [`Parameters::markdown`] between
    /// the lines `<!-- parameters NODE -->` and `<!-- /parameters NODE -->`; with
    /// `KOHONAV_WRITE_DOCS=1` in the environment it writes it there instead. For the nodes'
    /// unit tests, so that the documentation is the code's.
    pub fn check_documented(&self) -> std::result::Result<(), String> {
        let doc = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/protocol.md"
        ));
        let text = std::fs::read_to_string(doc).map_err(|e| format!("{}: {e}", doc.display()))?;
        let (start, end) = (
            format!("<!-- parameters {} -->\n", self.node),
            format!("<!-- /parameters {} -->", self.node),
        );
        let (Some(a), Some(b)) = (text.find(&start), text.find(&end)) else {
            return Err(format!("{}: no {start:?} ... {end:?}", doc.display()));
        };
        let table = self.markdown();
        let a = a + start.len();
        if text.get(a..b) == Some(table.as_str()) {
            return Ok(());
        }
        if std::env::var_os("KOHONAV_WRITE_DOCS").is_some_and(|v| v == "1") {
            let new = format!("{}{table}{}", &text[..a], &text[b..]);
            return std::fs::write(doc, new).map_err(|e| format!("{}: {e}", doc.display()));
        }
        Err(format!(
            "{}: the {} parameter table is out of date (KOHONAV_WRITE_DOCS=1 rewrites it):\n{table}",
            doc.display(),
            self.node
        ))
    }

    /// `name`'s descriptor.
    pub fn descriptor(&self, name: &str) -> Option<&raw::ParameterDescriptor> {
        self.declared.get(name).map(|d| &d.descriptor)
    }

    /// `name`'s value (`NotSet` when it has none).
    pub fn value(&self, name: &str) -> Option<&ParameterValue> {
        self.declared.get(name).map(|d| &d.value)
    }

    /// ListParameters, as rclcpp answers it: with no `prefixes` every name with fewer than
    /// `depth` dots (0: any), else the names equal to a prefix or under `prefix.`.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let shallow = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let names: Vec<String> = self
            .declared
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
        ListParametersResult {
            names,
            prefixes: namespaces,
        }
    }

    /// GetParameters: NOT_SET for a name that is not a parameter (as rclpy answers).
    pub fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        names
            .iter()
            .map(|n| {
                self.value(n)
                    .cloned()
                    .unwrap_or(ParameterValue::NotSet)
                    .into()
            })
            .collect()
    }

    /// GetParameterTypes: the type of each value (NOT_SET for none).
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        names
            .iter()
            .map(|n| {
                self.value(n).map_or(
                    raw::ParameterType::NOT_SET,
                    ParameterValue::to_parameter_type_raw,
                )
            })
            .collect()
    }

    /// DescribeParameters: a name that is not a parameter gets a NOT_SET descriptor that says
    /// so.
    pub fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        names
            .iter()
            .map(|n| match self.descriptor(n) {
                Some(d) => d.clone(),
                None => raw::ParameterDescriptor {
                    name: n.clone(),
                    r#type: raw::ParameterType::NOT_SET,
                    description: self.not_a_parameter(n),
                    additional_constraints: String::new(),
                    read_only: true,
                    dynamic_typing: false,
                    floating_point_range: Vec::new(),
                    integer_range: Vec::new(),
                },
            })
            .collect()
    }

    fn not_a_parameter(&self, name: &str) -> String {
        format!("{name} is not a parameter of the {}", self.node)
    }

    /// Whether setting `name` to `value` is accepted: only the value it has.
    fn check_set(&self, p: &raw::Parameter) -> std::result::Result<(), String> {
        match self.value(&p.name) {
            None => Err(self.not_a_parameter(&p.name)),
            Some(v) if *v == ParameterValue::from(p.value.clone()) => Ok(()),
            Some(_) => Err(format!(
                "{} is fixed for the run; restart the {} to change it",
                p.name, self.node
            )),
        }
    }

    /// SetParameters: one result per parameter.
    pub fn set(&self, params: &[raw::Parameter]) -> Vec<raw::SetParametersResult> {
        params.iter().map(|p| self.check_set(p).into()).collect()
    }

    /// SetParametersAtomically: successful only if every one is.
    pub fn set_atomically(&self, params: &[raw::Parameter]) -> raw::SetParametersResult {
        params.iter().try_for_each(|p| self.check_set(p)).into()
    }
}

/// The running parameter services of a node (see [`serve`]).
pub(crate) struct Services {
    task: tokio::task::JoinHandle<()>,
}

impl Services {
    /// Stops answering and drops the servers (before the node is dropped).
    pub(crate) async fn stop(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

/// One rcl_interfaces service of `node`, named and mapped as rclpy names and maps it
/// (`rq/<node>/<service>Request`, `rr/<node>/<service>Reply`, the enhanced mapping Fast DDS
/// uses), with ROS 2's default service QoS (reliable, volatile, keep last 10).
fn server<Req, Resp>(node: &mut Node, service: &str, type_name: &str) -> Result<Server<Req, Resp>>
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    let fqn = node.fully_qualified_name();
    let name = Name::new(&fqn, service).map_err(|e| Error::Name {
        name: format!("{fqn}/{service}"),
        reason: e.to_string(),
    })?;
    let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    Ok(node.create_server(
        ServiceMapping::Enhanced,
        &name,
        &ServiceTypeName::new("rcl_interfaces", type_name),
        qos.clone(),
        qos,
    )?)
}

/// Creates `node`'s six parameter services and answers them from `params` in a task of their
/// own until [`Services::stop`]. Must run inside a tokio runtime.
pub(crate) fn serve(node: &mut Node, params: Parameters) -> Result<Services> {
    let list: Server<ListParametersRequest, ListParametersResponse> =
        server(node, "list_parameters", "ListParameters")?;
    let get: Server<GetParametersRequest, GetParametersResponse> =
        server(node, "get_parameters", "GetParameters")?;
    let types: Server<GetParameterTypesRequest, GetParameterTypesResponse> =
        server(node, "get_parameter_types", "GetParameterTypes")?;
    let describe: Server<DescribeParametersRequest, DescribeParametersResponse> =
        server(node, "describe_parameters", "DescribeParameters")?;
    let set: Server<SetParametersRequest, SetParametersResponse> =
        server(node, "set_parameters", "SetParameters")?;
    let set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse> =
        server(node, "set_parameters_atomically", "SetParametersAtomically")?;
    let fqn = node.fully_qualified_name();
    let task = tokio::spawn(async move {
        let mut list_rq = list.receive_request_stream();
        let mut get_rq = get.receive_request_stream();
        let mut types_rq = types.receive_request_stream();
        let mut describe_rq = describe.receive_request_stream();
        let mut set_rq = set.receive_request_stream();
        let mut set_atomically_rq = set_atomically.receive_request_stream();
        loop {
            // A bad request (one that does not decode) is logged and skipped.
            let sent = tokio::select! {
                Some(rq) = list_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let result = params.list(&rq.prefixes, rq.depth);
                        list.async_send_response(id, ListParametersResponse { result }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad list_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = get_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = params.get(&rq.names);
                        get.async_send_response(id, GetParametersResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad get_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = types_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = params.types(&rq.names);
                        types.async_send_response(id, GetParameterTypesResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad get_parameter_types request: {e}"); Ok(()) }
                },
                Some(rq) = describe_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = params.describe(&rq.names);
                        describe.async_send_response(id, DescribeParametersResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad describe_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = set_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let results = params.set(&rq.parameter);
                        set.async_send_response(id, SetParametersResponse { results }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad set_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = set_atomically_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let result = params.set_atomically(&rq.parameter);
                        set_atomically
                            .async_send_response(id, SetParametersAtomicallyResponse { result })
                            .await
                    }
                    Err(e) => {
                        log::warn!("{fqn}: bad set_parameters_atomically request: {e}");
                        Ok(())
                    }
                },
                else => break,
            };
            if let Err(e) = sent {
                log::warn!("{fqn}: parameter service reply not sent: {e}");
            }
        }
    });
    Ok(Services { task })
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
        #[arg(long)]
        rate: Option<f64>,
        /// Also write the summary here.
        #[arg(long)]
        summary: Option<std::path::PathBuf>,
        /// Wait for each move.
        #[arg(long)]
        lockstep: bool,
        #[arg(long, hide = true)]
        test_only: bool,
    }

    const RATE: FloatRange = FloatRange::above(0.0, 100.0);

    fn params() -> Parameters {
        Parameters::new("simulator", Args::command())
            .int("seed", 17, COUNT)
            .double("rate", 4.0, RATE)
            .path("summary", None)
            .boolean("lockstep", false)
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn raw(name: &str, value: ParameterValue) -> raw::Parameter {
        raw::Parameter {
            name: name.to_string(),
            value: value.into(),
        }
    }

    #[test]
    fn descriptors_come_from_the_options() {
        let p = params();
        assert_eq!(p.mismatches(), Vec::<String>::new());
        let d = p.describe(&names(&["seed", "rate", "summary", "use_sim_time", "nope"]));
        assert_eq!(d[0].description, "Seed of the run");
        assert_eq!(d[0].r#type, raw::ParameterType::INTEGER);
        assert!(d.iter().all(|d| d.read_only));
        assert_eq!(d[0].integer_range[0].to_value, i64::MAX);
        assert_eq!(
            d[1].description,
            "Steps per second.\n\nReal time: a step every 1/HZ s."
        );
        let r = &d[1].floating_point_range[0];
        assert!(r.from_value > 0.0 && r.from_value < 1e-300, "{r:?}");
        assert_eq!(r.to_value, 100.0);
        assert_eq!(d[1].additional_constraints, "in (0, 100]: more than 0");
        // No value: NOT_SET in get, its type in describe.
        assert_eq!(d[2].r#type, raw::ParameterType::STRING);
        assert_eq!(
            p.types(&names(&["summary", "lockstep", "nope"])),
            vec![
                raw::ParameterType::NOT_SET,
                raw::ParameterType::BOOL,
                raw::ParameterType::NOT_SET
            ]
        );
        assert_eq!(d[3].r#type, raw::ParameterType::BOOL);
        assert_eq!(d[4].r#type, raw::ParameterType::NOT_SET);
        assert_eq!(d[4].description, "nope is not a parameter of the simulator");
        let got = p.get(&names(&["seed", "use_sim_time"]));
        assert_eq!(got[0].int_value, 17);
        assert_eq!(got[1].ptype, raw::ParameterType::BOOL);
        assert!(!got[1].boolean_value);
    }

    #[test]
    fn mismatches_name_what_drifted() {
        let p = Parameters::new("simulator", Args::command())
            .int("seed", 1, COUNT)
            .boolean("lockstep", true)
            .string("extra", "x".to_string());
        assert_eq!(
            p.mismatches(),
            vec![
                "option rate is not a declared parameter",
                "option summary is not a declared parameter",
                "parameter extra is not an option",
                "parameter extra has no description",
            ]
        );
    }

    #[test]
    fn set_requests_are_refused_with_their_reason() {
        let p = params();
        let r = p.set(&[
            raw("seed", ParameterValue::Integer(99)),
            raw("seed", ParameterValue::Integer(17)),
            raw("seed", ParameterValue::Double(17.0)),
            raw("use_sim_time", ParameterValue::Boolean(true)),
            raw("nope", ParameterValue::Integer(1)),
        ]);
        let reasons: Vec<(bool, &str)> = r
            .iter()
            .map(|r| (r.successful, r.reason.as_str()))
            .collect();
        assert_eq!(
            reasons,
            vec![
                (
                    false,
                    "seed is fixed for the run; restart the simulator to change it"
                ),
                (true, ""),
                (
                    false,
                    "seed is fixed for the run; restart the simulator to change it"
                ),
                (
                    false,
                    "use_sim_time is fixed for the run; restart the simulator to change it"
                ),
                (false, "nope is not a parameter of the simulator"),
            ]
        );
        let all = p.set_atomically(&[
            raw("seed", ParameterValue::Integer(17)),
            raw("nope", ParameterValue::Integer(1)),
        ]);
        assert!(!all.successful);
        assert_eq!(all.reason, "nope is not a parameter of the simulator");
        assert!(
            p.set_atomically(&[raw("rate", ParameterValue::Double(4.0))])
                .successful
        );
    }

    #[test]
    fn lists_like_rclcpp() {
        let p = params();
        let all = p.list(&[], 0);
        assert_eq!(
            all.names,
            names(&["lockstep", "rate", "seed", "summary", "use_sim_time"])
        );
        assert!(all.prefixes.is_empty());
        assert_eq!(p.list(&names(&["seed"]), 1).names, names(&["seed"]));
        assert!(p.list(&names(&["se"]), 0).names.is_empty());
    }

    #[test]
    fn ranges() {
        assert!(COUNT.contains(i64::MAX as u64));
        assert!(!COUNT.contains(u64::MAX));
        assert!(!RATE.contains(0.0) && RATE.contains(f64::MIN_POSITIVE));
        assert!(RATE.contains(100.0) && !RATE.contains(100.1) && !RATE.contains(f64::NAN));
        assert!(SECS.contains(0.0) && !SECS.contains(-0.1));
        assert_eq!(RATE.to_string(), "(0, 100]");
        assert_eq!(SECS.to_string(), "[0, 1000000]");
        assert_eq!(RATE.ros().from_value, 0.0f64.next_up());
    }
}
