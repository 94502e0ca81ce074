#!/usr/bin/env bash
# The reading study behind the corrected default (README, "The reading study"): six designs,
# each cell a 1000-run paired experiment on seed 1, the best cells confirmed on seed 2.
# About 6 minutes on 2 cores. Design 1 starts from the `spec` preset; designs 2-6 from
# `corrected` (which also flushes weights within ±1e-30, arithmetic the spec preset keeps
# off), with every switch they vary or pin listed.
#   docs/calibration/run_study.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
cargo build --release --quiet -p kohonav
K=target/release/kohonav
out=docs/calibration
S="study readings --runs 1000 --seed 1 --confirm-seed 2"
sq=square_of_one_minus
om=one_minus_square
$K $S --top 3 --reading spec --rho-weight $om,$sq --rho-activity $om,$sq --activity-rule add_capped,max \
    > $out/readings_1_rho_and_activity.md
$K $S --top 5 --reading corrected --shift-timing before_move --mean-value state_values \
    --alpha-half-life 800,1600,3200,6400,12800,51200 --radius-half-life 50,100,200,400,800 \
    > $out/readings_2_half_lives.md
$K $S --top 4 --reading corrected --alpha-half-life 6400,12800 \
    --shift-timing before_move,after_move,after_move_and_terminal \
    --mean-value state_values,all_values --conscience old_frequencies,new_frequencies \
    > $out/readings_3_order.md
$K $S --top 5 --reading corrected --activity-rule add_capped,max \
    --alpha-half-life 3200,6400,12800,25600 --radius-half-life 25,50,100,200,400 \
    > $out/readings_4_half_lives_after_move.md
$K $S --top 3 --reading corrected --decay-clock captures \
    --alpha-half-life 20,40,80,160 --radius-half-life 0.5,1,2,4 \
    > $out/readings_5_capture_clock.md
$K $S --top 2 --reading corrected --rho-weight $om,$sq --rho-activity $om,$sq \
    --activity-rule add_capped,max > $out/readings_6_rho_at_the_default.md
