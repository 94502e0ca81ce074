//! kohonav_inject: an operator's and a test's tool for the node stack.
//!
//!   kohonav_inject [--domain D] [--namespace NS] send ITEM...
//!       ITEM = beacon:REASON[:DETAIL]   REASON = mission_complete|stuck|sensor_timeout|
//!                                                 operator_halt|fault or a number
//!            | move:STEP:CODE           a Move (CODE may be out of range, e.g. 7)
//!            | garbage                  4 bytes on /robot/cmd_move that do not decode as a Move
//!     Waits until the topics have a subscriber, publishes the items in order, then stays up for
//!     --linger seconds so that reliable repair and late joiners (beacons are latched) get them.
//!   kohonav_inject [--domain D] [--namespace NS] watch-beacons [--count N] [--timeout S]
//!     Prints every beacon received, one line each: `BEACON step=S reason=NAME detail=TEXT`.
//!
//! `kohonav_inject send beacon:operator_halt` is how an operator stops a running stack.

use std::io::Write;
use std::pin::pin;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use futures::StreamExt;
use kohonav_msgs::{Beacon, Move};
use kohonav_node::{DdsArgs, Parameters, RosNode, logging, qos, shell, topics};
use kohonav_protocol::beacon::{self, Reason};
use ros2_client::{MessageTypeName, Name};
use serde::Serialize;

#[derive(Parser)]
#[command(
    name = "kohonav_inject",
    about = "Publish beacons and (also malformed) moves; watch beacons",
    allow_negative_numbers = true
)]
struct Cli {
    #[command(flatten)]
    dds: DdsArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Publish ITEMs in order: beacon:REASON[:DETAIL], move:STEP:CODE, garbage.
    #[command(allow_negative_numbers = true)]
    Send {
        #[arg(required = true)]
        items: Vec<String>,
        /// Seconds to wait for a subscriber on each topic used.
        #[arg(long, default_value_t = 10.0)]
        wait: f64,
        /// Seconds to stay up after publishing.
        #[arg(long, default_value_t = 1.0)]
        linger: f64,
    },
    /// Print each beacon received (the latched last one included).
    #[command(allow_negative_numbers = true)]
    WatchBeacons {
        /// Exit after this many beacons.
        #[arg(long)]
        count: Option<u64>,
        /// Exit after this many seconds.
        #[arg(long)]
        timeout: Option<f64>,
    },
}

enum Item {
    Beacon(u8, String),
    Move(u64, u8),
    Garbage,
}

/// 4 bytes: too short for any Move (whose header alone is 12 bytes or more).
#[derive(Serialize)]
struct Garbage(u32);

fn reason_name(r: u8) -> String {
    beacon::key(r).map_or_else(|| format!("unknown({r})"), str::to_string)
}

fn parse_item(s: &str) -> anyhow::Result<Item> {
    let parts: Vec<&str> = s.splitn(3, ':').collect();
    Ok(match parts.as_slice() {
        ["garbage"] => Item::Garbage,
        ["beacon", reason, rest @ ..] => {
            let code = match Reason::ALL.into_iter().find(|r| r.key() == *reason) {
                Some(r) => r.code(),
                None => reason
                    .parse()
                    .with_context(|| format!("unknown beacon reason {reason:?}"))?,
            };
            Item::Beacon(code, rest.first().copied().unwrap_or("").to_string())
        }
        ["move", step, code] => Item::Move(
            step.parse().with_context(|| format!("step in {s:?}"))?,
            code.parse().with_context(|| format!("code in {s:?}"))?,
        ),
        _ => bail!("cannot parse item {s:?} (beacon:REASON[:DETAIL], move:STEP:CODE, garbage)"),
    })
}

async fn with_timeout<F: std::future::Future>(
    secs: f64,
    what: &str,
    f: F,
) -> anyhow::Result<F::Output> {
    tokio::time::timeout(Duration::from_secs_f64(secs), f)
        .await
        .map_err(|_| anyhow::anyhow!("no subscriber on {what} within {secs} s"))
}

async fn send(
    dds: &kohonav_node::DdsConfig,
    items: Vec<Item>,
    wait: f64,
    linger: f64,
) -> anyhow::Result<()> {
    let mut node = RosNode::new(dds, "inject", Parameters::none("inject"))?;
    let beacons = node.publisher(&topics::BEACON)?;
    let moves = node.publisher(&topics::CMD_MOVE)?;
    let garbage_topic = node.node().create_topic(
        &Name::parse(&node.namespace().topic(topics::CMD_MOVE.path))?,
        MessageTypeName::new("kohonav_msgs", "Move"),
        &qos::step(),
    )?;
    let garbage = node
        .node_mut()
        .create_publisher::<Garbage>(&garbage_topic, Some(qos::step()))?;
    let needs_moves = items.iter().any(|i| !matches!(i, Item::Beacon(..)));
    let needs_beacons = items.iter().any(|i| matches!(i, Item::Beacon(..)));
    if needs_moves {
        with_timeout(
            wait,
            topics::CMD_MOVE.path,
            moves.wait_for_subscription(node.node()),
        )
        .await?;
        if items.iter().any(|i| matches!(i, Item::Garbage)) {
            with_timeout(
                wait,
                topics::CMD_MOVE.path,
                garbage.wait_for_subscription(node.node()),
            )
            .await?;
        }
    }
    if needs_beacons {
        with_timeout(
            wait,
            topics::BEACON.path,
            beacons.wait_for_subscription(node.node()),
        )
        .await?;
    }
    // Let the subscriber side finish matching our writers too.
    tokio::time::sleep(Duration::from_millis(200)).await;
    for item in items {
        match item {
            Item::Beacon(reason, detail) => {
                beacons
                    .async_publish(Beacon {
                        header: kohonav_node::header(""),
                        step: 0,
                        reason,
                        detail,
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("publishing a beacon: {e}"))?;
                log::info!("sent beacon {}", reason_name(reason));
            }
            Item::Move(step, code) => {
                moves
                    .async_publish(Move {
                        header: kohonav_node::header(""),
                        step,
                        r#move: code,
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("publishing a move: {e}"))?;
                log::info!("sent move step {step} code {code}");
            }
            Item::Garbage => {
                garbage
                    .async_publish(Garbage(0xdead_beef))
                    .await
                    .map_err(|e| anyhow::anyhow!("publishing garbage: {e}"))?;
                log::info!("sent 4 undecodable bytes on {}", topics::CMD_MOVE.path);
            }
        }
    }
    tokio::time::sleep(Duration::from_secs_f64(linger)).await;
    drop((beacons, moves, garbage));
    node.shutdown(Duration::from_secs(2)).await;
    Ok(())
}

async fn watch(
    dds: &kohonav_node::DdsConfig,
    count: Option<u64>,
    timeout: Option<f64>,
) -> anyhow::Result<()> {
    let mut node = RosNode::new(dds, "beacon_watch", Parameters::none("beacon_watch"))?;
    // The latched history and any reliable writer, as the nodes listen.
    let sub = kohonav_node::beacons::BeaconReaders::new(&mut node)?;
    let mut shutdown = kohonav_node::shutdown::Shutdown::install()?;
    {
        let mut stream = pin!(sub.stream());
        let deadline = tokio::time::sleep(Duration::from_secs_f64(timeout.unwrap_or(1e9)));
        let mut deadline = pin!(deadline);
        let mut seen = 0u64;
        loop {
            tokio::select! {
                _ = shutdown.recv() => break,
                _ = &mut deadline => break,
                Some(r) = stream.next() => match r {
                    Ok((b, _)) => {
                        let mut out = std::io::stdout().lock();
                        writeln!(out, "BEACON step={} reason={} detail={}", b.step, reason_name(b.reason), b.detail)?;
                        out.flush()?;
                        seen += 1;
                        if count.is_some_and(|c| seen >= c) {
                            break;
                        }
                    }
                    Err(e) => log::warn!("undecodable beacon: {e}"),
                },
            }
        }
    }
    drop(sub);
    node.shutdown(Duration::from_secs(2)).await;
    Ok(())
}

fn main() -> std::process::ExitCode {
    logging::init("kohonav_inject");
    kohonav_protocol::exit::status(run(Cli::parse()))
}

/// Checks everything before DDS, then sends or watches.
fn run(cli: Cli) -> anyhow::Result<()> {
    let dds = cli.dds.resolve()?;
    let rt = kohonav_node::runtime().context("starting the tokio runtime")?;
    match cli.command {
        Command::Send {
            items,
            wait,
            linger,
        } => {
            shell::secs("wait", wait)?;
            shell::secs("linger", linger)?;
            let items = items
                .iter()
                .map(|s| parse_item(s))
                .collect::<anyhow::Result<Vec<_>>>()?;
            rt.block_on(send(&dds, items, wait, linger))
        }
        Command::WatchBeacons { count, timeout } => {
            if let Some(t) = timeout {
                shell::secs("timeout", t)?;
            }
            rt.block_on(watch(&dds, count, timeout))
        }
    }
}
