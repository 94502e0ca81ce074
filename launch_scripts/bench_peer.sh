#!/usr/bin/env bash
# kohonav's Kohonen step beside a peer in one invocation: MiniSom (the usual Python SOM
# library) doing winner + update on the same 256-neuron, 3-D map. Prints both medians and the
# ratio. kohonav's step does more (conscience, activities, 1024 values, the move choice).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
launch_scripts/setup_ros.sh >/dev/null
.venv-ros/bin/pip install -q minisom==2.3.6
peer=$(.venv-ros/bin/python cli/benches/minisom_peer.py | awk '/^minisom_step_ns/ {print $2}')
ours=$(cargo bench -q -p learners --bench learners -- kohonen_step --output-format bencher 2>/dev/null \
  | awk '$2 == "kohonen_step" {gsub(",", "", $5); print $5}')
printf 'kohonav Kohonen step (criterion median): %s ns\n' "$ours"
printf 'MiniSom winner + update (median of %s): %s ns\n' 15 "$peer"
awk -v a="$peer" -v b="$ours" 'BEGIN { printf "ratio MiniSom / kohonav: %.0fx\n", a / b }'
