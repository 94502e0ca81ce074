"""Endpoint info as `ros2 topic info -v` shows it: the type hash and node of every endpoint,
next to the hash rclpy gives its own endpoints of the same types.

    hash_probe.py --expect EXPECT.json [--timeout 20]

EXPECT.json is a list of {"topic", "type", "kind" ("publisher" | "subscription"), "node"}:
endpoints of other processes to wait for (graph discovery, and the node names from
ros_discovery_info, arrive asynchronously). For each type in it the probe creates an rclpy
publisher and subscription on /hash_probe/<pkg>_<Name>. It prints one RESULT line:
  own:        type -> {"publisher": hash, "subscription": hash} of the probe's own endpoints
              (and of its /rosout and /parameter_events publishers);
  endpoints:  topic -> [{"kind", "node", "type", "hash"}] for every topic of the graph;
  nodes:      every fully qualified node name;
  satisfied:  whether every expected endpoint appeared under its node before the timeout.
The Rust test makes the assertions.
"""

import argparse
import importlib
import json
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

import kohonav_rt as rt


def message_class(type_name):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def fq(ns, name):
    return f"{ns.rstrip('/')}/{name}"


def endpoint_infos(node, topic):
    out = []
    for kind, infos in (
        ("publisher", node.get_publishers_info_by_topic(topic)),
        ("subscription", node.get_subscriptions_info_by_topic(topic)),
    ):
        for i in infos:
            out.append(
                {
                    "kind": kind,
                    "node": fq(i.node_namespace, i.node_name),
                    "type": i.topic_type,
                    "hash": str(i.topic_type_hash),
                }
            )
    return out


def observe(node):
    topics = [t for t, _ in node.get_topic_names_and_types()]
    return {
        "nodes": sorted(fq(ns, n) for n, ns in node.get_node_names_and_namespaces()),
        "endpoints": {t: endpoint_infos(node, t) for t in topics},
    }


def satisfied(obs, expected):
    for e in expected:
        seen = obs["endpoints"].get(e["topic"], [])
        if not any(s["kind"] == e["kind"] and s["node"] == e["node"] for s in seen):
            return False
    return True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--expect", required=True, help="JSON list of expected endpoints")
    ap.add_argument("--timeout", type=float, default=20.0)
    args = ap.parse_args()
    expected = json.loads(args.expect)

    rt.init()
    node = rclpy.create_node("hash_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    own_topics = {}
    keep = []
    for type_name in sorted({e["type"] for e in expected}):
        cls = message_class(type_name)
        t = "/hash_probe/" + type_name.replace("/msg/", "_")
        keep.append(node.create_publisher(cls, t, 10))
        keep.append(node.create_subscription(cls, t, lambda _m: None, 10))
        own_topics[type_name] = t
    own_topics["rcl_interfaces/msg/Log"] = "/rosout"
    own_topics["rcl_interfaces/msg/ParameterEvent"] = "/parameter_events"

    obs = {}

    def done():
        nonlocal obs
        obs = observe(node)
        return satisfied(obs, expected)

    ok = rt.spin_until(ex, done, args.timeout, period=0.1)
    # Let late ros_discovery_info updates in, then look once more.
    rt.spin_until(ex, lambda: False, 1.0, period=0.1)
    obs = observe(node)

    own = {}
    for type_name, t in own_topics.items():
        mine = [e for e in endpoint_infos(node, t) if e["node"] == "/hash_probe"]
        own[type_name] = {e["kind"]: e["hash"] for e in mine}
    obs["own"] = own
    obs["satisfied"] = bool(ok)
    rt.emit(obs)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
