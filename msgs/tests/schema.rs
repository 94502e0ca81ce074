//! Each type's MCAP `ros2msg` schema is exactly what rosbag2 would write for
//! it from the installed share/ directories (tests/golden/schema/*.ros2msg,
//! made by tools/make_golden.py, which also checks that the mcap_ros2 writer
//! and reader encode and decode the golden messages with these schemas).

use std::path::Path;

use kohonav_msgs::builtin_interfaces::{Duration, Time};
use kohonav_msgs::geometry_msgs::{Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3};
use kohonav_msgs::nav_msgs::{MapMetaData, OccupancyGrid};
use kohonav_msgs::schema::{self, SEPARATOR};
use kohonav_msgs::sensor_msgs::CompressedImage;
use kohonav_msgs::std_msgs::{ColorRGBA, Header};
use kohonav_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use kohonav_msgs::{Beacon, Move, Outcome, RosMessage, SensorReading};

fn golden_schema<T: RosMessage>() -> String {
    let file = format!("{}.ros2msg", T::TYPE_NAME.replace('/', "__"));
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden/schema")
        .join(file);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The `MSG:` names of a schema, in order.
fn dependencies(text: &str) -> Vec<&str> {
    text.lines()
        .filter_map(|l| l.strip_prefix("MSG: "))
        .collect()
}

/// Checks `T`'s schema against the golden file and the rules of the format;
/// `deps` is the expected order of the `MSG:` sections.
fn check<T: RosMessage>(deps: &[&str]) {
    let text = T::schema_text();
    assert_eq!(text, golden_schema::<T>(), "{}", T::TYPE_NAME);
    assert_eq!(text, schema::full_text(T::TYPE_NAME).unwrap());
    assert!(text.starts_with(T::DEFINITION), "{}", T::TYPE_NAME);
    assert_eq!(dependencies(text), deps, "{}", T::TYPE_NAME);
    // A REP-2011 hash: "RIHS01_" and 64 lowercase hex digits (rmw_dds_common parses no other).
    let hex = T::TYPE_HASH.strip_prefix("RIHS01_").unwrap_or_default();
    assert!(
        hex.len() == 64 && hex.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')),
        "{}: {}",
        T::TYPE_NAME,
        T::TYPE_HASH
    );

    // Each dependency appears once, after "\n" + 80 '=' + "\n", named
    // pkg/Name (no /msg/), and followed by its own definition verbatim.
    for dep in deps {
        let marker = format!("\n{SEPARATOR}\nMSG: {dep}\n");
        assert_eq!(text.matches(&marker).count(), 1, "{}: {dep}", T::TYPE_NAME);
        assert!(!dep.contains("/msg/"));
        let body = &text[text.find(&marker).unwrap() + marker.len()..];
        assert!(body.starts_with(schema::definition(dep).unwrap()));
    }
    assert_eq!(text.matches(SEPARATOR).count(), deps.len());
    for line in text.lines().filter(|l| l.starts_with("===")) {
        assert_eq!(line, SEPARATOR);
    }
}

const HEADER: [&str; 2] = ["std_msgs/Header", "builtin_interfaces/Time"];
const POSE: [&str; 3] = [
    "geometry_msgs/Pose",
    "geometry_msgs/Point",
    "geometry_msgs/Quaternion",
];

#[test]
fn schemas_match_rosbag2() {
    check::<Time>(&[]);
    check::<Header>(&["builtin_interfaces/Time"]);
    check::<Point>(&[]);
    check::<Quaternion>(&[]);
    check::<Pose>(&POSE[1..]);
    let pose_then_header = [POSE.as_slice(), HEADER.as_slice()].concat();
    check::<PoseStamped>(&pose_then_header);
    check::<PoseArray>(&pose_then_header);
    check::<MapMetaData>(&[
        "builtin_interfaces/Time",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
    ]);
    // Sorted at each level, depth first: MapMetaData pulls in Time and Pose
    // before std_msgs/Header is reached, so Header's Time is not repeated.
    check::<OccupancyGrid>(&[
        "nav_msgs/MapMetaData",
        "builtin_interfaces/Time",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
        "std_msgs/Header",
    ]);
    check::<SensorReading>(&HEADER);
    check::<Move>(&HEADER);
    check::<Outcome>(&HEADER);
    check::<Beacon>(&HEADER);

    check::<Duration>(&[]);
    check::<ColorRGBA>(&[]);
    check::<Vector3>(&[]);
    check::<UVCoordinate>(&[]);
    check::<MeshFile>(&[]);
    check::<CompressedImage>(&HEADER);
    // Marker's own fields in sorted order (builtin_interfaces < geometry_msgs <
    // sensor_msgs < std_msgs < visualization_msgs), each expanded depth first.
    let marker = [
        "builtin_interfaces/Duration",
        "geometry_msgs/Point",
        "geometry_msgs/Pose",
        "geometry_msgs/Quaternion",
        "geometry_msgs/Vector3",
        "sensor_msgs/CompressedImage",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "std_msgs/ColorRGBA",
        "visualization_msgs/MeshFile",
        "visualization_msgs/UVCoordinate",
    ];
    check::<Marker>(&marker);
    check::<MarkerArray>(&[["visualization_msgs/Marker"].as_slice(), &marker].concat());
}

#[test]
fn names() {
    assert_eq!(SensorReading::TYPE_NAME, "kohonav_msgs/msg/SensorReading");
    assert_eq!(
        (SensorReading::PACKAGE, SensorReading::NAME),
        ("kohonav_msgs", "SensorReading")
    );
    assert_eq!(OccupancyGrid::TYPE_NAME, "nav_msgs/msg/OccupancyGrid");
    assert_eq!(Time::TYPE_NAME, "builtin_interfaces/msg/Time");
    // Our definitions are the msg/ files themselves, comments included.
    assert!(SensorReading::DEFINITION.contains("uint8 EMPTY=0"));
    assert!(SensorReading::DEFINITION.starts_with('#'));
}
