//! `kohonav bag recover BAG` (and its alias `kohonav_recorder recover BAGDIR`): makes a
//! complete bag out of one whose recorder died (`kill -9`, power loss) before it finished the
//! MCAP file and wrote metadata.yaml.
//!
//! A crashed recorder leaves an MCAP file with its header and every chunk it closed, then
//! possibly the start of the chunk it was filling (a placeholder chunk header and part of the
//! compressed data), and no summary, footer or metadata.yaml. Recovery reads the file with
//! [`read_records`], which keeps every schema, channel and message of every complete, readable
//! record up to the first damage (a chunk whole or not at all), and rewrites the file with the
//! same schemas, channels (and their metadata) and messages (log time, publish time, sequence
//! and bytes unchanged), zstd chunks, message indexes, summary, statistics, the `rosbag2`
//! metadata record, and then metadata.yaml with the real counts — as the recorder would have
//! written them had it stopped normally at the last complete chunk.
//!
//! The new file is written next to the old one and renamed over it (after fsync), so a crash
//! during recovery leaves either the old or the new file. A bag that already ends with its
//! footer and has its metadata.yaml is left alone. A file that is not MCAP is an error.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use crate::metadata::{
    BagMetadata, METADATA_FILE, MetadataFile, QosProfile, TopicMetadata, TopicWithCount,
    ros_distro_from_env,
};
use crate::read::{ReadRecords, mcap_path, read_records};
use crate::{Error, Result, io};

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
    /// The report `kohonav bag recover` prints.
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

fn mcap_error(what: String) -> impl FnOnce(mcap::McapError) -> Error {
    move |source| Error::Mcap { what, source }
}

/// Recovers the bag in `dir` (see the module documentation).
pub fn recover(dir: &Path) -> Result<Recovery> {
    if !dir.is_dir() {
        return Err(Error::Bag(format!(
            "{} is not a bag directory",
            dir.display()
        )));
    }
    let path = mcap_path(dir)?;
    let bytes = fs::read(&path).map_err(io(format!("cannot read {}", path.display())))?;
    let s = read_records(&bytes);
    let original_bytes = bytes.len() as u64;
    drop(bytes);
    require_header(&path, &s)?;

    let (topics, bounds) = tally(&s);
    let mut report = Recovery {
        mcap_path: path.clone(),
        intact: false,
        messages: s.records.len() as u64,
        chunks_read: s.chunks,
        topics,
        original_bytes,
        kept_bytes: s.kept_bytes,
        dropped_bytes: original_bytes - s.kept_bytes,
        stopped: s.problem.clone(),
        file_bytes: original_bytes,
    };
    if s.footer && s.problem.is_none() && dir.join(METADATA_FILE).is_file() {
        report.intact = true;
        return Ok(report);
    }
    report.file_bytes = replace_with_recovered(dir, &path, &s, &report, bounds)?;
    Ok(report)
}

/// A file without a header record is not MCAP (or not readable as MCAP): nothing to recover.
fn require_header(path: &Path, s: &ReadRecords) -> Result<()> {
    if s.header.is_some() {
        return Ok(());
    }
    let why = match &s.problem {
        Some(p) if p.starts_with("not an MCAP file") => p.clone(),
        _ => "not a readable MCAP file: it does not start with a header record".into(),
    };
    Err(Error::Bag(format!(
        "{} cannot be recovered: {why}",
        path.display()
    )))
}

/// The messages per channel, and the first and last log time.
fn tally(s: &ReadRecords) -> (Vec<RecoveredTopic>, Option<(u64, u64)>) {
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut bounds: Option<(u64, u64)> = None;
    for m in &s.records {
        *counts.entry(m.channel_id).or_default() += 1;
        bounds = Some(match bounds {
            None => (m.log_time, m.log_time),
            Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
        });
    }
    let topics = s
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
    (topics, bounds)
}

/// Writes the recovered file next to `path`, renames it over `path` and writes metadata.yaml;
/// the new file's size.
fn replace_with_recovered(
    dir: &Path,
    path: &Path,
    s: &ReadRecords,
    report: &Recovery,
    bounds: Option<(u64, u64)>,
) -> Result<u64> {
    let file_name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Error::Bag(format!("{}: the file name is not UTF-8", path.display())))?
        .to_owned();
    let tmp = dir.join(format!(".{file_name}.recover.tmp"));
    let (meta, file_bytes) = match rewrite(s, &tmp, report, &file_name, bounds) {
        Ok(v) => v,
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
    };
    fs::rename(&tmp, path).map_err(io(format!(
        "cannot replace {} with the recovered file",
        path.display()
    )))?;
    crate::atomic::sync_dir_of(path)?;
    MetadataFile {
        rosbag2_bagfile_information: meta,
    }
    .write(dir)?;
    Ok(file_bytes)
}

type McapWriter = mcap::Writer<BufWriter<File>>;

/// Writes the recovered MCAP file to `tmp` and syncs it; the bag metadata and the file size.
fn rewrite(
    s: &ReadRecords,
    tmp: &Path,
    report: &Recovery,
    file_name: &str,
    bounds: Option<(u64, u64)>,
) -> Result<(BagMetadata, u64)> {
    let writing = || format!("cannot write {}", tmp.display());
    let mut w = create_writer(s, tmp)?;
    let (channel_ids, topics) = copy_channels(s, report, &mut w, tmp)?;
    for m in &s.records {
        let header = MessageHeader {
            channel_id: channel_ids[&m.channel_id],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data)
            .map_err(mcap_error(writing()))?;
    }
    let meta = BagMetadata::new(
        file_name,
        topics,
        report.messages,
        bounds,
        Some(recovery_notes(report)),
        ros_distro_from_env(),
    );
    w.write_metadata(&mcap::records::Metadata {
        name: "rosbag2".to_owned(),
        metadata: BTreeMap::from([("serialized_metadata".to_owned(), meta.to_yaml()?)]),
    })
    .map_err(mcap_error(writing()))?;
    let len = finish_and_sync(w, tmp)?;
    Ok((meta, len))
}

/// An MCAP writer on `tmp` with the old file's profile and library (ours if it named none).
fn create_writer(s: &ReadRecords, tmp: &Path) -> Result<McapWriter> {
    let file = File::create(tmp).map_err(io(format!("cannot create {}", tmp.display())))?;
    let header = s.header.clone().unwrap_or_default();
    let library = if header.library.is_empty() {
        format!(
            "kohonav_recorder/{}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        )
    } else {
        header.library
    };
    mcap::WriteOptions::new()
        .profile(header.profile)
        .library(library)
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(1 << 20))
        .create(BufWriter::with_capacity(256 * 1024, file))
        .map_err(mcap_error(format!("cannot write {}", tmp.display())))
}

/// Adds the old file's schemas and channels to `w`: the old channel id → the new one, and each
/// channel's metadata.yaml entry with its count.
fn copy_channels(
    s: &ReadRecords,
    report: &Recovery,
    w: &mut McapWriter,
    tmp: &Path,
) -> Result<(BTreeMap<u16, u16>, Vec<TopicWithCount>)> {
    let writing = || format!("cannot write {}", tmp.display());
    let mut schema_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channel_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut topics = Vec::new();
    for ((old_id, c), t) in s.channels.iter().zip(&report.topics) {
        let schema_id = match s.schemas.get(&c.schema_id) {
            None => 0,
            Some(schema) => match schema_ids.get(&c.schema_id) {
                Some(&id) => id,
                None => {
                    let id = w
                        .add_schema(&schema.name, &schema.encoding, &schema.data)
                        .map_err(mcap_error(writing()))?;
                    schema_ids.insert(c.schema_id, id);
                    id
                }
            },
        };
        let id = w
            .add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)
            .map_err(mcap_error(writing()))?;
        channel_ids.insert(*old_id, id);
        topics.push(topic_with_count(&c.metadata, t));
    }
    Ok((channel_ids, topics))
}

/// A topic's metadata.yaml entry, its QoS and type hash from the channel's metadata.
fn topic_with_count(
    channel_metadata: &BTreeMap<String, String>,
    t: &RecoveredTopic,
) -> TopicWithCount {
    let offered_qos_profiles = channel_metadata
        .get("offered_qos_profiles")
        .and_then(|q| QosProfile::parse_list(q).ok())
        .unwrap_or_default();
    TopicWithCount {
        topic_metadata: TopicMetadata {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            serialization_format: "cdr".into(),
            offered_qos_profiles,
            type_description_hash: channel_metadata
                .get("topic_type_hash")
                .cloned()
                .unwrap_or_default(),
        },
        message_count: t.count,
    }
}

/// The custom_data of the recovered bag's metadata: that it was recovered, and what was kept.
fn recovery_notes(report: &Recovery) -> BTreeMap<String, String> {
    BTreeMap::from([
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
    ])
}

/// Writes the summary and footer, flushes and fsyncs the file; its size.
fn finish_and_sync(mut w: McapWriter, tmp: &Path) -> Result<u64> {
    w.finish()
        .map_err(mcap_error(format!("cannot finish {}", tmp.display())))?;
    let file = w
        .into_inner()
        .into_inner()
        .map_err(|e| e.into_error())
        .map_err(io(format!("cannot write {}", tmp.display())))?;
    file.sync_all()
        .map_err(io(format!("cannot sync {}", tmp.display())))?;
    Ok(file.metadata().map(|m| m.len()).unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_mcap_is_refused() {
        let dir = std::env::temp_dir().join(format!("kohonav_bag_recover_{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let err = recover(&dir).unwrap_err().to_string();
        assert!(err.contains("holds no .mcap file"), "{err}");
        fs::write(dir.join("x_0.mcap"), b"hello world, not a bag").unwrap();
        let err = recover(&dir).unwrap_err().to_string();
        assert!(err.contains("not an MCAP file"), "{err}");
        let err = recover(&dir.join("missing")).unwrap_err().to_string();
        assert!(err.contains("is not a bag directory"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
