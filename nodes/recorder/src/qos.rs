//! Offered QoS profiles of the publishers on the recorded topics, as rosbag2 stores them.
//!
//! rosbag2 (metadata version 9) writes each publisher's offered profile as a map
//! `history, depth, reliability, durability, deadline{sec,nsec}, lifespan{sec,nsec},
//! liveliness, liveliness_lease_duration{sec,nsec}, avoid_ros_namespace_conventions`, with the
//! policies as rmw's strings (`keep_last`, `reliable`, `transient_local`, `automatic`, or
//! `unknown`), see rosbag2_storage/src/rosbag2_storage/qos.cpp. DDS discovery carries no
//! history, so for a discovered publisher rmw (and so rosbag2) reports `history: unknown,
//! depth: 0`; we do the same. Infinite durations are rmw's RMW_DURATION_INFINITE
//! `{sec: 9223372036, nsec: 854775807}`.

use rustdds::discovery::DiscoveredWriterData;
use rustdds::policy::{Durability, Liveliness, Reliability};

use kohonav_bag::metadata::{QosDuration, QosProfile};

/// rmw's RMW_DURATION_INFINITE, as rosbag2 writes it.
pub const INFINITE: (i64, i64) = (
    kohonav_bag::metadata::INFINITE.sec,
    kohonav_bag::metadata::INFINITE.nsec,
);

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    pub history: &'static str,
    pub depth: u32,
    pub reliability: &'static str,
    pub durability: &'static str,
    pub deadline: (i64, i64),
    pub lifespan: (i64, i64),
    pub liveliness: &'static str,
    pub liveliness_lease_duration: (i64, i64),
}

fn duration(d: Option<rustdds::Duration>) -> (i64, i64) {
    match d {
        None => INFINITE,
        Some(d) if d == rustdds::Duration::INFINITE => INFINITE,
        Some(d) => {
            let ns = d.to_nanoseconds();
            (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000))
        }
    }
}

impl OfferedQos {
    /// The offer of a publisher found by DDS discovery (absent policies have their DDS
    /// defaults: a DataWriter is reliable, volatile, automatic liveliness, infinite times).
    pub fn from_discovered(w: &DiscoveredWriterData) -> OfferedQos {
        let p = &w.publication_topic_data;
        let reliability = match p.reliability {
            None | Some(Reliability::Reliable { .. }) => "reliable",
            Some(Reliability::BestEffort) => "best_effort",
        };
        let durability = match p.durability {
            None | Some(Durability::Volatile) => "volatile",
            Some(Durability::TransientLocal) => "transient_local",
            // rmw has no names for these.
            Some(Durability::Transient) | Some(Durability::Persistent) => "unknown",
        };
        let (liveliness, lease) = match p.liveliness {
            None => ("automatic", None),
            Some(Liveliness::Automatic { lease_duration }) => ("automatic", Some(lease_duration)),
            Some(Liveliness::ManualByTopic { lease_duration }) => {
                ("manual_by_topic", Some(lease_duration))
            }
            // rmw's MANUAL_BY_NODE is deprecated and has no string.
            Some(Liveliness::ManualByParticipant { lease_duration }) => {
                ("unknown", Some(lease_duration))
            }
        };
        OfferedQos {
            history: "unknown",
            depth: 0,
            reliability,
            durability,
            deadline: duration(p.deadline.map(|d| d.0)),
            lifespan: duration(p.lifespan.map(|l| l.duration)),
            liveliness,
            liveliness_lease_duration: duration(lease),
        }
    }

    /// The profile as metadata.yaml and the channel metadata store it.
    pub fn to_profile(&self) -> QosProfile {
        let t = |(sec, nsec): (i64, i64)| QosDuration { sec, nsec };
        QosProfile {
            history: self.history.into(),
            depth: self.depth,
            reliability: self.reliability.into(),
            durability: self.durability.into(),
            deadline: t(self.deadline),
            lifespan: t(self.lifespan),
            liveliness: self.liveliness.into(),
            liveliness_lease_duration: t(self.liveliness_lease_duration),
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// A list of offers as rosbag2 stores them.
pub fn profiles(offered: &[OfferedQos]) -> Vec<QosProfile> {
    offered.iter().map(OfferedQos::to_profile).collect()
}

/// The offers of every publisher seen so far on each recorded topic, in discovery order. A
/// publisher that has left stays listed (it did publish into the bag).
pub struct QosBook {
    dds_names: Vec<String>,
    seen: Vec<Vec<(rustdds::GUID, OfferedQos)>>,
}

impl QosBook {
    /// `dds_names[i]` is the DDS topic name (`rt/...`) of recorded topic `i`.
    pub fn new(dds_names: Vec<String>) -> QosBook {
        let seen = vec![Vec::new(); dds_names.len()];
        QosBook { dds_names, seen }
    }

    /// Adds the publishers that discovery knows now.
    pub fn refresh(&mut self, discovered: &[DiscoveredWriterData]) {
        for w in discovered {
            let p = &w.publication_topic_data;
            let Some(i) = self.dds_names.iter().position(|n| *n == p.topic_name) else {
                continue;
            };
            if !self.seen[i].iter().any(|(g, _)| *g == p.key) {
                self.seen[i].push((p.key, OfferedQos::from_discovered(w)));
            }
        }
    }

    pub fn knows(&self, topic: usize, writer: rustdds::GUID) -> bool {
        self.seen[topic].iter().any(|(g, _)| *g == writer)
    }

    pub fn profiles(&self, topic: usize) -> Vec<OfferedQos> {
        self.seen[topic].iter().map(|(_, q)| q.clone()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_like_rosbag2() {
        let q = OfferedQos {
            history: "unknown",
            depth: 0,
            reliability: "reliable",
            durability: "transient_local",
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: "automatic",
            liveliness_lease_duration: INFINITE,
        };
        let text = QosProfile::list_to_yaml(&profiles(&[q])).unwrap();
        assert_eq!(
            text,
            "- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: transient_local\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        );
        assert_eq!(QosProfile::list_to_yaml(&profiles(&[])).unwrap(), "[]");
        assert_eq!(
            duration(Some(rustdds::Duration::from_millis(1500))),
            (1, 500_000_000)
        );
    }
}
