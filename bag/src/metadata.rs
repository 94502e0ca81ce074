//! rosbag2's `metadata.yaml`, format version 9 (ROS 2 Kilted's rosbag2_storage `BagMetadata`),
//! as serde structs in yaml-cpp's key order (rosbag2_storage/include/rosbag2_storage/yaml.hpp,
//! `convert<BagMetadata>::encode`), and the `offered_qos_profiles` YAML the recorder stores in
//! each MCAP channel's metadata. Read and written with `serde_yaml_ng`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{Error, Result, io};

/// rosbag2 metadata format version written (Kilted's rosbag2_storage `BagMetadata::version`).
pub const METADATA_VERSION: u32 = 9;

pub const METADATA_FILE: &str = "metadata.yaml";

/// The whole `metadata.yaml` document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagMetadata,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Duration,
    pub starting_time: Time,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// rosbag2-level compression: none (the MCAP chunks are zstd, a storage detail).
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    /// `null` when there is none, as yaml-cpp writes an empty map.
    #[serde(default)]
    pub custom_data: Option<BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    pub nanoseconds: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// Version 9 keeps the profiles as structure (older versions: a YAML string).
    pub offered_qos_profiles: Vec<QosProfile>,
    pub type_description_hash: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: Time,
    pub duration: Duration,
    pub message_count: u64,
}

/// rmw's RMW_DURATION_INFINITE, as rosbag2 writes it.
pub const INFINITE: QosDuration = QosDuration {
    sec: 9_223_372_036,
    nsec: 854_775_807,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosDuration {
    pub sec: i64,
    pub nsec: i64,
}

/// One offered QoS profile as rosbag2 stores it (rosbag2_storage/src/rosbag2_storage/qos.cpp):
/// the policies as rmw's strings. A field that is missing reads as rmw's "unknown" / infinite.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct QosProfile {
    pub history: String,
    pub depth: u32,
    pub reliability: String,
    pub durability: String,
    pub deadline: QosDuration,
    pub lifespan: QosDuration,
    pub liveliness: String,
    pub liveliness_lease_duration: QosDuration,
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for QosProfile {
    fn default() -> Self {
        QosProfile {
            history: "unknown".into(),
            depth: 0,
            reliability: "unknown".into(),
            durability: "unknown".into(),
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: "unknown".into(),
            liveliness_lease_duration: INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

impl QosProfile {
    /// The `offered_qos_profiles` channel metadata text of a list (`[]` when empty; no
    /// trailing newline, as yaml-cpp's `YAML::Dump` writes it).
    pub fn list_to_yaml(profiles: &[QosProfile]) -> Result<String> {
        let text = serde_yaml_ng::to_string(profiles).map_err(|source| Error::Yaml {
            what: "writing offered_qos_profiles".into(),
            source,
        })?;
        Ok(text.trim_end_matches('\n').to_owned())
    }

    /// The profiles of an `offered_qos_profiles` channel metadata text.
    pub fn parse_list(text: &str) -> Result<Vec<QosProfile>> {
        serde_yaml_ng::from_str(text).map_err(|source| Error::Yaml {
            what: "reading offered_qos_profiles".into(),
            source,
        })
    }
}

/// `ros_distro` for metadata.yaml: `$ROS_DISTRO`, else kilted (the distro bags are made for).
pub fn ros_distro_from_env() -> String {
    std::env::var("ROS_DISTRO")
        .ok()
        .filter(|d| !d.is_empty())
        .unwrap_or_else(|| "kilted".into())
}

impl BagMetadata {
    /// The metadata of a one-file MCAP bag whose messages span `bounds` (first and last log
    /// time, `None` for no message).
    pub fn new(
        file_name: &str,
        topics: Vec<TopicWithCount>,
        message_count: u64,
        bounds: Option<(u64, u64)>,
        custom_data: Option<BTreeMap<String, String>>,
        ros_distro: String,
    ) -> BagMetadata {
        let (start, end) = bounds.unwrap_or((0, 0));
        let duration = Duration {
            nanoseconds: end - start,
        };
        let starting_time = Time {
            nanoseconds_since_epoch: start,
        };
        BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration,
            starting_time,
            message_count,
            topics_with_message_count: topics,
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: vec![file_name.to_owned()],
            files: vec![FileInfo {
                path: file_name.to_owned(),
                starting_time,
                duration,
                message_count,
            }],
            custom_data,
            ros_distro,
        }
    }
}

impl BagMetadata {
    /// The `serialized_metadata` of the MCAP `rosbag2` metadata record (the document's inner
    /// map, as rosbag2's `update_metadata` writes it).
    pub fn to_yaml(&self) -> Result<String> {
        serde_yaml_ng::to_string(self).map_err(|source| Error::Yaml {
            what: "writing the rosbag2 metadata record".into(),
            source,
        })
    }
}

impl MetadataFile {
    /// The text of `metadata.yaml`.
    pub fn to_yaml(&self) -> Result<String> {
        serde_yaml_ng::to_string(self).map_err(|source| Error::Yaml {
            what: format!("writing {METADATA_FILE}"),
            source,
        })
    }

    pub fn from_yaml(text: &str) -> Result<MetadataFile> {
        serde_yaml_ng::from_str(text).map_err(|source| Error::Yaml {
            what: format!("reading {METADATA_FILE}"),
            source,
        })
    }

    /// `dir/metadata.yaml`.
    pub fn read(dir: &Path) -> Result<MetadataFile> {
        let path = dir.join(METADATA_FILE);
        let text =
            std::fs::read_to_string(&path).map_err(io(format!("reading {}", path.display())))?;
        MetadataFile::from_yaml(&text)
    }

    /// Writes `dir/metadata.yaml` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::atomic::atomic_write(&dir.join(METADATA_FILE), self.to_yaml()?.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile() -> QosProfile {
        QosProfile {
            reliability: "reliable".into(),
            durability: "transient_local".into(),
            liveliness: "automatic".into(),
            lifespan: QosDuration { sec: 1, nsec: 5 },
            ..QosProfile::default()
        }
    }

    #[test]
    fn qos_lists_round_trip() {
        for list in [
            vec![],
            vec![profile()],
            vec![profile(), QosProfile::default()],
        ] {
            let text = QosProfile::list_to_yaml(&list).unwrap();
            assert_eq!(QosProfile::parse_list(&text).unwrap(), list, "{text}");
        }
        assert_eq!(QosProfile::list_to_yaml(&[]).unwrap(), "[]");
        // A partial profile (another writer's) keeps rmw's unknowns for what it leaves out.
        let partial = QosProfile::parse_list("- history: keep_last\n  depth: 7\n").unwrap();
        assert_eq!(partial[0].depth, 7);
        assert_eq!(partial[0].deadline, INFINITE);
        assert!(QosProfile::parse_list("- depth: [").is_err());
    }

    #[test]
    fn metadata_round_trips_with_quoted_strings() {
        let topic = TopicWithCount {
            topic_metadata: TopicMetadata {
                name: "/robot/pose".into(),
                type_name: "geometry_msgs/msg/PoseStamped".into(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: vec![profile()],
                type_description_hash: "RIHS01_00".into(),
            },
            message_count: 3,
        };
        let custom = BTreeMap::from([
            ("k.count".to_owned(), "0".to_owned()),
            ("k.yes".to_owned(), "yes".to_owned()),
            ("k.text".to_owned(), "a: b".to_owned()),
        ]);
        let doc = MetadataFile {
            rosbag2_bagfile_information: BagMetadata::new(
                "b_0.mcap",
                vec![topic],
                3,
                Some((10, 25)),
                Some(custom),
                "kilted".into(),
            ),
        };
        let text = doc.to_yaml().unwrap();
        assert!(
            text.starts_with(
                "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: 15\n"
            ),
            "{text}"
        );
        assert_eq!(MetadataFile::from_yaml(&text).unwrap(), doc);
        // Strings that YAML would read as numbers or booleans stay strings.
        let value: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).unwrap();
        let custom = &value["rosbag2_bagfile_information"]["custom_data"];
        assert_eq!(custom["k.count"].as_str(), Some("0"));
        assert_eq!(custom["k.yes"].as_str(), Some("yes"));
        assert_eq!(
            value["rosbag2_bagfile_information"]["compression_format"].as_str(),
            Some("")
        );
    }
}
