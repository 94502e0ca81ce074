//! What is in kohonav bags (a rosbag2 directory with `metadata.yaml` and one `.mcap`, or a
//! bare `.mcap` file, read by `kohonav_bag`), a learner run over their sensor stream without
//! DDS, and a picture of the run.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::bail;
use kohonav_msgs::geometry_msgs::PoseStamped;
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading, decode};
use kohonav_protocol::convert::{move_from_msg, outcome_from_msg, reading_from_msg};
use kohonav_protocol::topics;
use kohonav_protocol::{StepsPerTarget, beacon};
use serde::Serialize;

// The reading layer lives in kohonav_bag (shared with the recorder and the replay node).
pub use kohonav_bag::{Bag, ReadRecords, Record, mcap_path, read_records};

#[derive(Debug, Clone, Serialize)]
pub struct TopicInfo {
    pub topic: String,
    pub type_name: String,
    pub count: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct BeaconInfo {
    pub step: u64,
    pub reason: String,
    pub detail: String,
}

/// What `kohonav bag info` reports. For a bag of several robots (a fleet) the counts are the
/// fleet's: moves, captures and collisions summed, and steps per target in robot steps as
/// `kohonav run --robots N` counts them (robot k's move of world step s is robot step
/// s·N + k, the robots in the order r1, r2, ...); `robots` has each robot's own.
#[derive(Debug, Clone, Serialize)]
pub struct BagInfo {
    pub path: String,
    pub messages: usize,
    pub topics: Vec<TopicInfo>,
    pub duration_s: f64,
    /// Steps with a recorded move (the steps the controller took).
    pub steps: usize,
    /// Moves recorded again for a step that already had one: a controller answering its
    /// simulator's re-sent readings sends its move again, and the recorder keeps both.
    pub resent_moves: usize,
    pub captures: usize,
    pub collisions: usize,
    pub steps_per_target: Vec<u64>,
    pub beacons: Vec<BeaconInfo>,
    /// Messages on the robot's topics that did not decode as their type.
    pub undecodable: usize,
    /// Each robot's moves, captures, collisions and steps per target.
    pub robots: Vec<RobotInfo>,
}

/// One robot's part of a bag.
#[derive(Debug, Clone, Serialize)]
pub struct RobotInfo {
    /// Its namespace (`/r3`; `/` for none).
    pub robot: String,
    pub steps: usize,
    pub resent_moves: usize,
    pub captures: usize,
    pub collisions: usize,
    pub steps_per_target: Vec<u64>,
}

/// The bag at `path` as robot `robot` (`r3`, `/r3`) recorded it, or its only robot.
pub fn open_robot(path: &Path, robot: Option<&str>) -> anyhow::Result<Bag> {
    Ok(Bag::open(path)?.robot(robot, &topics::robot_paths())?)
}

/// The reason's `Beacon.msg` name, or `UNKNOWN(code)`.
pub fn beacon_reason(code: u8) -> String {
    beacon::name(code).map_or_else(|| format!("UNKNOWN({code})"), str::to_string)
}

/// Outcomes in step order, one per step (a repeated step keeps its first outcome).
fn outcomes(bag: &Bag, undecodable: &mut usize) -> BTreeMap<u64, Outcome> {
    let mut out = BTreeMap::new();
    for r in bag.on(topics::OUTCOME.path) {
        match decode::<Outcome>(&r.data) {
            Ok(o) => {
                out.entry(o.step).or_insert(o);
            }
            Err(_) => *undecodable += 1,
        }
    }
    out
}

/// Steps per target from outcomes, counted as a training run counts them: the steps since the
/// previous capture, the capturing step included.
pub fn steps_per_target(outcomes: &BTreeMap<u64, Outcome>) -> Vec<u64> {
    let mut tally = StepsPerTarget::default();
    for (&step, o) in outcomes {
        if o.result == Outcome::CAPTURE {
            tally.capture(step);
        }
    }
    tally.into_vec()
}

/// What a bag holds: with `robot`, that robot's view ([`open_robot`]); otherwise every robot.
pub fn info(path: &Path, robot: Option<&str>) -> anyhow::Result<BagInfo> {
    let mut bag = Bag::open(path)?;
    if robot.is_some() {
        bag = bag.robot(robot, &topics::robot_paths())?;
    }
    let robots = bag.robots(&topics::robot_paths());
    if robots.len() <= 1 {
        return info_of_one(&bag);
    }
    let mut fleet: Option<BagInfo> = None;
    let mut capture_steps = Vec::new();
    let n = robots.len() as u64;
    for (k, ns) in fleet_order(robots).iter().enumerate() {
        let view = bag.robot(Some(ns), &topics::robot_paths())?;
        let one = info_of_one(&view)?;
        let mut undecodable = 0;
        capture_steps.extend(
            outcomes(&view, &mut undecodable)
                .into_iter()
                .filter(|(_, o)| o.result == Outcome::CAPTURE)
                .map(|(step, _)| step * n + k as u64),
        );
        match &mut fleet {
            None => fleet = Some(one),
            Some(f) => {
                f.steps += one.steps;
                f.resent_moves += one.resent_moves;
                f.captures += one.captures;
                f.collisions += one.collisions;
                f.beacons.extend(one.beacons);
                f.robots.extend(one.robots);
            }
        }
    }
    let mut fleet = fleet.expect("two robots or more");
    // The whole bag's messages, topics and decoding problems, not the first robot's view's.
    let whole = info_of_one(&bag)?;
    fleet.messages = whole.messages;
    fleet.topics = whole.topics;
    fleet.duration_s = whole.duration_s;
    fleet.undecodable = whole.undecodable;
    capture_steps.sort_unstable();
    let mut tally = StepsPerTarget::default();
    for step in capture_steps {
        tally.capture(step);
    }
    fleet.steps_per_target = tally.into_vec();
    fleet.beacons.sort_by_key(|b| b.step);
    Ok(fleet)
}

/// Robot namespaces in the fleet's order: by the number K of a last segment `rK` (`/r2`
/// before `/r10`), then by name.
fn fleet_order(mut robots: Vec<String>) -> Vec<String> {
    let number = |ns: &str| {
        ns.rsplit('/')
            .next()
            .and_then(|seg| seg.strip_prefix('r'))
            .and_then(|k| k.parse::<u64>().ok())
    };
    robots.sort_by(|a, b| number(a).cmp(&number(b)).then_with(|| a.cmp(b)));
    robots
}

/// [`info`] of a bag of one robot (or none). Each robot topic is read by its suffix, so a bag
/// of several robots would mix theirs: [`info`] gives this one robot's view at a time.
fn info_of_one(bag: &Bag) -> anyhow::Result<BagInfo> {
    let mut topics: BTreeMap<&str, TopicInfo> = BTreeMap::new();
    for r in &bag.records {
        topics
            .entry(&r.topic)
            .or_insert_with(|| TopicInfo {
                topic: r.topic.clone(),
                type_name: r.type_name.clone(),
                count: 0,
            })
            .count += 1;
    }
    let (lo, hi) = bag.records.iter().fold((u64::MAX, 0), |(lo, hi), r| {
        (lo.min(r.log_time), hi.max(r.log_time))
    });
    let mut undecodable = 0;
    let outcomes = outcomes(bag, &mut undecodable);
    let (mut moves, mut move_steps) = (0, BTreeSet::new());
    for r in bag.on(topics::CMD_MOVE.path) {
        match decode::<Move>(&r.data) {
            Ok(m) => {
                moves += 1;
                move_steps.insert(m.step);
            }
            Err(_) => undecodable += 1,
        }
    }
    let steps = move_steps.len();
    let mut beacons = Vec::new();
    for r in bag.on(topics::BEACON.path) {
        match decode::<Beacon>(&r.data) {
            Ok(b) => beacons.push(BeaconInfo {
                step: b.step,
                reason: beacon_reason(b.reason),
                detail: b.detail,
            }),
            Err(_) => undecodable += 1,
        }
    }
    for topic in topics::SENSORS {
        undecodable += bag
            .on(topic.path)
            .filter(|r| decode::<SensorReading>(&r.data).is_err())
            .count();
    }
    let count = |result: u8| outcomes.values().filter(|o| o.result == result).count();
    let (captures, collisions) = (count(Outcome::CAPTURE), count(Outcome::COLLISION));
    let steps_per_target = steps_per_target(&outcomes);
    Ok(BagInfo {
        path: bag.mcap_path.display().to_string(),
        messages: bag.records.len(),
        topics: topics.into_values().collect(),
        duration_s: if hi > lo { (hi - lo) as f64 / 1e9 } else { 0.0 },
        steps,
        resent_moves: moves - steps,
        captures,
        collisions,
        steps_per_target: steps_per_target.clone(),
        beacons,
        undecodable,
        robots: bag
            .robots(&topics::robot_paths())
            .into_iter()
            .map(|ns| RobotInfo {
                robot: if ns.is_empty() { "/".into() } else { ns },
                steps,
                resent_moves: moves - steps,
                captures,
                collisions,
                steps_per_target: steps_per_target.clone(),
            })
            .collect(),
    })
}

pub fn info_text(info: &BagInfo) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "bag:        {}", info.path);
    let _ = writeln!(
        s,
        "messages:   {} over {:.3} s",
        info.messages, info.duration_s
    );
    let _ = writeln!(
        s,
        "steps:      {} moves, {} captures, {} collisions",
        info.steps, info.captures, info.collisions
    );
    if info.resent_moves > 0 {
        let _ = writeln!(
            s,
            "re-sent:    {} moves sent again for a step already answered",
            info.resent_moves
        );
    }
    if info.undecodable > 0 {
        let _ = writeln!(
            s,
            "undecodable: {} messages did not decode as their type",
            info.undecodable
        );
    }
    let _ = writeln!(s, "topics:");
    for t in &info.topics {
        let _ = writeln!(s, "  {:<24} {:<36} {:>7}", t.topic, t.type_name, t.count);
    }
    let _ = writeln!(s, "steps per target: {:?}", info.steps_per_target);
    if info.robots.len() > 1 {
        let _ = writeln!(s, "robots:");
        for r in &info.robots {
            let _ = writeln!(
                s,
                "  {:<12} {:>7} moves {:>4} captures {:>5} collisions, steps per target {:?}",
                r.robot, r.steps, r.captures, r.collisions, r.steps_per_target
            );
        }
    }
    let _ = writeln!(s, "beacons:");
    for b in &info.beacons {
        let _ = writeln!(s, "  step {:>7} {:<17} {}", b.step, b.reason, b.detail);
    }
    if info.beacons.is_empty() {
        let _ = writeln!(s, "  (none)");
    }
    s
}

/// One step of a recorded run: what the robot sensed, what the controller did, what followed.
#[derive(Debug, Clone)]
pub struct RecordedStep {
    pub step: u64,
    pub readings: sim_world::Readings,
    pub recorded_move: Option<sim_world::Move>,
    pub outcome: Option<sim_world::Outcome>,
}

/// The steps of a bag that have every sensor's reading, in step order, converted as the nodes
/// convert them ([`kohonav_protocol::convert`]); messages that do not decode or break their
/// contract are counted in the second value and left out.
pub fn recorded_steps(bag: &Bag) -> anyhow::Result<(Vec<RecordedStep>, usize)> {
    let mut undecodable = 0;
    let mut readings: BTreeMap<u64, [Option<sim_world::Reading>; sim_world::SENSOR_COUNT]> =
        BTreeMap::new();
    for (k, topic) in topics::SENSORS.iter().enumerate() {
        for r in bag.on(topic.path) {
            let msg = decode::<SensorReading>(&r.data).ok();
            match msg.map(|m| (m.step, reading_from_msg(&m, k))) {
                Some((step, Ok(reading))) => {
                    readings.entry(step).or_default()[k].get_or_insert(reading);
                }
                _ => undecodable += 1,
            }
        }
    }
    let mut moves = BTreeMap::new();
    for r in bag.on(topics::CMD_MOVE.path) {
        let msg = decode::<Move>(&r.data).ok();
        match msg.map(|m| (m.step, move_from_msg(&m))) {
            Some((step, Ok(mv))) => {
                moves.entry(step).or_insert(mv);
            }
            _ => undecodable += 1,
        }
    }
    let outcomes: BTreeMap<u64, sim_world::Outcome> = outcomes(bag, &mut undecodable)
        .into_iter()
        .filter_map(|(step, o)| match outcome_from_msg(&o) {
            Ok(outcome) => Some((step, outcome)),
            Err(_) => {
                undecodable += 1;
                None
            }
        })
        .collect();
    let steps: Vec<RecordedStep> = readings
        .into_iter()
        .filter_map(|(step, r)| {
            // A complete step: every sensor's reading.
            let readings = r
                .iter()
                .all(Option::is_some)
                .then(|| r.map(Option::unwrap))?;
            Some(RecordedStep {
                step,
                readings,
                recorded_move: moves.get(&step).copied(),
                outcome: outcomes.get(&step).copied(),
            })
        })
        .collect();
    if steps.is_empty() {
        bail!(
            "{} has no complete step (three sensor readings of one step)",
            bag.mcap_path.display()
        );
    }
    Ok((steps, undecodable))
}

/// What `kohonav bag evaluate` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub policy: String,
    pub steps: usize,
    /// Steps that had a recorded move to compare with.
    pub compared: usize,
    pub agreed: usize,
    pub agreement: f64,
    pub first_disagreement: Option<u64>,
    /// Kohonen only: mean state value of the winner over all steps, over steps that saw a
    /// target, and over steps that saw none.
    pub mean_winner_value: Option<f64>,
    pub mean_winner_value_target_seen: Option<f64>,
    pub mean_winner_value_no_target: Option<f64>,
    pub undecodable: usize,
}

/// Runs `policy` over the recorded steps: the outcome of step k−1 is learned before step k's
/// readings are acted on, exactly as the controller node does.
pub fn evaluate(bag: &Bag, mut policy: learners::AnyPolicy) -> anyhow::Result<Evaluation> {
    use learners::Policy;
    let (steps, undecodable) = recorded_steps(bag)?;
    let (mut compared, mut agreed, mut first_disagreement) = (0, 0, None);
    let mut values: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut previous_outcome: Option<sim_world::Outcome> = None;
    for s in &steps {
        if let Some(outcome) = previous_outcome.take() {
            policy.outcome(outcome);
        }
        let mv = policy.act(&s.readings);
        if let learners::AnyPolicy::Kohonen(k) = &policy {
            let seen = s.readings.iter().any(|r| r.kind == sim_world::Kind::Target);
            if let Some(w) = k.last_winner() {
                values[usize::from(seen)].push(f64::from(k.state_values()[w]));
            }
        }
        if let Some(recorded) = s.recorded_move {
            compared += 1;
            if recorded == mv {
                agreed += 1;
            } else if first_disagreement.is_none() {
                first_disagreement = Some(s.step);
            }
        }
        previous_outcome = s.outcome;
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let all: Vec<f64> = values.concat();
    Ok(Evaluation {
        policy: policy.kind().name().into(),
        steps: steps.len(),
        compared,
        agreed,
        agreement: if compared > 0 {
            agreed as f64 / compared as f64
        } else {
            f64::NAN
        },
        first_disagreement,
        mean_winner_value: mean(&all),
        mean_winner_value_target_seen: mean(&values[1]),
        mean_winner_value_no_target: mean(&values[0]),
        undecodable,
    })
}

/// The recorded world map, if the bag has one: `(width, height, walls)` with `walls[y][x]`
/// in grid rows (row 0 at the top).
pub fn map(bag: &Bag) -> Option<(u32, u32, Vec<Vec<bool>>)> {
    let grid: OccupancyGrid = bag
        .on(topics::MAP.path)
        .find_map(|r| decode(&r.data).ok())?;
    let (w, h) = (grid.info.width, grid.info.height);
    if grid.data.len() != (w as usize) * (h as usize) || w == 0 || h == 0 {
        return None;
    }
    // OccupancyGrid rows start at the map origin (bottom); grid row y is map row h-1-y.
    let walls = (0..h)
        .map(|y| {
            (0..w)
                .map(|x| grid.data[((h - 1 - y) * w + x) as usize] > 50)
                .collect()
        })
        .collect();
    Some((w, h, walls))
}

/// Robot cells in step order, from the pose topic, in grid coordinates (row 0 at the top).
pub fn trajectory(bag: &Bag, height: u32) -> Vec<(i64, i64)> {
    bag.on(topics::POSE.path)
        .filter_map(|r| decode::<PoseStamped>(&r.data).ok())
        .map(|p| {
            (
                p.pose.position.x.floor() as i64,
                i64::from(height) - 1 - p.pose.position.y.floor() as i64,
            )
        })
        .collect()
}
