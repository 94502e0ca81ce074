#!/usr/bin/env bash
# Makes the sample bags in bags/samples/ that the tests and docs/gallery.md use: one short,
# complete lockstep mission (10 targets, seed 1) per policy, and one real-time run, recorded by the node stack through
# launch_scripts/train.sh. Each sample keeps the bag and the simulator's and controller's
# summaries (what the nodes reported when they wrote it), and for kohonen the controller's
# learned state (for kohonav network plot); logs are dropped.
#
#   bags/make_samples.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/bags/samples"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
for policy in kohonen lion fixed; do
    "$ROOT/launch_scripts/train.sh" --policy "$policy" --seed 1 --targets 10 --bag-dir "$scratch/$policy"
    run="$(ls -d "$scratch/$policy"/train-* | head -n 1)"
    dest="$OUT/$policy-seed1-targets10"
    rm -rf "$dest"
    mkdir -p "$dest"
    cp -r "$run/bag" "$dest/bag"
    cp "$run/simulator.json" "$run/controller.json" "$dest/"
    if [[ "$policy" == kohonen ]]; then cp "$run/learner.state" "$dest/"; fi
    echo "sample: $dest ($(du -sh "$dest" | cut -f1))"
done
# A real-time recording (100 steps per second, 150 steps), for the replay pacing tests: its gaps
# are the simulator's clock, not the lockstep loop's.
"$ROOT/launch_scripts/train.sh" --policy fixed --seed 1 --rate 100 --max-steps 150 --bag-dir "$scratch/rate100"
run="$(ls -d "$scratch/rate100"/train-* | head -n 1)"
dest="$OUT/fixed-seed1-rate100"
rm -rf "$dest"
mkdir -p "$dest"
cp -r "$run/bag" "$dest/bag"
cp "$run/simulator.json" "$run/controller.json" "$dest/"
echo "sample: $dest ($(du -sh "$dest" | cut -f1))"
