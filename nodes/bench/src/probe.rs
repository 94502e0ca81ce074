//! An instrumented Rust controller for the lockstep loop (the fixed behaviour), to see where a
//! step's time goes from the controller's side without touching `kohonav_controller`.
//!
//! Set up as `kohonav_controller` is: a [`RosNode`] (the nodes' loopback-only context), the
//! protocol's topics and QoS, one pinned `async_stream()` per subscription in one `select!`,
//! the move sent through the nodes' [`RenewingPublisher`]. The simulator it runs against
//! publishes a step's whole shape (outcome, three readings, pose). Per step `k`
//! it notes when the first and the last of its four inputs (three readings of `k`, the
//! outcome of `k-1`) arrived and when `Move{k}` went out; the medians over the run split a
//! step into: move sent -> first input (the simulator's turn and the transport both ways),
//! first -> last input (the four messages arriving one after another), last input -> move
//! sent (the controller's own work and the publish call).

use std::collections::BTreeMap;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use futures::StreamExt;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading};
use kohonav_node::shutdown::Shutdown;
use kohonav_node::{DdsConfig, RenewingPublisher, RosNode, Warnings, topics};
use kohonav_protocol::beacon::Reason;
use learners::{FixedBehaviour, Policy};
use ros2_client::{Publisher, Subscription};
use serde_json::{Value, json};
use sim_world::{Kind, Reading};

fn reading(m: &SensorReading) -> Reading {
    Reading {
        kind: Kind::from_code(m.kind).unwrap_or(Kind::Empty),
        distance: m.distance,
    }
}

#[derive(Default)]
struct StepTimes {
    first: Option<Instant>,
    last: Option<Instant>,
    readings: [Option<Reading>; 3],
}

/// The probe's DDS side, set up as `kohonav_controller`'s.
struct Endpoints {
    node: RosNode,
    subs: Vec<Subscription<SensorReading>>,
    out_sub: Subscription<Outcome>,
    move_pub: RenewingPublisher<Move>,
    beacon_sub: Subscription<Beacon>,
    beacon_pub: Publisher<Beacon>,
    warnings: Warnings,
}

impl Endpoints {
    fn open(domain: u16) -> Result<Endpoints> {
        let mut node = RosNode::new(
            &DdsConfig::local(domain),
            topics::NODE_CONTROLLER,
            kohonav_node::Parameters::none("probe controller"),
        )
        .context("creating the probe controller node")?;
        let subs = topics::SENSORS
            .iter()
            .map(|t| node.subscription(t))
            .collect::<kohonav_node::Result<Vec<_>>>()?;
        let out_sub = node.subscription(&topics::OUTCOME)?;
        let move_pub = RenewingPublisher::new(&mut node, &topics::CMD_MOVE)?;
        let beacon_sub = node.subscription(&topics::BEACON)?;
        let beacon_pub = node.publisher(&topics::BEACON)?;
        Ok(Endpoints {
            node,
            subs,
            out_sub,
            move_pub,
            beacon_sub,
            beacon_pub,
            warnings: Warnings::new("probe controller"),
        })
    }

    /// Drops the endpoints, then the node; an error if any publish or read was warned about.
    async fn close(self) -> Result<()> {
        let Endpoints {
            node,
            subs,
            out_sub,
            move_pub,
            beacon_sub,
            beacon_pub,
            warnings,
        } = self;
        drop(subs);
        drop(out_sub);
        drop(beacon_sub);
        drop(move_pub);
        drop(beacon_pub);
        node.shutdown(Duration::from_secs(2)).await;
        if warnings.sum() > 0 {
            bail!("probe controller: {:?}", warnings.totals());
        }
        Ok(())
    }
}

/// The fixed behaviour's steps and when each one's inputs came and its move went.
struct Steps {
    policy: FixedBehaviour,
    pending: BTreeMap<u64, StepTimes>,
    outcome_step: Option<u64>,
    next: Option<u64>,
    sent: BTreeMap<u64, Instant>,
    first_in: BTreeMap<u64, Instant>,
    last_in: BTreeMap<u64, Instant>,
    publish_us: Vec<f64>,
}

impl Steps {
    fn new(seed: u64) -> Steps {
        Steps {
            policy: FixedBehaviour::new(seed),
            pending: BTreeMap::new(),
            outcome_step: None,
            next: None,
            sent: BTreeMap::new(),
            first_in: BTreeMap::new(),
            last_in: BTreeMap::new(),
            publish_us: Vec::new(),
        }
    }

    /// The outcome of step `step` is an input of step `step + 1`.
    fn on_outcome(&mut self, step: u64, now: Instant) {
        let t = self.pending.entry(step + 1).or_default();
        t.first.get_or_insert(now);
        t.last = Some(now);
        self.outcome_step = Some(self.outcome_step.map_or(step, |s| s.max(step)));
    }

    /// Reading `i` (left, ahead, right); the first one seen sets the first step.
    fn on_reading(&mut self, i: usize, m: &SensorReading, now: Instant) {
        let k = m.step;
        if self.next.is_none() {
            self.next = Some(k);
            self.outcome_step = k.checked_sub(1).or(self.outcome_step);
        }
        if k >= self.next.unwrap_or(0) {
            let t = self.pending.entry(k).or_default();
            t.first.get_or_insert(now);
            t.last = Some(now);
            t.readings[i] = Some(reading(m));
        }
    }

    /// The move of step `next` once its three readings and the outcome before it are in.
    fn ready_move(&mut self) -> Option<(Move, StepTimes)> {
        let k = self.next?;
        let ready = self
            .pending
            .get(&k)
            .is_some_and(|t| t.readings.iter().all(Option::is_some))
            && (k == 0 || self.outcome_step.is_some_and(|s| s + 1 >= k));
        if !ready {
            return None;
        }
        let t = self.pending.remove(&k).unwrap();
        let r = t.readings.map(|x| x.unwrap());
        let mv = self.policy.act(&r);
        let msg = Move {
            header: Header::new(kohonav_node::now(), ""),
            step: k,
            r#move: mv as u8,
        };
        Some((msg, t))
    }

    /// Move `k` went out: its publish call took `publish_started..done`.
    fn on_sent(&mut self, k: u64, t: &StepTimes, publish_started: Instant, done: Instant) {
        self.publish_us
            .push((done - publish_started).as_secs_f64() * 1e6);
        self.sent.insert(k, done);
        self.first_in.insert(k, t.first.unwrap());
        self.last_in.insert(k, t.last.unwrap());
        self.next = Some(k + 1);
        self.pending.retain(|s, _| *s > k);
    }

    /// The probe's JSON: moves, rate and the medians of a step's parts.
    fn summary(&self, stopped: &str) -> Value {
        let (sent, first_in, last_in) = (&self.sent, &self.first_in, &self.last_in);
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        let steps: Vec<u64> = sent
            .keys()
            .copied()
            .filter(|k| *k >= 1 && sent.contains_key(&(k - 1)))
            .collect();
        let med = |v: Vec<f64>| crate::stats::median(&v);
        let step_us = med(steps.iter().map(|k| us(sent[k] - sent[&(k - 1)])).collect());
        let elapsed = match (sent.values().next(), sent.values().last()) {
            (Some(a), Some(b)) if b > a => us(*b - *a) / 1e6,
            _ => 0.0,
        };
        json!({
            "moves": sent.len(),
            "stopped": stopped,
            "steps_per_s": if elapsed > 0.0 { (sent.len() - 1) as f64 / elapsed } else { 0.0 },
            "timing": {
                "steps": steps.len(),
                "step_us": step_us,
                "sent_to_first_input_us": med(steps.iter().map(|k| us(first_in[k].saturating_duration_since(sent[&(k - 1)]))).collect()),
                "first_to_last_input_us": med(steps.iter().map(|k| us(last_in[k] - first_in[k])).collect()),
                "last_input_to_sent_us": med(steps.iter().map(|k| us(sent[k] - last_in[k])).collect()),
                "publish_call_us": crate::stats::median(&self.publish_us),
            }
        })
    }
}

pub async fn controller(domain: u16, seed: u64, idle: Duration) -> Result<Value> {
    let mut shutdown = Shutdown::install()?;
    let mut ep = Endpoints::open(domain)?;
    let mut steps = Steps::new(seed);
    let stopped = step_loop(&mut ep, &mut shutdown, &mut steps, idle).await;
    ep.close().await?;
    Ok(steps.summary(stopped))
}

/// Plays the fixed behaviour until a signal, a halting beacon, the last capture or `idle`
/// without input (a tenth of the time since the start before the first reading); why it
/// stopped.
async fn step_loop(
    ep: &mut Endpoints,
    shutdown: &mut Shutdown,
    steps: &mut Steps,
    idle: Duration,
) -> &'static str {
    let mut stopped = "idle";
    let mut left = pin!(ep.subs[0].async_stream());
    let mut ahead = pin!(ep.subs[1].async_stream());
    let mut right = pin!(ep.subs[2].async_stream());
    let mut outcomes = pin!(ep.out_sub.async_stream());
    let mut beacons = pin!(ep.beacon_sub.async_stream());
    let mut last_input = Instant::now();
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        let mut got: Option<(usize, SensorReading)> = None;
        tokio::select! {
            _ = shutdown.recv() => { stopped = "signal"; break }
            _ = tick.tick() => {
                let quiet = if steps.next.is_some() { last_input.elapsed() } else { start.elapsed() / 10 };
                if quiet > idle { break }
            }
            Some(Ok((b, _))) = beacons.next() => {
                if b.reason != Beacon::SENSOR_TIMEOUT { stopped = "beacon"; break }
            }
            Some(Ok((o, _))) = outcomes.next() => {
                let now = Instant::now();
                last_input = now;
                steps.on_outcome(o.step, now);
                if o.targets_remaining == 0 {
                    let b = Beacon { header: Header::new(kohonav_node::now(), ""), step: o.step, reason: Beacon::MISSION_COMPLETE, detail: "every target captured".into() };
                    let _ = ep.beacon_pub.async_publish(b).await;
                    stopped = Reason::MissionComplete.key();
                    tokio::time::sleep(Duration::from_millis(300)).await;
                    break;
                }
            }
            Some(Ok((m, _))) = left.next() => got = Some((0, m)),
            Some(Ok((m, _))) = ahead.next() => got = Some((1, m)),
            Some(Ok((m, _))) = right.next() => got = Some((2, m)),
        }
        if let Some((i, m)) = got {
            let now = Instant::now();
            last_input = now;
            steps.on_reading(i, &m, now);
        }
        // Act when step `next` is complete.
        let Some((msg, t)) = steps.ready_move() else {
            continue;
        };
        let k = msg.step;
        let p0 = Instant::now();
        ep.move_pub.publish(&mut ep.node, msg, &mut ep.warnings);
        steps.on_sent(k, &t, p0, Instant::now());
    }
    stopped
}
