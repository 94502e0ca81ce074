//! `kohonav_recorder`: the ROS 2 node `recorder`. Records the kohonav robot and world topics
//! into a rosbag2-style bag directory (metadata.yaml + `<bagname>_0.mcap`).
//!
//! `kohonav_recorder recover BAGDIR` finishes the bag of a recorder that died: an alias of
//! `kohonav bag recover BAG` (both call `kohonav_bag::recover`).
//!
//! Exit status: 0 when the bag was finished (dropped messages are reported, not an error),
//! 1 on an error (an option's value refused, bag not creatable or writable, DDS set-up
//! failed), 2 on a command line that does not parse, 130 on a second signal while finishing.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use kohonav_node::shell;
use kohonav_recorder::{Args, Config};

const BINARY: &str = "kohonav_recorder";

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
        Err(e) => shell::failed(e),
    }
}

fn main() -> ExitCode {
    let mut argv = std::env::args_os();
    if std::env::args_os().nth(1).is_some_and(|a| a == "recover") {
        argv.next();
        argv.next();
        return recover(argv);
    }
    shell::main(
        BINARY,
        Config::from_args(shell::parse::<Args>(kohonav_node::topics::NODE_RECORDER)),
        kohonav_recorder::run,
    )
}
