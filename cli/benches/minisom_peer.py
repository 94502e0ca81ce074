"""Peer benchmark: MiniSom's winner + update on the same 256-neuron chain in a 3-D sensor cube.

Prints the median time per step (winner + update, in ns) over repeated batches, as
`minisom_step_ns <median>`. Run by launch_scripts/bench_peer.sh beside kohonav's own step.
"""
import statistics
import sys
import time

import numpy as np
from minisom import MiniSom

BATCH = 2000
REPEATS = 15

rng = np.random.default_rng(1)
data = rng.uniform(-1.0, 1.0, size=(BATCH, 3))
# A 1 x 256 map: the same chain of 256 neurons in the same 3-D input space.
som = MiniSom(1, 256, 3, sigma=8.0, learning_rate=0.5, neighborhood_function="gaussian", random_seed=1)
som.random_weights_init(data)
times = []
t = 0
for _ in range(REPEATS):
    start = time.perf_counter_ns()
    for x in data:
        som.update(x, som.winner(x), t, BATCH * REPEATS)
        t += 1
    times.append((time.perf_counter_ns() - start) / BATCH)
print(f"minisom_step_ns {statistics.median(times):.0f}")
sys.stdout.flush()
