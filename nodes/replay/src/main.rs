use clap::Parser;
use kohonav_replay::{Args, BINARY, Config};

fn main() -> std::process::ExitCode {
    let config = Config::from_args(Args::parse());
    kohonav_node::shell::main(BINARY, config, kohonav_replay::run)
}
