#!/usr/bin/env bash
# One full training run of the kohonav node stack, recorded:
#
#   launch_scripts/train.sh [--seed S] [--policy kohonen|kohonen-dither|kohonen-gate|kohonen-2d|lion|fixed|rules:FILE]
#                           [--reading corrected|spec]
#                           [--lockstep | --rate HZ] [--bag-dir DIR] [--domain D]
#                           [--targets N] [--max-steps N] [--sensor-noise SPEC] [--robots N]
#                           [--secure [--keystore DIR]] [--here] [--no-build]
#
# --robots N (N > 1, lockstep only) trains a fleet: N robots in one world, one fleet simulator,
# N controllers (/r1/controller ../rN/controller, each its own process and learner) and one
# recorder, from the launch file `kohonav launch-file fleet --robots N` writes into the run
# directory (fleet.launch.yaml; `ros2 launch` runs it too). The summary gives each robot's steps,
# captures and steps per target, and the fleet's; `kohonav run --robots N --seed S` is the same
# run without DDS. `kohonav_inject --domain D --namespace rK send beacon:operator_halt` halts
# robot K alone; the same without --namespace (the fleet's /robot/beacon) halts the fleet.
#
# --here runs the nodes in the caller's own network namespace instead of a private one, so that
# the user's own tools (`ros2 topic echo /robot/cmd_move`, rclpy, Foxglove) on this machine see
# the run; the nodes stay localhost-only (their default: 127.0.0.1 locators). Without --here
# the run is alone in a new namespace with only loopback. --domain D joins domain D even when
# another participant uses it (with a notice); without --domain a free one is picked.
# --no-build uses the binaries as they are (target/release) instead of building them first.
#
# --secure runs every node with DDS Security, as rcl does (ROS_SECURITY_ENABLE=true,
# ROS_SECURITY_STRATEGY=Enforce, ROS_SECURITY_KEYSTORE): each node joins with its enclave
# /kohonav/<node> of the keystore DIR, else of a new keystore made in the run directory
# (keystore/, by `kohonav security create-keystore` and `create-enclave`). README, "Security".
#
# --sensor-noise sigma=CELLS,miss=P,swap=Q (any subset, or off) gives the simulator unreliable
# sensors (kohonav_simulator --help); `kohonav experiment --sensor-noise` with the same seed and
# SPEC takes the same steps.
# Builds the three nodes and `kohonav` if needed, then re-runs itself inside
# launch_scripts/netns.sh (a network namespace with only loopback: nothing leaves the machine)
# and starts the node graph of launch/train.launch.yaml (recorder, controller and simulator as
# separate processes) with `kohonav launch` on a fresh ROS domain. Shows the simulator's
# progress lines; the run ends when the simulator stops (after MISSION_COMPLETE, STUCK, ...), a
# node fails, or on Ctrl-C, and every node is then stopped cleanly, in order.
#
# rules:FILE runs rules read from a network (kohonav network rules; docs/rules/README.md).
# Everything of the run goes to DIR/train-<policy>-seed<S>-<timestamp>/ (DIR: bags/; for
# rules:FILE the policy part is rules-<FILE's name without .rules>):
#   bag/              the recording (rosbag2-style: metadata.yaml + MCAP)
#   simulator.json    the simulator's summary (steps per target, collisions, stop reason)
#   controller.json   the controller's summary
#   learner.state     the learned state (kohonav_controller --resume --state ... continues it)
#   logs/*.log        each node's stderr; launch.log: the launcher's report of each node's exit
#
# Exit status: 0 when every node exited cleanly, 1 when one failed (or had to be killed),
# 2 on bad arguments, 130 after Ctrl-C.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SELF="$ROOT/launch_scripts/$(basename "${BASH_SOURCE[0]}")"
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release"
# The domain bound, the RTPS port formula and the node names (generated from the code).
source "$ROOT/launch_scripts/graph.env"

usage() { sed -n '2,32p' "$SELF" | sed 's/^# \{0,1\}//' >&2; }
die() { echo "train.sh: error: $*" >&2; exit 1; }
bad_args() { echo "train.sh: $*" >&2; usage; exit 2; }

seed=1
policy=kohonen
reading=corrected
clock=(--lockstep)
bag_dir="$ROOT/bags"
domain=""
sensor_noise=off
world=()
secure=0
keystore=""
here=0
build=1
robots=1
orig_args=("$@")
while [[ $# -gt 0 ]]; do
    case "$1" in
        --seed) [[ $# -ge 2 ]] || bad_args "--seed needs a value"; seed="$2"; shift 2 ;;
        --policy) [[ $# -ge 2 ]] || bad_args "--policy needs a value"; policy="$2"; shift 2 ;;
        --reading) [[ $# -ge 2 ]] || bad_args "--reading needs a value"; reading="$2"; shift 2 ;;
        --lockstep) clock=(--lockstep); shift ;;
        --rate) [[ $# -ge 2 ]] || bad_args "--rate needs a value"; clock=(--rate "$2"); shift 2 ;;
        --bag-dir) [[ $# -ge 2 ]] || bad_args "--bag-dir needs a value"; bag_dir="$2"; shift 2 ;;
        --domain) [[ $# -ge 2 ]] || bad_args "--domain needs a value"; domain="$2"; shift 2 ;;
        --sensor-noise) [[ $# -ge 2 ]] || bad_args "--sensor-noise needs a value"; sensor_noise="$2"; shift 2 ;;
        --targets|--max-steps)
            [[ $# -ge 2 && "$2" =~ ^[0-9]+$ ]] || bad_args "$1 needs a whole number"
            world+=("$1" "$2"); shift 2 ;;
        --robots)
            [[ $# -ge 2 && "$2" =~ ^[0-9]+$ ]] && (( $2 >= 1 )) || bad_args "--robots needs a whole number >= 1"
            robots="$2"; shift 2 ;;
        --secure) secure=1; shift ;;
        --here) here=1; shift ;;
        --no-build) build=0; shift ;;
        --keystore) [[ $# -ge 2 ]] || bad_args "--keystore needs a value"; keystore="$2"; shift 2 ;;
        -h|--help) usage; exit 0 ;;
        *) bad_args "unknown option $1" ;;
    esac
done
[[ "$seed" =~ ^[0-9]+$ ]] || bad_args "--seed must be a non-negative integer, got '$seed'"
policy_name="$policy"
case "$policy" in
    kohonen|kohonen-dither|kohonen-gate|kohonen-2d|lion|fixed) ;;
    rules:?*)
        rules_file="${policy#rules:}"
        [[ -f "$rules_file" && -r "$rules_file" ]] || bad_args "--policy $policy: no readable rules file '$rules_file'"
        # Absolute, so the nodes find it whatever their working directory.
        rules_file="$(cd "$(dirname "$rules_file")" && pwd)/$(basename "$rules_file")"
        policy="rules:$rules_file"
        policy_name="rules-$(basename "$rules_file" .rules | tr -c 'A-Za-z0-9_.\n-' '_')"
        ;;
    *) bad_args "--policy must be kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed or rules:FILE, got '$policy'" ;;
esac
case "$reading" in corrected|spec) ;; *) bad_args "--reading must be corrected or spec, got '$reading'" ;; esac
if [[ "${clock[0]}" == --rate ]]; then
    [[ "${clock[1]}" =~ ^[0-9]*\.?[0-9]+$ ]] || bad_args "--rate must be a number of Hz, got '${clock[1]}'"
    (( robots == 1 )) || bad_args "--rate: a fleet (--robots $robots) runs in lockstep only"
fi
if [[ -n "$keystore" ]]; then
    (( secure )) || bad_args "--keystore needs --secure"
    [[ -d "$keystore/enclaves" ]] || bad_args "--keystore $keystore: not a keystore (no enclaves/ in it)"
    keystore="$(cd "$keystore" && pwd)"
fi
if [[ -n "$domain" ]]; then
    [[ "$domain" =~ ^[0-9]+$ ]] && (( domain <= KOHONAV_ROS_DOMAIN_MAX )) \
        || bad_args "--domain must be in 0..=$KOHONAV_ROS_DOMAIN_MAX, got '$domain'"
fi

# --- Stage 1 (outside the namespace): build, check, re-run inside netns.sh. ---------------
if [[ "${_KOHONAV_TRAIN_INNER:-}" != 1 ]]; then
    trap 'echo "train.sh: interrupted" >&2; exit 130' INT TERM
    if (( build )) && command -v cargo > /dev/null; then
        "$ROOT/launch_scripts/setup_system.sh" || die "system libraries missing (launch_scripts/setup_system.sh)"
        # cargo's own progress (a fresh machine builds for some minutes).
        echo "train.sh: building the nodes (release; cargo build, a few minutes the first time)" >&2
        (cd "$ROOT" && cargo build --release \
            -p kohonav -p kohonav_simulator -p kohonav_controller -p kohonav_recorder) \
            || die "cargo build failed"
    fi
    for b in kohonav kohonav_simulator kohonav_controller kohonav_recorder; do
        [[ -x "$BIN/$b" ]] || die "$BIN/$b is missing (cargo build --release -p $b)"
    done
    # The simulator's own parser checks the noise (it parses values in order and stops at
    # --version): a bad SPEC is refused here, with its message, before any DDS.
    noise_check="$("$BIN/kohonav_simulator" --sensor-noise "$sensor_noise" --version 2>&1)" \
        || bad_args "$(grep -m1 '^error' <<< "$noise_check")"
    # The recorder is another engineer's node; until it has its real CLI, fail clearly.
    recorder_help="$("$BIN/kohonav_recorder" --help 2>&1 || true)"
    [[ "$recorder_help" == *--out* ]] \
        || die "$BIN/kohonav_recorder does not take 'kohonav_recorder --domain D --out BAGDIR' yet: the recorder is not built or not finished"
    if (( ! here )); then
        _KOHONAV_TRAIN_INNER=1 exec "$ROOT/launch_scripts/netns.sh" "$SELF" "${orig_args[@]}"
    fi
fi

# --- Stage 2 (inside the loopback-only namespace, or with --here the caller's) ------------
if (( here )); then
    where="this network namespace, localhost only"
else
    [[ "${KOHONAV_NETNS:-}" == 1 ]] || die "not inside launch_scripts/netns.sh; refusing to start DDS"
    where="loopback only"
fi

# A domain is taken when some participant has bound its discovery multicast port.
domain_in_use() {
    local hex
    hex=$(printf '%04X' $((KOHONAV_RTPS_PORT_BASE + KOHONAV_RTPS_DOMAIN_GAIN * $1 + KOHONAV_RTPS_D0)))
    awk -v port=":$hex" 'substr($2, length($2) - 4) == port { found = 1 } END { exit !found }' \
        /proc/net/udp /proc/net/udp6 2> /dev/null
}
if [[ -z "$domain" ]]; then
    for _ in $(seq 1 200); do
        d=$((100 + RANDOM % (KOHONAV_ROS_DOMAIN_MAX - 99)))
        if ! domain_in_use "$d"; then domain=$d; break; fi
    done
    [[ -n "$domain" ]] || die "found no free ROS domain in 100..=$KOHONAV_ROS_DOMAIN_MAX"
elif domain_in_use "$domain"; then
    echo "train.sh: notice: ROS domain $domain is already in use here; joining it (its other participants see this run)" >&2
fi

stamp="$(date +%Y%m%d-%H%M%S)"
if (( robots > 1 )); then
    run_dir="$bag_dir/train-$policy_name-seed$seed-${robots}robots-$stamp"
else
    run_dir="$bag_dir/train-$policy_name-seed$seed-$stamp"
fi
[[ -e "$run_dir" ]] && run_dir="$run_dir-$$"
mkdir -p "$run_dir/logs" || die "cannot create $run_dir"
run_dir="$(cd "$run_dir" && pwd)"
logs="$run_dir/logs"
fleet_note=""
(( robots > 1 )) && fleet_note=", $robots robots"
echo "train.sh: policy $policy, seed $seed$fleet_note, ${clock[*]}, sensor noise $sensor_noise, ROS domain $domain ($where)" >&2
echo "train.sh: run directory $run_dir" >&2

if (( secure )); then
    if [[ -z "$keystore" ]]; then
        keystore="$run_dir/keystore"
        "$BIN/kohonav" security create-keystore "$keystore" > "$logs/keystore.log" 2>&1 \
            || die "kohonav security create-keystore failed (log: $logs/keystore.log)"
        for node in $KOHONAV_NODES; do
            "$BIN/kohonav" security create-enclave "$keystore" "/kohonav/$node" >> "$logs/keystore.log" 2>&1 \
                || die "kohonav security create-enclave /kohonav/$node failed (log: $logs/keystore.log)"
        done
    fi
    export ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce ROS_SECURITY_KEYSTORE="$keystore"
    unset ROS_SECURITY_ENCLAVE_OVERRIDE
    echo "train.sh: DDS Security on (enforce), keystore $keystore, enclaves /kohonav/<node>" >&2
fi

# The node graph (which nodes, their shared seed and domain, start and stop order) is
# launch/train.launch.yaml; `kohonav launch` starts it, waits for the simulator (or a failing
# node), stops the rest in order and reports each node's exit. Each node's stderr goes to
# logs/NAME.log, the launcher's report to logs/launch.log.
launch_args=(domain:="$domain" run_dir:="$run_dir" seed:="$seed" policy:="$policy"
    reading:="$reading" sensor_noise:="$sensor_noise")
[[ "${clock[0]}" == --rate ]] && launch_args+=(rate:="${clock[1]}")
# The step topics are volatile: a reader that matches late misses what came before. The
# simulator and the controller wait (up to 10 s) for both their readers, the other node and
# the recorder, so the bag starts at step 0: under load the recorder has matched seconds late
# (a secured participant also authenticates with each peer first, about a second).
launch_args+=(wait_for_subscribers:=2)
for ((i = 0; i < ${#world[@]}; i += 2)); do
    case "${world[i]}" in
        --targets) launch_args+=(targets:="${world[i + 1]}") ;;
        --max-steps) launch_args+=(max_steps:="${world[i + 1]}") ;;
    esac
done

# A fleet's graph: the launch file for N robots, written into the run directory.
launch_file="$ROOT/launch/train.launch.yaml"
if (( robots > 1 )); then
    launch_file="$run_dir/fleet.launch.yaml"
    "$BIN/kohonav" launch-file fleet --robots "$robots" --out "$launch_file" \
        || die "kohonav launch-file fleet --robots $robots failed"
    echo "train.sh: launch file $launch_file" >&2
fi

interrupted=0
on_signal() { interrupted=1; kill -INT "$launch_pid" 2> /dev/null || true; }
launch_pid=""
trap on_signal INT TERM
# --bin-dir: the nodes this script built, not an installed (colcon) copy on AMENT_PREFIX_PATH.
"$BIN/kohonav" launch "$launch_file" "${launch_args[@]}" --log-dir "$logs" --bin-dir "$BIN" \
    2> "$logs/launch.log" < /dev/null &
launch_pid=$!

# Progress: the simulator's progress lines, as they come.
tail -n +1 -s 0.2 -F --pid="$launch_pid" "$logs/simulator.log" 2> /dev/null \
    | grep --line-buffered 'progress:' | sed -u 's/^kohonav_simulator *[0-9.]* info: /  /' >&2 &
progress_pid=$!

# `wait` returns early when a trapped signal arrives: wait again until the launcher is gone.
launch_rc=0
wait "$launch_pid" || launch_rc=$?
while kill -0 "$launch_pid" 2> /dev/null; do
    launch_rc=0
    wait "$launch_pid" || launch_rc=$?
done
wait "$progress_pid" 2> /dev/null || true
trap - INT TERM

echo >&2
sed -n '/^simulator stopped/,$p' "$logs/simulator.log" >&2 || true
if (( robots > 1 )); then
    for ((k = 1; k <= robots; k++)); do
        sed -n "s/^controller stopped/r$k: controller stopped/p" "$logs/r$k.controller.log" >&2 || true
    done
else
    grep '^controller stopped' "$logs/controller.log" >&2 || true
fi
status=0
if [[ "$launch_rc" != 0 ]]; then
    status=1
    # The launcher's report: why the run ended and each failed node (or its own error).
    if grep -q '^launch: ended: ' "$logs/launch.log"; then
        sed -n 's/^launch: ended: /train.sh: the run ended: /p' "$logs/launch.log" >&2
        sed -n "s|^launch: \([^:]*\): FAILED: \(.*\)|train.sh: \1 failed: \2 (log: $logs/\1.log)|p" \
            "$logs/launch.log" >&2
    else
        sed 's/^/train.sh: /' "$logs/launch.log" >&2
    fi
fi
echo "bag: $run_dir/bag"
(( interrupted )) && exit 130
exit $status
