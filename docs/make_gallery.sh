#!/usr/bin/env bash
# Draws docs/gallery/*.svg from the sample bags (bags/samples/) with kohonav's own commands.
#   docs/make_gallery.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
cargo build --release --quiet -p kohonav
K=target/release/kohonav
for policy in kohonen lion fixed; do
    "$K" bag plot "bags/samples/$policy-seed1-targets10/bag" --out "docs/gallery/run-$policy.svg"
done
"$K" network plot bags/samples/kohonen-seed1-targets10/learner.state --out docs/gallery/network-values.svg
"$K" network plot bags/samples/kohonen-seed1-targets10/learner.state --colour activity --out docs/gallery/network-activity.svg
"$K" world --seed 1 --svg docs/gallery/world-seed1.svg
"$K" run --policy kohonen --seed 1 --state-out target/full-run.state > /dev/null
"$K" network plot target/full-run.state --out docs/gallery/network-full-run.svg
