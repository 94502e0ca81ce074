//! The receive side: one task per topic ([`receive`]) takes the serialized samples from its
//! ros2-client subscriptions and only tries to queue them for the writer ([`Item`], bounded in
//! messages and bytes), counting in [`Stats`] what it queued and what was lost on the way
//! (queue full, gaps in a publisher's sequence numbers, receive errors); on the beacon topic
//! it reports the first halting beacon ([`Event`]).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};

use futures::StreamExt;
use ros2_client::{MessageInfo, Subscription};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::Warnings;
use kohonav_node::beacons::SeenSamples;

use crate::now_ns;
use crate::qos::QosBook;
use crate::raw::RawSample;

/// Counters of one topic.
#[derive(Default, Debug)]
pub(crate) struct TopicStats {
    /// Taken from DDS and queued for writing.
    pub queued: AtomicU64,
    /// Not recorded: the channel to the writer was full (or the writer had stopped).
    pub dropped_queue: AtomicU64,
    /// Not recorded: missing sequence numbers of a publisher (lost before the recorder took
    /// them: DDS reader cache overwritten, or the publisher's history overwritten).
    pub missed: AtomicU64,
    /// Not recorded: samples rustdds could not hand over (e.g. unknown encapsulation).
    pub receive_errors: AtomicU64,
}

pub(crate) struct Stats {
    pub topics: Vec<TopicStats>,
    /// When the last sample on any topic was taken from DDS (ns since the epoch): the halt
    /// drain waits for the topics to fall quiet.
    pub last_sample_ns: AtomicU64,
    pub queued_bytes: AtomicUsize,
    pub queued_messages: AtomicUsize,
    pub peak_queued_messages: AtomicUsize,
}

/// One received message on its way to the writer.
pub(crate) struct Item {
    pub topic: usize,
    pub recv_ns: u64,
    pub data: Vec<u8>,
}

pub(crate) enum Event {
    Halt(u8),
    WriteFailed,
}

pub(crate) struct Receiver {
    pub topic: usize,
    pub name: String,
    /// One reader, or the beacon's two ([`kohonav_node::beacons`]).
    pub subs: Vec<Subscription<RawSample>>,
    pub tx: SyncSender<Item>,
    pub stats: Arc<Stats>,
    pub book: Arc<Mutex<QosBook>>,
    pub dp: rustdds::DomainParticipant,
    pub halt: Option<tmpsc::UnboundedSender<Event>>,
    pub max_bytes: usize,
}

/// Takes one topic's samples and queues them for the writer, counting what is lost on the way
/// (and, on the beacon topic with `stop_on_halt`, reporting the first halting beacon), until
/// `stop` says so; then takes what the readers still hold, so that a sample DDS received
/// before the stop is recorded even if its wake-up had not reached this task yet.
pub(crate) async fn receive(r: Receiver, mut stop: tokio::sync::watch::Receiver<bool>) {
    let st = &r.stats.topics[r.topic];
    let mut warnings = Warnings::new("");
    let mut last_seq: HashMap<ros2_client::Gid, i64> = HashMap::new();
    let mut halted = false;
    let mut seen = SeenSamples::default();
    let dedup = r.subs.len() > 1;
    let mut handle = |sample: Result<(RawSample, MessageInfo), ros2_client::ReadError>| {
        let (RawSample(data), info) = match sample {
            // A writer both beacon readers match delivers each sample twice.
            Ok((_, info)) if dedup && !seen.first(&info) => return,
            Ok(s) => s,
            Err(e) => {
                st.receive_errors.fetch_add(1, Relaxed);
                warnings.warn(
                    "receive_error",
                    format_args!("a sample on {} could not be received: {e:?}", r.name),
                );
                return;
            }
        };
        r.stats.last_sample_ns.store(now_ns(), Relaxed);
        let recv_ns = info
            .received_timestamp()
            .map(|t| t.to_nanos())
            .filter(|&t| t > 0)
            .map(|t| t as u64)
            .unwrap_or_else(now_ns);
        r.check_sequence(&mut last_seq, &info, &mut warnings);
        if !halted {
            halted = r.report_halt(&data);
        }
        r.enqueue(recv_ns, data, &mut warnings);
    };
    {
        let mut stream =
            futures::stream::select_all(r.subs.iter().map(|s| s.async_stream().boxed()));
        loop {
            tokio::select! {
                sample = stream.next() => match sample {
                    Some(sample) => handle(sample),
                    None => break,
                },
                // A stop, or its sender gone: the recording is over either way.
                _ = stop.changed() => break,
            }
        }
    }
    for sub in &r.subs {
        loop {
            match sub.take() {
                Ok(Some(sample)) => handle(Ok(sample)),
                Ok(None) => break,
                Err(e) => {
                    handle(Err(e));
                    break;
                }
            }
        }
    }
}

impl Receiver {
    /// Counts the gaps in a publisher's sequence numbers (messages DDS lost before the
    /// recorder took them); on a publisher's first message, makes sure its offered QoS is
    /// known before that message reaches the writer (which names the channel's offers).
    fn check_sequence(
        &self,
        last_seq: &mut HashMap<ros2_client::Gid, i64>,
        info: &MessageInfo,
        warnings: &mut Warnings,
    ) {
        let seq = info.sequence_number();
        let gid = info.publisher_gid();
        match last_seq.insert(gid, seq) {
            None => {
                let guid = rustdds::GUID::from(gid);
                let known = self
                    .book
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .knows(self.topic, guid);
                if !known {
                    let w = self.dp.discovered_writers();
                    self.book
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .refresh(&w);
                }
            }
            Some(prev) if seq > prev + 1 => {
                let n = (seq - prev - 1) as u64;
                self.stats.topics[self.topic].missed.fetch_add(n, Relaxed);
                warnings.warn(
                    "missed_in_dds",
                    format_args!(
                        "{n} messages on {} were lost before the recorder got them",
                        self.name
                    ),
                );
            }
            Some(_) => {}
        }
    }

    /// On the beacon topic (with `stop_on_halt`): whether `data` is a halting beacon, which
    /// is then reported to the recording loop.
    fn report_halt(&self, data: &[u8]) -> bool {
        if let Some(h) = &self.halt
            && let Ok(b) = kohonav_msgs::decode::<kohonav_msgs::Beacon>(data)
            && kohonav_protocol::beacon::halts(b.reason)
        {
            let _ = h.send(Event::Halt(b.reason));
            return true;
        }
        false
    }

    /// Queues a message for the writer unless that would exceed the byte budget or the
    /// channel is full (the message is then dropped and counted).
    fn enqueue(&self, recv_ns: u64, data: Vec<u8>, warnings: &mut Warnings) {
        let st = &self.stats.topics[self.topic];
        let len = data.len();
        let before = self.stats.queued_bytes.fetch_add(len, Relaxed);
        if before + len > self.max_bytes && before > 0 {
            self.stats.queued_bytes.fetch_sub(len, Relaxed);
            st.dropped_queue.fetch_add(1, Relaxed);
            warnings.warn(
                "dropped_queue_full",
                format_args!(
                    "writer queue over its byte budget: a message on {} was dropped",
                    self.name
                ),
            );
            return;
        }
        let queued = self.stats.queued_messages.fetch_add(1, Relaxed) + 1;
        match self.tx.try_send(Item {
            topic: self.topic,
            recv_ns,
            data,
        }) {
            Ok(()) => {
                st.queued.fetch_add(1, Relaxed);
                self.stats.peak_queued_messages.fetch_max(queued, Relaxed);
            }
            Err(e) => {
                self.stats.queued_bytes.fetch_sub(len, Relaxed);
                self.stats.queued_messages.fetch_sub(1, Relaxed);
                st.dropped_queue.fetch_add(1, Relaxed);
                let why = match e {
                    TrySendError::Full(_) => "writer queue full",
                    TrySendError::Disconnected(_) => "writer stopped",
                };
                warnings.warn(
                    "dropped_queue_full",
                    format_args!("{why}: a message on {} was dropped", self.name),
                );
            }
        }
    }
}
