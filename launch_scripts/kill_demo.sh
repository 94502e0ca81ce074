#!/usr/bin/env bash
# Kill a node with SIGKILL in the middle of a long lockstep run and print the simulator's
# progress: shows whether the run goes on or stalls behind the dead node's readers (README,
# Faults). Runs in a loopback-only network namespace.
#
#   launch_scripts/kill_demo.sh [--kill controller|recorder] [--watch SECONDS] [--domain N]
#
# --kill controller (default): the controller is killed and restarted with --resume.
# --kill recorder: a recorder runs beside the stack and is killed (not restarted).
#
# Needs the release binaries (cargo build --release --workspace). Logs in target/kill-demo/.
# The simulator (and, with --kill recorder, the controller) start from launch/train.launch.yaml.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
watch=30
domain=141
victim=controller
while [[ $# -gt 0 ]]; do
    case "$1" in
        --watch) watch="$2"; shift 2 ;;
        --domain) domain="$2"; shift 2 ;;
        --kill) victim="$2"; shift 2 ;;
        *) echo "usage: $0 [--kill controller|recorder] [--watch SECONDS] [--domain N]" >&2; exit 2 ;;
    esac
done
case "$victim" in
    controller | recorder) ;;
    *) echo "$0: --kill takes controller or recorder, not '$victim'" >&2; exit 2 ;;
esac

if [[ "${KOHONAV_NETNS:-}" != 1 ]]; then
    exec "$here/netns.sh" "$0" --kill "$victim" --watch "$watch" --domain "$domain"
fi

bin="${CARGO_TARGET_DIR:-$root/target}/release"
out="$root/target/kill-demo"
rm -rf "$out"
mkdir -p "$out"
pids=()
cleanup() { kill -9 "${pids[@]}" 2>/dev/null || true; }
trap cleanup EXIT

# The nodes that stay up come from launch/train.launch.yaml (a long, sparse lockstep world, no
# STUCK halt); the victim is started here, outside the launcher, because the launcher ends the
# run when one of its nodes dies, and this demo is about the run going on.
launch=("$bin/kohonav" launch "$root/launch/train.launch.yaml" domain:="$domain" run_dir:="$out"
    seed:=1 size:=300 targets:=300 stuck_steps:=0 --log-dir "$out" --bin-dir "$bin")
if [[ "$victim" == controller ]]; then
    "${launch[@]}" --nodes simulator 2>"$out/launch.log" &
    stack=$!
    ctl=(--domain "$domain" --policy kohonen --seed 1 --stuck-steps 0 --state "$out/state.bin" --save-every 1000)
    "$bin/kohonav_controller" "${ctl[@]}" --summary "$out/controller1.json" >"$out/controller1.log" 2>&1 &
    c1=$!
    pids+=("$c1")
else
    "${launch[@]}" --nodes controller,simulator 2>"$out/launch.log" &
    stack=$!
    "$bin/kohonav_recorder" --domain "$domain" --out "$out/bag" >"$out/recorder.log" 2>&1 &
    rec=$!
    pids+=("$rec")
fi
pids+=("$stack")
sleep 4
if [[ "$victim" == controller ]]; then
    kill -9 "$c1"
    wait "$c1" 2>/dev/null || true
    echo "kill_demo: controller killed with SIGKILL at $(date +%T.%N | cut -c1-12)"
    sleep 0.5
    "$bin/kohonav_controller" "${ctl[@]}" --resume --summary "$out/controller2.json" \
        >"$out/controller2.log" 2>&1 &
    c1=$!
    pids+=("$c1")
else
    kill -9 "$rec"
    wait "$rec" 2>/dev/null || true
    echo "kill_demo: recorder killed with SIGKILL at $(date +%T.%N | cut -c1-12)"
fi
sleep "$watch"
# The launcher stops its nodes in order (the simulator first) and reports their exits.
kill -INT "$stack"
wait "$stack" || true
if [[ "$victim" == controller ]]; then
    kill -INT "$c1"
    wait "$c1" || true
fi
cat "$out/launch.log"
grep -E "progress|publisher_renewed|stopped" "$out/simulator.log" | cut -c1-160
grep -hE "publisher_renewed|stopped" "$out"/controller*.log | cut -c1-160
