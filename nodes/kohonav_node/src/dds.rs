//! The DDS side of a node: participant, domain id, namespace, node + spinner, teardown.

use std::fmt;
use std::time::Duration;

use crate::discovery::Discovery;
use crate::{Error, Result};
use kohonav_msgs::RosMessage;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use rustdds::TopicDescription;

use crate::param_services;
use crate::params::{self, Parameters};
use crate::qos_watch::{Kind, QosWatch};
use crate::ros_args::{self, Remap, RosSettings};
use crate::rosout::Rosout;
use crate::security::{self, SecureEnclave};

/// Highest ROS 2 domain id (the DDS port formula leaves 0..=232 on Linux).
pub const MAX_DOMAIN: u16 = 232;

/// A domain id from text: an integer in `0..=232`.
pub fn parse_domain(s: &str) -> Result<u16> {
    s.trim()
        .parse::<u16>()
        .ok()
        .filter(|d| params::DOMAIN.contains(u64::from(*d)))
        .ok_or_else(|| Error::InvalidDomain(s.to_string()))
}

/// The domain id when no `--domain` is given: `ROS_DOMAIN_ID` if set (it must be valid), else 0.
pub fn default_domain() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => parse_domain(&v).map_err(|_| Error::InvalidDomainEnv(v)),
        Err(_) => Ok(0),
    }
}

/// The optional namespace every node and topic name sits under, normalised to `""` (none) or
/// `/a` / `/a/b`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct Namespace(String);

impl Namespace {
    /// No namespace: `/robot/sensors/left` stays `/robot/sensors/left`.
    pub fn root() -> Namespace {
        Namespace(String::new())
    }

    /// `robot1`, `/robot1` or `/fleet/robot1`; `""` and `"/"` mean none. Each token is a ROS
    /// name token: a letter or `_` first, then letters, digits and `_`, no `__`.
    pub fn parse(s: &str) -> Result<Namespace> {
        let bad = |why| {
            Err(Error::InvalidNamespace {
                ns: s.to_string(),
                why,
            })
        };
        let trimmed = s.strip_prefix('/').unwrap_or(s);
        if trimmed.is_empty() {
            return Ok(Namespace::root());
        }
        if trimmed.ends_with('/') {
            return bad("it must not end with '/'");
        }
        for token in trimmed.split('/') {
            let mut chars = token.chars();
            match chars.next() {
                None => return bad("it must not contain '//'"),
                Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
                Some(_) => return bad("each part must start with a letter or '_'"),
            }
            if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return bad("only letters, digits, '_' and '/' are allowed");
            }
            if token.contains("__") {
                return bad("ROS names must not contain '__'");
            }
        }
        Ok(Namespace(format!("/{trimmed}")))
    }

    pub fn is_root(&self) -> bool {
        self.0.is_empty()
    }

    /// `""` or `/a/b`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// A protocol topic (e.g. [`crate::topics::SENSOR_LEFT`]) under this namespace.
    pub fn topic(&self, path: &str) -> String {
        debug_assert!(path.starts_with('/'));
        format!("{}{path}", self.0)
    }

    /// The namespace as ros2-client's `NodeName` wants it (`/` for none).
    pub fn node_namespace(&self) -> &str {
        if self.0.is_empty() { "/" } else { &self.0 }
    }
}

impl fmt::Display for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.node_namespace())
    }
}

/// The DDS options every kohonav node takes (flatten into a clap parser).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DdsArgs {
    /// ROS domain id, 0..=232 [default: $ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID", add = params::DOMAIN, value_parser = |s: &str| parse_domain(s).map_err(|e| e.to_string()))]
    pub domain: Option<u16>,
    /// Namespace for every node and topic name, e.g. `robot1` (topics become
    /// /robot1/robot/...) [default: none].
    #[arg(long, value_name = "NS", value_parser = |s: &str| Namespace::parse(s).map_err(|e| e.to_string()))]
    pub namespace: Option<Namespace>,
    /// Open DDS to every network interface. Without it the node uses 127.0.0.1 only and talks
    /// to processes on this machine alone.
    #[arg(long)]
    pub network: bool,
    /// What `--ros-args` set (node name, `__ns`, remaps, enclave, log level); filled by
    /// [`crate::shell::parse`].
    #[arg(skip)]
    pub ros: RosSettings,
    /// The node's options as ROS parameters, with the values parsed; filled by
    /// [`crate::shell::parse`].
    #[arg(skip)]
    pub parameters: Parameters,
}

impl DdsArgs {
    /// The options with the defaults filled in (reads `ROS_DOMAIN_ID`; checks
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS`, and SUBNET or SYSTEM_DEFAULT
    /// open the network as `--network` does, see [`crate::discovery`]). A `-r __ns:=` of
    /// `--ros-args` wins over `--namespace`.
    pub fn resolve(&self) -> Result<DdsConfig> {
        let discovery = Discovery::from_env()?;
        Ok(DdsConfig {
            domain: match self.domain {
                Some(d) => d,
                None => default_domain()?,
            },
            namespace: self
                .ros
                .namespace
                .clone()
                .or_else(|| self.namespace.clone())
                .unwrap_or_default(),
            open_network: self.network || discovery.range.opens_network(),
            node_name: self.ros.node_name.clone(),
            remaps: self.ros.remaps.clone(),
            enclave: self.ros.enclave.clone(),
        })
    }
}

/// Where a node lives on DDS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsConfig {
    pub domain: u16,
    pub namespace: Namespace,
    /// Every interface instead of loopback only.
    pub open_network: bool,
    /// The node's name from `-r __node:=` (else the node's own).
    pub node_name: Option<String>,
    /// The topic remaps of `--ros-args` (`-r from:=to`), in order.
    pub remaps: Vec<Remap>,
    /// `--enclave`: the DDS Security enclave when `ROS_SECURITY_ENABLE=true` (see
    /// [`security::resolve`]; `ROS_SECURITY_ENCLAVE_OVERRIDE` wins over it).
    pub enclave: Option<String>,
}

impl DdsConfig {
    /// Loopback only, no namespace.
    pub fn local(domain: u16) -> DdsConfig {
        DdsConfig {
            domain,
            namespace: Namespace::root(),
            open_network: false,
            node_name: None,
            remaps: Vec::new(),
            enclave: None,
        }
    }

    /// The node's name: `-r __node:=` if given, else `base_name`.
    pub fn node_name<'a>(&'a self, base_name: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(base_name)
    }

    /// The DDS topic name of protocol topic `path` for node `node` (its final name): under
    /// the namespace, then remapped (see [`ros_args::resolve_topic`]).
    pub fn topic_name(&self, node: &str, path: &str) -> String {
        ros_args::resolve_topic(&self.remaps, &self.namespace, node, path)
    }

    pub fn validate(&self) -> Result<()> {
        if self.domain > MAX_DOMAIN {
            return Err(Error::InvalidDomain(self.domain.to_string()));
        }
        Ok(())
    }
}

/// A ros2-client context on `domain`. By default (`open_network == false`) the participant
/// uses 127.0.0.1 only: multicast and the unicast locators it announces are on loopback, so
/// only processes on this machine discover it. (Its unicast sockets still bind 0.0.0.0; for a
/// hard guarantee run it in a loopback-only network namespace, see launch_scripts/netns.sh.)
/// With `open_network` it uses every interface, as any ROS 2 node does.
/// `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS` apply ([`crate::discovery`]).
pub fn loopback_context(domain: u16, open_network: bool) -> Result<Context> {
    secured_context(domain, open_network, None)
}

/// [`loopback_context`] with DDS Security when `enclave` is given (rustdds's builtin
/// plugins: PKI-DH authentication, permissions, AES-GCM; the files of [`security`]).
pub fn secured_context(
    domain: u16,
    open_network: bool,
    enclave: Option<&SecureEnclave>,
) -> Result<Context> {
    if domain > MAX_DOMAIN {
        return Err(Error::InvalidDomain(domain.to_string()));
    }
    let mut builder = Discovery::from_env()?.builder(domain, open_network);
    if let Some(enclave) = enclave {
        // SROS2's file names; kohonav's keys are not encrypted (as SROS2's).
        builder = builder.builtin_security(
            rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                &enclave.dir,
                String::new(),
            ),
        );
    }
    let participant = builder
        .build()
        .map_err(|e| Error::Dds(ros2_client::CreateError::from(e)))?;
    Ok(Context::from_domain_participant(participant)?)
}

/// `T`'s ROS type with its REP-2011 hash: every publisher and subscription of a topic made
/// with it announces `typehash=<hash>;` in its discovery USER_DATA, as rmw does, so ROS 2's
/// endpoint info (`ros2 topic info -v`, rclpy's `get_publishers_info_by_topic`) shows the hash.
pub fn type_name<T: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(T::PACKAGE, T::NAME).with_type_hash(T::TYPE_HASH)
}

/// A node with its spinner running (discovery, ROS graph) and its parameter services
/// ([`param_services`]), and the teardown of the spike: drop every publisher and subscription first,
/// then call [`RosNode::shutdown`], which stops the parameter services, drops the node (that
/// stops the spinner), waits for the spinner with a bound and drops the context (the
/// participant tells its peers it is gone).
pub struct RosNode {
    node: Node,
    spinner: tokio::task::JoinHandle<ros2_client::CreateResult<()>>,
    parameters: param_services::Services,
    ctx: Context,
    namespace: Namespace,
    name: String,
    rosout: Rosout,
    qos_watch: QosWatch,
    /// The node's own name (`__node` applied) and the topic remaps, for [`RosNode::topic`].
    base_name: String,
    remaps: Vec<Remap>,
}

impl RosNode {
    /// Creates node `base_name` (or the `__node` name of `--ros-args`) in the configured
    /// namespace, serving `parameters`. Must run
    /// inside a tokio runtime.
    pub fn new(config: &DdsConfig, base_name: &str, parameters: Parameters) -> Result<RosNode> {
        config.validate()?;
        let base_name = config.node_name(base_name);
        let enclave = security::resolve(
            |v| std::env::var(v).ok(),
            config.enclave.as_deref(),
            base_name,
        )
        .map_err(Error::Security)?;
        let ctx = secured_context(config.domain, config.open_network, enclave.as_ref())?;
        let node_name =
            NodeName::new(config.namespace.node_namespace(), base_name).map_err(|e| {
                Error::Name {
                    name: base_name.to_string(),
                    reason: e.to_string(),
                }
            })?;
        let name = node_name.fully_qualified_name();
        // Its own parameter services instead of ros2-client's (see `param_services`), and its own
        // /rosout writer: ros2-client's keeps 1 line, rcl's 1000 (see `rosout`).
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let mut node = ctx.new_node(node_name, options).map_err(|e| Error::Node {
            name: name.clone(),
            reason: e.to_string(),
        })?;
        let spinner = tokio::spawn(node.spinner()?.spin());
        let rosout = Rosout::start(&ctx, &mut node, &name)?;
        let qos_watch = QosWatch::start(ctx.domain_participant(), name.clone());
        let parameters = param_services::serve(&mut node, parameters)?;
        if config.open_network {
            log::warn!("{name}: DDS is open to every network interface (--network)");
        }
        log::info!(
            "{name}: domain {}, {}",
            config.domain,
            if config.open_network {
                "all interfaces"
            } else {
                "loopback only"
            }
        );
        match &enclave {
            Some(e) => log::info!(
                "{name}: security: enclave {} ({}), {}",
                e.name,
                e.strategy.name(),
                e.dir.display()
            ),
            None => log::info!("{name}: security: off"),
        }
        Ok(RosNode {
            node,
            spinner,
            parameters,
            ctx,
            namespace: config.namespace.clone(),
            name,
            rosout,
            qos_watch,
            base_name: base_name.to_string(),
            remaps: config.remaps.clone(),
        })
    }

    pub fn node(&self) -> &Node {
        &self.node
    }

    pub fn node_mut(&mut self) -> &mut Node {
        &mut self.node
    }

    pub fn context(&self) -> &Context {
        &self.ctx
    }

    /// The fully qualified node name, e.g. `/simulator`.
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn namespace(&self) -> &Namespace {
        &self.namespace
    }

    fn topic<T: RosMessage>(&self, path: &str, qos: &QosProfile) -> Result<rustdds::Topic> {
        let full = ros_args::resolve_topic(&self.remaps, &self.namespace, &self.base_name, path);
        let name = Name::parse(&full).map_err(|e| Error::Name {
            name: full.clone(),
            reason: e.to_string(),
        })?;
        Ok(self.node.create_topic(&name, type_name::<T>(), qos)?)
    }

    /// A publisher on protocol topic `path` (namespace and remaps applied) with exactly `qos`.
    pub fn publisher<T: RosMessage>(
        &mut self,
        path: &str,
        qos: QosProfile,
    ) -> Result<Publisher<T>> {
        let topic = self.topic::<T>(path, &qos)?;
        self.qos_watch.add(&topic.name(), Kind::Writer, &qos);
        Ok(self.node.create_publisher(&topic, Some(qos))?)
    }

    /// A subscription on protocol topic `path` (namespace and remaps applied) with exactly `qos`.
    pub fn subscription<T: RosMessage + 'static>(
        &mut self,
        path: &str,
        qos: QosProfile,
    ) -> Result<Subscription<T>> {
        let topic = self.topic::<T>(path, &qos)?;
        self.qos_watch.add(&topic.name(), Kind::Reader, &qos);
        Ok(self.node.create_subscription(&topic, Some(qos))?)
    }

    /// Watches a reader the node made itself (not through [`RosNode::subscription`], e.g. the
    /// recorder's raw readers) for peers whose QoS cannot match it.
    pub fn watch_reader(&self, topic: &rustdds::Topic, qos: &QosProfile) {
        self.qos_watch.add(&topic.name(), Kind::Reader, qos);
    }

    /// Publishes the queued `/rosout` lines, drops the node, waits up to `timeout` for the
    /// spinner, drops the context. Drop the node's publishers and subscriptions before
    /// calling it.
    pub async fn shutdown(self, timeout: Duration) {
        let RosNode {
            node,
            spinner,
            parameters,
            ctx,
            name,
            rosout,
            qos_watch,
            ..
        } = self;
        qos_watch.stop().await;
        parameters.stop().await;
        rosout.stop(timeout).await;
        drop(node);
        match tokio::time::timeout(timeout, spinner).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(e))) => log::warn!("{name}: spinner ended with an error: {e}"),
            Ok(Err(e)) => log::warn!("{name}: spinner task failed: {e}"),
            Err(_) => log::warn!("{name}: spinner did not stop within {timeout:?}"),
        }
        drop(ctx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains() {
        assert_eq!(parse_domain("0").unwrap(), 0);
        assert_eq!(parse_domain(" 232 ").unwrap(), 232);
        for bad in ["233", "-1", "x", "", "70000"] {
            assert!(parse_domain(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn namespaces() {
        assert!(Namespace::parse("").unwrap().is_root());
        assert!(Namespace::parse("/").unwrap().is_root());
        let ns = Namespace::parse("robot1").unwrap();
        assert_eq!(ns, Namespace::parse("/robot1").unwrap());
        assert_eq!(
            ns.topic(crate::topics::SENSOR_LEFT),
            "/robot1/robot/sensors/left"
        );
        assert_eq!(ns.node_namespace(), "/robot1");
        assert_eq!(
            Namespace::root().topic(crate::topics::MAP),
            crate::topics::MAP
        );
        assert_eq!(Namespace::root().node_namespace(), "/");
        assert_eq!(
            Namespace::parse("fleet/r_2").unwrap().as_str(),
            "/fleet/r_2"
        );
        for bad in ["a//b", "a/", "1a", "a-b", "a__b", "a b", "/a/"] {
            assert!(Namespace::parse(bad).is_err(), "{bad}");
        }
    }
}
