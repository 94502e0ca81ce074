//! Beacon listening, the same in every node: two readers on `/robot/beacon`, one latched
//! (reliable, transient local: the last beacon raised before the node joined) and one
//! volatile ([`crate::qos::beacon_volatile`]: any reliable writer, `ros2 topic pub`'s default
//! among them), merged into one stream. A writer both readers match (the controller's,
//! `kohonav_inject`'s) delivers each beacon to both; [`SeenSamples`] passes the first copy
//! only.

use std::collections::VecDeque;

use futures::future::ready;
use futures::stream::{FusedStream, StreamExt};
use kohonav_msgs::Beacon;
use ros2_client::{Gid, MessageInfo, ReadResult, Subscription};

use crate::{Result, RosNode, qos, topics};

/// Which samples (writer, sequence number) were seen lately: the two copies of one beacon
/// arrive close together, and beacons are few.
#[derive(Debug, Default)]
pub struct SeenSamples {
    recent: VecDeque<(Gid, i64)>,
}

impl SeenSamples {
    const KEEP: usize = 64;

    /// Whether this is the first copy of the sample `info` describes (and remembers it).
    pub fn first(&mut self, info: &MessageInfo) -> bool {
        let key = (info.publisher_gid(), info.sequence_number());
        if self.recent.contains(&key) {
            return false;
        }
        if self.recent.len() == Self::KEEP {
            self.recent.pop_front();
        }
        self.recent.push_back(key);
        true
    }
}

/// A node's two beacon readers.
pub struct BeaconReaders {
    latched: Subscription<Beacon>,
    volatile: Subscription<Beacon>,
}

impl BeaconReaders {
    /// Both readers on [`topics::BEACON`] (namespace applied).
    pub fn new(node: &mut RosNode) -> Result<BeaconReaders> {
        BeaconReaders::on(node, &topics::BEACON)
    }

    /// Both readers on `topic` (a fleet robot's [`topics::BEACON`], namespace applied).
    pub fn on(node: &mut RosNode, topic: &topics::Topic<Beacon>) -> Result<BeaconReaders> {
        Ok(BeaconReaders {
            latched: node.subscription(topic)?,
            volatile: node.subscription_with(topic, qos::beacon_volatile())?,
        })
    }

    /// Every beacon once, from either reader (read errors pass through).
    pub fn stream(&self) -> impl FusedStream<Item = ReadResult<(Beacon, MessageInfo)>> + '_ {
        let mut seen = SeenSamples::default();
        futures::stream::select(self.latched.async_stream(), self.volatile.async_stream()).filter(
            move |r| {
                ready(match r {
                    Ok((_, info)) => seen.first(info),
                    Err(_) => true,
                })
            },
        )
    }
}
