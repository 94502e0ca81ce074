//! Warns about peers whose QoS cannot match the node's readers or writers, as rclpy does
//! ("New subscription discovered on topic '/x', requesting incompatible QoS. No messages will
//! be sent to it. Last incompatible policy: DURABILITY").
//!
//! rustdds raises the DDS incompatible-QoS statuses, but ros2-client neither exposes its
//! readers' and writers' statuses nor passes the participant's QoS events on (its spinner
//! takes them from the participant's one status channel and drops them), and a second
//! listener on that channel would steal the match events the spinner counts. So the watch
//! compares what discovery knows (`discovered_readers` / `discovered_writers`, polled) with
//! the node's own endpoints, with rustdds' own compatibility rule.
//!
//! A peer is reported when no endpoint of the node on its topic can match it: a volatile
//! beacon writer matches the volatile one of the two beacon readers (module `beacons`), so
//! the transient-local one failing is no news. Each (topic, peer) is reported once.

use std::collections::HashSet;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ros2_client::QosProfile;
use rustdds::qos::QosPolicyId;
use rustdds::{DomainParticipant, GUID, QosPolicies};

/// How often discovery is compared.
const PERIOD: Duration = Duration::from_millis(500);

/// Reader or writer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Reader,
    Writer,
}

#[derive(Clone, Debug, PartialEq)]
struct Local {
    dds_topic: String,
    kind: Kind,
    qos: QosPolicies,
}

/// rclpy's name of a QoS policy (`QoSPolicyKind`).
pub fn policy_name(id: QosPolicyId) -> &'static str {
    match id {
        QosPolicyId::Durability => "DURABILITY",
        QosPolicyId::Presentation => "PRESENTATION",
        QosPolicyId::Deadline => "DEADLINE",
        QosPolicyId::LatencyBudget => "LATENCY_BUDGET",
        QosPolicyId::Ownership => "OWNERSHIP",
        QosPolicyId::Liveliness => "LIVELINESS",
        QosPolicyId::TimeBasedFilter => "TIME_BASED_FILTER",
        QosPolicyId::Reliability => "RELIABILITY",
        QosPolicyId::DestinationOrder => "DESTINATION_ORDER",
        QosPolicyId::History => "HISTORY",
        QosPolicyId::ResourceLimits => "RESOURCE_LIMITS",
        QosPolicyId::Lifespan => "LIFESPAN",
        QosPolicyId::Representation => "DATA_REPRESENTATION",
        QosPolicyId::Property => "PROPERTY",
    }
}

/// The policy that keeps a remote endpoint (`remote_kind` on `dds_topic`, offering or
/// requesting `remote`) from matching any of `locals` of the other kind on that topic; `None`
/// if one of them matches or the node has none there.
fn incompatible(
    locals: &[Local],
    dds_topic: &str,
    remote_kind: Kind,
    remote: &QosPolicies,
) -> Option<QosPolicyId> {
    let mut failure = None;
    for l in locals
        .iter()
        .filter(|l| l.dds_topic == dds_topic && l.kind != remote_kind)
    {
        // Offered (writer) against requested (reader).
        let f = match l.kind {
            Kind::Reader => remote.compliance_failure_wrt(&l.qos),
            Kind::Writer => l.qos.compliance_failure_wrt(remote),
        };
        match f {
            None => return None,
            Some(p) => failure = Some(p),
        }
    }
    failure
}

/// The line rclpy logs, with the ROS topic name.
fn message(node: &str, dds_topic: &str, remote_kind: Kind, policy: QosPolicyId) -> String {
    let topic = match dds_topic.strip_prefix("rt") {
        Some(rest) if rest.starts_with('/') => rest,
        _ => dds_topic,
    };
    let policy = policy_name(policy);
    match remote_kind {
        Kind::Reader => format!(
            "{node}: New subscription discovered on topic '{topic}', requesting incompatible QoS. No messages will be sent to it. Last incompatible policy: {policy}"
        ),
        Kind::Writer => format!(
            "{node}: New publisher discovered on topic '{topic}', offering incompatible QoS. No messages will be received from it. Last incompatible policy: {policy}"
        ),
    }
}

/// The node's endpoints and the task comparing them with discovery.
pub struct QosWatch {
    locals: Arc<Mutex<Vec<Local>>>,
    task: tokio::task::JoinHandle<()>,
}

impl QosWatch {
    /// Starts watching for node `node` (its name starts each warning). Must run inside a
    /// tokio runtime.
    pub fn start(dp: DomainParticipant, node: String) -> QosWatch {
        let locals: Arc<Mutex<Vec<Local>>> = Arc::default();
        let shared = locals.clone();
        let task = tokio::spawn(async move {
            let mut reported: HashSet<(String, Kind, GUID)> = HashSet::new();
            let mut tick = tokio::time::interval(PERIOD);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            loop {
                tick.tick().await;
                let locals = shared.lock().unwrap_or_else(|e| e.into_inner()).clone();
                let readers = dp.discovered_readers().into_iter().map(|r| {
                    let t = r.subscription_topic_data;
                    (t.topic_name().clone(), Kind::Reader, t.key(), t.qos())
                });
                let writers = dp.discovered_writers().into_iter().map(|w| {
                    let t = w.publication_topic_data;
                    (t.topic_name().clone(), Kind::Writer, t.key, t.qos())
                });
                for (topic, kind, guid, qos) in readers.chain(writers) {
                    let Some(policy) = incompatible(&locals, &topic, kind, &qos) else {
                        continue;
                    };
                    let msg = message(&node, &topic, kind, policy);
                    if reported.insert((topic, kind, guid)) {
                        log::warn!("{msg}");
                    }
                }
            }
        });
        QosWatch { locals, task }
    }

    /// Adds one of the node's endpoints (`dds_topic` as DDS names it, `rt/...`).
    pub fn add(&self, dds_topic: &str, kind: Kind, qos: &QosProfile) {
        let local = Local {
            dds_topic: dds_topic.to_string(),
            kind,
            qos: QosPolicies::from(qos),
        };
        let mut locals = self.locals.lock().unwrap_or_else(|e| e.into_inner());
        if !locals.contains(&local) {
            locals.push(local);
        }
    }

    /// Ends the task (it holds a participant handle: end it before the context goes).
    pub async fn stop(mut self) {
        self.task.abort();
        let _ = (&mut self.task).await;
    }
}

impl Drop for QosWatch {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qos;

    fn local(kind: Kind, q: QosProfile) -> Local {
        Local {
            dds_topic: "rt/robot/beacon".into(),
            kind,
            qos: QosPolicies::from(&q),
        }
    }

    #[test]
    fn a_peer_is_incompatible_only_if_no_endpoint_matches_it() {
        let volatile_writer = QosPolicies::from(&qos::beacon_volatile());
        let latched = local(Kind::Reader, qos::latched());
        let both = [latched.clone(), local(Kind::Reader, qos::beacon_volatile())];
        let t = "rt/robot/beacon";
        assert_eq!(
            incompatible(&[latched], t, Kind::Writer, &volatile_writer),
            Some(QosPolicyId::Durability)
        );
        assert_eq!(incompatible(&both, t, Kind::Writer, &volatile_writer), None);
        // Another topic, or a peer of the same kind: nothing to match.
        assert_eq!(
            incompatible(&both, "rt/x", Kind::Writer, &volatile_writer),
            None
        );
        assert_eq!(incompatible(&both, t, Kind::Reader, &volatile_writer), None);
        // A best-effort writer cannot feed a reliable reader.
        let best_effort = QosPolicies::from(&qos::step().reliability_best_effort());
        assert_eq!(
            incompatible(
                &[local(Kind::Reader, qos::step())],
                t,
                Kind::Writer,
                &best_effort
            ),
            Some(QosPolicyId::Reliability)
        );
        // A reliable reader cannot be fed by a best-effort writer of ours.
        assert_eq!(
            incompatible(
                &[local(Kind::Writer, qos::step().reliability_best_effort())],
                t,
                Kind::Reader,
                &QosPolicies::from(&qos::step())
            ),
            Some(QosPolicyId::Reliability)
        );
    }

    #[test]
    fn messages_read_like_rclpy() {
        assert_eq!(
            message(
                "/controller",
                "rt/robot/beacon",
                Kind::Reader,
                QosPolicyId::Durability
            ),
            "/controller: New subscription discovered on topic '/robot/beacon', requesting incompatible QoS. No messages will be sent to it. Last incompatible policy: DURABILITY"
        );
        assert_eq!(
            message(
                "/simulator",
                "rt/robot/cmd_move",
                Kind::Writer,
                QosPolicyId::Reliability
            ),
            "/simulator: New publisher discovered on topic '/robot/cmd_move', offering incompatible QoS. No messages will be received from it. Last incompatible policy: RELIABILITY"
        );
    }
}
