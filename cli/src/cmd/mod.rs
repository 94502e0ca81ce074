//! The commands of the `kohonav` binary, one module each (`main.rs` parses the command line
//! and dispatches), and the helpers they share.

pub mod args;
pub mod bag;
pub mod diagnose;
pub mod experiment;
pub mod launch;
pub mod network;
pub mod robustness;
pub mod run;
pub mod security;
pub mod study;
pub mod sweep;
pub mod world;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

pub fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {per_sec} eta {eta}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

pub fn write_file(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
