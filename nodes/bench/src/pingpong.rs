//! Rust↔Rust exchange over DDS, the floor a lockstep step is measured against.
//!
//! `client` publishes `Move{step: k}` on `/bench/cmd`; `server` answers each with `fan`
//! `SensorReading{step: k}`, one on each of `/bench/reply0..fan`; the client waits for all of
//! them before it sends `k+1`. `fan = 1` is the plain ping-pong of one small message each way;
//! `fan = 4` has the shape of a lockstep step (three readings and an outcome one way, one move
//! back), so the slope over `fan` is what each extra message of a step costs.
//!
//! Same set-up as the nodes: ros2-client on a loopback-only rustdds participant, reliable,
//! volatile, keep last 100 (the contract's step QoS), one pinned `async_stream()` per
//! subscription, a multi-thread tokio runtime.

use std::net::{IpAddr, Ipv4Addr};
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use futures::StreamExt;
use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::std_msgs::Header;
use kohonav_msgs::{Move, RosMessage, SensorReading};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::Serialize;

pub const STOP: u64 = u64::MAX;

/// Reliable, volatile, keep last 100.
pub fn step_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 100 })
}

pub fn loopback_context(domain: u16) -> Result<Context> {
    let dp = rustdds::DomainParticipantBuilder::new(domain)
        .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
        .build()
        .context("DDS participant")?;
    Context::from_domain_participant(dp).context("ros2-client context")
}

fn type_of<T: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(T::PACKAGE, T::NAME)
}

struct Endpoints {
    node: Node,
    cmd_pub: Option<Publisher<Move>>,
    cmd_sub: Option<Subscription<Move>>,
    reply_pubs: Vec<Publisher<SensorReading>>,
    reply_subs: Vec<Subscription<SensorReading>>,
}

fn endpoints(ctx: &Context, server: bool, fan: usize) -> Result<Endpoints> {
    let q = step_qos();
    let node = ctx.new_node(
        NodeName::new("/bench", if server { "pong" } else { "ping" })?,
        NodeOptions::new().enable_rosout(false),
    )?;
    let cmd = node.create_topic(&Name::new("/bench", "cmd")?, type_of::<Move>(), &q)?;
    let mut e = Endpoints {
        cmd_pub: None,
        cmd_sub: None,
        reply_pubs: vec![],
        reply_subs: vec![],
        node,
    };
    let mut replies = Vec::new();
    for i in 0..fan {
        let name = Name::new("/bench", &format!("reply{i}"))?;
        replies.push(e.node.create_topic(&name, type_of::<SensorReading>(), &q)?);
    }
    if server {
        e.cmd_sub = Some(e.node.create_subscription(&cmd, Some(q.clone()))?);
        for t in &replies {
            e.reply_pubs
                .push(e.node.create_publisher(t, Some(q.clone()))?);
        }
    } else {
        e.cmd_pub = Some(e.node.create_publisher(&cmd, Some(q.clone()))?);
        for t in &replies {
            e.reply_subs
                .push(e.node.create_subscription(t, Some(q.clone()))?);
        }
    }
    Ok(e)
}

fn reading(step: u64, i: usize) -> SensorReading {
    let frame = ["left", "ahead", "right", "outcome", "pose", "extra"][i.min(5)];
    SensorReading::seen(Time::default(), frame, step, SensorReading::WALL, 3.0, 40.0)
}

fn mv(step: u64) -> Move {
    Move {
        header: Header::new(Time::default(), ""),
        step,
        r#move: Move::AHEAD,
    }
}

async fn publish<T: Serialize>(p: &Publisher<T>, m: T) -> Result<()> {
    p.async_publish(m)
        .await
        .map_err(|e| anyhow::anyhow!("publish: {e}"))
}

/// Answers every command with `fan` replies until it gets [`STOP`] or a signal.
pub async fn server(domain: u16, fan: usize) -> Result<()> {
    let ctx = loopback_context(domain)?;
    let mut e = endpoints(&ctx, true, fan)?;
    let spinner = tokio::spawn(e.node.spinner()?.spin());
    {
        let sub = e.cmd_sub.as_ref().unwrap();
        let mut cmds = pin!(sub.async_stream());
        let mut stop = pin!(shutdown_signal());
        loop {
            let m = tokio::select! {
                _ = &mut stop => break,
                m = cmds.next() => match m { Some(Ok((m, _))) => m, Some(Err(err)) => bail!("server read: {err:?}"), None => break },
            };
            for (i, p) in e.reply_pubs.iter().enumerate() {
                publish(p, reading(m.step, i)).await?;
            }
            if m.step == STOP {
                tokio::time::sleep(Duration::from_millis(200)).await;
                break;
            }
        }
    }
    drop(e.reply_pubs);
    drop(e.cmd_sub);
    drop(e.node);
    let _ = tokio::time::timeout(Duration::from_secs(2), spinner).await;
    Ok(())
}

/// Round trips, sorted, in µs.
pub async fn client(domain: u16, fan: usize, warmup: usize, n: usize) -> Result<Vec<f64>> {
    let ctx = loopback_context(domain)?;
    let mut e = endpoints(&ctx, false, fan)?;
    let spinner = tokio::spawn(e.node.spinner()?.spin());
    let rtts = {
        let p = e.cmd_pub.as_ref().unwrap();
        let mut streams: Vec<_> = e
            .reply_subs
            .iter()
            .map(|s| Box::pin(s.async_stream()))
            .collect();
        // Matching: publish step 0 until its replies come back (the first sample after a match
        // may wait for a heartbeat), then drain duplicates.
        let t_match = Instant::now();
        p.wait_for_subscription(&e.node).await;
        'first: loop {
            publish(p, mv(0)).await?;
            let mut got = 0;
            while got < fan {
                match tokio::time::timeout(Duration::from_millis(100), streams[got].next()).await {
                    Ok(Some(Ok(_))) => got += 1,
                    Ok(Some(Err(err))) => bail!("client read: {err:?}"),
                    Ok(None) => bail!("stream closed"),
                    Err(_) => {
                        if t_match.elapsed() > Duration::from_secs(20) {
                            bail!("no reply from the server within 20 s");
                        }
                        continue 'first;
                    }
                }
            }
            break;
        }
        for s in streams.iter_mut() {
            while tokio::time::timeout(Duration::from_millis(150), s.next())
                .await
                .is_ok()
            {}
        }
        let mut rtts = Vec::with_capacity(n);
        for step in 1..=(warmup + n) as u64 {
            let t0 = Instant::now();
            publish(p, mv(step)).await?;
            for s in streams.iter_mut() {
                loop {
                    match s.next().await {
                        Some(Ok((m, _))) if m.step == step => break,
                        Some(Ok(_)) => continue,
                        Some(Err(err)) => bail!("client read: {err:?}"),
                        None => bail!("stream closed"),
                    }
                }
            }
            if step as usize > warmup {
                rtts.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        publish(p, mv(STOP)).await?;
        tokio::time::sleep(Duration::from_millis(200)).await;
        rtts
    };
    drop(e.cmd_pub);
    drop(e.reply_subs);
    drop(e.node);
    let _ = tokio::time::timeout(Duration::from_secs(2), spinner).await;
    let mut rtts = rtts;
    rtts.sort_by(f64::total_cmp);
    Ok(rtts)
}

pub async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate()).expect("SIGTERM handler");
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
}
