//! The world's command-line flags, one definition for `kohonav_simulator` and the offline CLI
//! (`kohonav experiment`, `kohonav world`, ...), so both draw the same world from the same flags.

use sim_world::WorldConfig;

use crate::ranges::IntRange;

/// `--size`: sim_world's bounds on a side.
pub const SIZE: IntRange = IntRange::new(sim_world::MIN_SIDE as i64, sim_world::MAX_SIDE as i64);
/// `--targets` (also fewer than the grid's cells, which sim_world checks).
pub const TARGETS: IntRange = IntRange::new(1, u32::MAX as i64);

/// World overrides, as `kohonav experiment` takes them; defaults are the calibrated world. The
/// ranges (`add`) are the simulator's parameter ranges; the offline CLI leaves the checks to
/// sim_world.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct WorldArgs {
    /// Number of walls.
    #[arg(long)]
    pub walls: Option<u32>,
    /// Shortest wall, in cells.
    #[arg(long)]
    pub wall_min: Option<u32>,
    /// Longest wall, in cells.
    #[arg(long)]
    pub wall_max: Option<u32>,
    /// Grid side (square torus).
    #[arg(long, add = SIZE)]
    pub size: Option<u32>,
    /// Number of targets.
    #[arg(long, add = TARGETS)]
    pub targets: Option<u32>,
}

impl WorldArgs {
    /// Overrides the fields of `config` that were given.
    pub fn apply(&self, config: &mut WorldConfig) {
        if let Some(v) = self.walls {
            config.walls.count = v;
        }
        if let Some(v) = self.wall_min {
            config.walls.min_len = v;
        }
        if let Some(v) = self.wall_max {
            config.walls.max_len = v;
        }
        if let Some(v) = self.size {
            config.width = v;
            config.height = v;
        }
        if let Some(v) = self.targets {
            config.targets = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        world: WorldArgs,
    }

    #[test]
    fn flags_override_only_what_is_given() {
        let mut c = WorldConfig::default();
        let before = c;
        Cli::try_parse_from(["x"]).unwrap().world.apply(&mut c);
        assert_eq!(c, before);
        let cli = Cli::try_parse_from(["x", "--size", "30", "--wall-max", "9", "--targets", "4"])
            .unwrap();
        cli.world.apply(&mut c);
        assert_eq!(
            (c.width, c.height, c.walls.max_len, c.targets),
            (30, 30, 9, 4)
        );
        assert_eq!(c.walls.count, before.walls.count);
    }
}
