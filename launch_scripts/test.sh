#!/usr/bin/env bash
# Every test of kohonav, as CI runs it (.ci/run calls exactly this), from a fresh machine:
#  1. the pinned ROS 2 venv with kohonav_msgs built into it (rclpy peers, MCAP readers), and
#     the system libraries the build links (OpenSSL, for DDS Security);
#  2. formatting, lints, and the module graph (no import cycle in any crate);
#  3. a release build of every crate, target and test, and of the fuzz targets (needs crates.io);
#  4. all tests, inside a network namespace with only loopback: every DDS participant a test
#     starts can reach nothing but this machine.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

step() { printf '\n== %s\n' "$*"; }

step "ROS 2 venv (launch_scripts/setup_ros.sh)"
launch_scripts/setup_ros.sh

step "system libraries (launch_scripts/setup_system.sh)"
launch_scripts/setup_system.sh

step "cargo fmt --check"
cargo fmt --all -- --check

step "module graph: no import cycle in any crate (tools/modgraph.py)"
python3 tools/modgraph.py --quiet

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -- -D warnings

step "build (release): binaries and tests"
cargo build --workspace --release --bins
cargo test --workspace --release --no-run

step "fuzz targets build (fuzz/, plain build; the long runs are cargo fuzz run, see README)"
cargo build --manifest-path fuzz/Cargo.toml --release --bins

step "cargo test (release), in a loopback-only network namespace"
launch_scripts/netns.sh cargo test --workspace --release --offline --no-fail-fast
