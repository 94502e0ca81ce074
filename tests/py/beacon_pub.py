"""Raises a beacon the way an operator would.

    beacon_pub.py --reason 3 [--latched] [--wait-subs N] [--hold SECS]

Default: `ros2 topic pub --once /robot/beacon kohonav_msgs/msg/Beacon "{reason: 3}"`, i.e.
rclpy's default QoS (reliable, volatile, keep last 10). With --latched: reliable, transient
local, keep last 1 (docs/protocol.md), so that a node joining later still gets it. Waits until
N subscriptions match (--wait-subs, at most 10 s), publishes once, prints `PUBLISHED`, keeps
spinning for --hold seconds (a latched writer keeps the beacon for late joiners only while it
lives), then prints a RESULT line with the matched count.
"""

import argparse
import time

import rclpy
from kohonav_msgs.msg import Beacon
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from std_msgs.msg import Header

import kohonav_rt as rt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reason", type=int, default=Beacon.OPERATOR_HALT)
    ap.add_argument("--latched", action="store_true")
    ap.add_argument("--wait-subs", type=int, default=0)
    ap.add_argument("--hold", type=float, default=1.0)
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("operator_pub")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    qos = rt.latched_qos() if args.latched else QoSProfile(depth=10)
    pub = node.create_publisher(Beacon, "/robot/beacon", qos)
    matched = rt.spin_until(ex, lambda: pub.get_subscription_count() >= args.wait_subs, 10.0)
    count = pub.get_subscription_count()
    pub.publish(Beacon(header=Header(stamp=rt.stamp_now(node)), step=0, reason=args.reason,
                       detail="beacon_pub.py"))
    print("PUBLISHED", flush=True)
    end = time.monotonic() + args.hold
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    rt.emit({"matched": bool(matched), "subscriptions": count})
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
