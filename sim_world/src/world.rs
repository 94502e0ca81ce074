use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::noise::{NoisySensors, SensorNoise};
use crate::rng::{KohonavRng, below, robot_seed};
use crate::{Error, Heading, Pose, Reading, Readings, Result, WorldConfig};

/// Contents of one grid cell. A robot is not a cell content: its cell is always `Free`.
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

/// A grid world with its robots (one, unless placed with [`World::generate_fleet`] or
/// [`World::add_robot`]). Moving ahead onto a target captures it and the robot enters the
/// vacated cell (the paper leaves this open; kohonav always enters: docs/algorithm.md). Moving
/// ahead into a wall, or into another robot's cell, is a collision and the robot stays where it
/// is. Another robot reads on a sensor as a wall. The methods without a robot index
/// ([`World::robot`], [`World::look`], [`World::sense`], [`World::observe`], [`World::apply`])
/// are robot 0's; with one robot they are the whole world.
///
/// A world may carry a sensor-noise model ([`World::set_sensor_noise`]), one stream per robot:
/// [`World::observe`] is then what a robot is told, while [`World::sense`] and every move stay
/// the truth.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct World {
    width: u32,
    height: u32,
    sensor_range: u32,
    cells: Vec<Cell>,
    /// Robot `k`'s pose at index `k`; never empty, no two on one cell, each on a free cell.
    robots: Vec<Pose>,
    targets_remaining: u32,
    /// Empty without noise; otherwise robot `k`'s model at index `k`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    noise: Vec<NoisySensors>,
}

/// The most robots one world holds (a bound against typos, far above what a grid of the
/// paper's size can move in).
pub const MAX_ROBOTS: u32 = 1024;

impl World {
    /// Draws walls, the robot's start and the targets. Every target is on a distinct free cell
    /// that the robot can reach from its start; layouts in which too few cells are reachable
    /// are redrawn, up to `max_layout_attempts` times.
    pub fn generate(config: &WorldConfig, rng: &mut KohonavRng) -> Result<World> {
        World::generate_fleet(config, 1, rng)
    }

    /// [`World::generate`] with `robots` robots. Robot 0 and the targets are drawn exactly as
    /// by [`World::generate`] (one robot: the same world, the same stream position). Robots
    /// 1.. continue the targets' partial Fisher–Yates shuffle over the cells reachable from
    /// robot 0's start, from the same stream: each takes a distinct reachable free cell (not a
    /// target, not another robot's) and then draws its heading. A layout is redrawn unless
    /// the targets and robots 1.. all fit on its reachable cells.
    pub fn generate_fleet(
        config: &WorldConfig,
        robots: u32,
        rng: &mut KohonavRng,
    ) -> Result<World> {
        config.validate()?;
        check_robot_count(config, robots)?;
        let others = robots as usize - 1;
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
                robots: vec![Pose {
                    x: (start % config.width as usize) as u32,
                    y: (start / config.width as usize) as u32,
                    heading,
                }],
                targets_remaining: 0,
                noise: Vec::new(),
            };
            let mut reachable = world.reachable_from(start);
            reachable.retain(|&i| i != start);
            best = best.max(reachable.len());
            if reachable.len() < config.targets as usize + others {
                continue;
            }
            // Partial Fisher–Yates over the reachable cells in index order: the targets, then
            // the cells of robots 1.. (each followed by its heading's draw).
            reachable.sort_unstable();
            let targets = config.targets as usize;
            for k in 0..targets + others {
                let j = k + below(rng, (reachable.len() - k) as u32) as usize;
                reachable.swap(k, j);
                let i = reachable[k];
                if k < targets {
                    world.cells[i] = Cell::Target;
                } else {
                    world.robots.push(Pose {
                        x: (i % config.width as usize) as u32,
                        y: (i / config.width as usize) as u32,
                        heading: Heading::from_index(below(rng, 8) as u8),
                    });
                }
            }
            world.targets_remaining = config.targets;
            return Ok(world);
        }
        Err(Error::TooFewReachableCells {
            attempts: config.max_layout_attempts,
            reachable: best,
            targets: config.targets as usize,
            robots: others,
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
            robots: vec![robot],
            targets_remaining,
            noise: Vec::new(),
        })
    }

    /// Adds a robot at `pose` (scripted fleets; [`World::generate_fleet`] draws them) and
    /// returns its index. Refused on a wall, a target or another robot's cell, outside the
    /// grid, beyond [`MAX_ROBOTS`], and once the sensors have noise (set it after the robots,
    /// so that each gets its stream).
    pub fn add_robot(&mut self, pose: Pose) -> Result<usize> {
        let bad = |m: String| Err(Error::InvalidRobot(m));
        if pose.x >= self.width || pose.y >= self.height {
            return bad(format!(
                "({}, {}) is outside the {}x{} grid",
                pose.x, pose.y, self.width, self.height
            ));
        }
        if self.robots.len() >= MAX_ROBOTS as usize {
            return bad(format!("a world holds at most {MAX_ROBOTS} robots"));
        }
        if !self.noise.is_empty() {
            return bad("add robots before giving the sensors noise".into());
        }
        match self.cell(pose.x, pose.y) {
            Cell::Free => {}
            cell => return bad(format!("({}, {}) is a {cell:?} cell", pose.x, pose.y)),
        }
        if let Some(k) = self.robot_at(pose.x, pose.y, usize::MAX) {
            return bad(format!("({}, {}) is robot {k}'s cell", pose.x, pose.y));
        }
        self.robots.push(pose);
        Ok(self.robots.len() - 1)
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

    /// Robot 0's pose.
    pub fn robot(&self) -> Pose {
        self.robots[0]
    }

    /// Every robot's pose, robot `k` at index `k`.
    pub fn robots(&self) -> &[Pose] {
        &self.robots
    }

    /// How many robots the world holds (at least 1).
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// The robot other than `except` standing on `(x, y)`, if any.
    fn robot_at(&self, x: u32, y: u32, except: usize) -> Option<usize> {
        // One robot asking: no other can be there (the common case, kept cheap).
        if self.robots.len() == 1 && except == 0 {
            return None;
        }
        self.robots
            .iter()
            .enumerate()
            .find(|&(k, p)| k != except && p.x == x && p.y == y)
            .map(|(k, _)| k)
    }

    /// A robot index, or a clear error.
    fn check_robot(&self, robot: usize) -> Result<()> {
        if robot < self.robots.len() {
            Ok(())
        } else {
            Err(Error::InvalidRobot(format!(
                "robot {robot} does not exist (the world holds {})",
                self.robots.len()
            )))
        }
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

    /// What one of robot 0's sensors sees along `heading` ([`World::look_from`] of robot 0).
    pub fn look(&self, heading: Heading) -> Reading {
        self.look_of(0, heading)
    }

    /// What one sensor of robot `robot` sees along `heading`: the first wall, target or other
    /// robot within `sensor_range` cells, with the number of free cells before it (another
    /// robot reads as a wall); otherwise `EMPTY`.
    pub fn look_from(&self, robot: usize, heading: Heading) -> Result<Reading> {
        self.check_robot(robot)?;
        Ok(self.look_of(robot, heading))
    }

    pub(crate) fn look_of(&self, robot: usize, heading: Heading) -> Reading {
        let Pose { x, y, .. } = self.robots[robot];
        for k in 1..=self.sensor_range {
            let (cx, cy) = self.offset(x, y, heading, k);
            match self.cell(cx, cy) {
                Cell::Free if self.robot_at(cx, cy, robot).is_some() => {
                    return Reading::wall(k - 1);
                }
                Cell::Free => {}
                Cell::Wall => return Reading::wall(k - 1),
                Cell::Target => return Reading::target(k - 1),
            }
        }
        Reading::EMPTY
    }

    fn sense_of(&self, robot: usize) -> Readings {
        let h = self.robots[robot].heading;
        [
            self.look_of(robot, h.left()),
            self.look_of(robot, h),
            self.look_of(robot, h.right()),
        ]
    }

    /// Robot 0's left, ahead and right readings: the truth, whatever noise the world's sensors
    /// have.
    pub fn sense(&self) -> Readings {
        self.sense_of(0)
    }

    /// Every robot's true readings, robot `k` at index `k`.
    pub fn sense_all(&self) -> Vec<Readings> {
        (0..self.robots.len()).map(|k| self.sense_of(k)).collect()
    }

    fn observe_of(&mut self, robot: usize) -> Readings {
        let truth = self.sense_of(robot);
        match self.noise.get_mut(robot) {
            Some(model) => model.corrupt_all(truth),
            None => truth,
        }
    }

    /// What robot 0's sensors report this step: [`World::sense`] through the noise model when
    /// the world has one (each call draws the next readings' noise), the truth otherwise.
    pub fn observe(&mut self) -> Readings {
        self.observe_of(0)
    }

    /// What every robot's sensors report this step (the first half of a world step), robot `k`
    /// at index `k`, each through its own noise stream.
    pub fn observe_all(&mut self) -> Vec<Readings> {
        (0..self.robots.len()).map(|k| self.observe_of(k)).collect()
    }

    /// Gives the sensors `noise`, drawn from the noise stream of the world's seed
    /// (`world_seed`, the seed the world was generated from: [`crate::noise_stream_seed`]);
    /// robot `k` draws from the noise stream of [`crate::rng::robot_seed`]`(world_seed, k)`,
    /// so robot 0's is the world seed's own. No noise removes the model, so the world reads
    /// exactly as one that never had any.
    pub fn set_sensor_noise(&mut self, noise: SensorNoise, world_seed: u64) -> Result<()> {
        noise.validate()?;
        self.noise = if noise.is_off() {
            Vec::new()
        } else {
            (0..self.robots.len())
                .map(|k| NoisySensors::new(noise, robot_seed(world_seed, k), self.sensor_range))
                .collect::<Result<_>>()?
        };
        Ok(())
    }

    /// The noise the sensors have ([`SensorNoise::NONE`] when none).
    pub fn sensor_noise(&self) -> SensorNoise {
        self.noise
            .first()
            .map_or(SensorNoise::NONE, NoisySensors::noise)
    }

    /// Applies one move of robot 0 and reports what it led to.
    pub fn apply(&mut self, mv: Move) -> Outcome {
        self.apply_of(0, mv)
    }

    /// The second half of a world step: robot `k`'s move is `moves[k]`, and the moves are
    /// applied in robot order 0, 1, ..., so a later robot's move meets the earlier robots'
    /// new cells (and the targets they captured are gone). Every move of the step is applied,
    /// even after the last target went. One outcome per robot, in robot order.
    pub fn apply_all(&mut self, moves: &[Move]) -> Result<Vec<Outcome>> {
        if moves.len() != self.robots.len() {
            return Err(Error::InvalidRobot(format!(
                "{} moves for {} robots: a world step takes one move per robot",
                moves.len(),
                self.robots.len()
            )));
        }
        Ok(moves
            .iter()
            .enumerate()
            .map(|(k, &mv)| self.apply_of(k, mv))
            .collect())
    }

    /// Applies one move of robot `robot` alone (a scripted step; a world step is
    /// [`World::apply_all`]).
    pub fn apply_robot(&mut self, robot: usize, mv: Move) -> Result<Outcome> {
        self.check_robot(robot)?;
        Ok(self.apply_of(robot, mv))
    }

    fn apply_of(&mut self, robot: usize, mv: Move) -> Outcome {
        let pose = &mut self.robots[robot];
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
                if self.robot_at(nx, ny, robot).is_some() {
                    return Outcome::Collision;
                }
                match self.cells[i] {
                    Cell::Wall => Outcome::Collision,
                    cell => {
                        let pose = &mut self.robots[robot];
                        pose.x = nx;
                        pose.y = ny;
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

    /// Whether every remaining target can be reached from robot 0's cell (through walls only:
    /// robots move, so they do not cut a path for good).
    pub fn all_targets_reachable(&self) -> bool {
        let start = self.index(self.robots[0].x, self.robots[0].y);
        let reach = self.reachable_from(start);
        let reached = reach
            .iter()
            .filter(|&&i| self.cells[i] == Cell::Target)
            .count();
        reached == self.targets_remaining as usize
    }
}

/// At least one robot, at most [`MAX_ROBOTS`], and room for all of them beside the targets.
fn check_robot_count(config: &WorldConfig, robots: u32) -> Result<()> {
    let bad = |m: String| Err(Error::InvalidConfig(m));
    if !(1..=MAX_ROBOTS).contains(&robots) {
        return bad(format!("robots must be 1..={MAX_ROBOTS}, got {robots}"));
    }
    if config.targets as usize + robots as usize > config.cells() {
        return bad(format!(
            "world too small for its targets and robots: {} targets and {robots} robots need \
             more than the {} cells of a {}x{} grid",
            config.targets,
            config.cells(),
            config.width,
            config.height
        ));
    }
    Ok(())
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
