//! `kohonav_recorder recover BAGDIR`: makes a complete bag out of one whose recorder died
//! (`kill -9`, power loss) before it finished the MCAP file and wrote metadata.yaml.
//!
//! A crashed recorder leaves an MCAP file with its header and every chunk it closed, then
//! possibly the start of the chunk it was filling (a placeholder chunk header and part of the
//! compressed data), and no summary, footer or metadata.yaml. Recovery reads the file record
//! by record, keeps every schema, channel and message of every complete, readable record up to
//! the first damage (a chunk is kept whole or not at all), and rewrites the file with the same
//! schemas, channels (and their metadata) and messages (log time, publish time, sequence and
//! bytes unchanged), zstd chunks, message indexes, summary, statistics, the `rosbag2` metadata
//! record, and then metadata.yaml with the real counts — as the recorder would have written
//! them had it stopped normally at the last complete chunk.
//!
//! The new file is written next to the old one and renamed over it (after fsync), so a crash
//! during recovery leaves either the old or the new file. A bag that already ends with its
//! footer and has its metadata.yaml is left alone. A file that is not MCAP is an error.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use mcap::records::{MessageHeader, Record};

use crate::bag::{METADATA_FILE, METADATA_VERSION, write_atomically};
use crate::yaml::Yaml;

/// Largest chunk recovery decompresses: a damaged header must not allocate without bound.
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Per-topic count of a recovered bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecoveredTopic {
    pub name: String,
    pub type_name: String,
    pub count: u64,
}

/// What recovery found and did.
#[derive(Clone, Debug)]
pub struct Recovery {
    pub mcap_path: PathBuf,
    /// The bag was complete (footer and metadata.yaml): nothing was changed.
    pub intact: bool,
    /// Messages in the bag now.
    pub messages: u64,
    /// Complete chunks read from the old file.
    pub chunks_read: usize,
    pub topics: Vec<RecoveredTopic>,
    /// Size of the file before recovery.
    pub original_bytes: u64,
    /// Bytes of the old file read as complete records.
    pub kept_bytes: u64,
    /// Bytes after the last complete record (the incomplete trailing chunk): lost.
    pub dropped_bytes: u64,
    /// Why reading stopped before the end of the file, if it did.
    pub stopped: Option<String>,
    /// Size of the file after recovery.
    pub file_bytes: u64,
}

impl Recovery {
    /// The report `kohonav_recorder recover` prints.
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        if self.intact {
            let _ = writeln!(
                s,
                "recover: {} is a complete bag ({} messages, {} chunks); nothing to do",
                self.mcap_path.display(),
                self.messages,
                self.chunks_read
            );
            return s;
        }
        let _ = writeln!(
            s,
            "recover: {}: saved {} messages from {} complete chunks ({} of {} bytes); dropped {} bytes of an incomplete trailing record{}",
            self.mcap_path.display(),
            self.messages,
            self.chunks_read,
            self.kept_bytes,
            self.original_bytes,
            self.dropped_bytes,
            match &self.stopped {
                Some(why) => format!(" ({why})"),
                None => String::new(),
            }
        );
        let w = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        for t in &self.topics {
            let _ = writeln!(s, "  {:w$}  {:32} {:>8}", t.name, t.type_name, t.count);
        }
        let _ = writeln!(
            s,
            "recover: rewrote {} ({} bytes) with summary and index, and {}",
            self.mcap_path.display(),
            self.file_bytes,
            METADATA_FILE
        );
        s
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "mcap_path": self.mcap_path.display().to_string(),
            "intact": self.intact,
            "messages": self.messages,
            "chunks_read": self.chunks_read,
            "topics": self.topics.iter().map(|t| serde_json::json!({
                "name": t.name, "type": t.type_name, "count": t.count,
            })).collect::<Vec<_>>(),
            "original_bytes": self.original_bytes,
            "kept_bytes": self.kept_bytes,
            "dropped_bytes": self.dropped_bytes,
            "stopped": self.stopped,
            "file_bytes": self.file_bytes,
        })
    }
}

struct Schema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

struct Message {
    channel_id: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// Everything readable of an MCAP file, up to its first damage.
#[derive(Default)]
struct Scan {
    profile: String,
    library: String,
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, Channel>,
    messages: Vec<Message>,
    chunks: usize,
    /// End of the last complete record.
    kept: u64,
    footer: bool,
    stopped: Option<String>,
}

#[derive(Default)]
struct Batch {
    schemas: Vec<(u16, Schema)>,
    channels: Vec<(u16, Channel)>,
    messages: Vec<Message>,
}

impl Batch {
    fn take(&mut self, record: Record<'_>) {
        match record {
            Record::Schema { header, data } => self.schemas.push((
                header.id,
                Schema {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                },
            )),
            Record::Channel(c) => self.channels.push((
                c.id,
                Channel {
                    schema_id: c.schema_id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                },
            )),
            Record::Message { header, data } => self.messages.push(Message {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            }),
            _ => {}
        }
    }
}

fn decompress_chunk(header: mcap::records::ChunkHeader, data: &[u8]) -> Result<Batch, String> {
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk claims {} uncompressed bytes",
            header.uncompressed_size
        ));
    }
    let mut batch = Batch::default();
    let reader = mcap::read::ChunkReader::new(header, data).map_err(|e| e.to_string())?;
    for record in reader {
        batch.take(record.map_err(|e| format!("a chunk is damaged: {e}"))?);
    }
    Ok(batch)
}

/// Reads `bytes` record by record (the framing is checked here, before the mcap crate parses
/// a record), keeping whole records only.
fn scan(bytes: &[u8]) -> anyhow::Result<Scan> {
    if !bytes.starts_with(mcap::MAGIC) {
        bail!("not an MCAP file (no MCAP magic at its start)");
    }
    let mut s = Scan {
        kept: mcap::MAGIC.len() as u64,
        ..Scan::default()
    };
    let mut pos = mcap::MAGIC.len();
    let mut first = true;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        if rest.len() < 9 {
            s.stopped = Some(format!(
                "{} bytes after the last record, too few for a record",
                rest.len()
            ));
            break;
        }
        let op = rest[0];
        let len = u64::from_le_bytes(rest[1..9].try_into().expect("8 bytes"));
        if len > (rest.len() - 9) as u64 {
            s.stopped = Some(format!(
                "incomplete record (opcode 0x{op:02x}) claims {len} bytes, {} present",
                rest.len() - 9
            ));
            break;
        }
        let body = &rest[9..9 + len as usize];
        let record = match mcap::read::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                s.stopped = Some(format!("damaged record (opcode 0x{op:02x}): {e}"));
                break;
            }
        };
        if first && !matches!(record, Record::Header(_)) {
            bail!("not a readable MCAP file: it does not start with a header record");
        }
        first = false;
        let mut batch = Batch::default();
        let mut footer = false;
        match record {
            Record::Header(h) => {
                s.profile = h.profile;
                s.library = h.library;
            }
            Record::Chunk { header, data } => match decompress_chunk(header, &data) {
                Ok(b) => {
                    batch = b;
                    s.chunks += 1;
                }
                Err(e) => {
                    s.stopped = Some(e);
                    break;
                }
            },
            Record::Footer(_) => footer = true,
            other => batch.take(other),
        }
        s.schemas.extend(batch.schemas);
        s.channels.extend(batch.channels);
        s.messages.extend(batch.messages);
        pos += 9 + len as usize;
        s.kept = pos as u64;
        if footer {
            s.footer = true;
            if bytes[pos..] == *mcap::MAGIC {
                s.kept = bytes.len() as u64;
                break;
            }
        }
    }
    if first {
        bail!("not a readable MCAP file: no header record");
    }
    Ok(s)
}

/// The `.mcap` file of a bag directory (exactly one).
fn find_mcap(dir: &Path) -> anyhow::Result<PathBuf> {
    if !dir.is_dir() {
        bail!("{} is not a bag directory", dir.display());
    }
    let mut found: Vec<PathBuf> = fs::read_dir(dir)
        .with_context(|| format!("cannot read bag directory {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    match found.len() {
        0 => bail!("{} holds no .mcap file", dir.display()),
        1 => Ok(found.remove(0)),
        n => bail!(
            "{} holds {n} .mcap files; a kohonav bag has one",
            dir.display()
        ),
    }
}

/// The text YAML of the recorder's `offered_qos_profiles` channel metadata (the block style
/// of [`Yaml::to_text`]) parsed back, so metadata.yaml can carry it as structure.
pub fn parse_yaml(text: &str) -> Option<Yaml> {
    let mut lines: Vec<String> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(str::to_owned)
        .collect();
    if lines.is_empty() {
        return Some(Yaml::Null);
    }
    let mut i = 0;
    let indent = indent_of(&lines[0]);
    let v = parse_node(&mut lines, &mut i, indent)?;
    (i == lines.len()).then_some(v)
}

fn indent_of(l: &str) -> usize {
    l.len() - l.trim_start_matches(' ').len()
}

fn parse_node(lines: &mut [String], i: &mut usize, indent: usize) -> Option<Yaml> {
    let line = lines.get(*i)?.clone();
    let content = &line[indent_of(&line)..];
    if content.starts_with("- ") || content == "-" {
        let mut items = Vec::new();
        while let Some(l) = lines.get(*i) {
            if indent_of(l) != indent || !l[indent..].starts_with('-') {
                break;
            }
            let rest = l[indent + 1..].trim_start().to_owned();
            if rest.is_empty() {
                *i += 1;
                let child = indent_of(lines.get(*i)?);
                items.push(parse_node(lines, i, child)?);
            } else if split_key(&rest).is_some() {
                lines[*i] = format!("{}{rest}", " ".repeat(indent + 2));
                items.push(parse_node(lines, i, indent + 2)?);
            } else {
                items.push(scalar(&rest)?);
                *i += 1;
            }
        }
        return Some(Yaml::Seq(items));
    }
    if split_key(content).is_none() {
        *i += 1;
        return scalar(content);
    }
    let mut entries = Vec::new();
    while let Some(l) = lines.get(*i) {
        if indent_of(l) != indent || l[indent..].starts_with('-') {
            break;
        }
        let (k, v) = split_key(&l[indent..])?;
        let (k, v) = (k.to_owned(), v.to_owned());
        *i += 1;
        if v.is_empty() {
            let child = indent_of(lines.get(*i)?);
            if child <= indent && !lines[*i][child..].starts_with('-') {
                return None;
            }
            entries.push((k, parse_node(lines, i, child)?));
        } else {
            entries.push((k, scalar(&v)?));
        }
    }
    Some(Yaml::Map(entries))
}

/// `key: value` or `key:` (plain keys only, as the recorder writes them).
fn split_key(s: &str) -> Option<(&str, &str)> {
    if s.starts_with('"') {
        return None;
    }
    if let Some(k) = s.strip_suffix(':') {
        return (!k.contains(": ")).then_some((k, ""));
    }
    let at = s.find(": ")?;
    Some((&s[..at], s[at + 2..].trim()))
}

fn scalar(s: &str) -> Option<Yaml> {
    Some(match s {
        "~" | "null" => Yaml::Null,
        "true" => Yaml::Bool(true),
        "false" => Yaml::Bool(false),
        "[]" => Yaml::Seq(Vec::new()),
        "{}" => Yaml::Map(Vec::new()),
        _ if s.starts_with('"') => {
            let inner = s.strip_prefix('"')?.strip_suffix('"')?;
            let mut out = String::new();
            let mut chars = inner.chars();
            while let Some(c) = chars.next() {
                if c != '\\' {
                    out.push(c);
                    continue;
                }
                match chars.next()? {
                    'n' => out.push('\n'),
                    't' => out.push('\t'),
                    'r' => out.push('\r'),
                    'x' => {
                        let h: String = chars.by_ref().take(2).collect();
                        out.push(char::from(u8::from_str_radix(&h, 16).ok()?));
                    }
                    c => out.push(c),
                }
            }
            Yaml::Str(out)
        }
        _ => match s.parse::<i128>() {
            Ok(n) => Yaml::Int(n),
            Err(_) => Yaml::str(s),
        },
    })
}

/// metadata.yaml's `rosbag2_bagfile_information` for the recovered bag, in the recorder's
/// (rosbag2's) key order.
fn metadata(
    file_name: &str,
    topics: &[(RecoveredTopic, Yaml, String)],
    total: u64,
    bounds: Option<(u64, u64)>,
    custom: &[(String, String)],
) -> Yaml {
    let (start, end) = bounds.unwrap_or((0, 0));
    let duration = Yaml::map([("nanoseconds", Yaml::int(end - start))]);
    let starting = Yaml::map([("nanoseconds_since_epoch", Yaml::int(start))]);
    let topics = topics
        .iter()
        .map(|(t, qos, hash)| {
            Yaml::map([
                (
                    "topic_metadata",
                    Yaml::map([
                        ("name", Yaml::str(&t.name)),
                        ("type", Yaml::str(&t.type_name)),
                        ("serialization_format", Yaml::str("cdr")),
                        ("offered_qos_profiles", qos.clone()),
                        ("type_description_hash", Yaml::str(hash)),
                    ]),
                ),
                ("message_count", Yaml::int(t.count)),
            ])
        })
        .collect();
    let ros_distro = std::env::var("ROS_DISTRO")
        .ok()
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| "kilted".into());
    Yaml::map([
        ("version", Yaml::int(METADATA_VERSION)),
        ("storage_identifier", Yaml::str("mcap")),
        ("duration", duration.clone()),
        ("starting_time", starting.clone()),
        ("message_count", Yaml::int(total)),
        ("topics_with_message_count", Yaml::Seq(topics)),
        ("compression_format", Yaml::str("")),
        ("compression_mode", Yaml::str("")),
        ("relative_file_paths", Yaml::Seq(vec![Yaml::str(file_name)])),
        (
            "files",
            Yaml::Seq(vec![Yaml::map([
                ("path", Yaml::str(file_name)),
                ("starting_time", starting),
                ("duration", duration),
                ("message_count", Yaml::int(total)),
            ])]),
        ),
        (
            "custom_data",
            Yaml::map(custom.iter().map(|(k, v)| (k.clone(), Yaml::str(v)))),
        ),
        ("ros_distro", Yaml::str(ros_distro)),
    ])
}

/// Recovers the bag in `dir` (see the module documentation).
pub fn recover(dir: &Path) -> anyhow::Result<Recovery> {
    let path = find_mcap(dir)?;
    let bytes = fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let s = scan(&bytes).with_context(|| format!("{} cannot be recovered", path.display()))?;
    let original_bytes = bytes.len() as u64;
    drop(bytes);

    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut bounds: Option<(u64, u64)> = None;
    for m in &s.messages {
        if !s.channels.contains_key(&m.channel_id) {
            bail!(
                "{}: a message on channel {} that the file never defines",
                path.display(),
                m.channel_id
            );
        }
        *counts.entry(m.channel_id).or_default() += 1;
        bounds = Some(match bounds {
            None => (m.log_time, m.log_time),
            Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
        });
    }
    let topics: Vec<RecoveredTopic> = s
        .channels
        .iter()
        .map(|(id, c)| RecoveredTopic {
            name: c.topic.clone(),
            type_name: s
                .schemas
                .get(&c.schema_id)
                .map(|x| x.name.clone())
                .unwrap_or_default(),
            count: counts.get(id).copied().unwrap_or(0),
        })
        .collect();
    let mut report = Recovery {
        mcap_path: path.clone(),
        intact: false,
        messages: s.messages.len() as u64,
        chunks_read: s.chunks,
        topics,
        original_bytes,
        kept_bytes: s.kept,
        dropped_bytes: original_bytes - s.kept,
        stopped: s.stopped.clone(),
        file_bytes: original_bytes,
    };
    if s.footer && s.stopped.is_none() && dir.join(METADATA_FILE).is_file() {
        report.intact = true;
        return Ok(report);
    }

    let file_name = path
        .file_name()
        .and_then(|n| n.to_str())
        .context("the .mcap file name is not UTF-8")?
        .to_owned();
    let tmp = dir.join(format!(".{file_name}.recover.tmp"));
    let result = rewrite(&s, &tmp, &report, &file_name, bounds);
    let (meta, file_bytes) = match result {
        Ok(v) => v,
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
    };
    fs::rename(&tmp, &path)
        .with_context(|| format!("cannot replace {} with the recovered file", path.display()))?;
    File::open(dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("cannot sync {}", dir.display()))?;
    let doc = Yaml::map([("rosbag2_bagfile_information", meta)]);
    write_atomically(&dir.join(METADATA_FILE), doc.to_text(true).as_bytes())?;
    report.file_bytes = file_bytes;
    Ok(report)
}

/// Writes the recovered MCAP file to `tmp` and syncs it; the bag metadata and the file size.
fn rewrite(
    s: &Scan,
    tmp: &Path,
    report: &Recovery,
    file_name: &str,
    bounds: Option<(u64, u64)>,
) -> anyhow::Result<(Yaml, u64)> {
    let file = File::create(tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let library = if s.library.is_empty() {
        format!(
            "kohonav_recorder/{}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        )
    } else {
        s.library.clone()
    };
    let mut w = mcap::WriteOptions::new()
        .profile(s.profile.clone())
        .library(library)
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(1 << 20))
        .create(BufWriter::with_capacity(256 * 1024, file))
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    let mut schema_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channel_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut topics = Vec::new();
    for ((old_id, c), t) in s.channels.iter().zip(&report.topics) {
        let schema_id = match s.schemas.get(&c.schema_id) {
            None => 0,
            Some(schema) => match schema_ids.get(&c.schema_id) {
                Some(&id) => id,
                None => {
                    let id = w.add_schema(&schema.name, &schema.encoding, &schema.data)?;
                    schema_ids.insert(c.schema_id, id);
                    id
                }
            },
        };
        let id = w.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
        channel_ids.insert(*old_id, id);
        let qos = c
            .metadata
            .get("offered_qos_profiles")
            .and_then(|q| parse_yaml(q))
            .filter(|q| matches!(q, Yaml::Seq(_)))
            .unwrap_or(Yaml::Seq(Vec::new()));
        let hash = c
            .metadata
            .get("topic_type_hash")
            .cloned()
            .unwrap_or_default();
        topics.push((t.clone(), qos, hash));
    }
    for m in &s.messages {
        let header = MessageHeader {
            channel_id: channel_ids[&m.channel_id],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data)?;
    }
    let custom = vec![
        (
            "kohonav_recorder.version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        ),
        (
            "kohonav_recorder.stop_reason".to_owned(),
            "recovered after the recorder stopped without finishing the bag".to_owned(),
        ),
        (
            "kohonav_recorder.recovered_messages".to_owned(),
            report.messages.to_string(),
        ),
        (
            "kohonav_recorder.recovered_chunks".to_owned(),
            report.chunks_read.to_string(),
        ),
        (
            "kohonav_recorder.recovery_dropped_bytes".to_owned(),
            report.dropped_bytes.to_string(),
        ),
    ];
    let meta = metadata(file_name, &topics, report.messages, bounds, &custom);
    w.write_metadata(&mcap::records::Metadata {
        name: "rosbag2".to_owned(),
        metadata: BTreeMap::from([("serialized_metadata".to_owned(), meta.to_text(true))]),
    })?;
    w.finish()
        .with_context(|| format!("cannot finish {}", tmp.display()))?;
    let file = w
        .into_inner()
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    file.sync_all()
        .with_context(|| format!("cannot sync {}", tmp.display()))?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    Ok((meta, len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qos::{INFINITE, OfferedQos, profiles_yaml};

    #[test]
    fn qos_yaml_round_trips() {
        let q = OfferedQos {
            history: "unknown",
            depth: 0,
            reliability: "reliable",
            durability: "transient_local",
            deadline: INFINITE,
            lifespan: (1, 5),
            liveliness: "automatic",
            liveliness_lease_duration: INFINITE,
        };
        for v in [
            profiles_yaml(&[]),
            profiles_yaml(std::slice::from_ref(&q)),
            profiles_yaml(&[q.clone(), q]),
        ] {
            assert_eq!(parse_yaml(&v.to_text(false)), Some(v.clone()));
            assert_eq!(parse_yaml(&v.to_text(true)), Some(v));
        }
        let m = Yaml::map([
            ("a", Yaml::str("x y")),
            ("b", Yaml::str("12")),
            ("c", Yaml::Seq(vec![Yaml::str("p"), Yaml::int(3)])),
        ]);
        assert_eq!(parse_yaml(&m.to_text(true)), Some(m));
    }

    #[test]
    fn not_mcap_is_refused() {
        assert!(
            format!("{:#}", scan(b"hello world, not a bag").err().unwrap())
                .contains("not an MCAP file")
        );
    }
}
