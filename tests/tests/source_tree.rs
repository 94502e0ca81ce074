//! The shape of the source tree (issue "The graph as data"): no production file over 900
//! lines, so each reads in one sitting. Production lines are a file's lines without its
//! `#[cfg(test)]` module; test files (`tests/`, `benches/`, `examples/`, `fuzz/`) and the
//! vendored crates do not count.

use std::path::{Path, PathBuf};
use std::process::Command;

use kohonav_tests::repo_root;

const MAX_LINES: usize = 900;

/// The Rust files git knows, relative to the repository root.
fn tracked_rust_files(root: &Path) -> Vec<PathBuf> {
    let out = Command::new("git")
        .args(["ls-files", "-z", "--", "*.rs"])
        .current_dir(root)
        .output()
        .expect("git runs");
    assert!(out.status.success(), "git ls-files failed");
    out.stdout
        .split(|&b| b == 0)
        .filter(|p| !p.is_empty())
        .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
        .collect()
}

fn is_production(path: &Path) -> bool {
    let first = path
        .components()
        .next()
        .map(|c| c.as_os_str().to_string_lossy());
    if matches!(first.as_deref(), Some("vendor" | "fuzz" | "tests")) {
        return false;
    }
    !path.components().any(|c| {
        matches!(
            c.as_os_str().to_str(),
            Some("tests" | "benches" | "examples")
        )
    })
}

/// `text`'s lines without the `#[cfg(test)]` items (a `mod tests { ... }` block or a single
/// item), found by brace depth.
fn production_lines(text: &str) -> usize {
    let lines: Vec<&str> = text.lines().collect();
    let (mut count, mut i) = (0, 0);
    while i < lines.len() {
        if lines[i].trim() == "#[cfg(test)]" {
            // Skip the attribute and the item after it, up to its closing brace or `;`.
            let mut depth = 0i64;
            let mut opened = false;
            i += 1;
            while i < lines.len() {
                for ch in lines[i].chars() {
                    match ch {
                        '{' => {
                            depth += 1;
                            opened = true;
                        }
                        '}' => depth -= 1,
                        _ => {}
                    }
                }
                let ends_item =
                    (opened && depth <= 0) || (!opened && lines[i].trim_end().ends_with(';'));
                i += 1;
                if ends_item {
                    break;
                }
            }
            continue;
        }
        count += 1;
        i += 1;
    }
    count
}

#[test]
fn test_modules_do_not_count() {
    let text = "fn a() {}\n#[cfg(test)]\nmod tests {\n    fn b() {\n    }\n}\nfn c() {}\n#[cfg(test)]\nuse x;\n";
    assert_eq!(production_lines(text), 2);
}

#[test]
fn no_production_file_is_over_900_lines() {
    let root = repo_root();
    let mut long: Vec<String> = Vec::new();
    let mut checked = 0;
    for path in tracked_rust_files(&root) {
        if !is_production(&path) {
            continue;
        }
        let Ok(text) = std::fs::read_to_string(root.join(&path)) else {
            continue; // deleted in the work tree
        };
        checked += 1;
        let n = production_lines(&text);
        if n > MAX_LINES {
            long.push(format!("{} ({n} lines)", path.display()));
        }
    }
    assert!(checked > 50, "only {checked} production files found");
    assert!(
        long.is_empty(),
        "production files over {MAX_LINES} lines (split them by concern): {}",
        long.join(", ")
    );
}
