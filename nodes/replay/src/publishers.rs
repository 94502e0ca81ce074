//! The replay's DDS publishers: [`AnyPublisher`], one renewing publisher for any protocol type,
//! which decodes the recorded bytes and publishes them typed, and [`recorded_qos`], the QoS it
//! offers (what the recorder saw offered). The one place that knows the protocol's types.

use anyhow::bail;
use kohonav_bag::Bag;
use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::visualization_msgs::MarkerArray;
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading, decode};
use kohonav_node::topics::{self, TopicSpec};
use kohonav_node::{RenewingPublisher, RosNode, Warnings};
use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, WhenFull};

use crate::core::spec_of;

/// A publisher for any protocol type; the recorded bytes are decoded and published typed. Each
/// renews its writer when a killed reader holds it up, as the simulator's and the controller's
/// do: otherwise, from 8192 messages after such a kill until the dead reader's lease ends, every
/// write would time out after 100 ms and its message be lost, for every reader (see
/// [`RenewingPublisher`]).
pub(crate) enum AnyPublisher {
    Sensor(RenewingPublisher<SensorReading>),
    Outcome(RenewingPublisher<Outcome>),
    Move(RenewingPublisher<Move>),
    Beacon(RenewingPublisher<Beacon>),
    Pose(RenewingPublisher<PoseStamped>),
    Map(RenewingPublisher<OccupancyGrid>),
    Targets(RenewingPublisher<PoseArray>),
    Markers(RenewingPublisher<MarkerArray>),
}

/// `$body` with `$p` bound to the [`RenewingPublisher`] of whichever type `$any` publishes.
macro_rules! each {
    ($any:expr, $p:ident => $body:expr) => {
        match $any {
            AnyPublisher::Sensor($p) => $body,
            AnyPublisher::Outcome($p) => $body,
            AnyPublisher::Move($p) => $body,
            AnyPublisher::Beacon($p) => $body,
            AnyPublisher::Pose($p) => $body,
            AnyPublisher::Map($p) => $body,
            AnyPublisher::Targets($p) => $body,
            AnyPublisher::Markers($p) => $body,
        }
    };
}

fn typed<T: RosMessage>(data: &[u8]) -> Result<T, String> {
    decode::<T>(data).map_err(|e| e.to_string())
}

/// The QoS a topic was offered with when it was recorded (rosbag2's `offered_qos_profiles`
/// channel metadata: reliability, durability and, when known, the history depth), else the
/// protocol's. Publishers discovered over DDS report no depth (`history: unknown`); the
/// protocol's depth stands then.
pub fn recorded_qos(bag: &Bag, spec: &TopicSpec) -> QosProfile {
    let mut q = kohonav_node::qos::profile(spec.qos);
    let Some(yaml) = bag
        .offered_qos
        .iter()
        .find(|(t, _)| spec_of(t).is_some_and(|s| s.path == spec.path))
        .map(|(_, y)| y)
    else {
        return q;
    };
    // The first profile; channel metadata that does not parse leaves the protocol's.
    let Some(offered) = kohonav_bag::metadata::QosProfile::parse_list(yaml)
        .ok()
        .and_then(|list| list.into_iter().next())
    else {
        return q;
    };
    match offered.reliability.as_str() {
        "best_effort" => q = q.reliability_best_effort(),
        "reliable" => q = q.reliability_reliable(WhenFull::DEFAULT),
        _ => {}
    }
    match offered.durability.as_str() {
        "transient_local" => q = q.durability(Durability::TransientLocal),
        "volatile" => q = q.durability(Durability::Volatile),
        _ => {}
    }
    if offered.history == "keep_last"
        && let Ok(depth) = usize::try_from(offered.depth)
        && depth > 0
    {
        q = q.history(History::KeepLast { depth });
    }
    q
}

impl AnyPublisher {
    pub(crate) fn new(
        node: &mut RosNode,
        spec: &TopicSpec,
        q: QosProfile,
    ) -> anyhow::Result<AnyPublisher> {
        // The protocol's typed constant of the topic: its publisher has exactly that type.
        let path = spec.path;
        if let Some(sensor) = topics::SENSORS.iter().find(|t| t.path == path) {
            return Ok(AnyPublisher::Sensor(RenewingPublisher::with_qos(
                node, sensor, q,
            )?));
        }
        Ok(match path {
            p if p == topics::OUTCOME.path => {
                AnyPublisher::Outcome(RenewingPublisher::with_qos(node, &topics::OUTCOME, q)?)
            }
            p if p == topics::CMD_MOVE.path => {
                AnyPublisher::Move(RenewingPublisher::with_qos(node, &topics::CMD_MOVE, q)?)
            }
            p if p == topics::BEACON.path => {
                AnyPublisher::Beacon(RenewingPublisher::with_qos(node, &topics::BEACON, q)?)
            }
            p if p == topics::POSE.path => {
                AnyPublisher::Pose(RenewingPublisher::with_qos(node, &topics::POSE, q)?)
            }
            p if p == topics::MAP.path => {
                AnyPublisher::Map(RenewingPublisher::with_qos(node, &topics::MAP, q)?)
            }
            p if p == topics::TARGETS.path => {
                AnyPublisher::Targets(RenewingPublisher::with_qos(node, &topics::TARGETS, q)?)
            }
            p if p == topics::SENSOR_RAYS.path => {
                AnyPublisher::Markers(RenewingPublisher::with_qos(node, &topics::SENSOR_RAYS, q)?)
            }
            other => bail!("{other} is not a protocol topic"),
        })
    }

    pub(crate) fn subscribers(&self, node: &RosNode) -> usize {
        each!(self, p => p.subscription_count(node))
    }

    /// Decodes recorded `data` and publishes it, renewing a writer a reader holds up (what
    /// could not be written, even by a renewed writer, is a `publish_failed` warning); whether
    /// it was written. Bytes that do not decode as the topic's type are an error.
    pub(crate) fn publish(
        &mut self,
        node: &mut RosNode,
        data: &[u8],
        warnings: &mut Warnings,
    ) -> Result<bool, String> {
        Ok(each!(self, p => p.publish(node, typed(data)?, warnings)))
    }

    /// Decodes recorded `data` and writes it with the current writer, which a reader may hold
    /// up (see [`RenewingPublisher::write`]).
    pub(crate) fn write(&mut self, data: &[u8], warnings: &mut Warnings) -> Result<Wrote, String> {
        let wrote = each!(self, p => p.write(typed(data)?, warnings).map_err(drop));
        Ok(match wrote {
            Ok(true) => Wrote::Yes,
            Ok(false) => Wrote::No,
            Err(()) => Wrote::HeldUp,
        })
    }

    /// A new writer for the one a reader holds up (see [`RenewingPublisher::renew`]).
    pub(crate) fn renew(&mut self, node: &mut RosNode, warnings: &mut Warnings) -> bool {
        each!(self, p => p.renew(node, warnings))
    }
}

/// What became of a recorded message given to a writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wrote {
    Yes,
    /// Not written (a warning says why).
    No,
    /// Not written: the write timed out, a matched reader holds the writer up.
    HeldUp,
}

#[cfg(test)]
mod tests {
    use super::*;
    use kohonav_node::topics;

    fn bag_with(topic: &str, yaml: &str) -> Bag {
        Bag {
            mcap_path: "x.mcap".into(),
            records: Vec::new(),
            offered_qos: [(topic.to_string(), yaml.to_string())].into(),
        }
    }

    #[test]
    fn recorded_qos_overrides_the_protocol() {
        let map = topics::ALL
            .iter()
            .find(|s| s.path == topics::MAP.path)
            .unwrap();
        let pose = topics::ALL
            .iter()
            .find(|s| s.path == topics::POSE.path)
            .unwrap();
        let yaml = "- history: keep_last\n  depth: 7\n  reliability: best_effort\n  durability: volatile\n";
        let q = recorded_qos(&bag_with("/ns/robot/pose", yaml), pose);
        assert_eq!(q.history, History::KeepLast { depth: 7 });
        assert_eq!(q.durability, Durability::Volatile);
        assert!(matches!(
            q.reliability,
            ros2_client::qos::Reliability::BestEffort
        ));
        // What DDS discovery reports (no depth) keeps the protocol's depth.
        let seen = "- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: transient_local\n";
        let q = recorded_qos(&bag_with(topics::MAP.path, seen), map);
        assert_eq!(q.history, History::KeepLast { depth: 1 });
        assert_eq!(q.durability, Durability::TransientLocal);
        // Nothing recorded: the protocol's profile.
        assert_eq!(
            recorded_qos(&bag_with("/other", yaml), pose),
            kohonav_node::qos::profile(pose.qos)
        );
    }
}
