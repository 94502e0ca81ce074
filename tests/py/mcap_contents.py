"""What a kohonav recording holds, decoded with the mcap / mcap_ros2 readers from PyPI (they
decode from the schema stored in the file, not from our generated types).

    mcap_contents.py PATH

PATH is an .mcap file or a directory holding them (a rosbag2-style bag directory). Prints one
RESULT line: per topic the message count, schema name and encodings, and the decoded kohonav
step topics in compact form, in log-time order:
    readings: [[step, frame_id, kind, distance or null], ...]
    outcomes: [[step, result, targets_remaining], ...]
    moves:    [[step, move], ...]
    beacons:  [[step, reason, detail], ...]
    map:      {"width", "height", "frame_id", "walls"} of the last map; targets: last count.
No DDS: this only reads files.
"""

import glob
import math
import os
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kohonav_rt as rt  # noqa: E402  (emit only; no rclpy.init here)


def main():
    path = sys.argv[1]
    files = sorted(glob.glob(os.path.join(path, "**", "*.mcap"), recursive=True)) if os.path.isdir(path) else [path]
    out = {"files": [os.path.relpath(f, path) if os.path.isdir(path) else f for f in files], "topics": {},
           "readings": [], "outcomes": [], "moves": [], "beacons": [], "map": None, "targets": None,
           "poses": 0, "errors": []}
    for f in files:
        with open(f, "rb") as fd:
            reader = make_reader(fd, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is not None:
                for ch in summary.channels.values():
                    sc = summary.schemas.get(ch.schema_id)
                    out["topics"].setdefault(ch.topic, {
                        "count": 0,
                        "schema": sc.name if sc else None,
                        "schema_encoding": sc.encoding if sc else None,
                        "message_encoding": ch.message_encoding,
                    })
            try:
                for schema, channel, _message, m in reader.iter_decoded_messages(log_time_order=True):
                    t = channel.topic
                    entry = out["topics"].setdefault(t, {"count": 0, "schema": schema.name if schema else None,
                                                         "schema_encoding": schema.encoding if schema else None,
                                                         "message_encoding": channel.message_encoding})
                    entry["count"] += 1
                    base = t.split("/robot/", 1)[-1] if "/robot/" in t else t
                    if base.startswith("sensors/"):
                        d = float(m.distance)
                        out["readings"].append([int(m.step), m.header.frame_id, int(m.kind),
                                                None if math.isnan(d) else d])
                    elif base == "outcome":
                        out["outcomes"].append([int(m.step), int(m.result), int(m.targets_remaining)])
                    elif base == "cmd_move":
                        out["moves"].append([int(m.step), int(m.move)])
                    elif base == "beacon":
                        out["beacons"].append([int(m.step), int(m.reason), m.detail])
                    elif base == "pose":
                        out["poses"] += 1
                    elif t.endswith("/world/map"):
                        out["map"] = {"width": m.info.width, "height": m.info.height,
                                      "frame_id": m.header.frame_id,
                                      "walls": sum(1 for v in m.data if v == 100)}
                    elif t.endswith("/world/targets"):
                        out["targets"] = len(m.poses)
            except Exception as e:  # a truncated or undecodable file: report, don't hide
                out["errors"].append(f"{f}: {e!r}")
    rt.emit(out)


if __name__ == "__main__":
    main()
