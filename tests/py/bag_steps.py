"""The steps a kohonav bag holds on the step topics, read with the mcap 1.6.0 / mcap_ros2 0.6.0
readers from PyPI (decoded from the ros2msg schemas stored in the file, not our types).

    bag_steps.py BAGDIR --from-ns T0 --to-ns T1

A message is the stack's own when it decodes, keeps the contract of docs/protocol.md (checked
here, independently of the nodes' validate(): known constants, the sensor topic's own frame_id,
a finite positive max_range, NaN distance exactly when EMPTY, else 0 <= distance <= max_range,
targets_remaining >= -1) and its header stamp lies in [T0, T1], the wall-clock span of the run
(kohonav_hostile stamps its messages at random over 63 years, so one of its valid ones lands in
a run of seconds with a chance of about 1e-8). Prints one RESULT line, per step topic:
`steps` (the sorted distinct steps of its own messages), `own`, `foreign` (decoded, not own),
`undecodable`, `conflicts` (steps whose own messages differ beyond the stamp: a re-sent step
must repeat itself), and for /robot/outcome `captures` (own distinct steps with CAPTURE).
No DDS: this only reads the file.
"""

import argparse
import collections
import glob
import math
import os
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kohonav_rt as rt  # noqa: E402  (emit only; no rclpy.init here)

SENSORS = {"/robot/sensors/left": "left", "/robot/sensors/ahead": "ahead", "/robot/sensors/right": "right"}
STEP_TOPICS = list(SENSORS) + ["/robot/outcome", "/robot/cmd_move"]


def keeps_contract(topic, m):
    """The message's own check of docs/protocol.md, and the fields that must repeat on a re-send."""
    if topic in SENSORS:
        if m.header.frame_id != SENSORS[topic] or m.kind not in (0, 1, 2):
            return None
        r, d = float(m.max_range), float(m.distance)
        if not (math.isfinite(r) and r > 0):
            return None
        if m.kind == 0:
            ok = math.isnan(d)
        else:
            ok = math.isfinite(d) and 0 <= d <= r
        return (m.kind, None if m.kind == 0 else d, r) if ok else None
    if topic == "/robot/outcome":
        ok = m.result in (0, 1, 2) and m.targets_remaining >= -1
        return (m.result, m.targets_remaining) if ok else None
    return (m.move,) if m.move in (0, 1, 2) else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--from-ns", type=int, required=True)
    ap.add_argument("--to-ns", type=int, required=True)
    args = ap.parse_args()
    files = sorted(glob.glob(os.path.join(args.bag, "*.mcap")))
    if not files:
        raise SystemExit(f"no .mcap in {args.bag}")
    factory = DecoderFactory()
    decoders = {}
    out = {t: {"own": 0, "foreign": 0, "undecodable": 0} for t in STEP_TOPICS}
    content = {t: {} for t in STEP_TOPICS}
    conflicts = collections.Counter()
    for f in files:
        with open(f, "rb") as fd:
            for schema, channel, message in make_reader(fd).iter_messages(log_time_order=False):
                t = channel.topic
                if t not in out:
                    continue
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                try:
                    m = decoders[channel.id](message.data)
                except Exception:
                    out[t]["undecodable"] += 1
                    continue
                stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                fields = keeps_contract(t, m)
                if fields is None or not (args.from_ns <= stamp <= args.to_ns):
                    out[t]["foreign"] += 1
                    continue
                out[t]["own"] += 1
                seen = content[t].setdefault(int(m.step), fields)
                if seen != fields:
                    conflicts[t] += 1
    for t in STEP_TOPICS:
        out[t]["steps"] = sorted(content[t])
        out[t]["conflicts"] = conflicts[t]
    out["/robot/outcome"]["captures"] = sum(1 for v in content["/robot/outcome"].values() if v[0] == 1)
    rt.emit(out)


if __name__ == "__main__":
    main()
