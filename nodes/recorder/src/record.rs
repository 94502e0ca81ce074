//! The recorder's DDS side: the node `recorder`, its raw subscriptions ([`subscribe`]), one
//! receive task per topic, and the wait for a stop (a signal, a halting beacon and then the
//! topics falling quiet, or a write error) while the offered-QoS book is kept up to date.

use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use ros2_client::qos::History;
use ros2_client::{MessageTypeName, Name, Subscription};
use tokio::sync::mpsc as tmpsc;

use kohonav_node::RosNode;
use kohonav_node::shutdown::Shutdown;

use crate::bag::BagTopic;
use crate::qos::QosBook;
use crate::raw::RawSample;
use crate::receive::{Event, Item, Receiver, Stats, receive, receive_polled};
use crate::{Config, HALT_DRAIN_LIMIT, now_ns, topics};

/// What the DDS side records into.
pub(crate) struct Dds<'a> {
    pub config: &'a Config,
    pub ns: &'a str,
    pub topics: &'a [BagTopic],
    pub tx: Sender<Vec<Item>>,
    pub stats: Arc<Stats>,
    pub book: Arc<Mutex<QosBook>>,
    pub ev_tx: tmpsc::UnboundedSender<Event>,
}

impl Dds<'_> {
    /// Subscribes to every topic, hands their samples to the writer until a stop condition,
    /// and returns why it stopped.
    pub async fn record(
        self,
        mut ev_rx: tmpsc::UnboundedReceiver<Event>,
        mut shutdown: Shutdown,
    ) -> anyhow::Result<String> {
        let config = self.config;
        let mut node = RosNode::new(
            &config.dds,
            kohonav_node::topics::NODE_RECORDER,
            config.parameters(),
        )
        .with_context(|| {
            format!(
                "cannot create the recorder node on domain {}",
                config.dds.domain
            )
        })?;
        let dp = node.context().domain_participant();
        let subs = subscribe(&mut node, self.topics)?;
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let tasks = self.spawn_receivers(subs, &dp, &stop_rx);
        let Dds {
            ns,
            topics,
            tx,
            stats,
            book,
            ev_tx,
            ..
        } = self;
        drop(tx);
        drop(ev_tx);
        log_start(config, ns, topics.len());

        let (reason, signalled) =
            wait_for_stop(config, &stats, &book, &dp, &mut ev_rx, &mut shutdown).await;
        // A second signal while the bag is being finished ends the process at once. After a
        // halting beacon the first signal (a launcher stopping the nodes it started) only
        // says what the beacon said already: the bag is finished all the same.
        tokio::spawn(async move {
            if !signalled {
                let sig = shutdown.recv().await;
                log::info!("{sig} while finishing the bag: finishing it (a second signal exits)");
            }
            shutdown.recv().await;
            eprintln!("recorder: second signal: exiting without finishing the bag");
            std::process::exit(130);
        });

        let w = dp.discovered_writers();
        book.lock().unwrap_or_else(|e| e.into_inner()).refresh(&w);
        // Each task takes what its readers still hold, then ends (none blocks: the queue to
        // the writer is only tried); one that has not ended after 2 s is aborted.
        let _ = stop_tx.send(true);
        for t in tasks {
            let abort = t.abort_handle();
            if tokio::time::timeout(Duration::from_secs(2), t)
                .await
                .is_err()
            {
                log::warn!("recorder: a receive task did not stop within 2 s; aborted");
                abort.abort();
            }
        }
        drop(dp);
        node.shutdown(Duration::from_secs(2)).await;
        Ok(reason)
    }

    /// One [`receive`] task per latched topic, one [`receive_polled`] task for the others
    /// (the step topics), in the order of `self.topics`.
    fn spawn_receivers(
        &self,
        subs: Vec<Vec<Subscription<RawSample>>>,
        dp: &rustdds::DomainParticipant,
        stop: &tokio::sync::watch::Receiver<bool>,
    ) -> Vec<tokio::task::JoinHandle<()>> {
        let config = self.config;
        let mut tasks = Vec::new();
        let mut polled = Vec::new();
        for (i, sub) in subs.into_iter().enumerate() {
            let spec = self.topics[i].spec;
            let is_beacon = spec.path == topics::BEACON.path;
            let r = Receiver {
                topic: i,
                name: self.topics[i].name.clone(),
                subs: sub,
                tx: self.tx.clone(),
                stats: self.stats.clone(),
                book: self.book.clone(),
                dp: dp.clone(),
                halt: (is_beacon && config.stop_on_halt).then(|| self.ev_tx.clone()),
                fleet_robot: config.robots > 1,
                max_bytes: config.queue_bytes,
                max_messages: config.queue_messages,
            };
            if spec.latched() {
                tasks.push(tokio::spawn(receive(r, stop.clone())));
            } else {
                polled.push(r);
            }
        }
        if !polled.is_empty() {
            tasks.push(tokio::spawn(receive_polled(polled, stop.clone())));
        }
        tasks
    }
}

/// The raw subscriptions of each topic, with the protocol's QoS (a deeper history and a
/// heartbeat response delay on the volatile topics); the beacon gets a second, volatile reader so that a volatile writer's
/// beacons (`ros2 topic pub`'s default) are recorded too.
fn subscribe(
    node: &mut RosNode,
    bag_topics: &[BagTopic],
) -> anyhow::Result<Vec<Vec<Subscription<RawSample>>>> {
    let mut subs = Vec::new();
    for t in bag_topics {
        let spec = t.spec;
        let qos = if spec.latched() {
            kohonav_node::qos::latched()
        } else {
            // The protocol's profile with a deeper reader history (depth does not take
            // part in matching).
            kohonav_node::qos::step()
                .history(History::KeepLast {
                    depth: topics::VOLATILE_READER_DEPTH,
                })
                // One ACKNACK per writer every few ms, not one per sample (it is local: a
                // writer sees the same reader; vendor/PATCHES.md 16, 23).
                .heartbeat_response_delay(Some(topics::HEARTBEAT_RESPONSE_DELAY))
        };
        let name = Name::parse(&t.name).map_err(|e| anyhow!("topic name {}: {e:?}", t.name))?;
        let topic = node
            .node()
            .create_topic(
                &name,
                // With the hash, as every kohonav endpoint announces it in discovery.
                MessageTypeName::new(spec.package, spec.name).with_type_hash(spec.type_hash),
                &qos,
            )
            .map_err(|e| anyhow!("cannot create topic {}: {e:?}", t.name))?;
        let mut profiles = vec![qos];
        if spec.path == topics::BEACON.path {
            profiles.push(kohonav_node::qos::beacon_volatile());
        }
        let mut readers = Vec::new();
        for qos in profiles {
            // A peer whose QoS cannot match it is warned about, as the other nodes do.
            node.watch_reader(&topic, &qos);
            readers.push(
                node.node_mut()
                    .create_subscription::<RawSample>(&topic, Some(qos))
                    .map_err(|e| anyhow!("cannot subscribe to {}: {e:?}", t.name))?,
            );
        }
        subs.push(readers);
    }
    Ok(subs)
}

fn log_start(config: &Config, ns: &str, topics: usize) {
    log::info!(
        "node {}/recorder on domain {}{}: recording {} topics into {}",
        ns,
        config.dds.domain,
        if config.dds.open_network {
            " (all networks)"
        } else {
            " (loopback only)"
        },
        topics,
        config.out.display()
    );
}

/// Waits for a signal, a halting beacon (then for the topics to fall quiet) or a write
/// error, keeping the offered-QoS book up to date meanwhile; returns the stop's description.
async fn wait_for_stop(
    config: &Config,
    stats: &Stats,
    book: &Mutex<QosBook>,
    dp: &rustdds::DomainParticipant,
    ev_rx: &mut tmpsc::UnboundedReceiver<Event>,
    shutdown: &mut Shutdown,
) -> (String, bool) {
    let mut refresh = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            sig = shutdown.recv() => break (sig.to_owned(), true),
            ev = ev_rx.recv() => match ev {
                Some(Event::Halt(r)) => {
                    let name = kohonav_protocol::beacon::name(r)
                        .map_or_else(|| format!("reason {r}"), str::to_string);
                    log::info!(
                        "halting beacon {name} received; stopping once the topics have been quiet for {:?}",
                        config.halt_drain
                    );
                    let signalled = drain(stats, config.halt_drain, shutdown).await;
                    break (format!("halting beacon {name}"), signalled);
                }
                Some(Event::WriteFailed) => break ("write error".to_owned(), false),
                // Every sender gone (cannot happen while the tasks run).
                None => break ("internal: event channel closed".to_owned(), false),
            },
            _ = refresh.tick() => {
                let w = dp.discovered_writers();
                book.lock().unwrap_or_else(|e| e.into_inner()).refresh(&w);
            }
        }
    }
}

/// After a halting beacon: the robot's last steps can still be on their way (or in the
/// readers' caches, behind a busy machine), so wait for the topics to have been quiet for
/// `quiet`, not a fixed time (at most [`HALT_DRAIN_LIMIT`]; a signal cuts it short, and then
/// it returns true).
async fn drain(stats: &Stats, quiet: Duration, shutdown: &mut Shutdown) -> bool {
    let started = tokio::time::Instant::now();
    let quiet_ns = quiet.as_nanos() as u64;
    loop {
        let last = stats.last_sample_ns.load(Relaxed);
        if now_ns().saturating_sub(last) >= quiet_ns {
            return false;
        }
        if started.elapsed() >= HALT_DRAIN_LIMIT {
            log::warn!("topics still busy {HALT_DRAIN_LIMIT:?} after the halting beacon: stopping");
            return false;
        }
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_millis(20)) => {}
            _ = shutdown.recv() => return true,
        }
    }
}
