"""An rclpy listener for a replay: listen.py's `Listener` (every contract topic, decoded and
checked) until the replay has gone quiet.

    replay_listen.py [--idle 2.0] [--timeout 30] [--namespace NS]

It spins until `--idle` seconds have passed without a message after the first one, or
`--timeout` seconds in all (then with whatever it got, possibly nothing), and prints one
RESULT line: the counts per topic (listen.py's names: sensors/left, outcome, cmd_move, pose,
map, targets, beacon), the contract violations, and `first_message_s`, how long after its start
the first message came.
"""

import argparse
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

import kohonav_rt as rt
from listen import Listener


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--idle", type=float, default=2.0)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--namespace", default="")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("replay_listener")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    li = Listener(node, args.namespace)
    # Ready: the replay may count this listener once its readers exist.
    print("LISTENING", flush=True)
    start = time.monotonic()
    first, last, seen = None, None, 0
    while time.monotonic() - start < args.timeout:
        ex.spin_once(timeout_sec=0.05)
        total = sum(li.counts.values())
        if total != seen:
            seen, last = total, time.monotonic()
            if first is None:
                first = last - start
        if last is not None and time.monotonic() - last >= args.idle:
            break
    rt.emit(
        {
            "counts": li.counts,
            "violations": li.violations,
            "n_violations": li.n_violations,
            "first_message_s": first,
        }
    )
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
