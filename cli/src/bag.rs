//! Reading kohonav bags (a rosbag2 directory with `metadata.yaml` and one `.mcap`, or a bare
//! `.mcap` file): what is in them, a learner run over their sensor stream without DDS, and a
//! picture of the run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use kohonav_msgs::geometry_msgs::PoseStamped;
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading, decode};
use kohonav_protocol::convert::{move_from_msg, outcome_from_msg, reading_from_msg};
use kohonav_protocol::topics;
use kohonav_protocol::{StepsPerTarget, beacon};
use serde::Serialize;

/// One recorded message.
#[derive(Debug, Clone)]
pub struct Record {
    pub topic: String,
    pub type_name: String,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A bag read whole into memory.
#[derive(Debug, Clone)]
pub struct Bag {
    pub mcap_path: PathBuf,
    pub records: Vec<Record>,
    /// Per topic, the `offered_qos_profiles` channel metadata (rosbag2's YAML), if recorded.
    pub offered_qos: BTreeMap<String, String>,
}

/// The `.mcap` file of a bag directory (or the file itself).
pub fn mcap_path(path: &Path) -> anyhow::Result<PathBuf> {
    if path.is_dir() {
        let mut found: Vec<PathBuf> = std::fs::read_dir(path)
            .with_context(|| format!("reading bag directory {}", path.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
            .collect();
        found.sort();
        match found.len() {
            0 => bail!(
                "{} holds no .mcap file, so it is not a kohonav bag",
                path.display()
            ),
            1 => Ok(found.remove(0)),
            n => bail!(
                "{} holds {n} .mcap files; kohonav bags have one",
                path.display()
            ),
        }
    } else if path.exists() {
        Ok(path.to_path_buf())
    } else {
        bail!("{} does not exist", path.display())
    }
}

impl Bag {
    pub fn open(path: &Path) -> anyhow::Result<Bag> {
        let mcap_path = mcap_path(path)?;
        let bytes = std::fs::read(&mcap_path)
            .with_context(|| format!("reading {}", mcap_path.display()))?;
        Bag::from_bytes(mcap_path, &bytes)
    }

    /// A bag from the bytes of its `.mcap` file (`mcap_path` names it in messages). Any input
    /// gives a bag or an error, never a panic (fuzzed: `fuzz/fuzz_targets/bag_reader.rs`).
    pub fn from_bytes(mcap_path: PathBuf, bytes: &[u8]) -> anyhow::Result<Bag> {
        let read = read_records(bytes);
        if let Some(problem) = read.problem {
            bail!("{}: {problem}", mcap_path.display());
        }
        if !read.footer {
            bail!(
                "{} is truncated: it ends without an MCAP footer",
                mcap_path.display()
            );
        }
        Ok(Bag {
            mcap_path,
            records: read.records,
            offered_qos: read.offered_qos,
        })
    }

    /// Records whose topic ends with `suffix` (so a namespaced bag reads the same).
    pub fn on<'a>(&'a self, suffix: &'a str) -> impl Iterator<Item = &'a Record> + 'a {
        self.records
            .iter()
            .filter(move |r| r.topic.ends_with(suffix))
    }
}

/// What [`read_records`] got out of an MCAP file: every message up to the first problem.
#[derive(Debug, Default)]
pub struct ReadRecords {
    pub records: Vec<Record>,
    /// Complete chunks read.
    pub chunks: usize,
    /// The file ended with its footer and closing magic.
    pub footer: bool,
    /// Why reading stopped early, if it did.
    pub problem: Option<String>,
    /// Per topic, the `offered_qos_profiles` channel metadata, if any.
    pub offered_qos: BTreeMap<String, String>,
    /// Per schema name, its encoding and data (e.g. `ros2msg` text), for rewriting a bag.
    pub schemas: BTreeMap<String, (String, Vec<u8>)>,
}

/// Largest chunk kohonav will decompress: a damaged header must not allocate without bound.
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// A bounds-checked cursor over one record's body.
struct Fields<'a>(&'a [u8]);

impl<'a> Fields<'a> {
    /// Bytes behind a u64 length (a chunk's records).
    fn bytes32_u64(&mut self) -> Result<&'a [u8], String> {
        let n = self.u64()?;
        if n > self.0.len() as u64 {
            return Err(format!(
                "a chunk claims {n} bytes of records, {} are there",
                self.0.len()
            ));
        }
        self.take(n as usize)
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.0.len() {
            return Err(format!(
                "a field of {n} bytes runs past its record ({} left)",
                self.0.len()
            ));
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u16(&mut self) -> Result<u16, String> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().expect("2 bytes"),
        ))
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn bytes32(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> Result<String, String> {
        String::from_utf8(self.bytes32()?.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
}

/// `(opcode, body)` of each record in `buf`, framed as MCAP frames them (opcode u8, length u64).
fn frames(mut buf: &[u8]) -> impl Iterator<Item = Result<(u8, &[u8]), String>> {
    std::iter::from_fn(move || {
        if buf.is_empty() {
            return None;
        }
        if buf.len() < 9 {
            buf = &[];
            return Some(Err("the file ends inside a record header".into()));
        }
        let op = buf[0];
        let len = u64::from_le_bytes(buf[1..9].try_into().expect("8 bytes"));
        let rest = &buf[9..];
        if len > rest.len() as u64 {
            buf = &[];
            return Some(Err(format!(
                "a record of {len} bytes runs past the end of the file ({} left)",
                rest.len()
            )));
        }
        let (body, after) = rest.split_at(len as usize);
        buf = after;
        Some(Ok((op, body)))
    })
}

/// What a reader keeps of schemas and channels while it walks a file.
#[derive(Default)]
struct Registry {
    /// Schema id → name.
    schemas: BTreeMap<u16, String>,
    /// Channel id → (topic, schema name).
    channels: BTreeMap<u16, (String, String)>,
}

/// One schema, channel or message record (other records are skipped, not parsed).
fn take_record(
    op: u8,
    body: &[u8],
    out: &mut ReadRecords,
    reg: &mut Registry,
) -> Result<(), String> {
    use mcap::records::op;
    let mut f = Fields(body);
    match op {
        op::SCHEMA => {
            let id = f.u16()?;
            let name = f.string()?;
            let encoding = f.string()?;
            let data = f.bytes32()?;
            out.schemas.insert(name.clone(), (encoding, data.to_vec()));
            reg.schemas.insert(id, name);
        }
        op::CHANNEL => {
            let id = f.u16()?;
            let schema_id = f.u16()?;
            let topic = f.string()?;
            let _encoding = f.string()?;
            let mut map = Fields(f.bytes32()?);
            while !map.0.is_empty() {
                let (k, v) = (map.string()?, map.string()?);
                if k == "offered_qos_profiles" {
                    out.offered_qos.insert(topic.clone(), v);
                }
            }
            let schema = reg.schemas.get(&schema_id).cloned().unwrap_or_default();
            reg.channels.insert(id, (topic, schema));
        }
        op::MESSAGE => {
            let channel = f.u16()?;
            let _sequence = f.u32()?;
            let log_time = f.u64()?;
            let _publish_time = f.u64()?;
            let (topic, schema) = reg
                .channels
                .get(&channel)
                .ok_or_else(|| format!("message on unknown channel {channel}"))?;
            out.records.push(Record {
                topic: topic.clone(),
                type_name: schema.clone(),
                log_time,
                data: f.0.to_vec(),
            });
        }
        _ => {}
    }
    Ok(())
}

/// Reads messages with kohonav's own bounds-checked record parser (schemas, channels, messages
/// and zstd chunks; every other record is skipped unparsed). The `mcap` 0.26 reader panics on
/// some damaged files (an overflowing record length in its chunk flattener, an attachment
/// shorter than its header) and allocates string lengths it has not checked, all found by the
/// bag_reader fuzz target (fixtures in `tests/fixtures/`). Stops at the first damaged record and
/// says why, keeping every message before it.
pub fn read_records(bytes: &[u8]) -> ReadRecords {
    use mcap::records::op;
    let mut out = ReadRecords::default();
    let Some(body) = bytes.strip_prefix(mcap::MAGIC) else {
        out.problem = Some("not an MCAP file (no MCAP magic at its start)".into());
        return out;
    };
    let mut reg = Registry::default();
    let mut rest_after_footer: Option<&[u8]> = None;
    let mut walked = 0usize;
    for frame in frames(body) {
        let result = frame.and_then(|(opcode, record)| {
            walked += 9 + record.len();
            match opcode {
                op::FOOTER => {
                    out.footer = true;
                    rest_after_footer = Some(&body[walked..]);
                    Ok(())
                }
                op::CHUNK => {
                    let mut f = Fields(record);
                    let (_start, _end) = (f.u64()?, f.u64()?);
                    let uncompressed = f.u64()?;
                    let _crc = f.u32()?;
                    let compression = f.string()?;
                    let data = f.bytes32_u64()?;
                    let inner = match compression.as_str() {
                        "" => std::borrow::Cow::Borrowed(data),
                        "zstd" if uncompressed <= MAX_CHUNK_BYTES => std::borrow::Cow::Owned(
                            zstd::bulk::decompress(data, uncompressed as usize)
                                .map_err(|e| format!("a zstd chunk does not decompress: {e}"))?,
                        ),
                        "zstd" => {
                            return Err(format!(
                                "a chunk claims {uncompressed} uncompressed bytes"
                            ));
                        }
                        other => {
                            return Err(format!("chunk compression {other:?} is not supported"));
                        }
                    };
                    for inner_frame in frames(&inner) {
                        let (o, r) = inner_frame.map_err(|e| format!("a chunk is damaged: {e}"))?;
                        take_record(o, r, &mut out, &mut reg)?;
                    }
                    out.chunks += 1;
                    Ok(())
                }
                other => take_record(other, record, &mut out, &mut reg),
            }
        });
        if let Err(problem) = result {
            out.problem = Some(format!(
                "truncated or damaged after {} messages: {problem}",
                out.records.len()
            ));
            break;
        }
        if out.footer {
            break;
        }
    }
    if out.footer && rest_after_footer != Some(mcap::MAGIC) {
        out.footer = false;
    }
    out
}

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

/// What `kohonav bag info` reports.
#[derive(Debug, Clone, Serialize)]
pub struct BagInfo {
    pub path: String,
    pub messages: usize,
    pub topics: Vec<TopicInfo>,
    pub duration_s: f64,
    /// Moves recorded (steps the controller took).
    pub steps: usize,
    pub captures: usize,
    pub collisions: usize,
    pub steps_per_target: Vec<u64>,
    pub beacons: Vec<BeaconInfo>,
    /// Messages on the robot's topics that did not decode as their type.
    pub undecodable: usize,
}

/// The reason's `Beacon.msg` name, or `UNKNOWN(code)`.
pub fn beacon_reason(code: u8) -> String {
    beacon::name(code).map_or_else(|| format!("UNKNOWN({code})"), str::to_string)
}

/// Outcomes in step order, one per step (a repeated step keeps its first outcome).
fn outcomes(bag: &Bag, undecodable: &mut usize) -> BTreeMap<u64, Outcome> {
    let mut out = BTreeMap::new();
    for r in bag.on(topics::OUTCOME) {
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

pub fn info(path: &Path) -> anyhow::Result<BagInfo> {
    let bag = Bag::open(path)?;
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
    let outcomes = outcomes(&bag, &mut undecodable);
    let mut steps = 0;
    for r in bag.on(topics::CMD_MOVE) {
        match decode::<Move>(&r.data) {
            Ok(_) => steps += 1,
            Err(_) => undecodable += 1,
        }
    }
    let mut beacons = Vec::new();
    for r in bag.on(topics::BEACON) {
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
            .on(topic)
            .filter(|r| decode::<SensorReading>(&r.data).is_err())
            .count();
    }
    Ok(BagInfo {
        path: bag.mcap_path.display().to_string(),
        messages: bag.records.len(),
        topics: topics.into_values().collect(),
        duration_s: if hi > lo { (hi - lo) as f64 / 1e9 } else { 0.0 },
        steps,
        captures: outcomes
            .values()
            .filter(|o| o.result == Outcome::CAPTURE)
            .count(),
        collisions: outcomes
            .values()
            .filter(|o| o.result == Outcome::COLLISION)
            .count(),
        steps_per_target: steps_per_target(&outcomes),
        beacons,
        undecodable,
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
    pub readings: [sim_world::Reading; 3],
    pub recorded_move: Option<sim_world::Move>,
    pub outcome: Option<sim_world::Outcome>,
}

/// The steps of a bag that have all three readings, in step order, converted as the nodes
/// convert them ([`kohonav_protocol::convert`]); messages that do not decode or break their
/// contract are counted in the second value and left out.
pub fn recorded_steps(bag: &Bag) -> anyhow::Result<(Vec<RecordedStep>, usize)> {
    let mut undecodable = 0;
    let mut readings: BTreeMap<u64, [Option<sim_world::Reading>; 3]> = BTreeMap::new();
    for (k, topic) in topics::SENSORS.iter().enumerate() {
        for r in bag.on(topic) {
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
    for r in bag.on(topics::CMD_MOVE) {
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
        .filter_map(|(step, r)| match r {
            [Some(a), Some(b), Some(c)] => Some(RecordedStep {
                step,
                readings: [a, b, c],
                recorded_move: moves.get(&step).copied(),
                outcome: outcomes.get(&step).copied(),
            }),
            _ => None,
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
    let grid: OccupancyGrid = bag.on(topics::MAP).find_map(|r| decode(&r.data).ok())?;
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
    bag.on(topics::POSE)
        .filter_map(|r| decode::<PoseStamped>(&r.data).ok())
        .map(|p| {
            (
                p.pose.position.x.floor() as i64,
                i64::from(height) - 1 - p.pose.position.y.floor() as i64,
            )
        })
        .collect()
}
