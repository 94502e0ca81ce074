"""The RIHS01 type hash rclpy reports for its own publisher of each given type.

    type_hash.py DOMAIN pkg/msg/Name...

One rclpy node on DOMAIN (run it under launch_scripts/netns.sh) creates a publisher of each
type on a topic of its own and reads the hash back with get_publishers_info_by_topic, as
`ros2 topic info -v` shows it. Prints one RESULT line: {type name: hash string}.
"""

import importlib
import os
import sys

import rclpy
from rclpy.node import Node

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kohonav_rt as rt  # noqa: E402


def main():
    domain, names = int(sys.argv[1]), sys.argv[2:]
    rclpy.init(domain_id=domain)
    node = Node("type_hash_probe")
    out = {}
    for i, name in enumerate(names):
        pkg, _, msg = name.split("/")
        cls = getattr(importlib.import_module(pkg + ".msg"), msg)
        topic = f"/type_hash_probe/t{i}"
        node.create_publisher(cls, topic, 1)
        infos = node.get_publishers_info_by_topic(topic)
        out[name] = str(infos[0].topic_type_hash) if infos else None
    node.destroy_node()
    rclpy.shutdown()
    rt.emit(out)


if __name__ == "__main__":
    main()
