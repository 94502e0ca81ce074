#!/usr/bin/env bash
# Kill the controller with SIGKILL in the middle of a long lockstep run, restart it with
# --resume, and print the simulator's progress: shows whether the run goes on or stalls behind
# the dead controller's readers (README, Faults). Runs in a loopback-only network namespace.
#
#   launch_scripts/kill_controller_demo.sh [--watch SECONDS] [--domain N]
#
# Needs the release binaries (cargo build --release --workspace). Logs in target/kill-demo/.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
watch=30
domain=141
while [[ $# -gt 0 ]]; do
    case "$1" in
        --watch) watch="$2"; shift 2 ;;
        --domain) domain="$2"; shift 2 ;;
        *) echo "usage: $0 [--watch SECONDS] [--domain N]" >&2; exit 2 ;;
    esac
done

if [[ "${KOHONAV_NETNS:-}" != 1 ]]; then
    exec "$here/netns.sh" "$0" --watch "$watch" --domain "$domain"
fi

bin="$root/target/release"
out="$root/target/kill-demo"
rm -rf "$out"
mkdir -p "$out"
pids=()
cleanup() { kill -9 "${pids[@]}" 2>/dev/null || true; }
trap cleanup EXIT

"$bin/kohonav_simulator" --domain "$domain" --lockstep --seed 1 --size 300 --targets 300 \
    --progress-interval 1 --summary "$out/simulator.json" >"$out/simulator.log" 2>&1 &
sim=$!
pids+=("$sim")
ctl=(--domain "$domain" --policy kohonen --seed 1 --stuck-steps 0 --state "$out/state.bin" --save-every 1000)
"$bin/kohonav_controller" "${ctl[@]}" >"$out/controller1.log" 2>&1 &
c1=$!
pids+=("$c1")
sleep 4
kill -9 "$c1"
wait "$c1" 2>/dev/null || true
echo "kill_controller_demo: controller killed with SIGKILL at $(date +%T.%N | cut -c1-12)"
sleep 0.5
"$bin/kohonav_controller" "${ctl[@]}" --resume --summary "$out/controller2.json" \
    >"$out/controller2.log" 2>&1 &
c2=$!
pids+=("$c2")
sleep "$watch"
kill -INT "$sim"
wait "$sim" || true
kill -INT "$c2"
wait "$c2" || true
grep -E "progress|publisher_renewed|stopped" "$out/simulator.log" | cut -c1-160
