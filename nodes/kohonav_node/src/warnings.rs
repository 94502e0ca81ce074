use std::collections::BTreeMap;
use std::fmt::Display;
use std::time::{Duration, Instant};

/// Totals per kind, sorted by kind (serialises as a JSON object).
pub type WarnTotals = BTreeMap<&'static str, u64>;

#[derive(Debug)]
struct Entry {
    kind: &'static str,
    total: u64,
    /// Occurrences since the last logged one that were not logged.
    suppressed: u64,
    last_logged: Option<Instant>,
}

/// Counted, rate-limited warnings for dropped or bad messages: every occurrence is counted per
/// kind; at most one line per kind per interval (1 s) is logged, carrying how many were
/// suppressed since the previous line. Kinds are static strings (`"stale_move"`, ...); a
/// handful per node, so a linear scan beats hashing. The detail is only formatted when it is
/// logged.
#[derive(Debug)]
pub struct Warnings {
    entries: Vec<Entry>,
    interval: Duration,
    /// Prefix of every logged line (the node's fully qualified name, e.g. `/r3/simulator`).
    prefix: String,
}

impl Default for Warnings {
    fn default() -> Self {
        Warnings::new("")
    }
}

impl Warnings {
    pub fn new(prefix: impl Into<String>) -> Warnings {
        Warnings::with_interval(prefix, Duration::from_secs(1))
    }

    pub fn with_interval(prefix: impl Into<String>, interval: Duration) -> Warnings {
        Warnings {
            entries: Vec::new(),
            interval,
            prefix: prefix.into(),
        }
    }

    /// What every line starts with: the node's name.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Prefixes the lines from now on with `prefix` (the node's name once it has one).
    pub fn set_prefix(&mut self, prefix: impl Into<String>) {
        self.prefix = prefix.into();
    }

    fn entry(&mut self, kind: &'static str) -> &mut Entry {
        let i = self.index(kind);
        &mut self.entries[i]
    }

    fn index(&mut self, kind: &'static str) -> usize {
        match self.entries.iter().position(|e| e.kind == kind) {
            Some(i) => i,
            None => {
                self.entries.push(Entry {
                    kind,
                    total: 0,
                    suppressed: 0,
                    last_logged: None,
                });
                self.entries.len() - 1
            }
        }
    }

    /// Counts one `kind` and logs it unless a line of this kind went out less than the interval
    /// ago. Returns whether it logged.
    pub fn warn(&mut self, kind: &'static str, detail: impl Display) -> bool {
        let now = Instant::now();
        let interval = self.interval;
        let i = self.index(kind);
        let (prefix, e) = (&self.prefix, &mut self.entries[i]);
        e.total += 1;
        let due = e
            .last_logged
            .is_none_or(|t| now.duration_since(t) >= interval);
        if !due {
            e.suppressed += 1;
            return false;
        }
        let sep = if prefix.is_empty() { "" } else { ": " };
        if e.suppressed > 0 {
            log::warn!(
                "{prefix}{sep}{kind}: {detail} ({} more suppressed; {} in all)",
                e.suppressed,
                e.total
            );
        } else {
            log::warn!("{prefix}{sep}{kind}: {detail}");
        }
        e.suppressed = 0;
        e.last_logged = Some(now);
        true
    }

    /// Counts one `kind` without logging (expected events worth a number, e.g. duplicates).
    pub fn count(&mut self, kind: &'static str) {
        self.entry(kind).total += 1;
    }

    pub fn total(&self, kind: &str) -> u64 {
        self.entries
            .iter()
            .find(|e| e.kind == kind)
            .map_or(0, |e| e.total)
    }

    /// Every kind seen, with its count.
    pub fn totals(&self) -> WarnTotals {
        self.entries.iter().map(|e| (e.kind, e.total)).collect()
    }

    /// All occurrences of all kinds.
    pub fn sum(&self) -> u64 {
        self.entries.iter().map(|e| e.total).sum()
    }

    /// Logs one line per kind whose last occurrences were suppressed (call at exit).
    pub fn flush(&mut self) {
        let prefix = &self.prefix;
        let sep = if prefix.is_empty() { "" } else { ": " };
        for e in &mut self.entries {
            if e.suppressed > 0 {
                log::warn!(
                    "{prefix}{sep}{}: {} more suppressed; {} in all",
                    e.kind,
                    e.suppressed,
                    e.total
                );
                e.suppressed = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_everything_logs_once_per_interval() {
        let mut w = Warnings::with_interval("t", Duration::from_millis(50));
        assert!(w.warn("stale", 1));
        assert!(!w.warn("stale", 2));
        assert!(!w.warn("stale", 3));
        assert!(w.warn("bad", "x"), "kinds are limited separately");
        w.count("dup");
        assert_eq!(w.total("stale"), 3);
        assert_eq!(w.total("dup"), 1);
        assert_eq!(w.total("never"), 0);
        assert_eq!(w.sum(), 5);
        std::thread::sleep(Duration::from_millis(60));
        assert!(w.warn("stale", 4));
        let t = w.totals();
        assert_eq!(t.get("stale"), Some(&4));
        assert_eq!(
            t.keys().copied().collect::<Vec<_>>(),
            ["bad", "dup", "stale"]
        );
        w.flush();
    }
}
