//! What the kohonav ROS 2 nodes share (docs/protocol.md is the contract):
//!
//! * [`dds`]: the DDS context (loopback-only unless `--network`), a node with its spinner
//!   ([`RosNode`]) and its clean teardown, typed publishers and subscriptions for
//!   [`kohonav_msgs::RosMessage`] types.
//! * [`options`]: the DDS options every node takes ([`DdsArgs`] → [`DdsConfig`]), and
//!   [`names`]: the domain id and the [`Namespace`]; both pure.
//! * [`discovery`]: `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS`, as rcl reads them.
//! * [`topics`]: the protocol's topic table (from [`kohonav_protocol`]).
//! * [`qos`]: the two QoS profiles (step topics, latched topics) as DDS profiles.
//! * [`steps`]: the step window (stale / far-future) every node applies to incoming messages.
//! * [`driver`]: the driver side of lockstep (which step is out, which move answers it, when
//!   to re-send), shared by the simulator and the replay.
//! * [`RenewingPublisher`]: a reliable publisher that renews its writer when a killed peer
//!   stops acknowledging, instead of stalling until the peer's lease ends.
//! * [`Warnings`]: counted, rate-limited warnings for dropped or bad messages.
//! * [`shutdown`]: SIGINT / SIGTERM as a future.
//! * [`convert`]: sim_world values ⇄ kohonav_msgs messages (from [`kohonav_protocol`]).
//! * [`logging`]: a tiny stderr logger for the `log` records of the nodes, ros2-client and
//!   rustdds; [`rosout`]: the nodes' own records on `/rosout`, as rcl publishes them.
//! * [`beacons`]: the two beacon readers (latched history, any reliable writer) as one stream.
//! * [`qos_watch`]: a warning, like rclpy's, for a peer whose QoS cannot match the node's;
//!   [`peers`]: a warning when a topic the node needs has no peer at all.
//! * [`fsutil::atomic_write`]: write-fsync-rename-fsync for state and summary files
//!   (kohonav_bag's, re-exported).
//! * [`params`]: every option of a node as a described, read-only ROS parameter, derived from
//!   its clap argument (no DDS); [`param_services`]: the parameter services that serve them.
//! * [`shell`]: what every node does around its own loop (the command line with its
//!   `--ros-args`, start-up, signals, exit status, stop reasons, the summary, the shared
//!   option checks).
//! * [`ros_args`]: `--ros-args` as rcl reads them (remaps, parameters, parameter files, log
//!   level, enclave), pure.

pub mod beacons;
pub mod dds;
pub mod discovery;
pub mod driver;
mod error;
pub mod fsutil;
pub mod logging;
pub mod names;
pub mod options;
pub mod param_services;
pub mod params;
pub mod peers;
pub mod qos;
pub mod qos_watch;
mod renewing;
pub mod ros_args;
pub mod rosout;
pub mod security;
pub mod shell;
pub mod shutdown;
pub mod steps;
pub mod topics;
mod warnings;

pub use kohonav_protocol::convert;

pub use dds::{RosNode, loopback_context, secured_context};
pub use error::{Error, Result};
pub use names::{Namespace, parse_domain};
pub use options::{DdsArgs, DdsConfig};
pub use params::Parameters;
pub use renewing::RenewingPublisher;
pub use warnings::{WarnTotals, Warnings};

use kohonav_msgs::builtin_interfaces::Time;
use kohonav_msgs::std_msgs::Header;

/// `f` of each item of `items`, or the first error: the endpoints of a topic array (the
/// sensors) as an array of the same length.
pub(crate) fn try_map<T, U, E, const N: usize>(
    items: &[T; N],
    f: impl FnMut(&T) -> std::result::Result<U, E>,
) -> std::result::Result<[U; N], E> {
    let made = items
        .iter()
        .map(f)
        .collect::<std::result::Result<Vec<U>, E>>()?;
    // N items in, N out.
    Ok(made
        .try_into()
        .unwrap_or_else(|_| unreachable!("one result per item")))
}

/// The system clock as a ROS time stamp.
pub fn now() -> Time {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A header stamped with the system clock now.
pub fn header(frame_id: impl Into<String>) -> Header {
    Header::new(now(), frame_id)
}

/// The tokio runtime a node runs on: two worker threads (rustdds runs its own event-loop
/// thread besides). `KOHONAV_RUNTIME=current` gives a single-thread runtime instead; on the
/// 2-core test machine it stepped the lockstep loop no faster (see the report).
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    limit_malloc_arenas();
    match std::env::var("KOHONAV_RUNTIME").as_deref() {
        Ok("current") => tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build(),
        _ => tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build(),
    }
}

/// Caps glibc malloc at two arenas (unless `MALLOC_ARENA_MAX` is set). Call before threads
/// start. Why: a rustdds reliable writer frees acknowledged samples only every 6 s, so a
/// node's heap is a sawtooth (heaptrack, simulator at ~2700 steps/s: 5 to 38 MB and back,
/// no trend over 148 s). With glibc's default of up to 8 arenas per core, each thread's
/// arena keeps its own high-water mark and resident memory crept up for minutes (3-minute
/// soak: simulator 31.9 -> 50.4 -> 67.8 MiB); with two arenas it levels off after about
/// a minute (62.3 MiB from 60 s to 180 s).
pub fn limit_malloc_arenas() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
        // SAFETY: mallopt only sets an allocator parameter; M_ARENA_MAX takes effect for
        // arenas created later.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 2);
        }
    }
}

/// How long a node waits for `--wait-for-subscribers` before it starts anyway (and warns).
pub const SUBSCRIBER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// Waits until `counts` (for each of a node's writers: its matched subscriptions, and how many
/// it waits for) are all reached, up to [`SUBSCRIBER_WAIT`]: whether they got there. A recorded
/// run needs it when peers match late (under load; a secured participant authenticates with
/// each peer first, about a second): the step topics are volatile, so what a reader misses
/// before it matches is gone. `peers` goes on checking meanwhile, so a peer that never comes
/// is said within [`peers::WARN_AFTER`], not only after the wait.
pub async fn wait_for_subscribers(
    counts: impl Fn() -> Vec<(usize, usize)>,
    node: &RosNode,
    peers: &mut peers::PeerWatch,
) -> bool {
    let start = std::time::Instant::now();
    loop {
        if counts().iter().all(|&(have, want)| have >= want) {
            return true;
        }
        peers.check(node.node());
        if start.elapsed() >= SUBSCRIBER_WAIT {
            return false;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
}
