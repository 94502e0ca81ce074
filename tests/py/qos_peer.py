"""An rclpy peer whose QoS the controller cannot match, held for a while.

    qos_peer.py [--hold SECS]

A best-effort writer on /robot/outcome (the controller's reader is reliable: RELIABILITY) and
a transient-local reader on /robot/cmd_move (the controller's writer is volatile: DURABILITY).
Prints `READY` once both exist, spins --hold seconds, then a RESULT line.
"""

import argparse
import time

import rclpy
from kohonav_msgs.msg import Move, Outcome
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

import kohonav_rt as rt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hold", type=float, default=5.0)
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("qos_peer")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    node.create_publisher(Outcome, "/robot/outcome",
                          QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(Move, "/robot/cmd_move", lambda _m: None, rt.latched_qos())
    print("READY", flush=True)
    end = time.monotonic() + args.hold
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    rt.emit({"held_s": args.hold})
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
