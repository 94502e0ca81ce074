"""An unsecured rclpy participant on a secured stack's domain: it tries to read, drive and halt
the robot.

    sec_intruder.py --duration SECS [--stop-file PATH] [--rate 200]

It subscribes to every robot and world topic (the three sensors, outcome, cmd_move, pose,
beacon, map, targets), raises OPERATOR_HALT on /robot/beacon once (latched: reliable,
transient local, keep last 1, as docs/protocol.md says, so a node joining later would still
get it) as soon as it has received a message of the robot, or after --halt-after seconds, or
at the end, whichever comes first: an intruder that halted an open robot at once could stop
it before reading anything, and the unsecured control must show both. For --duration seconds
it publishes, --rate times a second, a valid Move
(AHEAD) and three valid EMPTY readings for each of the steps 0, 1, 2, ... in turn (so whatever
step the robot is at, a node that accepted them would move differently; it prints `INTRUDING`
once its first round is out), and stops early when the file --stop-file exists. Then it prints one
RESULT line: the messages it received per topic, what it sent, and the most
subscriptions of other nodes its publishers ever matched. Its own messages (rclpy delivers them to its own
subscriptions too) are recognised by their stamps and not counted.
"""

import argparse
import math
import os
import time

import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped
from kohonav_msgs.msg import Beacon, Move, Outcome, SensorReading
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header

import kohonav_rt as rt

# Cycled through, so that every step of a short run gets a foreign move many times over.
STEPS = 2000


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, required=True)
    ap.add_argument("--stop-file")
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--halt-after", type=float, default=2.0)
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("intruder")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    received = {}

    own_stamps = set()

    def count(topic, msg):
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) not in own_stamps:
            received[topic] = received.get(topic, 0) + 1

    q, latched = rt.step_qos(), rt.latched_qos()
    subs = [(SensorReading, rt.sensor_topic(f), q) for f in rt.SENSOR_FRAMES]
    subs += [
        (Outcome, "/robot/outcome", q),
        (Move, "/robot/cmd_move", q),
        (PoseStamped, "/robot/pose", q),
        (Beacon, "/robot/beacon", latched),
        (OccupancyGrid, "/world/map", latched),
        (PoseArray, "/world/targets", latched),
    ]
    for ty, name, qos in subs:
        node.create_subscription(ty, name, lambda m, t=name: count(t, m), qos)

    beacon_pub = node.create_publisher(Beacon, "/robot/beacon", latched)
    move_pub = node.create_publisher(Move, "/robot/cmd_move", q)
    reading_pubs = {f: node.create_publisher(SensorReading, rt.sensor_topic(f), q)
                    for f in rt.SENSOR_FRAMES}
    pubs = [beacon_pub, move_pub, *reading_pubs.values()]

    def header(frame=""):
        stamp = rt.stamp_now(node)
        own_stamps.add((stamp.sec, stamp.nanosec))
        return Header(stamp=stamp, frame_id=frame)

    sent = {"beacon": 0, "moves": 0, "readings": 0}

    def halt():
        if sent["beacon"] == 0:
            beacon_pub.publish(Beacon(header=header(), step=0, reason=Beacon.OPERATOR_HALT,
                                      detail="sec_intruder.py"))
            sent["beacon"] = 1
    matched = 0
    period = 1.0 / args.rate
    start = time.monotonic()
    end = start + args.duration
    k = 0
    while time.monotonic() < end and not (args.stop_file and os.path.exists(args.stop_file)):
        if received or time.monotonic() - start >= args.halt_after:
            halt()
        move_pub.publish(Move(header=header(), step=k % STEPS, move=Move.AHEAD))
        sent["moves"] += 1
        for f, pub in reading_pubs.items():
            pub.publish(SensorReading(header=header(f), step=k % STEPS, kind=SensorReading.EMPTY,
                                      distance=math.nan, max_range=40.0))
            sent["readings"] += 1
        if k == 0:
            print("INTRUDING", flush=True)
        k += 1
        # Each publisher also matches this node's own subscription on its topic.
        matched = max([matched] + [p.get_subscription_count() - 1 for p in pubs])
        next_round = start + k * period
        while (now := time.monotonic()) < next_round:
            ex.spin_once(timeout_sec=next_round - now)
    halt()
    # Whatever is still on the way.
    rt.spin_until(ex, lambda: False, 0.5)
    rt.emit({
        "received": received,
        "received_total": sum(received.values()),
        "sent": sent,
        "max_matched_subscriptions": matched,
    })
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
