//! Rust encodes exactly the bytes rclpy serializes (tests/golden/*.cdr, made by
//! tools/make_golden.py from the same sample values), and decodes them back.

use std::collections::BTreeSet;
use std::fmt::Debug;
use std::path::{Path, PathBuf};

use kohonav_msgs::builtin_interfaces::{Duration, Time};
use kohonav_msgs::geometry_msgs::{Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3};
use kohonav_msgs::nav_msgs::{MapMetaData, OccupancyGrid};
use kohonav_msgs::sensor_msgs::CompressedImage;
use kohonav_msgs::std_msgs::{ColorRGBA, Header};
use kohonav_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading, decode, encode};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn golden(name: &str) -> Vec<u8> {
    let path = golden_dir().join(format!("{name}.cdr"));
    std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run msgs/tools/make_golden.py with .venv-ros/bin/python)",
            path.display()
        )
    })
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header::new(Time::new(sec, nanosec), frame_id)
}

fn pose(x: f64, y: f64, qz: f64, qw: f64) -> Pose {
    Pose {
        position: Point { x, y, z: 0.0 },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: qz,
            w: qw,
        },
    }
}

fn reading(h: Header, step: u64, kind: u8, distance: f32, max_range: f32) -> SensorReading {
    SensorReading {
        header: h,
        step,
        kind,
        distance,
        max_range,
    }
}

fn point(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

/// make_golden.py's `line_list_marker()`: every field set.
fn line_list_marker() -> Marker {
    Marker {
        header: header(7, 8, "map"),
        ns: "sensor_rays".into(),
        id: 2,
        r#type: Marker::LINE_LIST,
        action: Marker::ADD,
        pose: pose(0.0, 0.0, 0.0, 1.0),
        scale: Vector3 {
            x: 0.15,
            y: 0.0,
            z: 0.0,
        },
        color: ColorRGBA::new(1.0, 0.25, 0.0, 0.75),
        lifetime: Duration {
            sec: 1,
            nanosec: 500_000_000,
        },
        frame_locked: true,
        points: vec![point(0.5, 0.5, 0.0), point(3.5, -2.5, 0.25)],
        colors: vec![
            ColorRGBA::new(0.0, 1.0, 0.0, 1.0),
            ColorRGBA::new(0.5, 0.5, 0.5, 0.5),
        ],
        texture_resource: "embedded://tex".into(),
        texture: CompressedImage {
            header: header(1, 2, "cam"),
            format: "png".into(),
            data: vec![137, 80, 78],
        },
        uv_coordinates: vec![
            UVCoordinate { u: 0.0, v: 1.0 },
            UVCoordinate { u: 0.25, v: 0.5 },
        ],
        text: "ray".into(),
        mesh_resource: "embedded://mesh".into(),
        mesh_file: MeshFile {
            filename: "m.stl".into(),
            data: vec![1, 2, 3, 4, 5],
        },
        mesh_use_embedded_materials: true,
    }
}

/// Encodes `value`, compares with the golden bytes, decodes them and compares
/// again (through `Debug`, so that NaN fields compare equal).
fn check<T: RosMessage + Debug>(name: &str, value: T, checked: &mut BTreeSet<String>) {
    let bytes = golden(name);
    let ours = encode(&value);
    assert_eq!(
        ours,
        bytes,
        "{name} ({}): Rust encoding differs from rclpy's",
        T::TYPE_NAME
    );
    let back: T = decode(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(format!("{back:?}"), format!("{value:?}"), "{name}");
    assert_eq!(encode(&back), bytes, "{name}: re-encoding");
    assert!(checked.insert(name.to_owned()), "{name} checked twice");
}

#[test]
fn rust_bytes_equal_rclpy_bytes() {
    let c = &mut BTreeSet::new();
    check("time_zero", Time::default(), c);
    check("time_negative", Time::new(-2, 300_000_000), c);
    check("header_default", Header::default(), c);
    check("header_left", header(1_700_000_000, 123_456_789, "left"), c);
    check(
        "point",
        Point {
            x: 1.5,
            y: -2.25,
            z: 1e-300,
        },
        c,
    );
    check("quaternion_default", Quaternion::default(), c);
    check("pose", pose(3.5, 7.5, 0.5, 0.75), c);
    check(
        "pose_stamped",
        PoseStamped {
            header: header(5, 6, "map"),
            pose: pose(-1.0, 2.0, -0.25, 1.0),
        },
        c,
    );
    check(
        "pose_array_empty",
        PoseArray {
            header: header(1, 0, "map"),
            poses: vec![],
        },
        c,
    );
    check(
        "pose_array_two",
        PoseArray {
            header: header(1, 2, "world"),
            poses: vec![pose(0.5, 0.5, 0.0, 1.0), pose(39.5, 0.5, 1.0, 0.0)],
        },
        c,
    );
    check(
        "map_meta_data",
        MapMetaData {
            map_load_time: Time::new(3, 4),
            resolution: 1.0,
            width: 40,
            height: 40,
            origin: pose(0.0, 0.0, 0.0, 1.0),
        },
        c,
    );
    check("occupancy_grid_empty", OccupancyGrid::default(), c);
    check(
        "occupancy_grid_3x2",
        OccupancyGrid {
            header: header(10, 20, "map"),
            info: MapMetaData {
                map_load_time: Time::new(10, 0),
                resolution: 0.5,
                width: 3,
                height: 2,
                origin: pose(-0.75, -0.5, 0.0, 1.0),
            },
            data: vec![0, 100, -1, 0, 127, -128],
        },
        c,
    );
    check(
        "sensor_reading_empty_left",
        SensorReading::empty(Time::new(0, 1), SensorReading::FRAME_LEFT, 0, 40.0),
        c,
    );
    check(
        "sensor_reading_wall_ahead",
        reading(
            header(12, 500_000_000, "ahead"),
            1,
            SensorReading::WALL,
            0.0,
            40.0,
        ),
        c,
    );
    check(
        "sensor_reading_target_right",
        reading(
            header(-1, 999_999_999, "right"),
            (1 << 40) + 5,
            SensorReading::TARGET,
            24.0,
            40.0,
        ),
        c,
    );
    check(
        "sensor_reading_max_step",
        reading(
            header(i32::MAX, 0, "ahead"),
            u64::MAX,
            SensorReading::WALL,
            39.0,
            40.0,
        ),
        c,
    );
    let mv = |h, step, r#move| Move {
        header: h,
        step,
        r#move,
    };
    check("move_left", mv(header(1, 0, ""), 0, Move::LEFT), c);
    check("move_ahead", mv(header(2, 5, ""), 7, Move::AHEAD), c);
    check(
        "move_right",
        mv(header(3, 9, "robot"), 1 << 33, Move::RIGHT),
        c,
    );
    let outcome = |h, step, result, targets_remaining| Outcome {
        header: h,
        step,
        result,
        targets_remaining,
    };
    check(
        "outcome_nothing",
        outcome(header(4, 0, ""), 7, Outcome::NOTHING, 40),
        c,
    );
    check(
        "outcome_capture",
        outcome(header(4, 1, ""), 8, Outcome::CAPTURE, 39),
        c,
    );
    check(
        "outcome_collision_unknown",
        outcome(
            header(4, 2, ""),
            9,
            Outcome::COLLISION,
            Outcome::TARGETS_UNKNOWN,
        ),
        c,
    );
    let beacon = |h, step, reason, detail: &str| Beacon {
        header: h,
        step,
        reason,
        detail: detail.to_owned(),
    };
    check(
        "beacon_mission_complete",
        beacon(
            header(100, 0, ""),
            12345,
            Beacon::MISSION_COMPLETE,
            "all 40 targets captured",
        ),
        c,
    );
    check(
        "beacon_stuck_empty_detail",
        beacon(header(100, 1, ""), 99, Beacon::STUCK, ""),
        c,
    );
    check(
        "beacon_fault_unicode",
        beacon(
            header(100, 2, "robot"),
            3,
            Beacon::FAULT,
            "capteur gauche: pas de données — ü ✓",
        ),
        c,
    );
    check(
        "duration",
        Duration {
            sec: -3,
            nanosec: 999_999_999,
        },
        c,
    );
    check("color_rgba", ColorRGBA::new(0.0, 0.5, 1.0, 0.25), c);
    check(
        "vector3",
        Vector3 {
            x: 0.6,
            y: -0.6,
            z: 1e10,
        },
        c,
    );
    check("uv_coordinate", UVCoordinate { u: 0.125, v: 0.875 }, c);
    check(
        "mesh_file",
        MeshFile {
            filename: "robot.dae".into(),
            data: vec![0, 255, 7],
        },
        c,
    );
    check(
        "compressed_image",
        CompressedImage {
            header: header(9, 10, "camera"),
            format: "jpeg".into(),
            data: vec![255, 216, 255],
        },
        c,
    );
    check("marker_default", Marker::default(), c);
    check("marker_line_list", line_list_marker(), c);
    check("marker_array_empty", MarkerArray::default(), c);
    check(
        "marker_array_two",
        MarkerArray {
            markers: vec![
                line_list_marker(),
                Marker {
                    header: header(7, 8, "map"),
                    ns: "targets".into(),
                    r#type: Marker::CUBE_LIST,
                    action: Marker::DELETEALL,
                    pose: pose(0.0, 0.0, 0.0, 1.0),
                    scale: Vector3 {
                        x: 0.6,
                        y: 0.6,
                        z: 0.6,
                    },
                    color: ColorRGBA::new(0.125, 0.75, 0.125, 1.0),
                    points: vec![point(2.5, 0.5, 0.0)],
                    ..Marker::default()
                },
            ],
        },
        c,
    );

    // Every golden file is checked, and nothing is checked without one.
    let on_disk: BTreeSet<String> = std::fs::read_dir(golden_dir())
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".cdr").map(str::to_owned)
        })
        .collect();
    assert_eq!(&on_disk, c);
}

#[test]
fn samples_satisfy_their_contracts() {
    for name in [
        "sensor_reading_empty_left",
        "sensor_reading_wall_ahead",
        "sensor_reading_target_right",
        "sensor_reading_max_step",
    ] {
        let r: SensorReading = decode(&golden(name)).unwrap();
        assert_eq!(r.validate(), Ok(()), "{name}");
    }
    for name in ["move_left", "move_ahead", "move_right"] {
        assert_eq!(decode::<Move>(&golden(name)).unwrap().validate(), Ok(()));
    }
    for name in [
        "outcome_nothing",
        "outcome_capture",
        "outcome_collision_unknown",
    ] {
        assert_eq!(decode::<Outcome>(&golden(name)).unwrap().validate(), Ok(()));
    }
    for name in [
        "beacon_mission_complete",
        "beacon_stuck_empty_detail",
        "beacon_fault_unicode",
    ] {
        assert_eq!(decode::<Beacon>(&golden(name)).unwrap().validate(), Ok(()));
    }
}

#[test]
fn big_endian_and_padding_are_accepted() {
    // The same Header in big-endian CDR, with the encapsulation options field
    // announcing 3 bytes of end padding.
    let mut be = vec![0x00, 0x00, 0x00, 0x03];
    be.extend_from_slice(&1_700_000_000i32.to_be_bytes());
    be.extend_from_slice(&123_456_789u32.to_be_bytes());
    be.extend_from_slice(&5u32.to_be_bytes());
    be.extend_from_slice(b"left\0");
    be.extend_from_slice(&[0, 0, 0]);
    let h: Header = decode(&be).unwrap();
    assert_eq!(h, header(1_700_000_000, 123_456_789, "left"));
    assert_eq!(encode(&h), golden("header_left"));
}
