//! `kohonav_recorder`: the ROS 2 node `recorder`. Records the kohonav robot and world topics
//! into a rosbag2-style bag directory (metadata.yaml + `<bagname>_0.mcap`).
//!
//! `kohonav_recorder recover BAGDIR` finishes the bag of a recorder that died: an alias of
//! `kohonav bag recover BAG` (both call `kohonav_bag::recover`).
//!
//! Exit status: 0 when the bag was finished (dropped messages are reported, not an error),
//! 1 on an error (bag not creatable or writable, DDS set-up failed), 2 on bad arguments,
//! 130 on a second signal while finishing.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{ArgAction, Parser};
use kohonav_node::DdsArgs;
use kohonav_recorder::{Config, bag::BagOptions};

#[derive(Parser, Debug)]
#[command(name = "kohonav_recorder", version, about)]
struct Args {
    #[command(flatten)]
    dds: DdsArgs,
    /// Bag directory to create (may exist if empty).
    #[arg(long, value_name = "BAGDIR")]
    out: PathBuf,
    /// Topics to record, without namespace (default: every topic of docs/protocol.md).
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    topics: Option<Vec<String>>,
    /// Stop after a halting beacon (MISSION_COMPLETE, STUCK, OPERATOR_HALT, FAULT).
    #[arg(long, default_value_t = true, action = ArgAction::Set, value_name = "BOOL")]
    stop_on_halt: bool,
    /// After a halting beacon, stop once no message has arrived for this many seconds (at
    /// most 10 s after the beacon).
    #[arg(long, default_value_t = 0.5, value_name = "SECONDS")]
    halt_drain: f64,
    /// Target uncompressed size of an MCAP chunk (a crash loses at most the open chunk).
    #[arg(long, default_value_t = 1 << 20, value_name = "BYTES")]
    chunk_size: u64,
    /// Close and flush the open chunk after this long.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    flush_interval: f64,
    /// zstd level of the chunks (0: zstd's default).
    #[arg(long, default_value_t = 0)]
    zstd_level: u32,
    /// Capacity of the receive → writer queue, in messages.
    #[arg(long, default_value_t = 100_000)]
    queue_messages: usize,
    /// Capacity of the receive → writer queue, in MiB.
    #[arg(long, default_value_t = 256)]
    queue_mib: usize,
}

fn seconds(s: f64, what: &str) -> Result<Duration, String> {
    Duration::try_from_secs_f64(s)
        .map_err(|_| format!("--{what}: {s} is not a duration in seconds"))
}

/// `kohonav_recorder recover BAGDIR`: finishes the bag of a recorder that died (an alias of
/// `kohonav bag recover`).
#[derive(Parser, Debug)]
#[command(
    name = "kohonav_recorder recover",
    about = "Rewrites the bag of a recorder that died (kill -9, power loss) into a complete bag: \
             keeps every message of every complete chunk, drops the incomplete trailing one, \
             writes summary, index and metadata.yaml. A complete bag is left as it is."
)]
struct RecoverArgs {
    /// The bag directory (metadata.yaml, if any, and one .mcap file).
    bagdir: PathBuf,
    /// Also print the result as JSON on stdout.
    #[arg(long)]
    json: bool,
}

fn recover(args: impl Iterator<Item = std::ffi::OsString>) -> ExitCode {
    let args =
        RecoverArgs::parse_from(std::iter::once("kohonav_recorder recover".into()).chain(args));
    match kohonav_bag::recover::recover(&args.bagdir) {
        Ok(r) => {
            eprint!("{}", r.text());
            if args.json {
                println!("{}", r.json());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kohonav_recorder recover: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let mut argv = std::env::args_os();
    if std::env::args_os().nth(1).is_some_and(|a| a == "recover") {
        argv.next();
        argv.next();
        return recover(argv);
    }
    let args = Args::parse();
    kohonav_node::logging::init("recorder");
    let durations = seconds(args.halt_drain, "halt-drain")
        .and_then(|d| Ok((d, seconds(args.flush_interval, "flush-interval")?)));
    let (halt_drain, flush_interval) = match durations {
        Ok(d) => d,
        Err(e) => {
            eprintln!("kohonav_recorder: error: {e}");
            return ExitCode::from(2);
        }
    };
    let dds = match args.dds.resolve() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("kohonav_recorder: error: {e}");
            return ExitCode::from(2);
        }
    };
    let config = Config {
        dds,
        out: args.out,
        topics: args.topics,
        stop_on_halt: args.stop_on_halt,
        halt_drain,
        queue_messages: args.queue_messages,
        queue_bytes: args.queue_mib.saturating_mul(1 << 20),
        bag: BagOptions {
            chunk_size: args.chunk_size,
            compression_level: args.zstd_level,
            flush_interval,
            ..BagOptions::default()
        },
    };
    match kohonav_recorder::run(config) {
        Ok(report) => {
            eprint!("{}", report.text());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kohonav_recorder: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
