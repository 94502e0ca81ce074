"""The node graph as data, for the Python peers: protocol/graph.json (generated from the Rust
code; `cargo test -p kohonav_protocol` fails when it drifts) read once. No rclpy here, so the
raw-socket tools can use it too."""

import json
import os

GRAPH_JSON = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "protocol", "graph.json")
with open(GRAPH_JSON) as _f:
    GRAPH = json.load(_f)

TOPICS = {t["path"]: t for t in GRAPH["topics"]}
NODES = [n["name"] for n in GRAPH["nodes"]]
MAX_DOMAIN = GRAPH["ros_domain_max"]
_SENSOR_PREFIX = "/robot/sensors/"
SENSOR_FRAMES = tuple(p[len(_SENSOR_PREFIX):] for p in TOPICS if p.startswith(_SENSOR_PREFIX))


def discovery_port(domain):
    """The RTPS discovery multicast port of `domain` (the first of its 250 well-known ports)."""
    p = GRAPH["rtps_ports"]
    return p["base"] + p["domain_gain"] * domain + p["d0"]
