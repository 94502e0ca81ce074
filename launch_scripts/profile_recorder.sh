#!/usr/bin/env bash
# Where the CPU goes when the recorder records a lockstep run: CPU time per step of each
# process and each of its threads (simulator, fixed-behaviour controller, recorder) in three
# runs: without the recorder, with it, with it recording only the latched topics (so that none
# of a step's messages has a second reader); then a perf profile of the recorder in a fourth.
#
#   launch_scripts/profile_recorder.sh [BIN_DIR] [STEPS] [OUT_DIR]
#
# BIN_DIR: the kohonav_* binaries (default target/release); STEPS: lockstep steps per run
# (default 40000, in a 300x300 world with 300 targets so that no run ends early); OUT_DIR:
# logs, bags and perf.data (default target/profile-recorder). The perf run ends with the
# recorder's samples sorted into what they were doing. Runs itself inside
# launch_scripts/netns.sh (loopback only). PERF=0 skips the perf run. CPU times come from
# /proc (clock ticks, 10 ms): differences between a snapshot just before the simulator starts
# and one just after it ends, so discovery and start-up are not counted (the simulator's own
# figure, from /usr/bin/time, is its whole life).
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
    perf script -i "$out/perf.data" -F comm,tid,ip,sym,dso >"$out/perf-script.txt" 2>/dev/null
    # Each sample sorted by what its call chain was doing: the first rule (in order) that
    # matches any frame wins. "At a context switch": the sample landed in the scheduler.
    python3 - "$out/perf-script.txt" <<'EOF'
import sys, re, collections
RULES = [
    (r"ZSTD_|zstd::", "zstd compression"),
    (r"sync_all|fsync|fdatasync", "fsync"),
    (r"decode_stamp|kohonav_msgs::decode|cdr_encoding", "CDR stamp decoding"),
    (r"mcap::write", "MCAP records and index"),
    (r"mpmc::.*recv|recv_timeout", "bag-writer: waiting for / taking the next message (std mpsc, park/unpark)"),
    (r"mpmc::|SyncSender|try_send", "reader task: handing the sample to the bag-writer (std mpsc, wakes it)"),
    (r"notify_cache_change|LoopWaker|Waker::wake", "DDS thread: waking the reader task"),
    (r"tokio::runtime::(io|time)::driver|Driver::park|Condvar|Parker>::park|worker::Context::park", "reader task runtime: idle, parking and waking (tokio)"),
    (r"sendto|UDPSender|write_to_vec|send_acknack|send_status|ACKNACK|AckNack", "DDS thread: sending ACKNACKs"),
    (r"handle_heartbeat", "DDS thread: heartbeats"),
    (r"handle_received_packet|process_received_data|add_change|dds_cache", "DDS thread: handling received samples (cache)"),
    (r"messages_bounded|recvfrom|recvmsg|udp_listener", "DDS thread: reading UDP sockets"),
    (r"epoll_wait", "DDS thread: event loop waiting (epoll)"),
    (r"try_take|SimpleDataReader|async_stream|deserialize|RawSample|DataReader", "reader task: taking samples from DDS"),
    (r"kohonav_recorder::receive", "reader task: other"),
    (r"event_loop|DPEventLoop", "DDS thread: timers, other"),
    (r"writer_loop", "bag-writer: other"),
    (r"tokio::", "tokio: other"),
]
rules = [(re.compile(p), l) for p, l in RULES]
per = collections.Counter(); cs = collections.Counter(); thr = collections.Counter()
total = 0
def flush(comm, frames):
    global total
    if not frames: return
    total += 1
    thr[comm] += 1
    stack = "\n".join(frames)
    cat = next((l for r, l in rules if r.search(stack)), "other")
    per[cat] += 1
    if re.search(r"finish_task_switch|__schedule", frames[0]):
        cs[cat] += 1
comm, frames = None, []
for line in open(sys.argv[1]):
    if not line.strip():
        flush(comm, frames); comm, frames = None, []; continue
    if not line.startswith("\t"):
        comm = re.sub(r"\s+\d+\s*$", "", line.rstrip()); frames = []
    else:
        frames.append(line.strip())
flush(comm, frames)
print(f"{total} samples; by thread: " + ", ".join(f"{t.strip()} {100*n/total:.1f}%" for t, n in thr.most_common()))
print(f"{'share':>6} {'in a context switch':>20}  what")
for cat, m in per.most_common():
    print(f"{100*m/total:5.1f}% {100*cs[cat]/total:19.1f}%  {cat}")
EOF
fi
