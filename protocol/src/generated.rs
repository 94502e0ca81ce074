//! Text the code writes into the source tree (docs tables, `protocol/graph.json`): checked by
//! the tests, rewritten with `KOHONAV_WRITE_DOCS=1`. One mechanism for every generated piece.

use std::path::Path;

/// The repository root (this crate sits one level below it).
pub fn repo_root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn write_requested() -> bool {
    std::env::var_os("KOHONAV_WRITE_DOCS").is_some_and(|v| v == "1")
}

/// Checks that `file` (relative to the repository root) holds `text` between the lines
/// `start` and `end` (markers such as `<!-- topics -->\n` ... `<!-- /topics -->`); with
/// `KOHONAV_WRITE_DOCS=1` it writes it there instead. `what` names the piece in the error.
pub fn check_region(
    file: &str,
    start: &str,
    end: &str,
    text: &str,
    what: &str,
) -> Result<(), String> {
    let path = repo_root().join(file);
    let old = std::fs::read_to_string(&path).map_err(|e| format!("{file}: {e}"))?;
    let (Some(a), Some(b)) = (old.find(start), old.find(end)) else {
        return Err(format!("{file}: no {start:?} ... {end:?}"));
    };
    let a = a + start.len();
    if old.get(a..b) == Some(text) {
        return Ok(());
    }
    if write_requested() {
        let new = format!("{}{text}{}", &old[..a], &old[b..]);
        return std::fs::write(&path, new).map_err(|e| format!("{file}: {e}"));
    }
    Err(format!(
        "{file}: {what} is out of date (KOHONAV_WRITE_DOCS=1 rewrites it):\n{text}"
    ))
}

/// Checks that `file` (relative to the repository root) is exactly `text`; with
/// `KOHONAV_WRITE_DOCS=1` it writes it instead.
pub fn check_file(file: &str, text: &str) -> Result<(), String> {
    let path = repo_root().join(file);
    if std::fs::read_to_string(&path).ok().as_deref() == Some(text) {
        return Ok(());
    }
    if write_requested() {
        return std::fs::write(&path, text).map_err(|e| format!("{file}: {e}"));
    }
    Err(format!(
        "{file} is out of date (KOHONAV_WRITE_DOCS=1 rewrites it)"
    ))
}
