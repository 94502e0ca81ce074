//! `/rosout`: every kohonav log record a node writes, as `rcl_interfaces/msg/Log`, the way rcl
//! publishes a node's log lines (rqt_console, Foxglove's log panel and
//! `ros2 topic echo /rosout` read it).
//!
//! The logger (module `logging`) hands each record of kohonav's own targets to
//! [`forward`], which never blocks: it puts the message into a bounded channel (a full channel
//! drops and counts the line) that a task drains into the publisher. rustdds' and
//! ros2-client's records are not forwarded: they log from inside the DDS stack, and a
//! publish that logs would feed itself. Records logged while no node is up (before
//! [`Rosout::start`], after [`Rosout::stop`]) go to stderr only.
//!
//! ros2-client's own rosout writer (`NodeOptions::enable_rosout`) keeps only the last line
//! (keep last 1) where rcl keeps 1000, so `RosNode` turns it off and uses this one.

use std::sync::RwLock;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use log::{Level, Record};
use ros2_client::builtin_interfaces::Time;
use ros2_client::log::Log;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Context, Node, Publisher, QosProfile};
use tokio::sync::mpsc;

use crate::Result;
pub use crate::ros_args::logger_name;

/// Lines waiting for the publisher; more are dropped (and counted) rather than blocking the
/// thread that logs.
const QUEUE: usize = 1024;

/// rcl's `rmw_qos_profile_rosout_default` (rcl/logging_rosout.h, Kilted): reliable, transient
/// local, keep last 1000, lifespan 10 s; rclpy's `qos_profile_rosout_default`.
pub fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1000 })
        .lifespan(Some(Duration::from_secs(10)))
}

/// rcl's severity byte of a `log` level (`trace` is DEBUG: rcl has nothing finer).
pub fn severity(level: Level) -> u8 {
    match level {
        Level::Error => Log::ERROR,
        Level::Warn => Log::WARN,
        Level::Info => Log::INFO,
        Level::Debug | Level::Trace => Log::DEBUG,
    }
}

struct Sink {
    /// Which [`Rosout`] installed it.
    id: u64,
    tx: mpsc::Sender<Log>,
    name: String,
}

/// The running node's sink; `None` while no node is up.
static SINK: RwLock<Option<Sink>> = RwLock::new(None);
static NEXT_ID: AtomicU64 = AtomicU64::new(0);
/// Lines dropped because the queue was full (or the sink was being replaced).
static DROPPED: AtomicU64 = AtomicU64::new(0);

/// Queues `record` for `/rosout` if a node is up. Called by the logger for kohonav's own
/// records; never blocks, never panics.
pub(crate) fn forward(record: &Record) {
    let Ok(sink) = SINK.try_read() else {
        DROPPED.fetch_add(1, Relaxed);
        return;
    };
    let Some(sink) = sink.as_ref() else {
        return;
    };
    let msg = Log {
        stamp: Time::now(),
        level: severity(record.level()),
        name: sink.name.clone(),
        msg: record.args().to_string(),
        file: record.file().unwrap_or_default().to_string(),
        // `log` records carry no function name; the module is the nearest thing they have.
        function: record.module_path().unwrap_or(record.target()).to_string(),
        line: record.line().unwrap_or(0),
    };
    if sink.tx.try_send(msg).is_err() {
        DROPPED.fetch_add(1, Relaxed);
    }
}

/// A node's `/rosout` publisher and the task that feeds it.
/// One per process: a second one takes the records over from the first.
pub struct Rosout {
    id: u64,
    task: tokio::task::JoinHandle<(Publisher<Log>, u64)>,
}

impl Rosout {
    /// Creates the node's `/rosout` writer (with [`qos`]) and starts forwarding the log
    /// records to it under the node's logger name. Must run inside a tokio runtime.
    pub fn start(ctx: &Context, node: &mut Node, fully_qualified: &str) -> Result<Rosout> {
        let topic = ctx.get_rosout_topic();
        let publisher: Publisher<Log> = node.create_publisher(&topic, Some(qos()))?;
        let (tx, mut rx) = mpsc::channel::<Log>(QUEUE);
        let task = tokio::spawn(async move {
            let mut failed = 0u64;
            while let Some(msg) = rx.recv().await {
                if publisher.async_publish(msg).await.is_err() {
                    failed += 1;
                }
            }
            (publisher, failed)
        });
        let id = NEXT_ID.fetch_add(1, Relaxed);
        let sink = Sink {
            id,
            tx,
            name: logger_name(fully_qualified),
        };
        *SINK.write().unwrap_or_else(|e| e.into_inner()) = Some(sink);
        Ok(Rosout { id, task })
    }

    /// Stops forwarding, publishes what is queued (up to `timeout`), then drops the writer.
    /// Call before the node is dropped.
    pub async fn stop(self, timeout: Duration) {
        // Dropping the sender ends the task once the queue is empty.
        {
            let mut sink = SINK.write().unwrap_or_else(|e| e.into_inner());
            if sink.as_ref().is_some_and(|s| s.id == self.id) {
                *sink = None;
            }
        }
        let mut task = self.task;
        let failed = match tokio::time::timeout(timeout, &mut task).await {
            Ok(Ok((_publisher, failed))) => failed,
            Ok(Err(_)) => 0,
            Err(_) => {
                task.abort();
                log::warn!("/rosout: the queued lines were not all published within {timeout:?}");
                0
            }
        };
        let dropped = DROPPED.swap(0, Relaxed);
        if dropped + failed > 0 {
            log::warn!("/rosout: {dropped} lines dropped (queue full), {failed} failed to publish");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_levels_as_rcl() {
        assert_eq!(logger_name("/controller"), "controller");
        assert_eq!(logger_name("/r1/ctl"), "r1.ctl");
        assert_eq!(logger_name("/fleet/r_2/simulator"), "fleet.r_2.simulator");
        assert_eq!(severity(Level::Error), 40);
        assert_eq!(severity(Level::Warn), 30);
        assert_eq!(severity(Level::Info), 20);
        assert_eq!(severity(Level::Debug), 10);
        assert_eq!(severity(Level::Trace), 10);
    }

    #[test]
    fn the_profile_is_rcls() {
        let q = qos();
        assert_eq!(q.durability, Durability::TransientLocal);
        assert_eq!(q.history, History::KeepLast { depth: 1000 });
        assert_eq!(q.lifespan, Some(Duration::from_secs(10)));
        assert!(matches!(
            q.reliability,
            ros2_client::qos::Reliability::Reliable { .. }
        ));
    }
}
