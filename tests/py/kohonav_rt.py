"""What the rclpy test programs share: the network-safety check, the contract's topic names and
QoS (docs/protocol.md), a result line for the Rust test that started the program, and a few
spin helpers.

Every program here opens DDS, so every program calls `require_loopback_only()` before
`rclpy.init()`: it refuses to run in a network namespace that has any interface but `lo`
(start it through launch_scripts/netns.sh, as the Rust tests and the benchmark do).
"""

import json
import math
import os
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# --- the graph as data (protocol/graph.json, generated from the Rust code) --------------------

from kohonav_graph import GRAPH, MAX_DOMAIN, NODES, SENSOR_FRAMES, TOPICS, discovery_port  # noqa: E402,F401

# --- names (docs/protocol.md, "Names") ------------------------------------------------------


def topic(name, namespace=""):
    """`/robot/outcome` under the optional namespace (`NS` gives `/NS/robot/outcome`)."""
    ns = namespace.strip("/")
    return f"/{ns}{name}" if ns else name


def sensor_topic(frame, namespace=""):
    return topic(f"/robot/sensors/{frame}", namespace)


# --- QoS (docs/protocol.md, the topic table) -------------------------------------------------


def qos_of(path):
    """The protocol's QoS of topic `path` (no namespace), as protocol/graph.json states it."""
    t = TOPICS[path]
    durability = {
        "volatile": DurabilityPolicy.VOLATILE,
        "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
    }[t["durability"]]
    assert t["reliability"] == "reliable", t
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=t["depth"],
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


def step_qos():
    """Sensors, outcome, cmd_move, pose: the step class (reliable, volatile, keep last 100)."""
    return qos_of("/robot/cmd_move")


def latched_qos():
    """Beacon, map, targets: the latched class (reliable, transient local, keep last 1)."""
    return qos_of("/robot/beacon")


# --- safety -----------------------------------------------------------------------------------


def require_loopback_only():
    """Exit (status 3) unless this network namespace has only `lo`."""
    with open("/proc/net/dev") as f:
        names = [line.split(":")[0].strip() for line in f.readlines()[2:]]
    others = [n for n in names if n and n != "lo"]
    if others:
        sys.stderr.write(
            f"{os.path.basename(sys.argv[0])}: refusing to open DDS: this network namespace has "
            f"interfaces {others}; run it through launch_scripts/netns.sh\n"
        )
        sys.exit(3)


# --- output -----------------------------------------------------------------------------------

RESULT_PREFIX = "RESULT "


def emit(obj):
    """The program's result: one line `RESULT {json}` on stdout (the Rust test looks for it).
    NaN/inf are written as strings so the line stays strict JSON."""

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    sys.stdout.write(RESULT_PREFIX + json.dumps(clean(obj), sort_keys=True) + "\n")
    sys.stdout.flush()


def log(msg):
    sys.stderr.write(f"[{os.path.basename(sys.argv[0])} {time.monotonic():.3f}] {msg}\n")
    sys.stderr.flush()


# --- spinning ---------------------------------------------------------------------------------


def spin_until(executor, predicate, timeout, period=0.05):
    """Spins `executor` until `predicate()` is true or `timeout` seconds pass; the last value of
    the predicate."""
    end = time.monotonic() + timeout
    while True:
        ok = predicate()
        if ok or time.monotonic() >= end:
            return ok
        executor.spin_once(timeout_sec=min(period, max(0.0, end - time.monotonic())))


def stamp_now(node):
    return node.get_clock().now().to_msg()


def yaw_of(q):
    """Yaw (rad) of a geometry_msgs Quaternion (rotation about z only expected)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_from_yaw(yaw):
    from geometry_msgs.msg import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def init(argv=None):
    require_loopback_only()
    rclpy.init(args=argv)
