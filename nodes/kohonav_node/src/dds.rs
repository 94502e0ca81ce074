//! The DDS side of a node: participant, node + spinner, teardown.

use std::time::Duration;

use crate::discovery::Discovery;
use crate::{Error, Result};
use kohonav_msgs::RosMessage;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use rustdds::TopicDescription;

use crate::names::{MAX_DOMAIN, NameError, Namespace};
use crate::options::DdsConfig;
use crate::param_services;
use crate::params::Parameters;
use crate::peers::PeerWatch;
use crate::qos;
use crate::qos_watch::{Kind, QosWatch};
use crate::ros_args::{self, Remap};
use crate::rosout::Rosout;
use crate::security::{self, SecureEnclave};
use kohonav_protocol::topics::Topic;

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
        return Err(NameError::InvalidDomain(domain.to_string()).into());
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
    /// Domain and discovery in words, for [`RosNode::peer_watch`].
    reach: String,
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
        // secured_context read the same environment without error.
        let discovery = Discovery::from_env()?;
        let reach = format!(
            "domain {}, {}",
            config.domain,
            discovery.describe(config.open_network)
        );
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
            // Said with its cause: --network, or the discovery range the environment sets.
            let why = if discovery.range.opens_network() {
                format!("{}={}", crate::discovery::RANGE_VAR, discovery.range.name())
            } else {
                "--network".to_string()
            };
            log::warn!("{name}: DDS is open to every network interface ({why})");
        }
        let reach_peers = !config.open_network && discovery.announces_every_interface_to_peers();
        if reach_peers {
            log::warn!(
                "{name}: {} lists peers on other hosts ({}): every interface's address is announced to them; multicast stays on 127.0.0.1",
                crate::discovery::PEERS_VAR,
                discovery.remote_peers.join(";")
            );
        }
        log::info!(
            "{name}: domain {}, {}",
            config.domain,
            if config.open_network {
                "all interfaces"
            } else if reach_peers {
                "loopback, and unicast to static peers on other hosts"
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
            reach,
        })
    }

    /// The name `path` resolves to for this node (namespace and remaps applied).
    pub fn resolve(&self, path: &str) -> String {
        ros_args::resolve_topic(&self.remaps, &self.namespace, &self.base_name, path)
    }

    /// A [`PeerWatch`] for this node, its lines naming the node, the domain and discovery.
    pub fn peer_watch(&self) -> PeerWatch {
        PeerWatch::new(self.name.clone(), self.reach.clone())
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
        let full = self.resolve(path);
        let name = Name::parse(&full).map_err(|e| Error::Name {
            name: full.clone(),
            reason: e.to_string(),
        })?;
        Ok(self.node.create_topic(&name, type_name::<T>(), qos)?)
    }

    /// A publisher on `topic` (namespace and remaps applied) with the protocol's QoS for it.
    pub fn publisher<T: RosMessage>(&mut self, topic: &Topic<T>) -> Result<Publisher<T>> {
        self.publisher_with(topic, qos::profile(topic.qos))
    }

    /// A publisher on `topic` (namespace and remaps applied) with exactly `qos`: for a peer
    /// that must differ from the protocol on purpose (the tests' and tools' odd writers).
    pub fn publisher_with<T: RosMessage>(
        &mut self,
        topic: &Topic<T>,
        qos: QosProfile,
    ) -> Result<Publisher<T>> {
        let topic = self.topic::<T>(topic.path, &qos)?;
        self.qos_watch.add(&topic.name(), Kind::Writer, &qos);
        Ok(self.node.create_publisher(&topic, Some(qos))?)
    }

    /// A subscription on `topic` (namespace and remaps applied) with the protocol's QoS.
    pub fn subscription<T: RosMessage + 'static>(
        &mut self,
        topic: &Topic<T>,
    ) -> Result<Subscription<T>> {
        self.subscription_with(topic, qos::profile(topic.qos))
    }

    /// A subscription on `topic` (namespace and remaps applied) with exactly `qos` (the
    /// volatile beacon reader, the tools' odd readers).
    pub fn subscription_with<T: RosMessage + 'static>(
        &mut self,
        topic: &Topic<T>,
        qos: QosProfile,
    ) -> Result<Subscription<T>> {
        let topic = self.topic::<T>(topic.path, &qos)?;
        self.qos_watch.add(&topic.name(), Kind::Reader, &qos);
        Ok(self.node.create_subscription(&topic, Some(qos))?)
    }

    /// One subscription per topic of `topics` (the sensors), with the protocol's QoS.
    pub fn subscriptions<T: RosMessage + 'static, const N: usize>(
        &mut self,
        topics: &[Topic<T>; N],
    ) -> Result<[Subscription<T>; N]> {
        crate::try_map(topics, |t| self.subscription(t))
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
