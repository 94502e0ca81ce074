use kohonav_simulator::{Args, BINARY, Config};

fn main() -> std::process::ExitCode {
    let config = Config::from_args(kohonav_node::shell::parse::<Args>(
        kohonav_node::topics::NODE_SIMULATOR,
    ));
    kohonav_node::shell::main(BINARY, config, kohonav_simulator::start)
}
