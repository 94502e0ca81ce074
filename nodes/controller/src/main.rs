use clap::Parser;

fn main() -> anyhow::Result<()> {
    kohonav_node::logging::init("kohonav_controller");
    let config = kohonav_controller::Cli::parse().into_config()?;
    kohonav_controller::run(config)?;
    Ok(())
}
