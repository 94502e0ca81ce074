//! A rosbag2-style bag directory: `<dir>/metadata.yaml` and one MCAP file
//! `<dir>/<bagname>_0.mcap`, written as ROS 2 Kilted's rosbag2 (storage `mcap`) writes them.
//!
//! MCAP file (see rosbag2_storage_mcap/src/mcap_storage.cpp):
//! * profile `ros2`; library `kohonav_recorder/<version>; mcap-rust/<version>`;
//! * one schema per type: name `pkg/msg/Name`, encoding `ros2msg`, data = the `.msg` text with
//!   its dependencies appended (kohonav_msgs `schema::full_text`);
//! * one channel per topic: message encoding `cdr`, metadata `offered_qos_profiles` (the YAML
//!   text of the publishers' offered profiles, rosbag2 format version 9) and `topic_type_hash`
//!   (RIHS01);
//! * messages: the serialized CDR (encapsulation header included), log_time = receive time,
//!   publish_time = header stamp (receive time if the message does not decode or the stamp is
//!   not positive), sequence = 1, 2, 3, ... per channel;
//! * zstd chunks (default 1 MiB uncompressed), message indexes, summary with statistics and
//!   chunk indexes (the mcap crate's defaults), and a metadata record `rosbag2` whose
//!   `serialized_metadata` is the bag metadata YAML, as rosbag2's `update_metadata` writes it.
//!
//! `metadata.yaml` (`kohonav_bag::metadata`) is written atomically (temporary file, fsync,
//! rename) after the MCAP file is finished and synced.

use std::collections::{BTreeMap, HashMap};
use std::fs::{self, File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use kohonav_bag::metadata::{BagMetadata, MetadataFile, QosProfile, TopicMetadata, TopicWithCount};

use crate::qos::{OfferedQos, profiles};
use crate::topics::TopicSpec;

/// A topic as it appears in the bag (the name includes the namespace).
#[derive(Clone, Debug)]
pub struct BagTopic {
    pub name: String,
    pub spec: TopicSpec,
}

#[derive(Clone, Debug)]
pub struct BagOptions {
    /// Target uncompressed chunk size: a crash loses at most the open chunk.
    pub chunk_size: u64,
    /// zstd level (0 = zstd's default, 3).
    pub compression_level: u32,
    /// An open chunk is closed and flushed to the file after this long, so a slow topic is
    /// not held in memory either.
    pub flush_interval: Duration,
    /// `ros_distro` of metadata.yaml.
    pub ros_distro: String,
}

impl Default for BagOptions {
    fn default() -> Self {
        BagOptions {
            chunk_size: 1024 * 1024,
            compression_level: 0,
            flush_interval: Duration::from_secs(1),
            ros_distro: kohonav_bag::metadata::ros_distro_from_env(),
        }
    }
}

struct TopicState {
    topic: BagTopic,
    channel: Option<u16>,
    count: u64,
    undecodable: u64,
}

/// Per-topic result of a finished bag (every subscribed topic, listed in the bag or not).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicCount {
    pub name: String,
    pub type_name: String,
    pub count: u64,
    pub undecodable: u64,
    /// In the bag's metadata and channels: a publisher of it was seen or it got a message.
    pub listed: bool,
}

#[derive(Clone, Debug)]
pub struct BagSummary {
    pub dir: PathBuf,
    pub mcap_path: PathBuf,
    pub topics: Vec<TopicCount>,
    pub message_count: u64,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    pub file_bytes: u64,
    pub chunk_count: usize,
}

/// What happened to one message.
#[derive(Debug)]
pub enum Decoded {
    Ok,
    /// Recorded anyway; the decode error.
    Undecodable(String),
}

pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: mcap::Writer<BufWriter<File>>,
    opts: BagOptions,
    topics: Vec<TopicState>,
    schemas: HashMap<&'static str, u16>,
    bounds: Option<(u64, u64)>,
    total: u64,
    unflushed: bool,
    last_flush: Instant,
}

/// The bag's name: the last component of its directory.
fn bag_name(dir: &Path) -> anyhow::Result<String> {
    let name = match dir.file_name() {
        Some(n) => n.to_owned(),
        None => fs::canonicalize(dir)
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_owned()))
            .with_context(|| format!("{} does not name a bag directory", dir.display()))?,
    };
    name.into_string()
        .map_err(|n| anyhow::anyhow!("bag directory name {n:?} is not UTF-8"))
}

impl BagWriter {
    /// Creates the bag directory (it may exist if empty) and its MCAP file, and writes the MCAP
    /// header. Fails with a clear error if the directory cannot be made or written.
    pub fn create(
        dir: &Path,
        topics: Vec<BagTopic>,
        opts: BagOptions,
    ) -> anyhow::Result<BagWriter> {
        if dir.exists() {
            if !dir.is_dir() {
                bail!("output {} exists and is not a directory", dir.display());
            }
            let mut entries = fs::read_dir(dir)
                .with_context(|| format!("cannot read output directory {}", dir.display()))?;
            if entries.next().is_some() {
                bail!(
                    "output directory {} already exists and is not empty (a bag is never overwritten)",
                    dir.display()
                );
            }
        } else {
            fs::create_dir_all(dir)
                .with_context(|| format!("cannot create output directory {}", dir.display()))?;
        }
        let file_name = format!("{}_0.mcap", bag_name(dir)?);
        let path = dir.join(&file_name);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let library = format!(
            "kohonav_recorder/{}; {}",
            env!("CARGO_PKG_VERSION"),
            mcap_library()
        );
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(library)
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(opts.compression_level)
            // Compress in the writer thread: the machine's cores belong to the robot.
            .compression_threads(0)
            .chunk_size(Some(opts.chunk_size));
        let mut mcap = options
            .create(BufWriter::with_capacity(256 * 1024, file))
            .with_context(|| format!("cannot write {}", path.display()))?;
        mcap.flush()
            .with_context(|| format!("cannot write {}", path.display()))?;
        let topics = topics
            .into_iter()
            .map(|topic| TopicState {
                topic,
                channel: None,
                count: 0,
                undecodable: 0,
            })
            .collect();
        Ok(BagWriter {
            dir: dir.to_owned(),
            file_name,
            mcap,
            opts,
            topics,
            schemas: HashMap::new(),
            bounds: None,
            total: 0,
            unflushed: false,
            last_flush: Instant::now(),
        })
    }

    pub fn mcap_path(&self) -> PathBuf {
        self.dir.join(&self.file_name)
    }

    fn channel(&mut self, topic: usize, offered: &[OfferedQos]) -> anyhow::Result<u16> {
        if let Some(id) = self.topics[topic].channel {
            return Ok(id);
        }
        let spec = self.topics[topic].topic.spec;
        let schema_id = match self.schemas.get(spec.type_name) {
            Some(&id) => id,
            None => {
                let id =
                    self.mcap
                        .add_schema(spec.type_name, "ros2msg", (spec.schema)().as_bytes())?;
                self.schemas.insert(spec.type_name, id);
                id
            }
        };
        let metadata = BTreeMap::from([
            (
                "offered_qos_profiles".to_owned(),
                QosProfile::list_to_yaml(&profiles(offered))?,
            ),
            ("topic_type_hash".to_owned(), spec.type_hash.to_owned()),
        ]);
        let name = self.topics[topic].topic.name.clone();
        let id = self.mcap.add_channel(schema_id, &name, "cdr", &metadata)?;
        self.topics[topic].channel = Some(id);
        Ok(id)
    }

    /// Writes one serialized message received at `log_ns` on topic index `topic`. `offered`
    /// is asked for the topic's publishers' QoS when its channel is created (first message).
    pub fn write(
        &mut self,
        topic: usize,
        log_ns: u64,
        data: &[u8],
        offered: impl FnOnce() -> Vec<OfferedQos>,
    ) -> anyhow::Result<Decoded> {
        let channel_id = match self.topics[topic].channel {
            Some(id) => id,
            None => {
                let offered = offered();
                self.channel(topic, &offered)
                    .context("cannot add an MCAP channel")?
            }
        };
        let spec = self.topics[topic].topic.spec;
        let (publish_ns, decoded) = match (spec.decode_stamp)(data) {
            Ok(stamp) if stamp > 0 => (stamp as u64, Decoded::Ok),
            Ok(_) => (log_ns, Decoded::Ok),
            Err(e) => (log_ns, Decoded::Undecodable(e.to_string())),
        };
        let state = &mut self.topics[topic];
        state.count += 1;
        if matches!(decoded, Decoded::Undecodable(_)) {
            state.undecodable += 1;
        }
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: u32::try_from(state.count).unwrap_or(u32::MAX),
            log_time: log_ns,
            publish_time: publish_ns,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .with_context(|| format!("cannot write to {}", self.mcap_path().display()))?;
        self.total += 1;
        self.bounds = Some(match self.bounds {
            None => (log_ns, log_ns),
            Some((a, b)) => (a.min(log_ns), b.max(log_ns)),
        });
        self.unflushed = true;
        Ok(decoded)
    }

    /// Closes the open chunk and flushes it to the file if it is older than the flush interval.
    pub fn maybe_flush(&mut self) -> anyhow::Result<()> {
        if self.unflushed && self.last_flush.elapsed() >= self.opts.flush_interval {
            self.mcap
                .flush()
                .with_context(|| format!("cannot write to {}", self.mcap_path().display()))?;
            self.unflushed = false;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    pub fn message_count(&self) -> u64 {
        self.total
    }

    /// Per topic, the messages recorded although they did not decode.
    pub fn undecodable_counts(&self) -> Vec<u64> {
        self.topics.iter().map(|t| t.undecodable).collect()
    }

    /// Finishes the MCAP file (summary, footer), syncs it, then writes metadata.yaml
    /// atomically. `offered[i]` are the offers seen on topic `i`; `custom_data` goes to
    /// metadata.yaml's `custom_data`.
    pub fn finish(
        mut self,
        offered: &[Vec<OfferedQos>],
        custom_data: &[(String, String)],
    ) -> anyhow::Result<BagSummary> {
        let path = self.mcap_path();
        // A topic whose publisher was seen but sent nothing still gets its channel, with the
        // publisher's offer: rosbag2 creates a topic when it discovers a publisher of it (not
        // for every topic it would record), so a topic nobody published is not in the bag.
        for i in 0..self.topics.len() {
            let o = offered.get(i).cloned().unwrap_or_default();
            if self.topics[i].channel.is_none() && !o.is_empty() {
                self.channel(i, &o).context("cannot add an MCAP channel")?;
            }
        }
        let metadata = self.metadata(offered, custom_data);
        self.mcap
            .write_metadata(&mcap::records::Metadata {
                name: "rosbag2".into(),
                metadata: BTreeMap::from([("serialized_metadata".to_owned(), metadata.to_yaml()?)]),
            })
            .with_context(|| format!("cannot write to {}", path.display()))?;
        let summary = self
            .mcap
            .finish()
            .with_context(|| format!("cannot finish {}", path.display()))?;
        let file = self
            .mcap
            .into_inner()
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("cannot write to {}", path.display()))?;
        file.sync_all()
            .with_context(|| format!("cannot sync {}", path.display()))?;
        let file_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        drop(file);

        MetadataFile {
            rosbag2_bagfile_information: metadata,
        }
        .write(&self.dir)?;

        let (start, end) = self.bounds.unwrap_or((0, 0));
        Ok(BagSummary {
            dir: self.dir.clone(),
            mcap_path: path,
            topics: self
                .topics
                .iter()
                .map(|t| TopicCount {
                    name: t.topic.name.clone(),
                    type_name: t.topic.spec.type_name.into(),
                    count: t.count,
                    undecodable: t.undecodable,
                    listed: t.channel.is_some(),
                })
                .collect(),
            message_count: self.total,
            starting_time_ns: start,
            duration_ns: end - start,
            file_bytes,
            chunk_count: summary.chunk_indexes.len(),
        })
    }

    /// rosbag2_storage's `BagMetadata` (version 9) of what was recorded: the topics with a
    /// channel (see [`BagWriter::finish`]).
    fn metadata(
        &self,
        offered: &[Vec<OfferedQos>],
        custom_data: &[(String, String)],
    ) -> BagMetadata {
        let topics = self
            .topics
            .iter()
            .enumerate()
            .filter(|(_, t)| t.channel.is_some())
            .map(|(i, t)| TopicWithCount {
                topic_metadata: TopicMetadata {
                    name: t.topic.name.clone(),
                    type_name: t.topic.spec.type_name.into(),
                    serialization_format: "cdr".into(),
                    offered_qos_profiles: profiles(
                        offered.get(i).map(Vec::as_slice).unwrap_or_default(),
                    ),
                    type_description_hash: t.topic.spec.type_hash.into(),
                },
                message_count: t.count,
            })
            .collect();
        let custom = (!custom_data.is_empty()).then(|| custom_data.iter().cloned().collect());
        BagMetadata::new(
            &self.file_name,
            topics,
            self.total,
            self.bounds,
            custom,
            self.opts.ros_distro.clone(),
        )
    }
}

/// The mcap crate's library string (`mcap-rust/<version>`).
fn mcap_library() -> &'static str {
    mcap::LIBRARY_IDENTIFIER
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topics;
    use kohonav_bag::metadata::METADATA_FILE;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "kohonav_recorder_test_{}_{name}",
            std::process::id()
        ));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn writes_a_readable_bag() {
        let dir = scratch("bag").join("mybag");
        let all: Vec<BagTopic> = topics::ALL
            .iter()
            .map(|s| BagTopic {
                name: s.path.into(),
                spec: *s,
            })
            .collect();
        let mut w = BagWriter::create(&dir, all, BagOptions::default()).unwrap();
        let mut m = kohonav_msgs::Move::default();
        m.header.stamp = kohonav_msgs::builtin_interfaces::Time::new(7, 0);
        let bytes = kohonav_msgs::encode(&m);
        let mv = topics::ALL
            .iter()
            .position(|t| t.path == topics::CMD_MOVE.path)
            .unwrap();
        for i in 0..5u64 {
            assert!(matches!(
                w.write(mv, 1000 + i, &bytes, Vec::new).unwrap(),
                Decoded::Ok
            ));
        }
        assert!(matches!(
            w.write(mv, 2000, &[0, 1, 0, 0, 1], Vec::new).unwrap(),
            Decoded::Undecodable(_)
        ));
        // The map's publisher was seen but sent nothing; no other publisher was seen.
        let map = topics::ALL
            .iter()
            .position(|t| t.path == topics::MAP.path)
            .unwrap();
        let latched = crate::qos::OfferedQos {
            history: "unknown",
            depth: 0,
            reliability: "reliable",
            durability: "transient_local",
            deadline: crate::qos::INFINITE,
            lifespan: crate::qos::INFINITE,
            liveliness: "automatic",
            liveliness_lease_duration: crate::qos::INFINITE,
        };
        let mut offered = vec![Vec::new(); topics::ALL.len()];
        offered[map] = vec![latched.clone()];
        let s = w.finish(&offered, &[("k".into(), "0".into())]).unwrap();
        assert_eq!(s.message_count, 6);
        let listed: Vec<&str> = s
            .topics
            .iter()
            .filter(|t| t.listed)
            .map(|t| t.name.as_str())
            .collect();
        assert_eq!(listed, [topics::CMD_MOVE.path, topics::MAP.path]);
        assert_eq!(s.duration_ns, 1000);
        let data = fs::read(dir.join("mybag_0.mcap")).unwrap();
        let summary = mcap::Summary::read(&data).unwrap().unwrap();
        let mut channels: Vec<&str> = summary
            .channels
            .values()
            .map(|c| c.topic.as_str())
            .collect();
        channels.sort_unstable();
        assert_eq!(channels, [topics::CMD_MOVE.path, topics::MAP.path]);
        assert_eq!(summary.stats.as_ref().unwrap().message_count, 6);
        let msgs: Vec<_> = mcap::MessageStream::new(&data)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(msgs.len(), 6);
        assert_eq!(msgs[0].publish_time, 7_000_000_000);
        assert_eq!(msgs[0].sequence, 1);
        assert_eq!(msgs[5].publish_time, 2000);
        assert_eq!(&msgs[0].data[..], &bytes[..]);
        let meta = fs::read_to_string(dir.join(METADATA_FILE)).unwrap();
        assert!(meta.starts_with(
            "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        ));
        assert!(
            meta.contains("  relative_file_paths:\n  - mybag_0.mcap\n"),
            "{meta}"
        );
        assert!(
            meta.contains("  custom_data:\n    k: '0'\n  ros_distro: "),
            "{meta}"
        );
        let read = MetadataFile::read(&dir)
            .unwrap()
            .rosbag2_bagfile_information;
        assert_eq!(read.message_count, 6);
        let counts: Vec<(&str, u64, usize)> = read
            .topics_with_message_count
            .iter()
            .map(|t| {
                let m = &t.topic_metadata;
                (
                    m.name.as_str(),
                    t.message_count,
                    m.offered_qos_profiles.len(),
                )
            })
            .collect();
        // Protocol order; the map with 0 messages and its publisher's offer.
        assert_eq!(
            counts,
            [(topics::CMD_MOVE.path, 6, 0), (topics::MAP.path, 0, 1)]
        );
        let map_meta = &read.topics_with_message_count[1].topic_metadata;
        assert_eq!(map_meta.offered_qos_profiles[0], latched.to_profile());
        // A bag directory that is not empty is refused.
        let err = BagWriter::create(&dir, vec![], BagOptions::default())
            .err()
            .unwrap();
        assert!(format!("{err:#}").contains("not empty"));
        let _ = fs::remove_dir_all(dir.parent().unwrap());
    }

    #[test]
    fn unwritable_directory_is_a_clear_error() {
        let base = scratch("unwritable");
        fs::create_dir_all(&base).unwrap();
        let file = base.join("a_file");
        fs::write(&file, b"x").unwrap();
        let err = BagWriter::create(&file.join("bag"), vec![], BagOptions::default())
            .err()
            .unwrap();
        assert!(
            format!("{err:#}").contains("cannot create output directory"),
            "{err:#}"
        );
        let _ = fs::remove_dir_all(base);
    }
}
