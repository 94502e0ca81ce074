"""Summarises a saved Kohonen learner (kohonav run --state-out F): state values and how decided
each neuron's move choice is (best minus worst move value), for the neurons in the wall-only
sub-cube and for those that see a target within 10 cells (a weight above exp(-10.4/15) = 0.5).

    python3 docs/network_stats.py F
"""
import json
import statistics
import sys

payload = open(sys.argv[1], "rb").read().split(b"\n", 2)[2]
net = json.loads(payload)["kohonen"]
n, w, v = net["params"]["neurons"], net["weights"], net["values"]


def summary(name, neurons):
    gaps = [max(v[n + i], v[2 * n + i], v[3 * n + i]) - min(v[n + i], v[2 * n + i], v[3 * n + i]) for i in neurons]
    print(f"{name}: {len(neurons)} neurons, median state value {statistics.median(v[i] for i in neurons):+.2f}, "
          f"median best-worst move gap {statistics.median(gaps):.2f}")


summary("wall-only sub-cube", [i for i in range(n) if all(w[k][i] <= 0.0 for k in range(3))])
summary("target within 10 cells", [i for i in range(n) if all(w[k][i] >= 0.0 for k in range(3)) and max(w[k][i] for k in range(3)) > 0.5])
