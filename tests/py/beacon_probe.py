"""An operator's rclpy tool on the latched /robot/beacon topic (docs/protocol.md, "Beacons").

    beacon_probe.py [--expect REASON] [--timeout 10] [--halt] [--namespace NS]

Subscribes (reliable, transient local, keep last 1) and waits until a beacon with reason
--expect arrives; a late joiner must still get the last beacon raised before it started. With
--halt it then publishes Beacon{OPERATOR_HALT} (latched too) and keeps spinning for a second.
Prints one RESULT line: every beacon received (reason, step, detail, frame_id, header stamp,
seconds after the subscription was made), the wall-clock time just before the subscription was
made (`subscribed_at_ns`, the clock the nodes stamp with: a latched beacon stamped earlier was
raised before this probe joined) and whether the expected one came.
"""

import argparse
import time

import rclpy
from kohonav_msgs.msg import Beacon
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header

import kohonav_rt as rt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--expect", type=int, default=Beacon.SENSOR_TIMEOUT)
    ap.add_argument("--timeout", type=float, default=10.0)
    ap.add_argument("--halt", action="store_true")
    ap.add_argument("--namespace", default="")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("operator_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    got = []
    topic = rt.topic("/robot/beacon", args.namespace)
    subscribed_at_ns = time.time_ns()
    t0 = time.monotonic()

    def on_beacon(m):
        got.append({"reason": m.reason, "step": m.step, "detail": m.detail,
                    "frame_id": m.header.frame_id, "stamp_sec": m.header.stamp.sec, "stamp_nanosec": m.header.stamp.nanosec,
                    "after_s": round(time.monotonic() - t0, 3)})

    node.create_subscription(Beacon, topic, on_beacon, rt.latched_qos())
    ok = rt.spin_until(ex, lambda: any(b["reason"] == args.expect for b in got), args.timeout)
    halted = False
    if args.halt:
        pub = node.create_publisher(Beacon, topic, rt.latched_qos())
        # Wait for the nodes' beacon readers to match, then raise the halt.
        rt.spin_until(ex, lambda: pub.get_subscription_count() >= 1, 5.0)
        pub.publish(Beacon(header=Header(stamp=rt.stamp_now(node)), step=0,
                           reason=Beacon.OPERATOR_HALT, detail="beacon_probe.py: operator halt"))
        halted = True
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    rt.emit({"expected_seen": bool(ok), "beacons": got, "halt_sent": halted,
             "subscribed_at_ns": subscribed_at_ns})
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
