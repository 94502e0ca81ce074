"""Looks at the ROS graph with rclpy's own graph calls, as `ros2 node info` would.

    graph_probe.py --expect EXPECT.json [--timeout 15]

EXPECT.json maps a fully qualified node name to what it must show:
    {"/simulator": {"publishes": {"/robot/outcome": "kohonav_msgs/msg/Outcome", ...},
                    "subscribes": {"/robot/cmd_move": "kohonav_msgs/msg/Move"}}, ...}
The probe polls (graph discovery is asynchronous) until every expected node is present with
every expected endpoint and type, or the timeout passes, and then prints one RESULT line with
what it last saw: every node, every topic with its types, and for each expected node its
publishers, subscribers and services. The Rust test makes the assertions; `satisfied` only
says whether waiting ended early.
"""

import argparse
import json
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

import kohonav_rt as rt


def split_name(fq):
    ns, _, name = fq.rpartition("/")
    return (ns or "/"), name


def observe(node, expected):
    nodes = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces())
    topics = {t: sorted(types) for t, types in node.get_topic_names_and_types()}
    per_node = {}
    for fq in expected:
        ns, name = split_name(fq)
        entry = {"present": fq in nodes}
        if entry["present"]:
            try:
                entry["publishes"] = {
                    t: sorted(ty) for t, ty in node.get_publisher_names_and_types_by_node(name, ns)
                }
                entry["subscribes"] = {
                    t: sorted(ty) for t, ty in node.get_subscriber_names_and_types_by_node(name, ns)
                }
                entry["services"] = {
                    t: sorted(ty) for t, ty in node.get_service_names_and_types_by_node(name, ns)
                }
            except Exception as e:  # the node left between the two calls
                entry["error"] = repr(e)
        per_node[fq] = entry
    return {"nodes": nodes, "topics": topics, "per_node": per_node}


def satisfied(obs, expected):
    for fq, want in expected.items():
        got = obs["per_node"].get(fq, {})
        if not got.get("present") or "error" in got:
            return False
        for kind in ("publishes", "subscribes"):
            for t, ty in want.get(kind, {}).items():
                if ty not in got.get(kind, {}).get(t, []):
                    return False
    return True


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--expect", required=True, help="JSON file (or inline JSON) of expectations")
    ap.add_argument("--timeout", type=float, default=15.0)
    args = ap.parse_args()
    text = args.expect
    expected = json.loads(text if text.lstrip().startswith("{") else open(text).read())

    rt.init()
    node = rclpy.create_node("graph_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    t0 = time.monotonic()
    obs = {}

    def done():
        nonlocal obs
        obs = observe(node, expected)
        return satisfied(obs, expected)

    ok = rt.spin_until(ex, done, args.timeout, period=0.1)
    obs["satisfied"] = bool(ok)
    obs["elapsed_s"] = round(time.monotonic() - t0, 3)
    rt.emit(obs)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
