#!/usr/bin/env bash
# Every test of kohonav, as CI runs it (.ci/run calls exactly this), from a fresh machine:
# formatting, lints, then the whole workspace's tests in release mode (the 1000-run
# experiment test wants optimised code).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

step() { printf '\n== %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -- -D warnings

step "cargo test (release)"
cargo test --workspace --release
