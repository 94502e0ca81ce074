"""Reads a rosbag2 metadata.yaml with PyYAML and prints the recorder's counts as JSON:
{"message_count": N, "topics": {name: count}}."""
import json
import sys

import yaml

info = yaml.safe_load(open(sys.argv[1]))["rosbag2_bagfile_information"]
print(json.dumps({
    "message_count": info["message_count"],
    "topics": {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]},
}))
