"""The /robot/sensor_rays markers of a kohonav bag, decoded with the real readers of the ROS venv
and checked against the bag's other topics.

    bag_markers.py BAGDIR

Decoders: mcap_ros2 0.6.0 (from the ros2msg schema stored in the bag) and rclpy's
deserialize_message with the installed visualization_msgs/msg/MarkerArray; every message must
decode with both to the same value. Checks, each a failure if it does not hold:

* every message holds four markers: ns `sensor_rays` ids 0, 1, 2 (LINE_LIST: left, ahead,
  right) and ns `targets` id 0 (SPHERE_LIST), action ADD, frame `map`, one stamp for all four;
* the step's other messages carry the same stamp (the simulator stamps a step once): the ray
  of sensor i starts at the /robot/pose position and its colour is a function of the kind of
  the SensorReading on sensor topic i, a different colour for each kind; the length of its
  pieces in cell steps is `max_range` for EMPTY and `distance + 1` otherwise;
* the target points are the /world/targets poses latched at that time (x, y);
* there is one marker message per /robot/pose message.

Prints one RESULT line: `ok`, `failures`, `count`, `poses`, `colour_by_kind` (kind code ->
[r, g, b, a]), `first` (the first message as rclpy decodes it, a plain dict with the .msg
field names), `first_step` (its step, from the readings with its stamp) and `moves` (the
recorded move code of each step 0.., first copy; null where none). No DDS: this only reads
the file.
"""

import argparse
import glob
import math
import os
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "msgs", "tools"))
import kohonav_rt as rt  # noqa: E402  (emit only; no rclpy.init here)
from make_golden import plain  # noqa: E402  (rclpy and mcap_ros2 messages as plain dicts)

RAYS = "/robot/sensor_rays"
SENSORS = ["/robot/sensors/left", "/robot/sensors/ahead", "/robot/sensors/right"]
POSE = "/robot/pose"
TARGETS = "/world/targets"
MOVES = "/robot/cmd_move"
LAYOUT = [
    ("sensor_rays", 0, Marker.LINE_LIST),
    ("sensor_rays", 1, Marker.LINE_LIST),
    ("sensor_rays", 2, Marker.LINE_LIST),
    ("targets", 0, Marker.SPHERE_LIST),
]

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


def stamp_ns(header):
    return header["stamp"]["sec"] * 10**9 + header["stamp"]["nanosec"]


def ray_steps(points):
    """Cell steps covered by a LINE_LIST's pieces (each piece moves 1 per step on an axis)."""
    return sum(
        max(abs(b["x"] - a["x"]), abs(b["y"] - a["y"])) for a, b in zip(points[::2], points[1::2])
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    args = ap.parse_args()
    files = sorted(glob.glob(os.path.join(args.bag, "*.mcap")))
    if not files:
        raise SystemExit(f"no .mcap in {args.bag}")
    factory = DecoderFactory()
    decoders = {}
    rays, readings, poses, targets, moves = [], {}, {}, [], {}
    for f in files:
        with open(f, "rb") as fd:
            for schema, channel, message in make_reader(fd).iter_messages(log_time_order=True):
                t = channel.topic
                if t not in SENSORS + [POSE, TARGETS, RAYS, MOVES]:
                    continue
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                m = plain(decoders[channel.id](message.data))
                if t == RAYS:
                    check(schema.name == "visualization_msgs/msg/MarkerArray", f"schema {schema.name}")
                    typed = plain(deserialize_message(message.data, MarkerArray))
                    check(m == typed, f"mcap_ros2 and rclpy decode message {len(rays)} differently")
                    rays.append(typed)
                elif t in SENSORS:
                    readings[(stamp_ns(m["header"]), SENSORS.index(t))] = m
                elif t == MOVES:
                    moves.setdefault(m["step"], m["move"])
                elif t == POSE:
                    poses[stamp_ns(m["header"])] = m["pose"]["position"]
                else:
                    targets.append((stamp_ns(m["header"]), m["poses"]))

    colour_by_kind = {}
    for n, a in enumerate(rays):
        ms = a["markers"]
        if not check(len(ms) == 4, f"message {n}: {len(ms)} markers"):
            continue
        check(
            [(m["ns"], m["id"], m["type"]) for m in ms] == LAYOUT,
            f"message {n}: ns/id/type {[(m['ns'], m['id'], m['type']) for m in ms]}",
        )
        check(all(m["action"] == Marker.ADD for m in ms), f"message {n}: action")
        check(all(m["header"]["frame_id"] == "map" for m in ms), f"message {n}: frame_id")
        stamp = stamp_ns(ms[0]["header"])
        check(all(stamp_ns(m["header"]) == stamp for m in ms), f"message {n}: stamps differ")
        start = poses.get(stamp)
        if not check(start is not None, f"message {n}: no pose with its stamp"):
            continue
        for i, m in enumerate(ms[:3]):
            r = readings.get((stamp, i))
            if not check(r is not None, f"message {n}: no {SENSORS[i]} reading with its stamp"):
                continue
            c = m["color"]
            colour = [c["r"], c["g"], c["b"], c["a"]]
            check(
                colour_by_kind.setdefault(r["kind"], colour) == colour,
                f"message {n} ray {i}: colour {colour} for kind {r['kind']}, before {colour_by_kind[r['kind']]}",
            )
            p = m["points"]
            if not check(len(p) >= 2 and len(p) % 2 == 0, f"message {n} ray {i}: {len(p)} points"):
                continue
            check((p[0]["x"], p[0]["y"]) == (start["x"], start["y"]), f"message {n} ray {i}: start {p[0]}")
            want = r["max_range"] if r["kind"] == 0 else min(r["distance"] + 1, r["max_range"])
            got = ray_steps(p)
            check(math.isclose(got, want, abs_tol=1e-9), f"message {n} ray {i}: {got} steps, want {want}")
        latched = [poses_ for s, poses_ in targets if s <= stamp]
        if check(latched, f"message {n}: no target list before it"):
            want = sorted((q["position"]["x"], q["position"]["y"]) for q in latched[-1])
            got = sorted((q["x"], q["y"]) for q in ms[3]["points"])
            check(got == want, f"message {n}: targets {got} != /world/targets {want}")
    first_step = None
    if rays:
        first = readings.get((stamp_ns(rays[0]["markers"][0]["header"]), 0)) if rays[0]["markers"] else None
        first_step = first["step"] if first else None
    colours = [tuple(c) for c in colour_by_kind.values()]
    check(len(set(colours)) == len(colours), f"one colour for two kinds: {colour_by_kind}")
    check(len(rays) == len(poses), f"{len(rays)} marker messages, {len(poses)} poses")
    check(len(rays) > 0, "no /robot/sensor_rays messages")
    rt.emit(
        {
            "ok": not failures,
            "failures": failures[:30],
            "count": len(rays),
            "poses": len(poses),
            "colour_by_kind": colour_by_kind,
            "first": rays[0] if rays else None,
            "first_step": first_step,
            "moves": [moves.get(k) for k in range(max(moves) + 1)] if moves else [],
        }
    )


if __name__ == "__main__":
    main()
