"""An rclpy subscriber on /rosout, as rqt_console would be: prints every record as it comes.

    rosout_listen.py [--incompatible]

Subscribes to /rosout with rclpy's `qos_profile_rosout_default` (rcl's: reliable, transient
local, keep last 1000), prints `READY` once it has, then one line `LOG {json}` per record
(stamp, level, name, msg, file, function, line) until SIGINT or SIGTERM. With --incompatible it
also holds two endpoints the stack cannot match, so that the kohonav nodes warn: a best-effort
writer on /robot/cmd_move (the simulator's reader is reliable) and on /robot/outcome (the
controller's is).
"""

import argparse
import json
import signal
import sys

import rclpy
from kohonav_msgs.msg import Move, Outcome
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_rosout_default

import kohonav_rt as rt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--incompatible", action="store_true")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("rosout_listen")
    ex = SingleThreadedExecutor()
    ex.add_node(node)

    def on_log(m):
        rec = {"sec": m.stamp.sec, "nanosec": m.stamp.nanosec, "level": m.level, "name": m.name,
               "msg": m.msg, "file": m.file, "function": m.function, "line": m.line}
        sys.stdout.write("LOG " + json.dumps(rec, sort_keys=True) + "\n")
        sys.stdout.flush()

    node.create_subscription(Log, "/rosout", on_log, qos_profile_rosout_default)
    if args.incompatible:
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_publisher(Move, "/robot/cmd_move", best_effort)
        node.create_publisher(Outcome, "/robot/outcome", best_effort)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    print("READY", flush=True)
    while not stop:
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
