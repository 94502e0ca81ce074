//! Each package colcon builds alone (colcon-ros-cargo: `cargo build --manifest-path
//! PKG/Cargo.toml`) gets, on every dependency, the features `cargo build --workspace` gives
//! it; otherwise that dependency and all above it are built once more for that package, and
//! `colcon build` costs a multiple of the cargo build (workspace_hack/Cargo.toml says why and
//! how). A dependency update that breaks this fails here, naming the crate and the features to
//! pin in workspace_hack. No DDS; `cargo tree --offline`.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use kohonav_tests::repo_root;

/// The ament_cargo packages: each top-level or nodes/ directory whose package.xml has build
/// type ament_cargo.
fn ament_cargo_packages() -> Vec<String> {
    let root = repo_root();
    let dirs = |d: &std::path::Path| -> Vec<std::path::PathBuf> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_dir())
            .collect()
    };
    let mut found = Vec::new();
    for dir in dirs(&root).into_iter().chain(dirs(&root.join("nodes"))) {
        let Ok(text) = std::fs::read_to_string(dir.join("package.xml")) else {
            continue;
        };
        if text.contains("<build_type>ament_cargo</build_type>") {
            let name = text
                .split("<name>")
                .nth(1)
                .and_then(|s| s.split("</name>").next())
                .unwrap_or_else(|| panic!("{}: no <name>", dir.display()));
            found.push(name.to_string());
        }
    }
    found.sort();
    found
}

/// `cargo tree` of `selection`: each crate (name and version) with its enabled features.
fn features(selection: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let out = Command::new(env!("CARGO"))
        .current_dir(repo_root())
        .args([
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal,build",
            "--prefix",
            "none",
        ])
        .args(["-f", "{p}|{f}"])
        .args(selection)
        .output()
        .expect("running cargo tree");
    assert!(
        out.status.success(),
        "cargo tree {selection:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let line = line.trim_end_matches(" (*)");
        let Some((pkg, feats)) = line.split_once('|') else {
            continue;
        };
        // "name vX.Y.Z (path)" → "name vX.Y.Z"
        let id: String = pkg.split_whitespace().take(2).collect::<Vec<_>>().join(" ");
        map.entry(id).or_default().extend(
            feats
                .split(',')
                .filter(|f| !f.is_empty())
                .map(str::to_string),
        );
    }
    map
}

#[test]
fn every_colcon_package_builds_its_dependencies_with_the_workspace_features() {
    let packages = ament_cargo_packages();
    assert!(
        packages.len() >= 5,
        "the ament_cargo packages: {packages:?}"
    );
    let workspace = features(&["--workspace"]);
    let mut differ = Vec::new();
    for pkg in &packages {
        for (krate, feats) in features(&["-p", pkg]) {
            let ws = workspace
                .get(&krate)
                .unwrap_or_else(|| panic!("{krate} of {pkg} is not in the workspace's tree"));
            if ws != &feats {
                let missing: Vec<&String> = ws.difference(&feats).collect();
                differ.push(format!("{pkg}: {krate} lacks {missing:?}"));
            }
        }
    }
    assert!(
        differ.is_empty(),
        "packages whose dependencies differ from the workspace build's (pin these features in \
         workspace_hack/Cargo.toml):\n{}",
        differ.join("\n")
    );
}
