//! The receive side takes the serialized samples from the ros2-client subscriptions and only
//! tries to queue them for the writer ([`Item`]s, handed over in batches, bounded in messages
//! and bytes), counting in [`Stats`] what it queued and what was lost on the way (queue full,
//! gaps in a publisher's sequence numbers, receive errors); on the beacon topic it reports the
//! first halting beacon ([`Event`]).
//!
//! Two ways to take them. The latched topics (one task each, [`receive`]) are woken by DDS for
//! every sample: they are rare, and their readers keep only the last one. The step topics,
//! a few messages every lockstep step, are taken by one task for all of them
//! ([`receive_polled`]), every [`POLL_INTERVAL`], from readers deep enough to hold what comes
//! in meanwhile: no wake-up of a task and of the writer thread per message, one batch per
//! round (the recorder's CPU went mostly into handing each message from thread to thread).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{MessageInfo, Subscription};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::Warnings;
use kohonav_node::beacons::SeenSamples;

use crate::now_ns;
use crate::qos::QosBook;
use crate::raw::RawSample;

/// How often [`receive_polled`] takes what the step topics' readers hold. At 4000 lockstep
/// steps/s that is about 20 samples a topic, far below the readers' depth
/// ([`crate::topics::VOLATILE_READER_DEPTH`]).
pub(crate) const POLL_INTERVAL: Duration = Duration::from_millis(5);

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
    pub tx: Sender<Vec<Item>>,
    pub stats: Arc<Stats>,
    pub book: Arc<Mutex<QosBook>>,
    pub dp: rustdds::DomainParticipant,
    pub halt: Option<tmpsc::UnboundedSender<Event>>,
    /// A fleet's robot beacon: only MISSION_COMPLETE (the fleet's end) stops the recording; a
    /// robot's STUCK, OPERATOR_HALT or FAULT halts that robot alone, and the others go on.
    pub fleet_robot: bool,
    pub max_bytes: usize,
    pub max_messages: usize,
}

/// One topic's receiver and what it remembers between samples.
struct Taker {
    r: Receiver,
    warnings: Warnings,
    last_seq: HashMap<ros2_client::Gid, i64>,
    halted: bool,
    seen: SeenSamples,
    /// Two readers (the beacon's): a sample can come twice.
    dedup: bool,
}

impl Taker {
    fn new(r: Receiver) -> Taker {
        Taker {
            dedup: r.subs.len() > 1,
            r,
            warnings: Warnings::new(""),
            last_seq: HashMap::new(),
            halted: false,
            seen: SeenSamples::default(),
        }
    }

    /// Counts a sample and adds it to `batch` (or counts it lost).
    fn handle(
        &mut self,
        sample: Result<(RawSample, MessageInfo), ros2_client::ReadError>,
        batch: &mut Vec<Item>,
    ) {
        let r = &self.r;
        let st = &r.stats.topics[r.topic];
        let (RawSample(data), info) = match sample {
            // A writer both beacon readers match delivers each sample twice.
            Ok((_, info)) if self.dedup && !self.seen.first(&info) => return,
            Ok(s) => s,
            Err(e) => {
                st.receive_errors.fetch_add(1, Relaxed);
                self.warnings.warn(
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
        r.check_sequence(&mut self.last_seq, &info, &mut self.warnings);
        if !self.halted {
            self.halted = r.report_halt(&data);
        }
        r.enqueue(recv_ns, data, batch, &mut self.warnings);
    }

    /// Takes every sample the readers hold now.
    fn take_all(&mut self, batch: &mut Vec<Item>) {
        for i in 0..self.r.subs.len() {
            loop {
                match self.r.subs[i].take() {
                    Ok(Some(sample)) => self.handle(Ok(sample), batch),
                    Ok(None) => break,
                    Err(e) => {
                        self.handle(Err(e), batch);
                        break;
                    }
                }
            }
        }
    }
}

/// Hands a batch to the writer (all of it is counted queued already); if the writer has
/// stopped, counts its messages dropped.
fn send_batch(takers: &mut [Taker], batch: &mut Vec<Item>) {
    let Some(first) = takers.first() else {
        return;
    };
    if batch.is_empty() {
        return;
    }
    let (tx, stats) = (first.r.tx.clone(), first.r.stats.clone());
    if let Err(e) = tx.send(std::mem::take(batch)) {
        for item in e.0 {
            stats.queued_bytes.fetch_sub(item.data.len(), Relaxed);
            stats.queued_messages.fetch_sub(1, Relaxed);
            stats.topics[item.topic].queued.fetch_sub(1, Relaxed);
            stats.topics[item.topic].dropped_queue.fetch_add(1, Relaxed);
            if let Some(t) = takers.iter_mut().find(|t| t.r.topic == item.topic) {
                t.warnings.warn(
                    "dropped_queue_full",
                    format_args!("writer stopped: a message on {} was dropped", t.r.name),
                );
            }
        }
    }
}

/// Takes one topic's samples as DDS announces them and queues each for the writer, counting
/// what is lost on the way (and, on the beacon topic with `stop_on_halt`, reporting the first
/// halting beacon), until `stop` says so; then takes what the readers still hold, so that a
/// sample DDS received before the stop is recorded even if its wake-up had not reached this
/// task yet.
pub(crate) async fn receive(r: Receiver, mut stop: tokio::sync::watch::Receiver<bool>) {
    let mut takers = [Taker::new(r)];
    // The stream borrows the readers; they go back for the last take.
    let subs = std::mem::take(&mut takers[0].r.subs);
    let mut batch = Vec::new();
    {
        let mut stream = futures::stream::select_all(subs.iter().map(|s| s.async_stream().boxed()));
        loop {
            tokio::select! {
                sample = stream.next() => match sample {
                    Some(sample) => {
                        takers[0].handle(sample, &mut batch);
                        send_batch(&mut takers, &mut batch);
                    }
                    None => break,
                },
                // A stop, or its sender gone: the recording is over either way.
                _ = stop.changed() => break,
            }
        }
    }
    takers[0].r.subs = subs;
    takers[0].take_all(&mut batch);
    send_batch(&mut takers, &mut batch);
}

/// Takes the samples of several topics every [`POLL_INTERVAL`] and hands each round's to the
/// writer as one batch, counting what is lost on the way, until `stop` says so; then takes
/// what the readers still hold.
pub(crate) async fn receive_polled(
    rs: Vec<Receiver>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    let mut takers: Vec<Taker> = rs.into_iter().map(Taker::new).collect();
    let mut batch = Vec::new();
    let mut tick = tokio::time::interval(POLL_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.changed() => break,
        }
        for t in &mut takers {
            t.take_all(&mut batch);
        }
        send_batch(&mut takers, &mut batch);
    }
    for t in &mut takers {
        t.take_all(&mut batch);
    }
    send_batch(&mut takers, &mut batch);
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
            && (!self.fleet_robot || b.reason == kohonav_msgs::Beacon::MISSION_COMPLETE)
        {
            let _ = h.send(Event::Halt(b.reason));
            return true;
        }
        false
    }

    /// Counts a message queued for the writer and adds it to `batch`, unless that would
    /// exceed the queue's byte or message budget (the message is then dropped and counted).
    fn enqueue(&self, recv_ns: u64, data: Vec<u8>, batch: &mut Vec<Item>, warnings: &mut Warnings) {
        let st = &self.stats.topics[self.topic];
        let len = data.len();
        let before = self.stats.queued_bytes.fetch_add(len, Relaxed);
        let over_bytes = before + len > self.max_bytes && before > 0;
        let queued = self.stats.queued_messages.fetch_add(1, Relaxed) + 1;
        if over_bytes || queued > self.max_messages.max(1) {
            self.stats.queued_bytes.fetch_sub(len, Relaxed);
            self.stats.queued_messages.fetch_sub(1, Relaxed);
            st.dropped_queue.fetch_add(1, Relaxed);
            let why = if over_bytes {
                "writer queue over its byte budget"
            } else {
                "writer queue full"
            };
            warnings.warn(
                "dropped_queue_full",
                format_args!("{why}: a message on {} was dropped", self.name),
            );
            return;
        }
        st.queued.fetch_add(1, Relaxed);
        self.stats.peak_queued_messages.fetch_max(queued, Relaxed);
        batch.push(Item {
            topic: self.topic,
            recv_ns,
            data,
        });
    }
}
