#!/usr/bin/env python3
"""rclpy (Fast DDS) side of the recorder interop test (tests/tests/bags.rs).

    .venv-ros/bin/python tests/py/bag_rclpy_pub.py --count N --out EXPECT.json [--namespace NS]

1. Publishes one latched nav_msgs/OccupancyGrid on /world/map (reliable, transient local,
   depth 1) at once: the recorder, started later, must get it through transient local.
2. Subscribes raw (serialized bytes) to its own topics, so it knows the exact bytes the DDS
   samples carried.
3. Waits for the recorder: node `recorder` in the ROS graph, subscribed to /robot/sensors/left
   and /world/map with their types, and a matched subscription on /robot/sensors/left.
4. Publishes N kohonav_msgs/SensorReading on /robot/sensors/left (reliable, volatile,
   depth 100), lingers so the reliable writers can repair, and writes EXPECT.json:
   {"published": {topic: n}, "bytes": {topic: [hex of each serialized message]},
    "graph": {...}} for tests/py/read_bag.py --expect.
Exit status 0, or 1 if the recorder did not show up or the raw echo is incomplete.
"""

import argparse
import json
import sys
import time

import rclpy
from kohonav_msgs.msg import SensorReading
from nav_msgs.msg import OccupancyGrid
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

STEP = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp(msg):
    ns = time.time_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--out", required=True)
    ap.add_argument("--namespace", default="")
    ap.add_argument("--timeout", type=float, default=30.0)
    args = ap.parse_args()
    ns = args.namespace.rstrip("/")
    t_map, t_left = f"{ns}/world/map", f"{ns}/robot/sensors/left"

    rclpy.init()
    node = rclpy.create_node("bag_rclpy_pub", namespace=ns or "/")
    seen = {t_map: [], t_left: []}
    node.create_subscription(OccupancyGrid, t_map, lambda b: seen[t_map].append(bytes(b)), LATCHED, raw=True)
    node.create_subscription(SensorReading, t_left, lambda b: seen[t_left].append(bytes(b)), STEP, raw=True)
    map_pub = node.create_publisher(OccupancyGrid, t_map, LATCHED)
    left_pub = node.create_publisher(SensorReading, t_left, STEP)

    grid = OccupancyGrid()
    stamp(grid)
    grid.header.frame_id = "map"
    grid.info.resolution = 1.0
    grid.info.width, grid.info.height = 4, 3
    grid.data = [0, 100, 0, -1, 0, 0, 100, 0, 0, 0, 0, 100]
    map_pub.publish(grid)

    def spin_until(cond, timeout):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
        return cond()

    def recorder_in_graph():
        names = node.get_node_names_and_namespaces()
        if ("recorder", ns or "/") not in names:
            return False
        subs = dict(node.get_subscriber_names_and_types_by_node("recorder", ns or "/"))
        return (
            subs.get(t_left) == ["kohonav_msgs/msg/SensorReading"]
            and subs.get(t_map) == ["nav_msgs/msg/OccupancyGrid"]
        )

    # Our own raw reader on /robot/sensors/left counts as one subscription: wait for two.
    ok = spin_until(lambda: recorder_in_graph() and left_pub.get_subscription_count() >= 2, args.timeout)
    graph = {
        "recorder_in_graph": recorder_in_graph(),
        "left_subscriptions": left_pub.get_subscription_count(),
        "map_subscriptions": map_pub.get_subscription_count(),
    }
    if not ok:
        print(f"bag_rclpy_pub: no recorder within {args.timeout} s: {graph}", file=sys.stderr)
        return 1
    spin_until(lambda: False, 0.3)
    for k in range(args.count):
        r = SensorReading()
        stamp(r)
        r.header.frame_id = "left"
        r.step = k
        r.kind = SensorReading.WALL if k % 2 else SensorReading.TARGET
        r.distance = float(k % 7)
        r.max_range = 40.0
        left_pub.publish(r)
        spin_until(lambda: False, 0.002)
    # Linger: reliable repair towards the recorder, and our own raw echo.
    spin_until(lambda: len(seen[t_left]) >= args.count and len(seen[t_map]) >= 1, 10.0)
    spin_until(lambda: False, 2.0)
    if len(seen[t_left]) != args.count or len(seen[t_map]) != 1:
        print(f"bag_rclpy_pub: raw echo incomplete: {[(t, len(v)) for t, v in seen.items()]}", file=sys.stderr)
        return 1
    expect = {
        "published": {t_map: 1, t_left: args.count},
        "bytes": {t: [b.hex() for b in v] for t, v in seen.items()},
        "graph": graph,
    }
    with open(args.out, "w") as f:
        json.dump(expect, f)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
