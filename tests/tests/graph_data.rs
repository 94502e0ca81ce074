//! `protocol/graph.json` (and `launch_scripts/graph.env`) against the code: the nodes' names,
//! executables and declared parameters from their clap definitions, the topics and constants
//! from kohonav_protocol. Fails when the files drift; `KOHONAV_WRITE_DOCS=1` rewrites them.
//! No DDS: the parameters come from the clap definitions alone.

use clap::CommandFactory;
use kohonav_node::params;
use kohonav_protocol::graph::{self, Graph, NodeDecl, ParamDecl};
use kohonav_protocol::topics;

fn node(name: &str, command: clap::Command) -> NodeDecl {
    let executable = command.get_name().to_string();
    NodeDecl {
        name: name.to_string(),
        package: executable.clone(),
        executable,
        parameters: params::declared(&command)
            .into_iter()
            .map(|d| ParamDecl {
                name: d.name,
                r#type: d.r#type.name().to_string(),
            })
            .collect(),
    }
}

fn nodes() -> Vec<NodeDecl> {
    vec![
        node(topics::NODE_SIMULATOR, kohonav_simulator::Args::command()),
        node(topics::NODE_CONTROLLER, kohonav_controller::Args::command()),
        node(topics::NODE_RECORDER, kohonav_recorder::Args::command()),
        node(topics::NODE_REPLAY, kohonav_replay::Args::command()),
    ]
}

#[test]
fn graph_files_are_the_code() {
    let code = Graph::protocol(nodes());
    code.check_files().unwrap();
    // What the crate embeds is what the code says (the files were just checked or written).
    if std::env::var_os("KOHONAV_WRITE_DOCS").is_none() {
        assert_eq!(*graph::graph(), code);
    }
}

#[test]
fn every_node_declares_its_options_and_use_sim_time() {
    for n in nodes() {
        assert!(n.declares(params::USE_SIM_TIME), "{}", n.name);
        assert!(n.declares("domain"), "{}", n.name);
        assert!(!n.declares("help"), "{}", n.name);
        assert!(n.executable.starts_with("kohonav_"), "{}", n.executable);
    }
}
