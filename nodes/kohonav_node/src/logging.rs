//! A tiny stderr logger for the `log` facade.
//!
//! * `KOHONAV_LOG` (error|warn|info|debug|trace|off, default `info`): the level of kohonav's own
//!   records (targets starting with `kohonav`).
//! * `KOHONAV_DDS_LOG` (default `error`): the level of everything else, i.e. ros2-client and
//!   rustdds, whose warnings at start-up and shutdown are harmless noise (oversized discovery
//!   datagrams, broken pipes).
//! * `--ros-args --log-level LEVEL` ([`set_level`]) sets the level of kohonav's own records
//!   instead of `KOHONAV_LOG`.
//!
//! kohonav's own records also go to `/rosout` while a node is up ([`crate::rosout`]).

use std::io::Write;
use std::sync::OnceLock;
use std::time::Instant;

use log::{LevelFilter, Log, Metadata, Record};

struct StderrLogger {
    node: &'static str,
    own: LevelFilter,
    others: LevelFilter,
    start: Instant,
}

impl StderrLogger {
    fn level_for(&self, target: &str) -> LevelFilter {
        if target.starts_with("kohonav") {
            self.own
        } else {
            self.others
        }
    }
}

impl Log for StderrLogger {
    fn enabled(&self, m: &Metadata) -> bool {
        m.level() <= self.level_for(m.target())
    }

    fn log(&self, r: &Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let t = self.start.elapsed().as_secs_f64();
        let level = r.level().as_str().to_ascii_lowercase();
        let own = r.target().starts_with("kohonav");
        if own {
            crate::rosout::forward(r);
        }
        let line = if own {
            format!("{} {t:8.3} {level}: {}\n", self.node, r.args())
        } else {
            format!(
                "{} {t:8.3} {level} [{}]: {}\n",
                self.node,
                r.target(),
                r.args()
            )
        };
        // One write per line so lines of concurrent threads do not interleave.
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }

    fn flush(&self) {}
}

fn level_from_env(var: &str, default: LevelFilter) -> LevelFilter {
    std::env::var(var)
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

static LEVEL: OnceLock<LevelFilter> = OnceLock::new();

/// The level of kohonav's own records, from `--log-level` (it wins over `KOHONAV_LOG`). Call it
/// before [`init`]; the first call counts.
pub fn set_level(level: LevelFilter) {
    let _ = LEVEL.set(level);
}

/// Installs the logger once per process (later calls do nothing); every line starts with `node`.
pub fn init(node: &'static str) {
    let own = LEVEL
        .get()
        .copied()
        .unwrap_or_else(|| level_from_env("KOHONAV_LOG", LevelFilter::Info));
    let others = level_from_env("KOHONAV_DDS_LOG", LevelFilter::Error);
    let logger = Box::leak(Box::new(StderrLogger {
        node,
        own,
        others,
        start: Instant::now(),
    }));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(own.max(others));
    }
}
