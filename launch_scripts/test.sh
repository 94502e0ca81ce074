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

# Each step says how much disk is left: a build that runs out of it fails deep inside rustc or the
# linker ("Bus error", "No space left on device"), and this line shows where the space went.
step() { printf '\n== %s  [disk free: %s]\n' "$*" "$(df -h --output=avail . | tail -1 | tr -d ' ')"; }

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

# -- vendored crates (vendor/PATCHES.md): set-up needs crates.io --------------------------
step "vendored crates: pristine sources, dev-dependencies, unit test builds"
launch_scripts/fetch_pristine.sh
vendor_target="$PWD/target/vendor"
# ros2-client's tests build against vendor/rustdds (patch 21 needs patch 2, patch 23 patch 16) in a copy that is
# its own workspace, so the Cargo.lock that this changes is the copy's, not vendor/'s.
ros2_copy="$vendor_target/ros2-client-src"
rm -rf "$ros2_copy" && mkdir -p "$ros2_copy" && cp -a vendor/ros2-client/. "$ros2_copy/"
printf '\n[workspace]\n' >>"$ros2_copy/Cargo.toml"
ros2_patch=(--config "patch.crates-io.rustdds.path=\"$PWD/vendor/rustdds\"")
cargo fetch --manifest-path vendor/rustdds/Cargo.toml
cargo update --quiet --manifest-path "$ros2_copy/Cargo.toml" "${ros2_patch[@]}" -p rustdds
cargo fetch --manifest-path "$ros2_copy/Cargo.toml" "${ros2_patch[@]}"
rustdds_test=(cargo test --release --offline --manifest-path vendor/rustdds/Cargo.toml
    --target-dir "$vendor_target" --features security --lib)
ros2_test=(cargo test --release --offline --manifest-path "$ros2_copy/Cargo.toml"
    "${ros2_patch[@]}" --target-dir "$vendor_target" --features kilted,security --lib)
"${rustdds_test[@]}" --no-run
"${ros2_test[@]}" --no-run

step "vendored crates' unit tests (the patches' and rustdds's qos, sedp, discdb), in the namespace"
launch_scripts/netns.sh "${rustdds_test[@]}" -- qos sedp discdb event_loops \
    a_participant_does_not_match every_matched_remote an_encrypted_payload an_unregistered \
    creating_an_endpoint an_sedp_sample a_heartbeat_response_delay a_dropped_participant \
    udpl_multicast_leaves
launch_scripts/netns.sh "${ros2_test[@]}"
# -- end of vendored crates --------------------------------------------------------------

step "cargo test (release), in a loopback-only network namespace"
launch_scripts/netns.sh cargo test --workspace --release --offline --no-fail-fast

step "all green in $((SECONDS / 60)) min $((SECONDS % 60)) s"
