//! The node graph as data: the nodes (name, package, executable, declared parameters), the
//! topics, the ROS domain bound and the RTPS port formula, in one file, `protocol/graph.json`,
//! for what cannot link Rust: the launch scripts, the Python peers of the tests, and
//! `kohonav launch`'s check of a launch file's `param:` names (which must not link the DDS
//! nodes to know their options).
//!
//! The file is generated: the topics and constants from this crate ([`Graph::protocol`]), the
//! nodes' parameters from their clap definitions (the `graph_data` test of kohonav_tests
//! compares the file with the code and fails when they drift; `KOHONAV_WRITE_DOCS=1` rewrites
//! it, as it does docs/protocol.md's tables).

use std::sync::LazyLock;

use serde::{Deserialize, Serialize};

use crate::topics::{self, QosClass};

/// The largest ROS domain id (REP 2005 / rmw: 0..=232 on Linux, where the RTPS ports of a
/// higher domain would pass 65535 with enough participants).
pub const MAX_DOMAIN: u16 = 232;

/// RTPS's default port numbers (DDSI-RTPS 2.5, 9.6.2.3): `base + domain_gain * domain + d*`
/// (`+ participant_gain * participant id` for the unicast ports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtpsPorts {
    pub base: u16,
    pub domain_gain: u16,
    pub participant_gain: u16,
    pub d0: u16,
    pub d1: u16,
    pub d2: u16,
    pub d3: u16,
}

/// The values every DDS implementation uses unless configured otherwise.
pub const RTPS_PORTS: RtpsPorts = RtpsPorts {
    base: 7400,
    domain_gain: 250,
    participant_gain: 2,
    d0: 0,
    d1: 10,
    d2: 1,
    d3: 11,
};

impl RtpsPorts {
    /// The discovery (SPDP) multicast port of `domain`.
    pub const fn discovery_multicast(&self, domain: u16) -> u16 {
        self.base + self.domain_gain * domain + self.d0
    }

    /// The discovery (SPDP) unicast port of participant `participant` on `domain`.
    pub const fn discovery_unicast(&self, domain: u16, participant: u16) -> u16 {
        self.base + self.domain_gain * domain + self.d1 + self.participant_gain * participant
    }
}

/// One node of the stack.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NodeDecl {
    /// The ROS node name (in the namespace), e.g. `controller`.
    pub name: String,
    /// The cargo (and ament) package, e.g. `kohonav_controller`.
    pub package: String,
    /// The executable, e.g. `kohonav_controller`.
    pub executable: String,
    /// Every declared ROS parameter, `use_sim_time` included, by name.
    pub parameters: Vec<ParamDecl>,
}

impl NodeDecl {
    /// Whether `name` is a declared parameter of the node.
    pub fn declares(&self, name: &str) -> bool {
        self.parameters.iter().any(|p| p.name == name)
    }

    /// The parameter names, comma-separated (for error messages).
    pub fn parameter_names(&self) -> String {
        let names: Vec<&str> = self.parameters.iter().map(|p| p.name.as_str()).collect();
        names.join(", ")
    }
}

/// One declared parameter: its name and its type as `ros2 param describe` names it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParamDecl {
    pub name: String,
    #[serde(rename = "type")]
    pub r#type: String,
}

/// One topic, as rclpy needs it to subscribe.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopicDecl {
    /// Without namespace, e.g. `/robot/pose`.
    pub path: String,
    /// e.g. `geometry_msgs/msg/PoseStamped`.
    pub type_name: String,
    /// `step` or `latched` ([`QosClass`]).
    pub qos: String,
    pub reliability: String,
    pub durability: String,
    pub depth: usize,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Graph {
    pub generated_by: String,
    pub ros_domain_max: u16,
    pub rtps_ports: RtpsPorts,
    pub nodes: Vec<NodeDecl>,
    pub topics: Vec<TopicDecl>,
}

/// What the file says of itself.
const GENERATED_BY: &str = "generated from the code by `KOHONAV_WRITE_DOCS=1 cargo test --release \
     -p kohonav_tests --test graph_data`: do not edit";

static GRAPH: LazyLock<Graph> = LazyLock::new(|| {
    serde_json::from_str(include_str!("../graph.json"))
        .expect("protocol/graph.json parses (the graph_data test checks it)")
});

/// The graph as `protocol/graph.json` states it.
pub fn graph() -> &'static Graph {
    &GRAPH
}

/// The kohonav node whose executable is `executable` (a path's file name counts).
pub fn node_by_executable(executable: &str) -> Option<&'static NodeDecl> {
    let name = std::path::Path::new(executable)
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or(executable);
    graph().nodes.iter().find(|n| n.executable == name)
}

/// The node named `name` (`controller`).
pub fn node(name: &str) -> Option<&'static NodeDecl> {
    graph().nodes.iter().find(|n| n.name == name)
}

impl Graph {
    /// The graph this crate's tables give, with `nodes` (which only the node crates know).
    pub fn protocol(nodes: Vec<NodeDecl>) -> Graph {
        let topics = topics::ALL
            .iter()
            .map(|t| {
                let (qos, durability) = match t.qos {
                    QosClass::Step => ("step", "volatile"),
                    QosClass::Latched => ("latched", "transient_local"),
                };
                TopicDecl {
                    path: t.path.to_string(),
                    type_name: t.type_name.to_string(),
                    qos: qos.to_string(),
                    reliability: "reliable".to_string(),
                    durability: durability.to_string(),
                    depth: t.depth(),
                }
            })
            .collect();
        Graph {
            generated_by: GENERATED_BY.to_string(),
            ros_domain_max: MAX_DOMAIN,
            rtps_ports: RTPS_PORTS,
            nodes,
            topics,
        }
    }

    /// The same facts as shell variables, for the launch scripts (`launch_scripts/graph.env`,
    /// which they `source`): the domain bound, the RTPS port formula, the node names.
    pub fn to_shell(&self) -> String {
        let p = &self.rtps_ports;
        let names: Vec<&str> = self.nodes.iter().map(|n| n.name.as_str()).collect();
        format!(
            "# {}\n\
             KOHONAV_ROS_DOMAIN_MAX={}\n\
             # Discovery multicast port of domain D: BASE + DOMAIN_GAIN * D + D0.\n\
             KOHONAV_RTPS_PORT_BASE={}\n\
             KOHONAV_RTPS_DOMAIN_GAIN={}\n\
             KOHONAV_RTPS_D0={}\n\
             KOHONAV_NODES=\"{}\"\n",
            self.generated_by,
            self.ros_domain_max,
            p.base,
            p.domain_gain,
            p.d0,
            names.join(" ")
        )
    }

    /// Checks that the source tree's `protocol/graph.json` and `launch_scripts/graph.env` are
    /// this graph's; with `KOHONAV_WRITE_DOCS=1` it writes them instead.
    pub fn check_files(&self) -> Result<(), String> {
        crate::generated::check_file("protocol/graph.json", &self.to_json())?;
        crate::generated::check_file("launch_scripts/graph.env", &self.to_shell())
    }

    /// The file's text.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("plain data serializes");
        s.push('\n');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_states_this_crates_tables() {
        let file = graph();
        let code = Graph::protocol(file.nodes.clone());
        code.check_files().unwrap();
        assert_eq!(*file, code);
        let names: Vec<&str> = file.nodes.iter().map(|n| n.name.as_str()).collect();
        assert_eq!(
            names,
            [
                topics::NODE_SIMULATOR,
                topics::NODE_CONTROLLER,
                topics::NODE_RECORDER,
                topics::NODE_REPLAY
            ]
        );
        for n in &file.nodes {
            assert!(n.declares("use_sim_time"), "{}", n.name);
        }
    }

    #[test]
    fn ports_follow_the_rtps_formula() {
        // Domain 0's well-known ports, as every DDS vendor documents them.
        assert_eq!(RTPS_PORTS.discovery_multicast(0), 7400);
        assert_eq!(RTPS_PORTS.discovery_unicast(0, 0), 7410);
        assert_eq!(RTPS_PORTS.discovery_unicast(0, 1), 7412);
        assert_eq!(RTPS_PORTS.discovery_multicast(MAX_DOMAIN), 65400);
    }

    #[test]
    fn nodes_are_found_by_executable_path() {
        let n = node_by_executable("/x/target/release/kohonav_controller").unwrap();
        assert_eq!(n.name, "controller");
        assert!(n.declares("stuck_steps"));
        assert!(!n.declares("no_such_param"));
        assert!(node_by_executable("my_robot_driver").is_none());
        assert_eq!(node("recorder").unwrap().executable, "kohonav_recorder");
    }
}
