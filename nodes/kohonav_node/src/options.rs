//! The DDS options every node takes ([`DdsArgs`], flattened into its clap parser) and what
//! they resolve to ([`DdsConfig`]): pure, no DDS.

use crate::Result;
use crate::discovery::Discovery;
use crate::names::{DOMAIN, MAX_DOMAIN, NameError, Namespace, default_domain, parse_domain};
use crate::params::Parameters;
use crate::ros_args::{self, Remap, RosSettings};

/// The DDS options every kohonav node takes (flatten into a clap parser).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DdsArgs {
    /// ROS domain id, 0..=232 [default: $ROS_DOMAIN_ID, else 0].
    #[arg(long, value_name = "ID", add = DOMAIN, value_parser = |s: &str| parse_domain(s).map_err(|e| e.to_string()))]
    pub domain: Option<u16>,
    /// Namespace for every node and topic name, e.g. `robot1` (topics become
    /// /robot1/robot/...) [default: none].
    #[arg(long, value_name = "NS", value_parser = |s: &str| Namespace::parse(s).map_err(|e| e.to_string()))]
    pub namespace: Option<Namespace>,
    /// Open DDS to every network interface. Without it the node uses 127.0.0.1 only and talks
    /// to processes on this machine alone.
    #[arg(long)]
    pub network: bool,
    /// What `--ros-args` set (node name, `__ns`, remaps, enclave, log level); filled by the
    /// shell's `parse`.
    #[arg(skip)]
    pub ros: RosSettings,
    /// The node's options as ROS parameters, with the values parsed; filled by the shell's
    /// `parse`.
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
    /// [`crate::security::resolve`]; `ROS_SECURITY_ENCLAVE_OVERRIDE` wins over it).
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
            return Err(NameError::InvalidDomain(self.domain.to_string()).into());
        }
        Ok(())
    }

    /// `options` (a node's parameters) with the DDS ones as the node resolved them: the domain
    /// (`ROS_DOMAIN_ID` without `--domain`), the namespace (`-r __ns:=` wins; none: not set),
    /// `network` (also opened by `ROS_AUTOMATIC_DISCOVERY_RANGE`).
    pub fn parameters(&self, options: Parameters) -> Parameters {
        let ns = &self.namespace;
        options
            .derived("domain", self.domain)
            .derived(
                "namespace",
                (!ns.is_root()).then(|| ns.as_str().to_string()),
            )
            .derived("network", self.open_network)
    }
}
