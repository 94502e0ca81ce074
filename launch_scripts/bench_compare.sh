#!/usr/bin/env bash
# Old against new binaries in one alternated series (old, new, old, new, ...), so that a busy or
# a quiet spell of the machine touches both alike; prints every run, the medians and new/old.
#
#   launch_scripts/bench_compare.sh OLD_BIN_DIR NEW_BIN_DIR [ROUNDS]
#
# A round is, each old then new:
#   kohonav_bench dds   BIN_DIR/kohonav_bench dds --bin-dir BIN_DIR (so each bench drives the
#                       nodes of its own build) $DDS_ARGS: lockstep steps/s of the Rust node
#                       stack (fixed, Kohonen, fixed + recorder), measured by both versions the
#                       same way (the simulator's progress log). Their ping-pong floors differ
#                       (the new one is set up as the nodes are and adds the step-shaped
#                       exchange), so those are shown but not compared.
#   criterion           the benches `-p learners --bench learners` and `-p kohonav --bench
#                       experiment`, built (before the series) from OLD_SRC into OLD_TARGET and
#                       from NEW_SRC into NEW_TARGET, run with `--output-format bencher`.
#
# ROUNDS: default 5. Environment: OLD_SRC (default /work/old), OLD_TARGET (/work/tgt-old),
# NEW_SRC (this repository), NEW_TARGET ($CARGO_TARGET_DIR, else NEW_SRC/target), DDS_ARGS
# (default "--reps 5 --only rust,recorder --no-rclpy --max-fan 1 --wait-idle 5"), SIM_ARGS
# (the bench's --sim-args, default "--size 80 --targets 160": 4000-step runs, where the paper's
# world ends a fixed-behaviour run after about 1000 steps, a tenth of a second),
# CRITERION_ARGS (passed to every criterion bench, e.g. a name filter), SKIP (dds or criterion:
# leave that part out), OUT (default NEW_SRC/target/bench-compare). The series runs inside
# launch_scripts/netns.sh (the builds before it outside, as cargo may need the network).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)
if [[ $# -lt 2 ]]; then
    sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//' >&2
    exit 2
fi
old_bin=$(cd "$1" && pwd)
new_bin=$(cd "$2" && pwd)
rounds=${3:-5}
old_src=${OLD_SRC:-/work/old}
old_target=${OLD_TARGET:-/work/tgt-old}
new_src=${NEW_SRC:-$repo}
new_target=${NEW_TARGET:-${CARGO_TARGET_DIR:-$new_src/target}}
dds_args=${DDS_ARGS:---reps 5 --only rust,recorder --no-rclpy --max-fan 1 --wait-idle 5}
sim_args=${SIM_ARGS---size 80 --targets 160}
criterion_args=${CRITERION_ARGS:-}
skip=${SKIP:-}
out=${OUT:-$new_src/target/bench-compare}
benches=("learners learners" "kohonav experiment")

for side in old new; do
    bin=$([[ $side == old ]] && echo "$old_bin" || echo "$new_bin")
    for b in kohonav_bench kohonav_simulator kohonav_controller kohonav_recorder; do
        [[ -x $bin/$b ]] || { echo "bench_compare.sh: $bin/$b missing" >&2; exit 1; }
    done
done

# Stage 1, outside the namespace: build the criterion benches, note their executables.
if [[ "${KOHONAV_NETNS:-}" != 1 ]]; then
    rm -rf "$out"
    mkdir -p "$out"
    if [[ $skip != criterion ]]; then
        for side in old new; do
            src=$([[ $side == old ]] && echo "$old_src" || echo "$new_src")
            target=$([[ $side == old ]] && echo "$old_target" || echo "$new_target")
            for pb in "${benches[@]}"; do
                read -r pkg bench <<<"$pb"
                echo "building $side $pkg/$bench in $src (CARGO_TARGET_DIR=$target)" >&2
                exe=$(cd "$src" && CARGO_TARGET_DIR=$target cargo bench -p "$pkg" --bench "$bench" \
                    --no-run --message-format=json 2>"$out/build-$side-$bench.err" |
                    python3 -c 'import json, sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and "bench" in m["target"]["kind"]:
        print(m["executable"])' | tail -1) || true
                [[ -n $exe ]] || { echo "building $side $bench failed: $out/build-$side-$bench.err" >&2; exit 1; }
                echo "$side $bench $src $target $exe" >>"$out/exes.txt"
            done
        done
    fi
    exec "$here/netns.sh" "$0" "$@"
fi

# Stage 2, inside the namespace: the series.
mkdir -p "$out"
echo "bench_compare: $rounds rounds, old $old_bin, new $new_bin; logs in $out" >&2
for ((r = 1; r <= rounds; r++)); do
    for side in old new; do
        bin=$([[ $side == old ]] && echo "$old_bin" || echo "$new_bin")
        if [[ $skip != dds ]]; then
            echo "round $r/$rounds: $side kohonav_bench dds" >&2
            # shellcheck disable=SC2086 # DDS_ARGS is a list of flags
            "$bin/kohonav_bench" dds --bin-dir "$bin" --work-dir "$out/dds-work-$side" \
                --json "$out/dds-$side-$r.json" --sim-args "$sim_args" $dds_args >"$out/dds-$side-$r.out" 2>"$out/dds-$side-$r.err" ||
                # One failed invocation (e.g. a node exiting badly) leaves a gap, not the series.
                echo "  failed, left out of the medians: $out/dds-$side-$r.err" >&2
        fi
    done
    if [[ $skip != criterion ]]; then
        for pb in "${benches[@]}"; do
            read -r _ bench <<<"$pb"
            for side in old new; do
                read -r _ _ src target exe < <(grep "^$side $bench " "$out/exes.txt")
                echo "round $r/$rounds: $side criterion $bench" >&2
                # shellcheck disable=SC2086 # CRITERION_ARGS is a list of arguments
                (cd "$src" && CARGO_TARGET_DIR=$target "$exe" --bench --output-format bencher $criterion_args) \
                    >"$out/criterion-$side-$bench-$r.out" 2>"$out/criterion-$side-$bench-$r.err" ||
                    { echo "criterion $bench ($side, round $r) failed: $out/criterion-$side-$bench-$r.err" >&2; exit 1; }
            done
        done
    fi
done

python3 - "$out" "$rounds" <<'EOF'
import json, re, statistics, sys
from pathlib import Path

failed = [f.name for f in sorted(Path(sys.argv[1]).glob("dds-*-*.err"))
          if not (Path(sys.argv[1]) / f.name.replace(".err", ".json")).exists()]

out, rounds = Path(sys.argv[1]), int(sys.argv[2])
# (metric, unit, higher is better, {side: [value per round]})
rows = {}
def add(name, unit, higher, side, value):
    if value is not None:
        rows.setdefault(name, (unit, higher, {"old": [], "new": []}))[2][side].append(value)

for r in range(1, rounds + 1):
    for side in ("old", "new"):
        f = out / f"dds-{side}-{r}.json"
        if f.exists():
            d = json.loads(f.read_text())
            for case, v in sorted(d.get("lockstep", {}).items()):
                add(f"dds lockstep {case}", "steps/s", True, side, v.get("steps_per_s_median"))
            add("dds ping-pong RTT (set-up differs: not comparable)", "µs", False, side,
                d.get("pingpong_rtt_us", {}).get("median"))
            add("dds step exchange (new only)", "µs", False, side,
                d.get("step_exchange_us", {}).get("median"))
        for f in sorted(out.glob(f"criterion-{side}-*-{r}.out")):
            for line in f.read_text().splitlines():
                m = re.match(r"test (\S+) \.\.\. bench:\s+([\d,]+) ns/iter", line)
                if m:
                    add(f"criterion {m[1]}", "ns/iter", False, side, float(m[2].replace(",", "")))

def fmt(x):
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"

print(f"{'metric':58} {'unit':8} {'old runs':>26} {'new runs':>26} {'old med':>9} {'new med':>9} {'new/old':>8}")
for name, (unit, higher, v) in rows.items():
    o, n = v["old"], v["new"]
    mo = statistics.median(o) if o else None
    mn = statistics.median(n) if n else None
    ratio = f"{mn / mo:.3f}" if mo and mn else "-"
    print(f"{name:58} {unit:8} {'/'.join(map(fmt, o)) or '-':>26} {'/'.join(map(fmt, n)) or '-':>26} "
          f"{fmt(mo) if mo else '-':>9} {fmt(mn) if mn else '-':>9} {ratio:>8}")
print("new/old: for steps/s above 1 is faster; for ns/iter and µs below 1 is faster.")
if failed:
    print("failed kohonav_bench dds invocations (left out): " + ", ".join(failed))
EOF
