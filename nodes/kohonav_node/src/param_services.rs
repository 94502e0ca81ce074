//! The six rcl_interfaces parameter services of a node (`/<node>/list_parameters`,
//! `get_parameters`, `get_parameter_types`, `describe_parameters`, `set_parameters`,
//! `set_parameters_atomically`), answered from its [`Parameters`] (the model, in
//! [`crate::params`]).
//!
//! ros2-client's own parameter services describe every parameter as "(description missing,
//! not implemented)" and writable, so the nodes turn them off and `RosNode` (module `dds`) serves
//! these instead.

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

use crate::params::{Declared, FloatRange, ParamType, Parameters, Range, Value};
use crate::{Error, Result};

fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::NotSet => ParameterValue::NotSet,
        Value::Bool(v) => ParameterValue::Boolean(*v),
        Value::Integer(v) => ParameterValue::Integer(*v),
        Value::Double(v) => ParameterValue::Double(*v),
        Value::String(v) => ParameterValue::String(v.clone()),
        Value::StringArray(v) => ParameterValue::StringArray(v.clone()),
    }
}

/// A requested value as the model's (`None`: a type no parameter has).
fn from_ros(v: &raw::ParameterValue) -> Option<Value> {
    Some(match ParameterValue::from(v.clone()) {
        ParameterValue::NotSet => Value::NotSet,
        ParameterValue::Boolean(v) => Value::Bool(v),
        ParameterValue::Integer(v) => Value::Integer(v),
        ParameterValue::Double(v) => Value::Double(v),
        ParameterValue::String(v) => Value::String(v),
        ParameterValue::StringArray(v) => Value::StringArray(v),
        _ => return None,
    })
}

fn type_code(t: ParamType) -> u8 {
    match t {
        ParamType::Bool => raw::ParameterType::BOOL,
        ParamType::Integer => raw::ParameterType::INTEGER,
        ParamType::Double => raw::ParameterType::DOUBLE,
        ParamType::String => raw::ParameterType::STRING,
        ParamType::StringArray => raw::ParameterType::STRING_ARRAY,
    }
}

/// ROS's closed `FloatingPointRange` of a range: an open `from` is the next double above it.
fn float_range(r: &FloatRange) -> raw::FloatingPointRange {
    raw::FloatingPointRange {
        from_value: if r.from_open {
            r.from.next_up()
        } else {
            r.from
        },
        to_value: r.to,
        step: 0.0,
    }
}

/// A declared parameter's descriptor: read-only, statically typed, with its range (an open
/// float range also said in words in `additional_constraints`).
pub fn descriptor(d: &Declared) -> raw::ParameterDescriptor {
    let mut out = raw::ParameterDescriptor {
        name: d.name.clone(),
        r#type: type_code(d.r#type),
        description: d.description.clone(),
        additional_constraints: String::new(),
        read_only: true,
        dynamic_typing: false,
        floating_point_range: Vec::new(),
        integer_range: Vec::new(),
    };
    match d.range {
        Some(Range::Int(r)) => {
            out.integer_range = vec![raw::IntegerRange {
                from_value: r.from,
                to_value: r.to,
                step: 1,
            }]
        }
        Some(Range::Float(r)) => {
            out.floating_point_range = vec![float_range(&r)];
            if r.from_open {
                out.additional_constraints = format!("in {r}: more than {}", r.from);
            }
        }
        None => {}
    }
    out
}

/// ListParameters.
pub fn list(p: &Parameters, prefixes: &[String], depth: u64) -> ListParametersResult {
    let (names, prefixes) = p.list(prefixes, depth);
    ListParametersResult { names, prefixes }
}

/// GetParameters: NOT_SET for a name that is not a parameter (as rclpy answers).
pub fn get(p: &Parameters, names: &[String]) -> Vec<raw::ParameterValue> {
    names
        .iter()
        .map(|n| to_ros(p.value(n).unwrap_or(&Value::NotSet)).into())
        .collect()
}

/// GetParameterTypes: the type of each value (NOT_SET for none).
pub fn types(p: &Parameters, names: &[String]) -> Vec<u8> {
    names
        .iter()
        .map(|n| {
            ParameterValue::to_parameter_type_raw(&to_ros(p.value(n).unwrap_or(&Value::NotSet)))
        })
        .collect()
}

/// DescribeParameters: a parameter without a value has its declared type; a name that is
/// not a parameter gets a NOT_SET descriptor that says so.
pub fn describe(p: &Parameters, names: &[String]) -> Vec<raw::ParameterDescriptor> {
    names
        .iter()
        .map(|n| match p.declaration(n) {
            Some(d) => descriptor(d),
            None => raw::ParameterDescriptor {
                name: n.clone(),
                r#type: raw::ParameterType::NOT_SET,
                description: p.not_a_parameter(n),
                additional_constraints: String::new(),
                read_only: true,
                dynamic_typing: false,
                floating_point_range: Vec::new(),
                integer_range: Vec::new(),
            },
        })
        .collect()
}

fn check_set(p: &Parameters, rq: &raw::Parameter) -> std::result::Result<(), String> {
    p.check_set(&rq.name, from_ros(&rq.value).as_ref())
}

/// SetParameters: one result per parameter.
pub fn set(p: &Parameters, params: &[raw::Parameter]) -> Vec<raw::SetParametersResult> {
    params.iter().map(|rq| check_set(p, rq).into()).collect()
}

/// SetParametersAtomically: successful only if every one is.
pub fn set_atomically(p: &Parameters, params: &[raw::Parameter]) -> raw::SetParametersResult {
    params.iter().try_for_each(|rq| check_set(p, rq)).into()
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
                        let result = self::list(&params, &rq.prefixes, rq.depth);
                        list.async_send_response(id, ListParametersResponse { result }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad list_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = get_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = self::get(&params, &rq.names);
                        get.async_send_response(id, GetParametersResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad get_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = types_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = self::types(&params, &rq.names);
                        types.async_send_response(id, GetParameterTypesResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad get_parameter_types request: {e}"); Ok(()) }
                },
                Some(rq) = describe_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let values = self::describe(&params, &rq.names);
                        describe.async_send_response(id, DescribeParametersResponse { values }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad describe_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = set_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let results = self::set(&params, &rq.parameter);
                        set.async_send_response(id, SetParametersResponse { results }).await
                    }
                    Err(e) => { log::warn!("{fqn}: bad set_parameters request: {e}"); Ok(()) }
                },
                Some(rq) = set_atomically_rq.next() => match rq {
                    Ok((id, rq)) => {
                        let result = self::set_atomically(&params, &rq.parameter);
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
    use crate::params::{COUNT, IntRange};
    use clap::{CommandFactory, Parser};

    #[derive(Parser)]
    struct Args {
        /// Seed of the run.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Steps per second.
        #[arg(long, add = FloatRange::above(0.0, 100.0))]
        rate: Option<f64>,
        /// Also write the summary here.
        #[arg(long)]
        summary: Option<std::path::PathBuf>,
        /// Wait for each move.
        #[arg(long)]
        lockstep: bool,
    }

    fn params() -> Parameters {
        let cmd = Args::command();
        let m = cmd
            .clone()
            .try_get_matches_from(["x", "--seed", "17", "--rate", "4"])
            .unwrap();
        Parameters::from_matches("simulator", &cmd, &m)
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
    fn descriptors_come_from_the_declarations() {
        let p = params();
        let d = describe(
            &p,
            &names(&["seed", "rate", "summary", "use_sim_time", "nope"]),
        );
        assert_eq!(d[0].description, "Seed of the run");
        assert_eq!(d[0].r#type, raw::ParameterType::INTEGER);
        assert!(d.iter().all(|d| d.read_only));
        let IntRange { from, to } = COUNT;
        assert_eq!(
            (
                d[0].integer_range[0].from_value,
                d[0].integer_range[0].to_value
            ),
            (from, to)
        );
        let r = &d[1].floating_point_range[0];
        assert_eq!(r.from_value, 0.0f64.next_up());
        assert_eq!(r.to_value, 100.0);
        assert_eq!(d[1].additional_constraints, "in (0, 100]: more than 0");
        // No value: NOT_SET in get, its type in describe.
        assert_eq!(d[2].r#type, raw::ParameterType::STRING);
        assert_eq!(
            types(&p, &names(&["summary", "lockstep", "nope"])),
            vec![
                raw::ParameterType::NOT_SET,
                raw::ParameterType::BOOL,
                raw::ParameterType::NOT_SET
            ]
        );
        assert_eq!(d[3].r#type, raw::ParameterType::BOOL);
        assert_eq!(d[4].r#type, raw::ParameterType::NOT_SET);
        assert_eq!(d[4].description, "nope is not a parameter of the simulator");
        let got = get(&p, &names(&["seed", "use_sim_time"]));
        assert_eq!(got[0].int_value, 17);
        assert_eq!(got[1].ptype, raw::ParameterType::BOOL);
        assert!(!got[1].boolean_value);
        assert_eq!(
            list(&p, &[], 0).names,
            names(&["lockstep", "rate", "seed", "summary", "use_sim_time"])
        );
    }

    #[test]
    fn set_requests_are_refused_with_their_reason() {
        let p = params();
        let r = set(
            &p,
            &[
                raw("seed", ParameterValue::Integer(99)),
                raw("seed", ParameterValue::Integer(17)),
                raw("seed", ParameterValue::Double(17.0)),
                raw("use_sim_time", ParameterValue::Boolean(true)),
                raw("nope", ParameterValue::Integer(1)),
                raw("seed", ParameterValue::IntegerArray(vec![17])),
            ],
        );
        let reasons: Vec<(bool, &str)> = r
            .iter()
            .map(|r| (r.successful, r.reason.as_str()))
            .collect();
        let fixed =
            |n: &str| format!("{n} is fixed for the run; restart the simulator to change it");
        assert_eq!(
            reasons,
            vec![
                (false, fixed("seed").as_str()),
                (true, ""),
                (false, fixed("seed").as_str()),
                (false, fixed("use_sim_time").as_str()),
                (false, "nope is not a parameter of the simulator"),
                (false, fixed("seed").as_str()),
            ]
        );
        let all = set_atomically(
            &p,
            &[
                raw("seed", ParameterValue::Integer(17)),
                raw("nope", ParameterValue::Integer(1)),
            ],
        );
        assert!(!all.successful);
        assert_eq!(all.reason, "nope is not a parameter of the simulator");
        assert!(set_atomically(&p, &[raw("rate", ParameterValue::Double(4.0))]).successful);
    }
}
