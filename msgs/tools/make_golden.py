#!/usr/bin/env python3
"""Write the golden files the Rust tests of kohonav_msgs compare against.

Run with the ROS venv's interpreter, after launch_scripts/setup_ros.sh:

    .venv-ros/bin/python msgs/tools/make_golden.py

It opens no DDS participant (no rclpy.init): it only serializes.

For each sample message below, built with the generated Python types
(kohonav_msgs from this package, the standard ones from the PyPI wheels):

* msgs/tests/golden/<sample>.cdr: rclpy.serialization.serialize_message bytes,
  with the CDR padding bytes set to zero. Fast CDR does not initialise padding
  (rclpy's own output carries stray heap bytes there), so the padding offsets
  are computed from the type's layout and cleared; every other byte is rclpy's.
* msgs/tests/golden/schema/<pkg>__msg__<Name>.ros2msg: the MCAP schema of each
  type, concatenated from the installed share/<pkg>/msg/*.msg files exactly as
  rosbag2 does it (rosbag2_cpp LocalMessageDefinitionSource::get_full_text).

And it checks, failing loudly:

* the cleared bytes deserialize (rclpy) back to the sample;
* they equal what the mcap_ros2 writer's own CDR encoder makes from the sample
  with that schema (an independent encoder, parsing the schema text);
* an MCAP written with mcap_ros2.writer and read back with mcap_ros2.reader
  gives back the sample and the schema text unchanged.
"""

from __future__ import annotations

import io
import math
import os
import re
import sys
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from mcap_ros2.reader import read_ros2_messages
from mcap_ros2.writer import Writer as McapRos2Writer
from nav_msgs.msg import MapMetaData, OccupancyGrid
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import (
    AbstractSequence,
    AbstractString,
    AbstractWString,
    Array,
    BasicType,
    NamespacedType,
)
from sensor_msgs.msg import CompressedImage
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray, MeshFile, UVCoordinate

from kohonav_msgs.msg import Beacon, Move, Outcome, SensorReading

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden"

# --------------------------------------------------------------------------
# The samples. msgs/tests/cdr_golden.rs builds the same values in Rust, by
# the same names.


def header(sec: int, nanosec: int, frame_id: str) -> Header:
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)


def pose(x: float, y: float, qz: float, qw: float) -> Pose:
    return Pose(
        position=Point(x=x, y=y, z=0.0),
        orientation=Quaternion(x=0.0, y=0.0, z=qz, w=qw),
    )


def reading(h: Header, step: int, kind: int, distance: float, max_range: float):
    return SensorReading(
        header=h, step=step, kind=kind, distance=distance, max_range=max_range
    )


def line_list_marker() -> Marker:
    """A marker with every field set (the texture and mesh fields included)."""
    return Marker(
        header=header(7, 8, "map"),
        ns="sensor_rays",
        id=2,
        type=Marker.LINE_LIST,
        action=Marker.ADD,
        pose=pose(0.0, 0.0, 0.0, 1.0),
        scale=Vector3(x=0.15, y=0.0, z=0.0),
        color=ColorRGBA(r=1.0, g=0.25, b=0.0, a=0.75),
        lifetime=Duration(sec=1, nanosec=500_000_000),
        frame_locked=True,
        points=[Point(x=0.5, y=0.5, z=0.0), Point(x=3.5, y=-2.5, z=0.25)],
        colors=[ColorRGBA(r=0.0, g=1.0, b=0.0, a=1.0), ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.5)],
        texture_resource="embedded://tex",
        texture=CompressedImage(header=header(1, 2, "cam"), format="png", data=[137, 80, 78]),
        uv_coordinates=[UVCoordinate(u=0.0, v=1.0), UVCoordinate(u=0.25, v=0.5)],
        text="ray",
        mesh_resource="embedded://mesh",
        mesh_file=MeshFile(filename="m.stl", data=[1, 2, 3, 4, 5]),
        mesh_use_embedded_materials=True,
    )


SAMPLES = {
    "time_zero": Time(),
    "time_negative": Time(sec=-2, nanosec=300_000_000),
    "header_default": Header(),
    "header_left": header(1_700_000_000, 123_456_789, "left"),
    "point": Point(x=1.5, y=-2.25, z=1e-300),
    "quaternion_default": Quaternion(),
    "pose": pose(3.5, 7.5, 0.5, 0.75),
    "pose_stamped": PoseStamped(header=header(5, 6, "map"), pose=pose(-1.0, 2.0, -0.25, 1.0)),
    "pose_array_empty": PoseArray(header=header(1, 0, "map"), poses=[]),
    "pose_array_two": PoseArray(
        header=header(1, 2, "world"),
        poses=[pose(0.5, 0.5, 0.0, 1.0), pose(39.5, 0.5, 1.0, 0.0)],
    ),
    "map_meta_data": MapMetaData(
        map_load_time=Time(sec=3, nanosec=4),
        resolution=1.0,
        width=40,
        height=40,
        origin=pose(0.0, 0.0, 0.0, 1.0),
    ),
    "occupancy_grid_empty": OccupancyGrid(),
    "occupancy_grid_3x2": OccupancyGrid(
        header=header(10, 20, "map"),
        info=MapMetaData(
            map_load_time=Time(sec=10, nanosec=0),
            resolution=0.5,
            width=3,
            height=2,
            origin=pose(-0.75, -0.5, 0.0, 1.0),
        ),
        data=[0, 100, -1, 0, 127, -128],
    ),
    "sensor_reading_empty_left": reading(
        header(0, 1, "left"), 0, SensorReading.EMPTY, math.nan, 40.0
    ),
    "sensor_reading_wall_ahead": reading(
        header(12, 500_000_000, "ahead"), 1, SensorReading.WALL, 0.0, 40.0
    ),
    "sensor_reading_target_right": reading(
        header(-1, 999_999_999, "right"), 2**40 + 5, SensorReading.TARGET, 24.0, 40.0
    ),
    "sensor_reading_max_step": reading(
        header(2**31 - 1, 0, "ahead"), 2**64 - 1, SensorReading.WALL, 39.0, 40.0
    ),
    "move_left": Move(header=header(1, 0, ""), step=0, move=Move.LEFT),
    "move_ahead": Move(header=header(2, 5, ""), step=7, move=Move.AHEAD),
    "move_right": Move(header=header(3, 9, "robot"), step=2**33, move=Move.RIGHT),
    "outcome_nothing": Outcome(
        header=header(4, 0, ""), step=7, result=Outcome.NOTHING, targets_remaining=40
    ),
    "outcome_capture": Outcome(
        header=header(4, 1, ""), step=8, result=Outcome.CAPTURE, targets_remaining=39
    ),
    "outcome_collision_unknown": Outcome(
        header=header(4, 2, ""), step=9, result=Outcome.COLLISION, targets_remaining=-1
    ),
    "beacon_mission_complete": Beacon(
        header=header(100, 0, ""),
        step=12345,
        reason=Beacon.MISSION_COMPLETE,
        detail="all 40 targets captured",
    ),
    "beacon_stuck_empty_detail": Beacon(
        header=header(100, 1, ""), step=99, reason=Beacon.STUCK, detail=""
    ),
    "beacon_fault_unicode": Beacon(
        header=header(100, 2, "robot"),
        step=3,
        reason=Beacon.FAULT,
        detail="capteur gauche: pas de données — ü ✓",
    ),
    "duration": Duration(sec=-3, nanosec=999_999_999),
    "color_rgba": ColorRGBA(r=0.0, g=0.5, b=1.0, a=0.25),
    "vector3": Vector3(x=0.6, y=-0.6, z=1e10),
    "uv_coordinate": UVCoordinate(u=0.125, v=0.875),
    "mesh_file": MeshFile(filename="robot.dae", data=[0, 255, 7]),
    "compressed_image": CompressedImage(
        header=header(9, 10, "camera"), format="jpeg", data=[255, 216, 255]
    ),
    "marker_default": Marker(),
    "marker_line_list": line_list_marker(),
    "marker_array_empty": MarkerArray(),
    "marker_array_two": MarkerArray(
        markers=[
            line_list_marker(),
            Marker(
                header=header(7, 8, "map"),
                ns="targets",
                id=0,
                type=Marker.CUBE_LIST,
                action=Marker.DELETEALL,
                pose=pose(0.0, 0.0, 0.0, 1.0),
                scale=Vector3(x=0.6, y=0.6, z=0.6),
                color=ColorRGBA(r=0.125, g=0.75, b=0.125, a=1.0),
                points=[Point(x=2.5, y=0.5, z=0.0)],
            ),
        ]
    ),
}

# --------------------------------------------------------------------------
# Schemas, as rosbag2 builds them.

SEPARATOR = "=" * 80
# rosbag2_cpp's MSG_FIELD_TYPE_REGEX, verbatim.
FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8",
    "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
}  # fmt: skip


def type_name(msg_type) -> str:
    """'pkg/msg/Name' of a generated message class."""
    module = msg_type.__module__.split(".")[0]
    return f"{module}/msg/{msg_type.__name__}"


def msg_text(name: str) -> tuple[str, str]:
    """(package, .msg text) of 'pkg/Name' or 'pkg/msg/Name' from share/."""
    parts = name.split("/")
    package, base = parts[0], parts[-1]
    path = Path(get_package_share_directory(package)) / "msg" / f"{base}.msg"
    return package, path.read_text(encoding="utf-8")


def full_text(root: str) -> str:
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RuntimeError(f"max recursion depth resolving {root}")
        package, text = msg_text(name)
        deps = set()
        for m in FIELD_TYPE_RE.finditer(text):
            t = m.group(1)
            if t in PRIMITIVES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
        result = text
        for dep in sorted(deps):  # std::set<std::string> order
            if dep not in seen:
                seen.add(dep)
                result += "\n" + SEPARATOR + "\nMSG: " + dep + "\n" + append(dep, depth - 1)
        return result

    return append(root, 50)


# --------------------------------------------------------------------------
# CDR layout, to find the padding bytes Fast CDR leaves uninitialised.

SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float": 4,
    "int64": 8, "uint64": 8, "double": 8,
}  # fmt: skip


class Layout:
    """Walks a message as plain CDR does; records padding offsets (body-relative)."""

    def __init__(self) -> None:
        self.pos = 0
        self.padding: list[int] = []

    def align(self, n: int) -> None:
        while self.pos % n:
            self.padding.append(self.pos)
            self.pos += 1

    def value(self, slot_type, v) -> None:
        if isinstance(slot_type, BasicType):
            size = SIZES[slot_type.typename]
            self.align(size)
            self.pos += size
        elif isinstance(slot_type, AbstractWString):
            raise NotImplementedError("wstring")
        elif isinstance(slot_type, AbstractString):
            self.align(4)
            self.pos += 4 + len(v.encode("utf-8")) + 1
        elif isinstance(slot_type, NamespacedType):
            self.message(v)
        elif isinstance(slot_type, AbstractSequence):
            self.align(4)
            self.pos += 4
            for e in v:
                self.value(slot_type.value_type, e)
        elif isinstance(slot_type, Array):
            for e in v:
                self.value(slot_type.value_type, e)
        else:
            raise NotImplementedError(repr(slot_type))

    def message(self, msg) -> None:
        fields = list(msg.get_fields_and_field_types())
        for name, slot_type in zip(fields, msg.SLOT_TYPES, strict=True):
            self.value(slot_type, getattr(msg, name))


def cleared(msg) -> bytes:
    raw = serialize_message(msg)
    if raw[:4] != b"\x00\x01\x00\x00":
        raise AssertionError(f"unexpected encapsulation {raw[:4].hex()}")
    layout = Layout()
    layout.message(msg)
    if 4 + layout.pos != len(raw):
        raise AssertionError(f"layout says {4 + layout.pos} bytes, rclpy wrote {len(raw)}")
    out = bytearray(raw)
    for p in layout.padding:
        out[4 + p] = 0
    return bytes(out)


# --------------------------------------------------------------------------
# Comparing messages of either kind (rclpy or mcap_ros2 dynamic), NaN-aware.


def plain(obj):
    if hasattr(obj, "get_fields_and_field_types"):
        return {k: plain(getattr(obj, k)) for k in obj.get_fields_and_field_types()}
    if hasattr(obj, "__slots__") and not isinstance(obj, (str, bytes)):
        return {k: plain(getattr(obj, k)) for k in obj.__slots__}
    # uint8[]: rclpy gives array('B'), mcap_ros2 bytes.
    if isinstance(obj, (list, tuple, bytes)) or type(obj).__name__ in ("array", "ndarray"):
        return [plain(e) for e in obj]
    if isinstance(obj, float) and math.isnan(obj):
        return "NaN"
    return obj


def same(a, b) -> bool:
    return plain(a) == plain(b)


def main() -> int:
    # The wheels need no sourced setup; the packages are in this venv's prefix.
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    GOLDEN.mkdir(parents=True, exist_ok=True)
    (GOLDEN / "schema").mkdir(exist_ok=True)
    for old in list(GOLDEN.glob("*.cdr")) + list((GOLDEN / "schema").glob("*.ros2msg")):
        old.unlink()

    schemas: dict[str, str] = {}
    mcap_buf = io.BytesIO()
    writer = McapRos2Writer(mcap_buf)
    registered = {}
    for name, msg in SAMPLES.items():
        tname = type_name(type(msg))
        if tname not in schemas:
            schemas[tname] = full_text(tname)
            registered[tname] = writer.register_msgdef(tname, schemas[tname])
        schema = schemas[tname]

        data = cleared(msg)
        back = deserialize_message(data, type(msg))
        if not same(back, msg):
            raise AssertionError(f"{name}: rclpy does not read back the sample")
        mcap_bytes = serialize_dynamic(tname, schema)[tname](msg)
        if mcap_bytes != data:
            raise AssertionError(
                f"{name}: mcap_ros2 encodes {mcap_bytes.hex()}, rclpy {data.hex()}"
            )
        decoded = generate_dynamic(tname, schema)[tname](data)
        if not same(decoded, msg):
            raise AssertionError(f"{name}: mcap_ros2 decodes {decoded!r}")
        writer.write_message(f"/{name}", registered[tname], msg, log_time=1, publish_time=1)

        (GOLDEN / f"{name}.cdr").write_bytes(data)
        print(f"{name:32} {tname:32} {len(data):4} bytes")
    writer.finish()

    mcap_buf.seek(0)
    count = 0
    for m in read_ros2_messages(mcap_buf):
        sample = SAMPLES[m.channel.topic[1:]]
        if m.schema.data.decode() != schemas[m.schema.name]:
            raise AssertionError(f"{m.schema.name}: schema changed in the MCAP round trip")
        if not same(m.ros_msg, sample):
            raise AssertionError(f"{m.channel.topic}: MCAP round trip gives {m.ros_msg!r}")
        count += 1
    if count != len(SAMPLES):
        raise AssertionError(f"MCAP gave back {count} of {len(SAMPLES)} messages")

    for tname, text in schemas.items():
        path = GOLDEN / "schema" / (tname.replace("/", "__") + ".ros2msg")
        path.write_bytes(text.encode("utf-8"))
        print(f"schema {tname:32} {len(text):5} chars, {text.count('MSG: ')} dependencies")
    print(f"ok: {len(SAMPLES)} samples, {len(schemas)} schemas, MCAP round trip checked")
    return 0


if __name__ == "__main__":
    sys.exit(main())
