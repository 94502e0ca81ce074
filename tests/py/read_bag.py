#!/usr/bin/env python3
"""Checks a kohonav bag directory with the real ROS 2 / MCAP Python readers.

    .venv-ros/bin/python tests/py/read_bag.py BAGDIR [--expect EXPECT.json] [--no-loss]

Readers: mcap 1.6.0 (records, summary, indexes), mcap_ros2 0.6.0 (decodes every message
from the ros2msg schema in the file), rclpy's deserialize_message with the installed
message packages (a second, independent CDR decoder), PyYAML for metadata.yaml.

Checks, every one a failure if it does not hold:
* metadata.yaml: `rosbag2_bagfile_information` with version 9, storage_identifier mcap, one
  relative file path `<bagname>_0.mcap` (= files[0].path), message counts (total, per topic,
  per file) equal to the MCAP's, per topic serialization_format cdr, offered_qos_profiles a
  list of rosbag2 QoS maps, type_description_hash equal to the RIHS01 hash in the installed
  `share/<pkg>/msg/<Name>.json`, compression fields, custom_data, ros_distro; a topic with 0
  messages is listed only with a publisher's offered QoS (rosbag2 adds a topic when it sees a
  publisher of it).
* MCAP: profile ros2; summary with statistics, chunk indexes (all zstd), message indexes
  for every channel that has messages;
  schemas ros2msg equal to the golden rosbag2 schemas of msgs/tests/golden/schema; channels
  cdr with YAML `offered_qos_profiles` and `topic_type_hash` metadata; sequence 1..n per
  channel; statistics counts equal to what was read; the `rosbag2` metadata record's
  serialized_metadata equal (as YAML) to metadata.yaml's content.
* Messages: every message decodes with mcap_ros2 and rclpy, except the ones --expect lists
  as undecodable (those must fail in both); publish_time = header stamp where positive (a
  MarkerArray: its first marker's).
  Without --expect, any message that does not decode is a failure (named by topic and count).
* --expect: `{"published": {topic: n}, "undecodable": {topic: n}}` (what
  kohonav_recorder_selftest_pub prints): per-topic counts equal `published`, topics not
  listed have 0 messages; optional `"bytes": {topic: [hex]}` (bag_rclpy_pub.py): the
  recorded payloads of that topic are exactly these serialized messages.
* --no-loss: custom_data kohonav_recorder.lost_total is "0".

Prints a JSON report on stdout; exit status 0 if every check passed, 1 otherwise.
"""

import argparse
import collections
import importlib
import json
import os
import sys

import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN_SCHEMAS = os.path.join(REPO, "msgs", "tests", "golden", "schema")
QOS_KEYS = [
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
]

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
    return cond


def installed_type_hash(type_name):
    pkg, _, name = type_name.split("/")
    path = os.path.join(sys.prefix, "share", pkg, "msg", name + ".json")
    with open(path) as f:
        d = json.load(f)
    for h in d["type_hashes"]:
        if h["type_name"] == type_name:
            return h["hash_string"]
    return None


def stamp_of(m):
    """header.stamp in ns; a MarkerArray (no header) has its first marker's, or 0."""
    if not hasattr(m, "header"):
        if not m.markers:
            return 0
        m = m.markers[0]
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def rclpy_type(type_name):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(pkg + ".msg"), name)


def check_qos_list(profiles, where):
    if not check(isinstance(profiles, list), f"{where}: offered_qos_profiles is not a list"):
        return
    for p in profiles:
        check(isinstance(p, dict) and list(p.keys()) == QOS_KEYS, f"{where}: QoS keys {p}")
        if isinstance(p, dict):
            check(p.get("reliability") in ("reliable", "best_effort", "unknown"), f"{where}: reliability {p}")
            check(
                p.get("durability") in ("volatile", "transient_local", "unknown"), f"{where}: durability {p}"
            )
            for k in ("deadline", "lifespan", "liveliness_lease_duration"):
                check(set(p.get(k, {}).keys()) == {"sec", "nsec"}, f"{where}: {k} {p.get(k)}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--expect")
    ap.add_argument("--no-loss", action="store_true")
    args = ap.parse_args()
    expect = None
    if args.expect:
        with open(args.expect) as f:
            expect = json.load(f)

    bag = os.path.abspath(args.bag)
    bag_name = os.path.basename(bag.rstrip("/"))
    with open(os.path.join(bag, "metadata.yaml")) as f:
        meta_doc = yaml.safe_load(f)
    check(list(meta_doc.keys()) == ["rosbag2_bagfile_information"], "metadata.yaml top-level key")
    meta = meta_doc["rosbag2_bagfile_information"]
    check(meta["version"] == 9, f"metadata version {meta['version']}")
    check(meta["storage_identifier"] == "mcap", "storage_identifier")
    file_name = f"{bag_name}_0.mcap"
    check(meta["relative_file_paths"] == [file_name], f"relative_file_paths {meta['relative_file_paths']}")
    check(len(meta["files"]) == 1 and meta["files"][0]["path"] == file_name, "files[0].path")
    check(meta["compression_format"] == "" and meta["compression_mode"] == "", "compression fields")
    check(meta["ros_distro"] == "kilted", f"ros_distro {meta['ros_distro']}")
    check(isinstance(meta["custom_data"], dict), "custom_data is a map")
    check(all(isinstance(v, str) for v in meta["custom_data"].values()), "custom_data values are strings")
    files_in_dir = sorted(os.listdir(bag))
    check(files_in_dir == sorted(["metadata.yaml", file_name]), f"bag directory holds {files_in_dir}")

    counts = collections.Counter()
    undecodable = collections.Counter()
    seqs = collections.defaultdict(list)
    payloads = collections.defaultdict(collections.Counter)
    min_log, max_log = None, None
    factory = DecoderFactory()
    with open(os.path.join(bag, file_name), "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        check(header.profile == "ros2", f"profile {header.profile!r}")
        check(header.library.startswith("kohonav_recorder/"), f"library {header.library!r}")
        summary = reader.get_summary()
        if not check(summary is not None, "MCAP summary section present"):
            raise SystemExit(report(None, counts, undecodable))
        check(summary.statistics is not None, "MCAP statistics present")
        check(len(summary.chunk_indexes) > 0, "MCAP chunk indexes present")
        check(all(ci.compression == "zstd" for ci in summary.chunk_indexes), "every chunk is zstd")
        indexed_channels = set()
        for ci in summary.chunk_indexes:
            indexed_channels |= set(ci.message_index_offsets)
        for s in summary.schemas.values():
            check(s.encoding == "ros2msg", f"schema {s.name} encoding {s.encoding}")
            golden = os.path.join(GOLDEN_SCHEMAS, s.name.replace("/", "__") + ".ros2msg")
            with open(golden, "rb") as g:
                check(s.data == g.read(), f"schema {s.name} differs from {golden}")
        channels = {c.topic: c for c in summary.channels.values()}
        for c in summary.channels.values():
            check(c.message_encoding == "cdr", f"{c.topic}: message encoding {c.message_encoding}")
            check_qos_list(yaml.safe_load(c.metadata.get("offered_qos_profiles", "")), f"channel {c.topic}")
            schema = summary.schemas[c.schema_id]
            check(
                c.metadata.get("topic_type_hash") == installed_type_hash(schema.name),
                f"{c.topic}: topic_type_hash {c.metadata.get('topic_type_hash')}",
            )

        rosbag2_records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        if check(len(rosbag2_records) == 1, "one `rosbag2` metadata record"):
            inner = yaml.safe_load(rosbag2_records[0].metadata["serialized_metadata"])
            check(inner == meta, "MCAP rosbag2 serialized_metadata == metadata.yaml")

        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] += 1
            seqs[topic].append(message.sequence)
            payloads[topic][message.data.hex()] += 1
            min_log = message.log_time if min_log is None else min(min_log, message.log_time)
            max_log = message.log_time if max_log is None else max(max_log, message.log_time)
            ok_mcap, ok_rclpy = True, True
            try:
                decoded = factory.decoder_for(channel.message_encoding, schema)(message.data)
            except Exception:
                ok_mcap = False
            try:
                from rclpy.serialization import deserialize_message

                msg = deserialize_message(message.data, rclpy_type(schema.name))
            except Exception:
                ok_rclpy = False
            check(ok_mcap == ok_rclpy, f"{topic}: mcap_ros2 and rclpy disagree on a message")
            if not ok_mcap:
                undecodable[topic] += 1
                check(message.publish_time == message.log_time, f"{topic}: undecodable publish_time")
                continue
            stamp = stamp_of(decoded)
            check(stamp == stamp_of(msg), f"{topic}: stamps of the two decoders differ")
            if stamp > 0:
                check(message.publish_time == stamp, f"{topic}: publish_time {message.publish_time} != stamp {stamp}")
        stats = summary.statistics
        check(
            indexed_channels == {cid for cid, n in stats.channel_message_counts.items() if n > 0},
            "message indexes cover exactly the channels with messages",
        )
        check(stats.message_count == sum(counts.values()), "statistics message_count")
        for cid, n in stats.channel_message_counts.items():
            check(n == counts[summary.channels[cid].topic], f"statistics count of {summary.channels[cid].topic}")

    for topic, s in seqs.items():
        check(sorted(s) == list(range(1, len(s) + 1)), f"{topic}: sequence numbers are not 1..n")

    # metadata.yaml against the MCAP.
    check(meta["message_count"] == sum(counts.values()), "metadata message_count")
    check(meta["files"][0]["message_count"] == sum(counts.values()), "files[0].message_count")
    if min_log is not None:
        check(meta["starting_time"]["nanoseconds_since_epoch"] == min_log, "starting_time")
        check(meta["duration"]["nanoseconds"] == max_log - min_log, "duration")
    meta_topics = {}
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        meta_topics[tm["name"]] = t["message_count"]
        check(tm["serialization_format"] == "cdr", f"{tm['name']}: serialization_format")
        check(tm["type_description_hash"] == installed_type_hash(tm["type"]), f"{tm['name']}: type hash")
        check_qos_list(tm["offered_qos_profiles"], f"metadata {tm['name']}")
        ch = channels.get(tm["name"])
        if check(ch is not None, f"{tm['name']}: no MCAP channel"):
            check(summary.schemas[ch.schema_id].name == tm["type"], f"{tm['name']}: type")
    check(set(meta_topics) == set(channels), "metadata topics == MCAP channels")
    # As rosbag2: a topic enters the bag when a publisher of it is seen, so a topic without
    # messages is there only with that publisher's offer.
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        check(
            t["message_count"] > 0 or len(tm["offered_qos_profiles"]) > 0,
            f"{tm['name']}: listed with 0 messages and no publisher's offered QoS",
        )
    for topic, n in meta_topics.items():
        check(n == counts[topic], f"{topic}: metadata count {n} != MCAP count {counts[topic]}")

    if expect is not None:
        published = expect.get("published", {})
        for topic in set(published) | set(counts):
            check(
                counts[topic] == published.get(topic, 0),
                f"{topic}: recorded {counts[topic]}, published {published.get(topic, 0)}",
            )
        exp_bad = expect.get("undecodable", {})
        for topic in set(exp_bad) | set(undecodable):
            check(
                undecodable[topic] == exp_bad.get(topic, 0),
                f"{topic}: {undecodable[topic]} undecodable, expected {exp_bad.get(topic, 0)}",
            )
        for topic, hexes in expect.get("bytes", {}).items():
            check(
                payloads[topic] == collections.Counter(hexes),
                f"{topic}: recorded bytes differ from the serialized messages the DDS samples carried",
            )
        cd = meta["custom_data"]
        check(
            cd.get("kohonav_recorder.undecodable_recorded") == str(sum(exp_bad.values())),
            "custom_data undecodable_recorded",
        )
    else:
        # Nothing allows an undecodable message: every one is a failure.
        for topic, n in sorted(undecodable.items()):
            check(
                False,
                f"{topic}: {n} of {counts[topic]} messages do not decode (mcap_ros2 and rclpy); "
                "only --expect can allow undecodable messages",
            )
    if args.no_loss:
        check(meta["custom_data"].get("kohonav_recorder.lost_total") == "0", "custom_data lost_total")
    return report(meta, counts, undecodable)


def report(meta, counts, undecodable):
    print(
        json.dumps(
            {
                "ok": not failures,
                "failures": failures[:50],
                "counts": dict(counts),
                "undecodable": dict(undecodable),
                "custom_data": (meta or {}).get("custom_data"),
            },
            sort_keys=True,
        )
    )
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
