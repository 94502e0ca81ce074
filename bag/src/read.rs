//! Reading MCAP files with kohonav's own bounds-checked record parser.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::{Error, Result, io};

/// One recorded message.
#[derive(Debug, Clone)]
pub struct Record {
    pub topic: String,
    pub type_name: String,
    pub log_time: u64,
    pub data: Vec<u8>,
    /// The MCAP channel, sequence and publish time, kept so recovery rewrites them unchanged.
    pub channel_id: u16,
    pub sequence: u32,
    pub publish_time: u64,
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
pub fn mcap_path(path: &Path) -> Result<PathBuf> {
    if path.is_dir() {
        let mut found: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(io(format!("reading bag directory {}", path.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
            .collect();
        found.sort();
        match found.len() {
            0 => Err(Error::Bag(format!(
                "{} holds no .mcap file, so it is not a kohonav bag",
                path.display()
            ))),
            1 => Ok(found.remove(0)),
            n => Err(Error::Bag(format!(
                "{} holds {n} .mcap files; kohonav bags have one",
                path.display()
            ))),
        }
    } else if path.exists() {
        Ok(path.to_path_buf())
    } else {
        Err(Error::Bag(format!("{} does not exist", path.display())))
    }
}

impl Bag {
    pub fn open(path: &Path) -> Result<Bag> {
        let mcap_path = mcap_path(path)?;
        let bytes =
            std::fs::read(&mcap_path).map_err(io(format!("reading {}", mcap_path.display())))?;
        Bag::from_bytes(mcap_path, &bytes)
    }

    /// A bag from the bytes of its `.mcap` file (`mcap_path` names it in messages). Any input
    /// gives a bag or an error, never a panic (fuzzed: `fuzz/fuzz_targets/bag_reader.rs`).
    pub fn from_bytes(mcap_path: PathBuf, bytes: &[u8]) -> Result<Bag> {
        let read = read_records(bytes);
        if let Some(problem) = read.problem {
            return Err(Error::Bag(format!("{}: {problem}", mcap_path.display())));
        }
        if !read.footer {
            return Err(Error::Bag(format!(
                "{} is truncated: it ends without an MCAP footer",
                mcap_path.display()
            )));
        }
        Ok(Bag {
            mcap_path,
            records: read.records,
            offered_qos: read.offered_qos,
        })
    }

    /// Records whose topic ends with `suffix` (so a namespaced bag reads the same). A bag of
    /// several robots mixes theirs: take one robot's view first ([`Bag::robot`]).
    pub fn on<'a>(&'a self, suffix: &'a str) -> impl Iterator<Item = &'a Record> + 'a {
        self.records
            .iter()
            .filter(move |r| r.topic.ends_with(suffix))
    }

    /// The robots recorded: the namespaces in which any of `robot_paths` (a robot's topics
    /// without namespace, e.g. `/robot/cmd_move`) was recorded, sorted; `""` for a robot
    /// recorded without namespace.
    pub fn robots(&self, robot_paths: &[&str]) -> Vec<String> {
        let mut robots = BTreeSet::new();
        for r in &self.records {
            for path in robot_paths {
                if let Some(ns) = r.topic.strip_suffix(path) {
                    robots.insert(ns.to_string());
                }
            }
        }
        robots.into_iter().collect()
    }

    /// One robot's view of the bag: `robot` (`r3` or `/r3`, one of [`Bag::robots`]), or the only
    /// robot when `None`. The records under another robot's namespace are left out; topics
    /// outside every robot's namespace (a fleet's shared map and targets) stay. Only the kept
    /// records are copied, so taking each robot's view of a fleet bag copies it once in all.
    pub fn robot(&self, robot: Option<&str>, robot_paths: &[&str]) -> Result<Bag> {
        let robots = self.robots(robot_paths);
        let shown = |r: &[String]| {
            r.iter()
                .map(|n| if n.is_empty() { "/" } else { n.as_str() })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let chosen = match robot {
            Some(name) => {
                let ns = match name.trim_end_matches('/') {
                    "" => String::new(),
                    n if n.starts_with('/') => n.to_string(),
                    n => format!("/{n}"),
                };
                if !robots.contains(&ns) {
                    return Err(Error::Bag(format!(
                        "{}: no robot {name:?} recorded (robots: {})",
                        self.mcap_path.display(),
                        shown(&robots)
                    )));
                }
                ns
            }
            None => match robots.as_slice() {
                [] => return Ok(self.clone()),
                [only] => only.clone(),
                many => {
                    return Err(Error::Bag(format!(
                        "{} holds {} robots ({}): choose one (--robot)",
                        self.mcap_path.display(),
                        many.len(),
                        shown(many)
                    )));
                }
            },
        };
        // A record belongs to the robot of the longest namespace its topic is under.
        let mut prefixes: Vec<(String, bool)> = robots
            .iter()
            .map(|ns| (format!("{ns}/"), *ns == chosen))
            .collect();
        prefixes.sort_by_key(|(p, _)| std::cmp::Reverse(p.len()));
        let keep = |topic: &str| {
            prefixes
                .iter()
                .find(|(p, _)| topic.starts_with(p.as_str()))
                .is_none_or(|(_, mine)| *mine)
        };
        Ok(Bag {
            mcap_path: self.mcap_path.clone(),
            records: self
                .records
                .iter()
                .filter(|r| keep(&r.topic))
                .cloned()
                .collect(),
            offered_qos: self
                .offered_qos
                .iter()
                .filter(|(topic, _)| keep(topic))
                .map(|(t, q)| (t.clone(), q.clone()))
                .collect(),
        })
    }
}

/// The MCAP header record: profile and library.
#[derive(Debug, Clone, Default)]
pub struct Header {
    pub profile: String,
    pub library: String,
}

/// An MCAP schema record.
#[derive(Debug, Clone)]
pub struct Schema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// An MCAP channel record.
#[derive(Debug, Clone)]
pub struct Channel {
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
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
    /// The header record, if the file starts with one (as every MCAP file must).
    pub header: Option<Header>,
    /// Schemas and channels by id, for rewriting a bag.
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    /// Bytes from the start of the file to the end of the last whole record read (a chunk
    /// counts only when all of it was read): what a rewrite keeps of a truncated file.
    pub kept_bytes: u64,
}

/// Largest chunk kohonav will decompress: a damaged header must not allocate without bound.
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// A bounds-checked cursor over one record's body.
struct Fields<'a>(&'a [u8]);

impl<'a> Fields<'a> {
    /// Bytes behind a u64 length (a chunk's records).
    fn bytes32_u64(&mut self) -> std::result::Result<&'a [u8], String> {
        let n = self.u64()?;
        if n > self.0.len() as u64 {
            return Err(format!(
                "a chunk claims {n} bytes of records, {} are there",
                self.0.len()
            ));
        }
        self.take(n as usize)
    }

    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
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
    fn array<const N: usize>(&mut self) -> std::result::Result<[u8; N], String> {
        let mut a = [0; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u16(&mut self) -> std::result::Result<u16, String> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn u64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    fn bytes32(&mut self) -> std::result::Result<&'a [u8], String> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> std::result::Result<String, String> {
        String::from_utf8(self.bytes32()?.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
}

/// `(opcode, body)` of each record in `buf`, framed as MCAP frames them (opcode u8, length u64).
fn frames(mut buf: &[u8]) -> impl Iterator<Item = std::result::Result<(u8, &[u8]), String>> {
    std::iter::from_fn(move || {
        if buf.is_empty() {
            return None;
        }
        if buf.len() < 9 {
            buf = &[];
            return Some(Err("the file ends inside a record header".into()));
        }
        let op = buf[0];
        let mut len = [0; 8];
        len.copy_from_slice(&buf[1..9]);
        let len = u64::from_le_bytes(len);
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

/// One schema, channel or message record (other records are skipped, not parsed).
fn take_record(op: u8, body: &[u8], out: &mut ReadRecords) -> std::result::Result<(), String> {
    use mcap::records::op;
    let mut f = Fields(body);
    match op {
        op::SCHEMA => {
            let id = f.u16()?;
            let name = f.string()?;
            let encoding = f.string()?;
            let data = f.bytes32()?.to_vec();
            out.schemas.insert(
                id,
                Schema {
                    name,
                    encoding,
                    data,
                },
            );
        }
        op::CHANNEL => {
            let id = f.u16()?;
            let schema_id = f.u16()?;
            let topic = f.string()?;
            let message_encoding = f.string()?;
            let mut map = Fields(f.bytes32()?);
            let mut metadata = BTreeMap::new();
            while !map.0.is_empty() {
                let (k, v) = (map.string()?, map.string()?);
                metadata.insert(k, v);
            }
            if let Some(qos) = metadata.get("offered_qos_profiles") {
                out.offered_qos.insert(topic.clone(), qos.clone());
            }
            out.channels.insert(
                id,
                Channel {
                    schema_id,
                    topic,
                    message_encoding,
                    metadata,
                },
            );
        }
        op::MESSAGE => {
            let channel_id = f.u16()?;
            let sequence = f.u32()?;
            let log_time = f.u64()?;
            let publish_time = f.u64()?;
            let channel = out
                .channels
                .get(&channel_id)
                .ok_or_else(|| format!("message on unknown channel {channel_id}"))?;
            let type_name = out
                .schemas
                .get(&channel.schema_id)
                .map(|s| s.name.clone())
                .unwrap_or_default();
            out.records.push(Record {
                topic: channel.topic.clone(),
                type_name,
                log_time,
                data: f.0.to_vec(),
                channel_id,
                sequence,
                publish_time,
            });
        }
        _ => {}
    }
    Ok(())
}

/// The records of one chunk, added to `out` all or none: a damaged chunk leaves `out` as it
/// was before it.
fn take_chunk(record: &[u8], out: &mut ReadRecords) -> std::result::Result<(), String> {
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
        "zstd" => return Err(format!("a chunk claims {uncompressed} uncompressed bytes")),
        other => return Err(format!("chunk compression {other:?} is not supported")),
    };
    // A few schemas and channels: cheap to set aside.
    let before = (
        out.records.len(),
        out.schemas.clone(),
        out.channels.clone(),
        out.offered_qos.clone(),
    );
    let taken = frames(&inner).try_for_each(|inner_frame| {
        let (o, r) = inner_frame.map_err(|e| format!("a chunk is damaged: {e}"))?;
        take_record(o, r, out)
    });
    if taken.is_err() {
        let (records, schemas, channels, offered_qos) = before;
        out.records.truncate(records);
        (out.schemas, out.channels, out.offered_qos) = (schemas, channels, offered_qos);
    }
    taken
}

/// Reads messages with kohonav's own bounds-checked record parser (header, schemas, channels,
/// messages and zstd chunks; every other record is skipped unparsed). The `mcap` 0.26 reader
/// panics on some damaged files (an overflowing record length in its chunk flattener, an
/// attachment shorter than its header) and allocates string lengths it has not checked, all
/// found by the bag_reader fuzz target (fixtures in `cli/tests/fixtures/`). Stops at the first
/// damaged record and says why, keeping every message before it (a chunk whole or not at all):
/// a truncated file reads up to its last complete chunk.
pub fn read_records(bytes: &[u8]) -> ReadRecords {
    use mcap::records::op;
    let mut out = ReadRecords::default();
    let Some(body) = bytes.strip_prefix(mcap::MAGIC) else {
        out.problem = Some("not an MCAP file (no MCAP magic at its start)".into());
        return out;
    };
    let mut walked = 0usize;
    out.kept_bytes = mcap::MAGIC.len() as u64;
    for frame in frames(body) {
        let mut at_footer = false;
        let result = frame.and_then(|(opcode, record)| {
            let first = walked == 0;
            walked += 9 + record.len();
            match opcode {
                op::HEADER if first => {
                    // Read only for a rewrite; a damaged header does not stop the messages.
                    let mut f = Fields(record);
                    out.header = (|| {
                        Some(Header {
                            profile: f.string().ok()?,
                            library: f.string().ok()?,
                        })
                    })();
                    Ok(())
                }
                op::FOOTER => {
                    at_footer = true;
                    Ok(())
                }
                op::CHUNK => take_chunk(record, &mut out).map(|()| out.chunks += 1),
                other => take_record(other, record, &mut out),
            }
        });
        if let Err(problem) = result {
            out.problem = Some(format!(
                "truncated or damaged after {} messages: {problem}",
                out.records.len()
            ));
            break;
        }
        out.kept_bytes = (mcap::MAGIC.len() + walked) as u64;
        if at_footer {
            // Complete only with the closing magic right after the footer, and nothing else.
            out.footer = &body[walked..] == mcap::MAGIC;
            if out.footer {
                out.kept_bytes = bytes.len() as u64;
            }
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bag(topics: &[&str]) -> Bag {
        let records = topics
            .iter()
            .enumerate()
            .map(|(i, t)| Record {
                topic: t.to_string(),
                type_name: "t".into(),
                log_time: i as u64,
                data: vec![],
                channel_id: 0,
                sequence: i as u32,
                publish_time: 0,
            })
            .collect();
        Bag {
            mcap_path: PathBuf::from("fleet.mcap"),
            records,
            offered_qos: BTreeMap::new(),
        }
    }

    const ROBOT: &[&str] = &["/robot/cmd_move", "/robot/outcome"];

    fn topics(b: &Bag) -> Vec<&str> {
        b.records.iter().map(|r| r.topic.as_str()).collect()
    }

    #[test]
    fn one_robots_view_of_a_fleet_bag() {
        let fleet = bag(&[
            "/map",
            "/r1/robot/cmd_move",
            "/r2/robot/cmd_move",
            "/r10/robot/outcome",
            "/r1/robot/pose",
            "/r10/robot/pose",
        ]);
        assert_eq!(fleet.robots(ROBOT), ["/r1", "/r10", "/r2"]);
        let r1 = fleet.robot(Some("r1"), ROBOT).unwrap();
        assert_eq!(
            topics(&r1),
            ["/map", "/r1/robot/cmd_move", "/r1/robot/pose"]
        );
        let r10 = fleet.robot(Some("/r10/"), ROBOT).unwrap();
        assert_eq!(
            topics(&r10),
            ["/map", "/r10/robot/outcome", "/r10/robot/pose"]
        );
        let e = fleet.robot(None, ROBOT).unwrap_err().to_string();
        assert_eq!(
            e,
            "fleet.mcap holds 3 robots (/r1, /r10, /r2): choose one (--robot)"
        );
        let e = fleet.robot(Some("r3"), ROBOT).unwrap_err().to_string();
        assert_eq!(
            e,
            "fleet.mcap: no robot \"r3\" recorded (robots: /r1, /r10, /r2)"
        );
    }

    #[test]
    fn a_single_robot_bag_is_its_own_view() {
        let one = bag(&["/map", "/robot/cmd_move", "/robot/pose"]);
        assert_eq!(one.robots(ROBOT), [""]);
        assert_eq!(topics(&one.robot(None, ROBOT).unwrap()), topics(&one));
        assert_eq!(topics(&one.robot(Some("/"), ROBOT).unwrap()), topics(&one));
        let nested = bag(&["/site/r3/robot/cmd_move", "/site/r3/map"]);
        assert_eq!(nested.robots(ROBOT), ["/site/r3"]);
        assert_eq!(topics(&nested.robot(None, ROBOT).unwrap()), topics(&nested));
        let none = bag(&["/map"]);
        assert!(none.robots(ROBOT).is_empty());
        assert_eq!(topics(&none.robot(None, ROBOT).unwrap()), ["/map"]);
    }
}
