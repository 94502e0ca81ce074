use kohonav_replay::{Args, BINARY, Config};

fn main() -> std::process::ExitCode {
    let config = Config::from_args(kohonav_node::shell::parse::<Args>(
        kohonav_node::topics::NODE_REPLAY,
    ));
    kohonav_node::shell::main(BINARY, config, kohonav_replay::run)
}
