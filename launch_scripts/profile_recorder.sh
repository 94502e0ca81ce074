#!/usr/bin/env bash
# Where the CPU goes when the recorder records a lockstep run: CPU time per step of each
# process and each of its threads (simulator, fixed-behaviour controller, recorder), one run
# without and one with the recorder, then a perf profile of the recorder during a third run.
#
#   launch_scripts/profile_recorder.sh [BIN_DIR] [STEPS] [OUT_DIR]
#
# BIN_DIR: the kohonav_* binaries (default target/release); STEPS: lockstep steps per run
# (default 40000, in a 300x300 world with 300 targets so that no run ends early); OUT_DIR:
# logs, bags and perf.data (default target/profile-recorder). Runs itself inside
# launch_scripts/netns.sh (loopback only). PERF=0 skips the perf run. CPU times come from
# /proc (clock ticks, 10 ms): differences between a snapshot just before the simulator starts
# and one just after it ends, so discovery and start-up are not counted.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
if [[ "${KOHONAV_NETNS:-}" != 1 ]]; then
    exec "$here/netns.sh" "$0" "$@"
fi
bins=$(cd "${1:-$here/../target/release}" && pwd)
steps=${2:-40000}
out=${3:-$here/../target/profile-recorder}
rm -rf "$out"
mkdir -p "$out"
out=$(cd "$out" && pwd)
hz=$(getconf CLK_TCK)
world=(--size 300 --targets 300)

# "thread-name ticks context-switches" for every thread of process $1 (utime + stime; voluntary
# + involuntary switches).
thread_ticks() {
    local t
    for t in /proc/"$1"/task/*; do
        # comm may contain spaces: the fields after the closing parenthesis.
        awk -v comm="$(tr ' ' _ <"$t/comm")" -v cs="$(awk '/ctxt_switches/ { n += $2 } END { print n }' "$t/status")" \
            '{ sub(/^.*\) /, ""); print comm, $12 + $13, cs }' "$t/stat"
    done 2>/dev/null
}

# CPU per step of each thread name (summed over threads of that name) of one process, from
# the snapshots $2 (before) and $3 (after); $1 the label.
per_step() {
    local label=$1 before=$2 after=$3 steps=$4
    awk -v label="$label" -v hz="$hz" -v steps="$steps" '
        FNR == NR { b[$1] += $2; bc[$1] += $3; next }
        { a[$1] += $2; ac[$1] += $3 }
        END {
            for (n in a) {
                d = a[n] - b[n]; c = ac[n] - bc[n]; tot += d; ctot += c
                if (d > 0) printf "  %-10s %-18s %7.1f us/step %6.2f switches/step\n", label, n, d / hz * 1e6 / steps, c / steps
            }
            printf "  %-10s %-18s %7.1f us/step %6.2f switches/step\n", label, "(all threads)", tot / hz * 1e6 / steps, ctot / steps
        }' "$before" "$after" | sort -k3,3nr
}

domain=170
# One lockstep run, named $1; $2 = the recorder: none, all (every topic), latched (only the
# latched topics, so none of a step's messages has a second reader); $3 = perf on the recorder
# (0/1).
run() {
    local tag=$1 rec=$2 perf=$3
    domain=$((domain + 1))
    local d=$domain rec_pid="" perf_pid=""
    export ROS_DOMAIN_ID=$d
    if [[ $rec != none ]]; then
        local topics=()
        [[ $rec == latched ]] && topics=(--topics /robot/beacon /world/map /world/targets)
        "$bins/kohonav_recorder" --domain "$d" --out "$out/$tag-bag" "${topics[@]}" 2>"$out/$tag-recorder.err" &
        rec_pid=$!
    fi
    "$bins/kohonav_controller" --domain "$d" --seed 1 --policy fixed 2>"$out/$tag-controller.err" &
    local ctl_pid=$!
    sleep 1.5
    if [[ $perf == 1 ]]; then
        perf record -F 499 --call-graph dwarf,16384 -p "$rec_pid" -o "$out/perf.data" \
            2>"$out/perf-record.err" >/dev/null &
        perf_pid=$!
        sleep 0.5
    fi
    thread_ticks "$ctl_pid" >"$out/$tag-controller.before"
    [[ -n $rec_pid ]] && thread_ticks "$rec_pid" >"$out/$tag-recorder.before"
    local t0 t1
    t0=$(date +%s.%N)
    /usr/bin/time -f "%U %S %w %c" -o "$out/$tag-simulator.time" \
        "$bins/kohonav_simulator" --domain "$d" --seed 1 --lockstep --max-steps "$steps" "${world[@]}" \
        --summary "$out/$tag-summary.json" --progress-interval 0 2>"$out/$tag-simulator.err"
    t1=$(date +%s.%N)
    thread_ticks "$ctl_pid" >"$out/$tag-controller.after"
    [[ -n $rec_pid ]] && thread_ticks "$rec_pid" >"$out/$tag-recorder.after"
    [[ -n $perf_pid ]] && { kill -INT "$perf_pid"; wait "$perf_pid" || true; }
    kill -INT "$ctl_pid" && wait "$ctl_pid" || true
    [[ -n $rec_pid ]] && { kill -INT "$rec_pid"; wait "$rec_pid" || true; }
    local n
    n=$(grep -o '"steps": *[0-9]*' "$out/$tag-summary.json" | grep -o '[0-9]*$')
    echo "$tag: $n steps in $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }') s wall" \
        "($(awk -v a="$t0" -v b="$t1" -v n="$n" 'BEGIN { printf "%.0f", n / (b - a) }') steps/s incl. start-up); CPU per step:"
    awk -v n="$n" '{ printf "  %-10s %-18s %7.1f us/step %6.2f switches/step (whole process life)\n", "simulator", "(all threads)", ($1 + $2) * 1e6 / n, ($3 + $4) / n }' \
        "$out/$tag-simulator.time"
    per_step controller "$out/$tag-controller.before" "$out/$tag-controller.after" "$n"
    [[ -n $rec_pid ]] && per_step recorder "$out/$tag-recorder.before" "$out/$tag-recorder.after" "$n"
    return 0
}

run norec none 0
run rec all 0
run rec-latched latched 0
if [[ "${PERF:-1}" == 1 ]]; then
    run rec-perf all 1
    echo "perf profile of the recorder: $out/perf.data (perf report -i $out/perf.data --no-children)"
fi
