//! The writer side: the thread that writes what the receive tasks queued into the bag
//! ([`writer_loop`]), finishing the bag with every count in its metadata ([`finish`]), and the
//! recorder's report of it ([`Report`], the exit summary).

use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::Warnings;

use crate::bag::{BagSummary, BagTopic, BagWriter, Decoded};
use crate::qos::QosBook;
use crate::receive::{Event, Item, Stats};

/// Per-topic result.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicReport {
    pub name: String,
    pub type_name: String,
    pub recorded: u64,
    /// Recorded although they did not decode as the topic's type.
    pub undecodable: u64,
    pub dropped_queue_full: u64,
    pub missed_in_dds: u64,
    pub receive_errors: u64,
}

impl TopicReport {
    /// Messages that reached the recorder but are not in the bag.
    pub fn lost(&self) -> u64 {
        self.dropped_queue_full + self.missed_in_dds + self.receive_errors
    }
}

#[derive(Clone, Debug)]
pub struct Report {
    pub stop_reason: String,
    pub bag: BagSummary,
    pub topics: Vec<TopicReport>,
    pub peak_queued_messages: usize,
}

impl Report {
    pub fn lost(&self) -> u64 {
        self.topics.iter().map(TopicReport::lost).sum()
    }

    /// The exit summary (what the binary prints to stderr).
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let b = &self.bag;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "recorder: stopped ({}); {} messages in {:.3} s, {} chunks, {} bytes: {}",
            self.stop_reason,
            b.message_count,
            b.duration_ns as f64 / 1e9,
            b.chunk_count,
            b.file_bytes,
            b.mcap_path.display()
        );
        let w = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        for t in &self.topics {
            let _ = write!(s, "  {:w$}  {:32} {:>8}", t.name, t.type_name, t.recorded);
            if t.undecodable > 0 {
                let _ = write!(s, "  ({} did not decode, recorded anyway)", t.undecodable);
            }
            if t.lost() > 0 {
                let _ = write!(
                    s,
                    "  LOST {} (queue full {}, missed in DDS {}, receive errors {})",
                    t.lost(),
                    t.dropped_queue_full,
                    t.missed_in_dds,
                    t.receive_errors
                );
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "recorder: writer queue peak: {} messages",
            self.peak_queued_messages
        );
        let lost = self.lost();
        if lost > 0 {
            let _ = writeln!(
                s,
                "recorder: WARNING: {lost} messages were received but NOT recorded"
            );
        } else {
            let _ = writeln!(s, "recorder: nothing dropped");
        }
        s
    }
}

/// Waits for the writer (the receive side is gone, and with it every sender: it drains the
/// channel and returns the bag), then finishes the bag with the counts in its metadata.
pub(crate) fn finish(
    writer: std::thread::JoinHandle<anyhow::Result<BagWriter>>,
    stop_reason: String,
    stats: &Stats,
    book: &Mutex<QosBook>,
    bag_topics: &[BagTopic],
) -> anyhow::Result<Report> {
    let written = writer
        .join()
        .map_err(|_| anyhow!("the writer thread panicked"))?;
    let bag = written.with_context(|| {
        let queued: u64 = stats.topics.iter().map(|t| t.queued.load(Relaxed)).sum();
        format!(
            "recording stopped: the bag could not be written ({queued} messages had been received); \
             its MCAP file is incomplete (no summary) and metadata.yaml was not written"
        )
    })?;
    let offered: Vec<_> = {
        let b = book.lock().unwrap_or_else(|e| e.into_inner());
        (0..bag_topics.len()).map(|i| b.profiles(i)).collect()
    };
    let lost_per_topic: Vec<(u64, u64, u64)> = stats
        .topics
        .iter()
        .map(|t| {
            (
                t.dropped_queue.load(Relaxed),
                t.missed.load(Relaxed),
                t.receive_errors.load(Relaxed),
            )
        })
        .collect();
    let custom = custom_data(
        &stop_reason,
        &lost_per_topic,
        &bag.undecodable_counts(),
        bag_topics,
    );
    let summary = bag.finish(&offered, &custom)?;
    // The bag's topics, and any other that lost messages (none can: a message that reached
    // the recorder came from a publisher discovery knew).
    let topics = summary
        .topics
        .iter()
        .zip(&lost_per_topic)
        .filter(|(t, (q, m, r))| t.listed || q + m + r > 0)
        .map(|(t, &(q, m, r))| TopicReport {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            recorded: t.count,
            undecodable: t.undecodable,
            dropped_queue_full: q,
            missed_in_dds: m,
            receive_errors: r,
        })
        .collect();
    Ok(Report {
        stop_reason,
        bag: summary,
        topics,
        peak_queued_messages: stats.peak_queued_messages.load(Relaxed),
    })
}

/// metadata.yaml's `custom_data`: the version, the stop reason and every loss, in total and
/// per topic (dropped, missed and receive errors per topic as `lost_per_topic` counts them).
fn custom_data(
    stop_reason: &str,
    lost_per_topic: &[(u64, u64, u64)],
    undecodable: &[u64],
    bag_topics: &[BagTopic],
) -> Vec<(String, String)> {
    let mut custom: Vec<(String, String)> = vec![
        (
            "kohonav_recorder.version".into(),
            env!("CARGO_PKG_VERSION").into(),
        ),
        ("kohonav_recorder.stop_reason".into(), stop_reason.into()),
    ];
    let sum = |f: fn(&(u64, u64, u64)) -> u64| lost_per_topic.iter().map(f).sum::<u64>();
    let (q, m, r) = (sum(|x| x.0), sum(|x| x.1), sum(|x| x.2));
    custom.push((
        "kohonav_recorder.lost_total".into(),
        (q + m + r).to_string(),
    ));
    custom.push(("kohonav_recorder.dropped_queue_full".into(), q.to_string()));
    custom.push(("kohonav_recorder.missed_in_dds".into(), m.to_string()));
    custom.push(("kohonav_recorder.receive_errors".into(), r.to_string()));
    custom.push((
        "kohonav_recorder.undecodable_recorded".into(),
        undecodable.iter().sum::<u64>().to_string(),
    ));
    for (i, t) in bag_topics.iter().enumerate() {
        let (q, m, r) = lost_per_topic[i];
        for (what, n) in [
            ("dropped_queue_full", q),
            ("missed_in_dds", m),
            ("receive_errors", r),
            ("undecodable_recorded", undecodable[i]),
        ] {
            if n > 0 {
                custom.push((format!("kohonav_recorder.{what}.{}", t.name), n.to_string()));
            }
        }
    }
    custom
}

pub(crate) fn writer_loop(
    mut bag: BagWriter,
    rx: mpsc::Receiver<Vec<Item>>,
    stats: Arc<Stats>,
    book: Arc<Mutex<QosBook>>,
    ev_tx: tmpsc::UnboundedSender<Event>,
    names: Vec<String>,
    tick: Duration,
) -> anyhow::Result<BagWriter> {
    let mut warnings = Warnings::new("");
    let fail = |e: anyhow::Error| {
        let _ = ev_tx.send(Event::WriteFailed);
        Err(e)
    };
    loop {
        match rx.recv_timeout(tick) {
            Ok(batch) => {
                for item in batch {
                    stats.queued_bytes.fetch_sub(item.data.len(), Relaxed);
                    stats.queued_messages.fetch_sub(1, Relaxed);
                    let offered = || {
                        book.lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .profiles(item.topic)
                    };
                    match bag.write(item.topic, item.recv_ns, &item.data, offered) {
                        Ok(Decoded::Ok) => {}
                        Ok(Decoded::Undecodable(e)) => {
                            warnings.warn(
                                "undecodable_recorded",
                                format_args!(
                                    "a message on {} does not decode ({e}); recorded anyway",
                                    names[item.topic]
                                ),
                            );
                        }
                        Err(e) => return fail(e),
                    }
                }
                if let Err(e) = bag.maybe_flush() {
                    return fail(e);
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = bag.maybe_flush() {
                    return fail(e);
                }
            }
            Err(RecvTimeoutError::Disconnected) => return Ok(bag),
        }
    }
}
