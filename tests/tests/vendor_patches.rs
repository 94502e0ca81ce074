//! vendor/ is the pristine crates.io sources of rustdds 0.15.1 and ros2-client 0.12.1 with
//! the series vendor/patches/<crate>/*.patch applied (vendor/PATCHES.md), less the
//! directories the copies omit. The .crate files come from cargo's registry cache, where
//! launch_scripts/fetch_pristine.sh puts them (checked against vendor/patches/pristine.sha256);
//! the test needs no network. vendor/ is taken as git tracks it (its files, from the working
//! tree), so build output or other untracked files there do not count.

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use kohonav_tests::{repo_root, scratch_dir};

/// The vendored crates, in the order of the series.
const CRATES: [(&str, &str); 2] = [("rustdds", "0.15.1"), ("ros2-client", "0.12.1")];
/// What the vendor/ copies leave out, at the top of each crate (vendor/PATCHES.md).
const OMITTED: [&str; 5] = [".github", ".gitignore", "examples", "interop", "tests"];

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// The .crate file `file` in cargo's registry cache, checked against its recorded sha256.
fn pristine_crate(file: &str) -> PathBuf {
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").expect("HOME")).join(".cargo"));
    let cache = cargo_home.join("registry").join("cache");
    let path = std::fs::read_dir(&cache)
        .into_iter()
        .flatten()
        .map(|entry| entry.expect("registry cache entry").path().join(file))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "{file} is not in cargo's registry cache ({}): run launch_scripts/fetch_pristine.sh \
                 (it needs crates.io once)",
                cache.display()
            )
        });
    let sums = std::fs::read_to_string(repo_root().join("vendor/patches/pristine.sha256"))
        .expect("vendor/patches/pristine.sha256");
    let expected = sums
        .lines()
        .find_map(|l| l.strip_suffix(&format!("  {file}")))
        .unwrap_or_else(|| panic!("no sha256 of {file} in vendor/patches/pristine.sha256"));
    let actual = run(Command::new("sha256sum").arg(&path));
    assert_eq!(
        actual.split_whitespace().next(),
        Some(expected),
        "{}: not the published {file} (launch_scripts/fetch_pristine.sh)",
        path.display()
    );
    path
}

/// The patch files of a crate, in order.
fn patches(name: &str) -> Vec<PathBuf> {
    let dir = repo_root().join("vendor/patches").join(name);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "patch"))
        .collect();
    files.sort();
    files
}

/// Files under `dir` (relative path -> (executable, contents)), without `dir`'s `.git`.
fn tree(dir: &Path) -> BTreeMap<String, (bool, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, files: &mut BTreeMap<String, (bool, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let meta = std::fs::symlink_metadata(&path).unwrap();
            if meta.is_dir() {
                if dir != root || path.file_name().unwrap() != ".git" {
                    walk(root, &path, files);
                }
            } else {
                assert!(meta.is_file(), "{}: not a file", path.display());
                let rel = path
                    .strip_prefix(root)
                    .unwrap()
                    .to_str()
                    .unwrap()
                    .to_string();
                let exec = meta.permissions().mode() & 0o111 != 0;
                files.insert(rel, (exec, std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut files = BTreeMap::new();
    walk(dir, dir, &mut files);
    files
}

/// The files git tracks under vendor/<name>, as the working tree has them.
fn vendor_tree(name: &str) -> BTreeMap<String, (bool, Vec<u8>)> {
    let root = repo_root();
    let prefix = format!("vendor/{name}/");
    run(Command::new("git")
        .arg("-C")
        .arg(&root)
        .args(["ls-files", "-z", "--"])
        .arg(&prefix))
    .split('\0')
    .filter(|p| !p.is_empty())
    .map(|p| {
        let path = root.join(p);
        let meta =
            std::fs::symlink_metadata(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(meta.is_file(), "{}: not a file", path.display());
        let exec = meta.permissions().mode() & 0o111 != 0;
        let rel = p.strip_prefix(&prefix).unwrap().to_string();
        (rel, (exec, std::fs::read(&path).unwrap()))
    })
    .collect()
}

/// Up to 10 differences between the two trees, one line each.
fn differences(
    patched: &BTreeMap<String, (bool, Vec<u8>)>,
    vendor: &BTreeMap<String, (bool, Vec<u8>)>,
) -> Vec<String> {
    let mut diffs = Vec::new();
    for (path, (exec, data)) in patched {
        match vendor.get(path) {
            None => diffs.push(format!("{path}: only in pristine + patches")),
            Some((_, d)) if d != data => diffs.push(format!("{path}: contents differ")),
            Some((e, _)) if e != exec => diffs.push(format!("{path}: executable bit differs")),
            Some(_) => {}
        }
    }
    for path in vendor.keys().filter(|p| !patched.contains_key(*p)) {
        diffs.push(format!("{path}: only in vendor/"));
    }
    diffs.truncate(10);
    diffs
}

#[test]
fn pristine_sources_with_the_patches_are_vendor() {
    let dir = scratch_dir("vendor_patches");
    let mut numbers = Vec::new();
    for (name, version) in CRATES {
        let krate = pristine_crate(&format!("{name}-{version}.crate"));
        run(Command::new("tar")
            .arg("xzf")
            .arg(&krate)
            .arg("-C")
            .arg(&dir));
        let src = dir.join(format!("{name}-{version}"));
        // A repository of its own, so that git apply takes the paths relative to it.
        run(Command::new("git").args(["init", "-q"]).current_dir(&src));
        let series = patches(name);
        assert!(!series.is_empty(), "no patches in vendor/patches/{name}");
        for patch in &series {
            run(Command::new("git")
                .args(["apply", "--whitespace=nowarn"])
                .arg(patch)
                .current_dir(&src));
            let file = patch.file_name().unwrap().to_str().unwrap();
            numbers.push(file[..4].parse::<usize>().expect("NNNN-*.patch"));
        }
        for omitted in OMITTED {
            let path = src.join(omitted);
            assert!(path.exists(), "{name} {version} has no {omitted}");
            if path.is_dir() {
                std::fs::remove_dir_all(&path).unwrap();
            } else {
                std::fs::remove_file(&path).unwrap();
            }
        }
        let patched = tree(&src);
        let vendor = vendor_tree(name);
        assert!(
            vendor.contains_key("Cargo.toml"),
            "vendor/{name}: no Cargo.toml"
        );
        let diffs = differences(&patched, &vendor);
        assert!(
            diffs.is_empty(),
            "{name} {version} + vendor/patches/{name}/*.patch is not vendor/{name} (first \
             differences):\n{}",
            diffs.join("\n")
        );
    }
    // One series, numbered 1..n across the crates, as vendor/PATCHES.md numbers its entries.
    let expected: Vec<usize> = (1..=numbers.len()).collect();
    assert_eq!(numbers, expected, "patch file numbers");
    let doc = std::fs::read_to_string(repo_root().join("vendor/PATCHES.md")).unwrap();
    let entries: Vec<usize> = doc
        .lines()
        .filter_map(|l| l.strip_prefix("### "))
        .map(|l| {
            l.split('.')
                .next()
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("PATCHES.md entry without a number: {l}"))
        })
        .collect();
    assert_eq!(entries, expected, "vendor/PATCHES.md entries");
}
