//! The recorder part of the `dds` benchmark: what a recorded lockstep run's bag holds against
//! what was published (distinct steps per step topic, decoded from the recorded CDR).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context, Result, bail};
use kohonav_msgs::{Move, Outcome, SensorReading};
use kohonav_protocol::topics;
use serde_json::{Value, json};

/// Per topic of every .mcap in a bag directory: the message count and, for the step topics,
/// the distinct steps (decoded from the recorded CDR) and the undecodable messages.
pub(super) fn count_bag(dir: &Path) -> Result<Value> {
    let mut files = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("bag {}", dir.display()))? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "mcap") {
            files.push(p);
        }
    }
    if files.is_empty() {
        bail!("no .mcap in {}", dir.display());
    }
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut steps: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    let mut undecodable = 0u64;
    for f in files {
        let buf = std::fs::read(&f)?;
        for m in mcap::MessageStream::new(&buf)? {
            let m = m.with_context(|| format!("reading {}", f.display()))?;
            let topic = m.channel.topic.clone();
            *counts.entry(topic.clone()).or_insert(0) += 1;
            let step = if topics::SENSORS.iter().any(|t| topic.ends_with(t.path)) {
                Some(kohonav_msgs::decode::<SensorReading>(&m.data).map(|x| x.step))
            } else if topic.ends_with(topics::OUTCOME.path) {
                Some(kohonav_msgs::decode::<Outcome>(&m.data).map(|x| x.step))
            } else if topic.ends_with(topics::CMD_MOVE.path) {
                Some(kohonav_msgs::decode::<Move>(&m.data).map(|x| x.step))
            } else {
                None
            };
            match step {
                Some(Ok(k)) => {
                    steps.entry(topic).or_default().insert(k);
                }
                Some(Err(_)) => undecodable += 1,
                None => {}
            }
        }
    }
    Ok(json!({
        "messages": counts,
        "distinct_steps": steps.iter().map(|(t, s)| (t.clone(), s.len())).collect::<BTreeMap<_, _>>(),
        "undecodable": undecodable,
    }))
}

/// Recorded vs published for the step topics of one recorder run. A run of S steps (the
/// summary's `steps`) publishes, once each, the readings of steps 0..S-1 on each sensor, the
/// outcomes of steps 0..S-1, and the controller's moves 0..S-1 (lockstep re-sends publish a
/// step again; those repeats are not counted). Loss = the steps of those ranges missing from
/// the bag.
/// The topics whose steps a lockstep run publishes once each: the sensors, the outcome and the
/// moves (the ones the recorder's loss is counted on).
pub(crate) fn loss_topics() -> Vec<&'static str> {
    let mut out: Vec<&'static str> = topics::SENSORS.iter().map(|t| t.path).collect();
    out.extend([topics::OUTCOME.path, topics::CMD_MOVE.path]);
    out
}

pub(super) fn recorder_loss(run: &Value) -> Value {
    let rec = &run["recorded"];
    let steps = run["summary"]["steps"].as_u64().unwrap_or(0);
    let topics = loss_topics();
    let mut expected = 0u64;
    let mut got = 0u64;
    let mut per = Vec::new();
    for t in topics {
        let d = rec["distinct_steps"][t].as_u64().unwrap_or(0).min(steps);
        expected += steps;
        got += d;
        per.push(format!("{} {d}/{steps}", t.rsplit('/').next().unwrap_or(t)));
    }
    let pose = rec["messages"][topics::POSE.path].as_u64().unwrap_or(0);
    let lost = expected - got;
    json!({
        "expected": expected,
        "recorded": got,
        "lost": lost,
        "loss_fraction": lost as f64 / expected.max(1) as f64,
        "pose_messages": pose,
        "undecodable": rec["undecodable"],
        "text": format!(
            "{got} of {expected} step messages recorded, loss {:.3}% ({}; pose {pose} messages for {steps} steps; {} undecodable)",
            100.0 * lost as f64 / expected.max(1) as f64,
            per.join(", "),
            rec["undecodable"]
        ),
    })
}
