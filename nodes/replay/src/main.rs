use clap::Parser;

fn main() -> anyhow::Result<()> {
    kohonav_node::logging::init("kohonav_replay");
    let config = kohonav_replay::Cli::parse().into_config()?;
    let summary = kohonav_replay::run(config)?;
    eprintln!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}
