//! `kohonav world`: the world of a seed (run 0), as text or SVG.

use std::path::PathBuf;

use anyhow::Context;
use kohonav_protocol::WorldArgs;
use sim_world::rng::rng_from_seed;
use sim_world::{RunSeeds, World};

pub fn world(seed: u64, svg: Option<PathBuf>, world: WorldArgs) -> anyhow::Result<()> {
    let mut config = sim_world::WorldConfig::default();
    world.apply(&mut config);
    let w = World::generate(&config, &mut rng_from_seed(RunSeeds::new(seed, 0).world))?;
    match svg {
        Some(path) => std::fs::write(&path, w.render_svg())
            .with_context(|| format!("writing {}", path.display()))?,
        None => print!("{}", w.render_text()),
    }
    Ok(())
}
