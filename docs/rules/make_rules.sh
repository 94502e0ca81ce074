#!/usr/bin/env bash
# Makes docs/rules/seed3.rules, the rules `kohonav experiment --policy all` runs beside the
# network they came from: the Kohonen network of `kohonav run --seed 3` (run 0 of seed 3, the
# first seed that is neither the experiment's seed 1 nor its confirmation seed 2; the default
# reading), saved as docs/rules/seed3.state, read into rules by `kohonav network rules` with its
# defaults (docs/rules/README.md). The kohonav binary embeds seed3.rules: rebuild it after this.
#
#   docs/rules/make_rules.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
(cd "$ROOT" && cargo build --release --quiet -p kohonav)
K="${CARGO_TARGET_DIR:-$ROOT/target}/release/kohonav"
"$K" run --seed 3 --state-out "$ROOT/docs/rules/seed3.state"
"$K" network rules "$ROOT/docs/rules/seed3.state" --out "$ROOT/docs/rules/seed3.rules"
(cd "$ROOT" && cargo build --release --quiet -p kohonav)
