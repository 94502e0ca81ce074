use clap::Parser;

fn main() -> anyhow::Result<()> {
    kohonav_node::logging::init("kohonav_simulator");
    let config = kohonav_simulator::Cli::parse().into_config()?;
    kohonav_simulator::run(config)?;
    Ok(())
}
