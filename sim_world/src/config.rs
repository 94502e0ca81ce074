use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Which orientations the wall generator may draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Orientations {
    pub horizontal: bool,
    pub vertical: bool,
    /// Diagonal walls are drawn as 4-connected staircases, so that neither a diagonal move nor
    /// a diagonal line of sight can slip between two of their cells.
    pub diagonal: bool,
}

/// The wall generator. The paper says only "a number of walls of random length and
/// orientation"; the defaults were calibrated so that the fixed behaviour reproduces the
/// paper's fixed-behaviour column (README, "Calibration").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallConfig {
    pub count: u32,
    /// Length in cells, drawn uniformly from `min_len..=max_len`.
    pub min_len: u32,
    pub max_len: u32,
    pub orientations: Orientations,
}

/// Every parameter of the testbed. `Default` is the paper's world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorldConfig {
    pub width: u32,
    pub height: u32,
    pub targets: u32,
    /// Cells a sensor looks along before it reports `EMPTY` (the world's diameter, 40).
    pub sensor_range: u32,
    pub walls: WallConfig,
    /// Wall layouts tried before giving up on one in which enough cells are reachable.
    pub max_layout_attempts: u32,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            width: 40,
            height: 40,
            targets: 40,
            sensor_range: 40,
            walls: WallConfig {
                count: DEFAULT_WALL_COUNT,
                min_len: DEFAULT_WALL_MIN_LEN,
                max_len: DEFAULT_WALL_MAX_LEN,
                orientations: Orientations {
                    horizontal: true,
                    vertical: true,
                    diagonal: true,
                },
            },
            max_layout_attempts: 100,
        }
    }
}

/// Calibrated defaults (see README, "Calibration": `kohonav sweep walls`).
pub const DEFAULT_WALL_COUNT: u32 = 9;
pub const DEFAULT_WALL_MIN_LEN: u32 = 4;
pub const DEFAULT_WALL_MAX_LEN: u32 = 12;

/// The smallest side a grid may have.
pub const MIN_SIDE: u32 = 3;
/// Upper bound on a side, so that a typo cannot ask for a grid that does not fit in memory.
pub const MAX_SIDE: u32 = 4096;

impl WorldConfig {
    pub fn cells(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Checks every field; called by `World::generate` before any work.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidConfig(m));
        let side = MIN_SIDE..=MAX_SIDE;
        if !side.contains(&self.width) || !side.contains(&self.height) {
            return bad(format!(
                "grid is {}x{}; each side must be {MIN_SIDE}..={MAX_SIDE}",
                self.width, self.height
            ));
        }
        if self.targets == 0 {
            return bad("targets must be at least 1".into());
        }
        if self.targets as usize >= self.cells() {
            return bad(format!(
                "world too small for its targets: {} targets need more than the {} cells of a {}x{} grid \
                 (one cell is the robot's)",
                self.targets,
                self.cells(),
                self.width,
                self.height
            ));
        }
        if self.sensor_range == 0 {
            return bad("sensor_range must be at least 1".into());
        }
        let w = &self.walls;
        if w.count > 0 {
            if w.min_len == 0 {
                return bad("walls.min_len must be at least 1".into());
            }
            if w.min_len > w.max_len {
                return bad(format!(
                    "walls.min_len ({}) is larger than walls.max_len ({})",
                    w.min_len, w.max_len
                ));
            }
            let o = w.orientations;
            if !(o.horizontal || o.vertical || o.diagonal) {
                return bad("walls: no orientation enabled".into());
            }
        }
        if self.max_layout_attempts == 0 {
            return bad("max_layout_attempts must be at least 1".into());
        }
        Ok(())
    }
}
