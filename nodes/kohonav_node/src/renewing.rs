//! A reliable publisher that does not stall behind a dead reader.
//!
//! A rustdds 0.15 reliable writer admits at most 8192 samples that some matched reliable reader
//! has not acknowledged; the next write waits and fails. (The async write checks its timeout
//! only when woken, and nothing wakes it while the window stays full, so it can hang for the
//! whole lease; this type uses the blocking write, which does time out after the QoS's
//! `WhenFull` wait, 100 ms for kohonav's profiles, and admits at once otherwise.) A peer
//! killed with `kill -9` stays matched until its participant lease runs out (rustdds announces
//! 50 s, Fast DDS 20 s) and never acknowledges again, so without this every writer it read
//! from stops 8192 messages after the kill: measured, a lockstep run stalled for 44 s after
//! the controller was killed and resumed, and went on only when the lease expired.
//!
//! [`RenewingPublisher`] answers a timed-out write by replacing its DDS writer with a new one
//! on the same topic and QoS and writing the sample again. The new writer starts with an empty
//! window, live readers match it a moment later (what it writes before then can be lost to
//! them, see below; a lockstep driver re-sends an unanswered step), and the dead reader can
//! hold it up for another 8192 samples at most, until its lease ends.
//! A live reader that is merely slow loses the old writer's unacknowledged samples, which is
//! what keep-last history means for it anyway. Each renewal is a counted, rate-limited
//! `publisher_renewed` warning.
//!
//! A caller that can pause (`kohonav_replay`) uses [`RenewingPublisher::write`] and
//! [`RenewingPublisher::renew`] instead and writes the held-up sample only once the live
//! readers have matched the new writer: until then they drop what it sends, and repair does
//! not bring a reader that matched late the writer's first samples (measured: a live recorder
//! lost the rewritten sample at each renewal).

use kohonav_msgs::RosMessage;
use kohonav_protocol::topics::Topic;
use ros2_client::error::WriteError;
use ros2_client::{Publisher, QosProfile};

use crate::{RosNode, Warnings};

/// A [`Publisher`] that renews its DDS writer when a write times out (see the module docs).
pub struct RenewingPublisher<T: RosMessage> {
    topic: Topic<T>,
    qos: QosProfile,
    inner: Publisher<T>,
}

impl<T: RosMessage> RenewingPublisher<T> {
    /// A publisher on `topic` (namespace and remaps applied) with the protocol's QoS.
    pub fn new(node: &mut RosNode, topic: &Topic<T>) -> crate::Result<Self> {
        Self::with_qos(node, topic, crate::qos::profile(topic.qos))
    }

    /// A publisher on `topic` with exactly `qos` (the replay offers what the bag recorded).
    pub fn with_qos(node: &mut RosNode, topic: &Topic<T>, qos: QosProfile) -> crate::Result<Self> {
        Ok(RenewingPublisher {
            topic: *topic,
            inner: node.publisher_with(topic, qos.clone())?,
            qos,
        })
    }

    /// One per topic of `topics` (the sensors).
    pub fn for_each<const N: usize>(
        node: &mut RosNode,
        topics: &[Topic<T>; N],
    ) -> crate::Result<[Self; N]> {
        crate::try_map(topics, |t| RenewingPublisher::new(node, t))
    }

    /// Publishes `msg`; whether it was written. A write that times out renews the writer and
    /// is written again; what still fails is a `publish_failed` warning (the message is then
    /// lost, and counted).
    pub fn publish(&mut self, node: &mut RosNode, msg: T, warnings: &mut Warnings) -> bool {
        let msg = match self.write(msg, warnings) {
            Ok(written) => return written,
            Err(held_up) => held_up,
        };
        if !self.renew(node, warnings) {
            return false;
        }
        match self.write(msg, warnings) {
            Ok(written) => written,
            Err(_) => {
                warnings.warn(
                    "publish_failed",
                    format_args!("{}: the new writer is held up too", self.topic.path),
                );
                false
            }
        }
    }

    /// Writes `msg` with the current writer: whether it was written (a failure is a
    /// `publish_failed` warning), or, when the write timed out because a matched reader holds
    /// the writer up, `msg` back unwritten, for [`RenewingPublisher::renew`].
    pub fn write(&mut self, msg: T, warnings: &mut Warnings) -> Result<bool, T> {
        match self.inner.publish(msg) {
            Ok(()) => Ok(true),
            Err(WriteError::WouldBlock { data }) => Err(data),
            Err(e) => {
                warnings.warn("publish_failed", format_args!("{}: {e}", self.topic.path));
                Ok(false)
            }
        }
    }

    /// Replaces the writer with a new one on the same topic and QoS, a `publisher_renewed`
    /// warning; false if that failed (a `publish_failed` warning; the old writer stays). The
    /// live readers match the new writer a moment later, through discovery; what it writes
    /// before then reaches them only by repair, if at all.
    pub fn renew(&mut self, node: &mut RosNode, warnings: &mut Warnings) -> bool {
        match node.publisher_with(&self.topic, self.qos.clone()) {
            Ok(p) => {
                // The old writer goes here (rustdds disposes of it without blocking).
                self.inner = p;
                warnings.warn(
                    "publisher_renewed",
                    format_args!(
                        "{}: a matched reader stopped acknowledging (a killed peer?); new writer",
                        self.topic.path
                    ),
                );
                true
            }
            Err(e) => {
                warnings.warn(
                    "publish_failed",
                    format_args!("{}: renewing: {e}", self.topic.path),
                );
                false
            }
        }
    }

    /// The readers matched with the current writer.
    pub fn subscription_count(&self, node: &RosNode) -> usize {
        self.inner.get_subscription_count(node.node())
    }
}
