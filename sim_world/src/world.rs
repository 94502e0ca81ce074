use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::noise::{NoisySensors, SensorNoise};
use crate::rng::{KohonavRng, below};
use crate::{Error, Heading, Pose, Reading, Readings, Result, WorldConfig};

/// Contents of one grid cell. The robot is not a cell content: its cell is always `Free`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Cell {
    Free,
    Wall,
    Target,
}

/// The three moves. Codes are those of `Move.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Move {
    Left = 0,
    Ahead = 1,
    Right = 2,
}

impl Move {
    pub const ALL: [Move; 3] = [Move::Left, Move::Ahead, Move::Right];

    pub fn from_code(code: u8) -> Option<Move> {
        Move::ALL.get(code as usize).copied()
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

/// What a move led to; the learner's whole sense of value. Codes are those of `Outcome.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Outcome {
    Nothing = 0,
    Capture = 1,
    Collision = 2,
}

impl Outcome {
    pub fn from_code(code: u8) -> Option<Outcome> {
        match code {
            0 => Some(Outcome::Nothing),
            1 => Some(Outcome::Capture),
            2 => Some(Outcome::Collision),
            _ => None,
        }
    }
}

/// A grid world with its robot. Moving ahead onto a target captures it and the robot enters
/// the vacated cell (the paper leaves this open; kohonav always enters: docs/algorithm.md). Moving ahead into a wall is
/// a collision and the robot stays where it is.
///
/// A world may carry a sensor-noise model ([`World::set_sensor_noise`]): [`World::observe`]
/// is then what the robot is told, while [`World::sense`] and every move stay the truth.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct World {
    width: u32,
    height: u32,
    sensor_range: u32,
    cells: Vec<Cell>,
    robot: Pose,
    targets_remaining: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    noise: Option<NoisySensors>,
}

impl World {
    /// Draws walls, the robot's start and the targets. Every target is on a distinct free cell
    /// that the robot can reach from its start; layouts in which too few cells are reachable
    /// are redrawn, up to `max_layout_attempts` times.
    pub fn generate(config: &WorldConfig, rng: &mut KohonavRng) -> Result<World> {
        config.validate()?;
        let mut best = 0;
        for _ in 0..config.max_layout_attempts {
            let cells = draw_walls(config, rng);
            let free: Vec<usize> = (0..cells.len())
                .filter(|&i| cells[i] == Cell::Free)
                .collect();
            if free.is_empty() {
                continue;
            }
            let start = free[below(rng, free.len() as u32) as usize];
            let heading = Heading::from_index(below(rng, 8) as u8);
            let mut world = World {
                width: config.width,
                height: config.height,
                sensor_range: config.sensor_range,
                cells,
                robot: Pose {
                    x: (start % config.width as usize) as u32,
                    y: (start / config.width as usize) as u32,
                    heading,
                },
                targets_remaining: 0,
                noise: None,
            };
            let mut reachable = world.reachable_from(start);
            reachable.retain(|&i| i != start);
            best = best.max(reachable.len());
            if reachable.len() < config.targets as usize {
                continue;
            }
            // Partial Fisher–Yates over the reachable cells in index order.
            reachable.sort_unstable();
            for k in 0..config.targets as usize {
                let j = k + below(rng, (reachable.len() - k) as u32) as usize;
                reachable.swap(k, j);
                world.cells[reachable[k]] = Cell::Target;
            }
            world.targets_remaining = config.targets;
            return Ok(world);
        }
        Err(Error::TooFewReachableCells {
            attempts: config.max_layout_attempts,
            reachable: best,
            targets: config.targets as usize,
        })
    }

    /// A world from its text rendering (see [`World::render_text`]): `#` wall, `o` target,
    /// `.` free, and the robot as one of `↑↗→↘↓↙←↖` (or `^ > v <`). For scripted tests.
    pub fn from_text(text: &str, sensor_range: u32) -> Result<World> {
        let rows: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        let parse_err = |line, message: String| Error::Parse { line, message };
        let height = rows.len();
        if height < 3 {
            return Err(parse_err(0, "need at least 3 rows".into()));
        }
        let width = rows[0].chars().count();
        let mut cells = Vec::with_capacity(width * height);
        let mut robot = None;
        for (y, row) in rows.iter().enumerate() {
            if row.chars().count() != width {
                return Err(parse_err(
                    y + 1,
                    format!("row has {} cells, first row {width}", row.chars().count()),
                ));
            }
            for (x, ch) in row.chars().enumerate() {
                let heading = match ch {
                    '↑' | '^' => Some(Heading::N),
                    '↗' => Some(Heading::NE),
                    '→' | '>' => Some(Heading::E),
                    '↘' => Some(Heading::SE),
                    '↓' | 'v' => Some(Heading::S),
                    '↙' => Some(Heading::SW),
                    '←' | '<' => Some(Heading::W),
                    '↖' => Some(Heading::NW),
                    _ => None,
                };
                let cell = match (ch, heading) {
                    (_, Some(h)) => {
                        if robot.is_some() {
                            return Err(parse_err(y + 1, "more than one robot".into()));
                        }
                        robot = Some(Pose {
                            x: x as u32,
                            y: y as u32,
                            heading: h,
                        });
                        Cell::Free
                    }
                    ('#', _) => Cell::Wall,
                    ('o', _) => Cell::Target,
                    ('.', _) => Cell::Free,
                    _ => return Err(parse_err(y + 1, format!("unknown cell {ch:?}"))),
                };
                cells.push(cell);
            }
        }
        let robot = robot.ok_or_else(|| parse_err(0, "no robot".into()))?;
        if sensor_range == 0 {
            return Err(Error::InvalidConfig(
                "sensor_range must be at least 1".into(),
            ));
        }
        let targets_remaining = cells.iter().filter(|&&c| c == Cell::Target).count() as u32;
        Ok(World {
            width: width as u32,
            height: height as u32,
            sensor_range,
            cells,
            robot,
            targets_remaining,
            noise: None,
        })
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    pub fn sensor_range(&self) -> u32 {
        self.sensor_range
    }

    pub fn robot(&self) -> Pose {
        self.robot
    }

    pub fn targets_remaining(&self) -> u32 {
        self.targets_remaining
    }

    pub fn cell(&self, x: u32, y: u32) -> Cell {
        self.cells[self.index(x, y)]
    }

    /// Cells in row-major order (`y * width + x`).
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// Positions of the targets not yet captured, in row-major order.
    pub fn targets(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.cells
            .iter()
            .enumerate()
            .filter(|(_, c)| **c == Cell::Target)
            .map(|(i, _)| {
                (
                    (i % self.width as usize) as u32,
                    (i / self.width as usize) as u32,
                )
            })
    }

    fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// The cell `k` steps from `(x, y)` along `heading`, wrapping on every edge.
    pub fn offset(&self, x: u32, y: u32, heading: Heading, k: u32) -> (u32, u32) {
        let (dx, dy) = heading.delta();
        let k = i64::from(k);
        let nx = (i64::from(x) + i64::from(dx) * k).rem_euclid(i64::from(self.width));
        let ny = (i64::from(y) + i64::from(dy) * k).rem_euclid(i64::from(self.height));
        (nx as u32, ny as u32)
    }

    /// What one sensor sees along `heading` from the robot: the first wall or target within
    /// `sensor_range` cells, with the number of free cells before it; otherwise `EMPTY`.
    pub fn look(&self, heading: Heading) -> Reading {
        let Pose { x, y, .. } = self.robot;
        for k in 1..=self.sensor_range {
            let (cx, cy) = self.offset(x, y, heading, k);
            match self.cell(cx, cy) {
                Cell::Free => {}
                Cell::Wall => return Reading::wall(k - 1),
                Cell::Target => return Reading::target(k - 1),
            }
        }
        Reading::EMPTY
    }

    /// Left, ahead and right readings: the truth, whatever noise the world's sensors have.
    pub fn sense(&self) -> Readings {
        let h = self.robot.heading;
        [self.look(h.left()), self.look(h), self.look(h.right())]
    }

    /// What the robot's sensors report this step: [`World::sense`] through the noise model when
    /// the world has one (each call draws the next readings' noise), the truth otherwise.
    pub fn observe(&mut self) -> Readings {
        let truth = self.sense();
        match &mut self.noise {
            Some(model) => model.corrupt_all(truth),
            None => truth,
        }
    }

    /// Gives the sensors `noise`, drawn from the noise stream of the world's seed
    /// (`world_seed`, the seed the world was generated from: [`crate::noise_stream_seed`]).
    /// No noise removes the model, so the world reads exactly as one that never had any.
    pub fn set_sensor_noise(&mut self, noise: SensorNoise, world_seed: u64) -> Result<()> {
        noise.validate()?;
        self.noise = if noise.is_off() {
            None
        } else {
            Some(NoisySensors::new(noise, world_seed, self.sensor_range)?)
        };
        Ok(())
    }

    /// The noise the sensors have ([`SensorNoise::NONE`] when none).
    pub fn sensor_noise(&self) -> SensorNoise {
        self.noise
            .as_ref()
            .map_or(SensorNoise::NONE, NoisySensors::noise)
    }

    /// Applies one move and reports what it led to.
    pub fn apply(&mut self, mv: Move) -> Outcome {
        let pose = &mut self.robot;
        match mv {
            Move::Left => {
                pose.heading = pose.heading.left();
                Outcome::Nothing
            }
            Move::Right => {
                pose.heading = pose.heading.right();
                Outcome::Nothing
            }
            Move::Ahead => {
                let Pose { x, y, heading } = *pose;
                let (nx, ny) = self.offset(x, y, heading, 1);
                let i = self.index(nx, ny);
                match self.cells[i] {
                    Cell::Wall => Outcome::Collision,
                    cell => {
                        self.robot.x = nx;
                        self.robot.y = ny;
                        if cell == Cell::Target {
                            self.cells[i] = Cell::Free;
                            self.targets_remaining -= 1;
                            Outcome::Capture
                        } else {
                            Outcome::Nothing
                        }
                    }
                }
            }
        }
    }

    /// Non-wall cells reachable from cell `start` by moving ahead in any of the 8 headings
    /// (the robot can always turn in place), in breadth-first order.
    pub fn reachable_from(&self, start: usize) -> Vec<usize> {
        let mut seen = vec![false; self.cells.len()];
        let mut order = Vec::new();
        let mut queue = VecDeque::from([start]);
        seen[start] = true;
        while let Some(i) = queue.pop_front() {
            order.push(i);
            let (x, y) = (
                (i % self.width as usize) as u32,
                (i / self.width as usize) as u32,
            );
            for h in Heading::ALL {
                let (nx, ny) = self.offset(x, y, h, 1);
                let j = self.index(nx, ny);
                if !seen[j] && self.cells[j] != Cell::Wall {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
        order
    }

    /// Whether every remaining target can be reached from the robot's cell.
    pub fn all_targets_reachable(&self) -> bool {
        let start = self.index(self.robot.x, self.robot.y);
        let reach = self.reachable_from(start);
        let reached = reach
            .iter()
            .filter(|&&i| self.cells[i] == Cell::Target)
            .count();
        reached == self.targets_remaining as usize
    }
}

/// Lays `count` straight walls of random start, orientation and length on an empty torus.
fn draw_walls(config: &WorldConfig, rng: &mut KohonavRng) -> Vec<Cell> {
    let (w, h) = (config.width as i64, config.height as i64);
    let mut cells = vec![Cell::Free; config.cells()];
    let walls = &config.walls;
    let o = walls.orientations;
    // Step patterns: a diagonal wall is a staircase (right, then down or up, repeated), so each
    // diagonal cell pair is joined through a shared edge.
    let mut kinds: Vec<&[(i64, i64)]> = Vec::new();
    if o.horizontal {
        kinds.push(&[(1, 0)]);
    }
    if o.vertical {
        kinds.push(&[(0, 1)]);
    }
    if o.diagonal {
        kinds.push(&[(1, 0), (0, 1)]);
        kinds.push(&[(1, 0), (0, -1)]);
    }
    for _ in 0..walls.count {
        let mut x = i64::from(below(rng, config.width));
        let mut y = i64::from(below(rng, config.height));
        let pattern = kinds[below(rng, kinds.len() as u32) as usize];
        let span = walls.max_len - walls.min_len + 1;
        let len = walls.min_len + below(rng, span);
        // A diagonal wall of length n covers n diagonal cells joined by n−1 corner cells.
        let cells_to_lay = if pattern.len() == 2 { 2 * len - 1 } else { len };
        for k in 0..cells_to_lay {
            cells[(y.rem_euclid(h) * w + x.rem_euclid(w)) as usize] = Cell::Wall;
            let (dx, dy) = pattern[k as usize % pattern.len()];
            x += dx;
            y += dy;
        }
    }
    cells
}
