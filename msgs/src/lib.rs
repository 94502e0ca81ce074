//! Rust mirrors of the `kohonav_msgs` ROS 2 interfaces (the `.msg` files in
//! `msg/` beside this crate) and of the standard ROS 2 types the kohonav stack
//! uses.
//!
//! * Each struct has the fields of its `.msg` file in the same order, with the
//!   same types, so serde + CDR (what ros2-client and rustdds use) puts it on
//!   the wire exactly as rclpy does. `.msg` constants are associated consts.
//! * [`RosMessage`] gives each type its ROS type name and its MCAP schema in
//!   `ros2msg` encoding, concatenated the way rosbag2 does it (see [`schema`]).
//! * [`encode`] / [`decode`] turn a message into a serialized message (CDR with
//!   the 4-byte encapsulation header) and back, byte-identical to
//!   `rclpy.serialization.serialize_message` except that padding bytes are
//!   zero here (Fast CDR leaves them uninitialised).
//! * `validate()` on each kohonav message checks the contract the `.msg`
//!   comments state.
//!
//! ros2-client's publishers and subscriptions need only `Serialize` /
//! `DeserializeOwned`, so these types can be published directly, with
//! `MessageTypeName::new(T::PACKAGE, T::NAME)`.

use serde::{Deserialize, Serialize, de::DeserializeOwned};

mod cdr;
pub mod schema;
mod validate;

pub use cdr::{CDR_BE, CDR_LE, Error, decode, encode, try_encode};
pub use validate::ValidationError;

/// A ROS 2 message type mirrored in Rust.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// The ROS package, e.g. `kohonav_msgs`.
    const PACKAGE: &'static str;
    /// The message name inside the package, e.g. `SensorReading`.
    const NAME: &'static str;
    /// The full ROS type name, e.g. `kohonav_msgs/msg/SensorReading` (what an
    /// MCAP schema record and rosbag2 call the type).
    const TYPE_NAME: &'static str;
    /// The type's own `.msg` text, byte for byte as installed in
    /// `share/<package>/msg/<Name>.msg`.
    const DEFINITION: &'static str;
    /// The REP-2011 type hash (`RIHS01_` and 64 hex digits) as ROS 2 Kilted computes it: the
    /// `type_hashes` entry of `share/<package>/msg/<Name>.json`. Every endpoint of the type
    /// announces it in discovery, as rmw does, and rosbag2 writes it into a bag's metadata.
    const TYPE_HASH: &'static str;

    /// The complete `ros2msg` schema: [`Self::DEFINITION`] followed by every
    /// type it depends on, as rosbag2 writes it into an MCAP schema record.
    fn schema_text() -> &'static str;
}

macro_rules! ros_message {
    ($ty:ty, $pkg:literal, $name:literal, $file:literal, $hash:literal) => {
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const TYPE_NAME: &'static str = concat!($pkg, "/msg/", $name);
            const DEFINITION: &'static str = include_str!($file);
            const TYPE_HASH: &'static str = $hash;

            fn schema_text() -> &'static str {
                static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
                TEXT.get_or_init(|| {
                    $crate::schema::full_text(<Self as $crate::RosMessage>::TYPE_NAME)
                        .expect("every dependency of a bundled definition is bundled")
                })
            }
        }
    };
}

/// `builtin_interfaces` (ROS 2 Kilted).
pub mod builtin_interfaces {
    use super::*;

    /// `builtin_interfaces/msg/Time`: ROS time as seconds and nanoseconds.
    #[derive(
        Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
    )]
    pub struct Time {
        /// Seconds, valid over all `i32` values.
        pub sec: i32,
        /// Nanoseconds in `[0, 1e9)`, added to `sec`.
        pub nanosec: u32,
    }
    ros_message!(
        Time,
        "builtin_interfaces",
        "Time",
        "../ros_std/builtin_interfaces/msg/Time.msg",
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"
    );

    impl Time {
        pub const fn new(sec: i32, nanosec: u32) -> Self {
            Self { sec, nanosec }
        }

        /// From nanoseconds since the epoch of the clock (negative values
        /// allowed). Seconds beyond the `i32` range saturate.
        pub fn from_nanos(nanos: i64) -> Self {
            let sec = nanos.div_euclid(1_000_000_000);
            let nanosec = nanos.rem_euclid(1_000_000_000) as u32;
            match i32::try_from(sec) {
                Ok(sec) => Self { sec, nanosec },
                Err(_) if sec < 0 => Self::new(i32::MIN, 0),
                Err(_) => Self::new(i32::MAX, 999_999_999),
            }
        }

        /// Nanoseconds since the epoch of the clock.
        pub fn as_nanos(&self) -> i64 {
            i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
        }
    }

    /// `builtin_interfaces/msg/Duration`: a signed span of ROS time.
    #[derive(
        Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
    )]
    pub struct Duration {
        /// Seconds, valid over all `i32` values.
        pub sec: i32,
        /// Nanoseconds in `[0, 1e9)`, added to `sec`.
        pub nanosec: u32,
    }
    ros_message!(
        Duration,
        "builtin_interfaces",
        "Duration",
        "../ros_std/builtin_interfaces/msg/Duration.msg",
        "RIHS01_e8d009f659816f758b75334ee1a9ca5b5c0b859843261f14c7f937349599d93b"
    );
}

/// `std_msgs` (ROS 2 Kilted).
pub mod std_msgs {
    use super::*;
    use crate::builtin_interfaces::Time;

    /// `std_msgs/msg/Header`: timestamp and coordinate frame.
    #[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: String,
    }
    ros_message!(
        Header,
        "std_msgs",
        "Header",
        "../ros_std/std_msgs/msg/Header.msg",
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
    );

    impl Header {
        pub fn new(stamp: Time, frame_id: impl Into<String>) -> Self {
            Self {
                stamp,
                frame_id: frame_id.into(),
            }
        }
    }

    /// `std_msgs/msg/ColorRGBA`: each channel in `[0, 1]`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct ColorRGBA {
        pub r: f32,
        pub g: f32,
        pub b: f32,
        pub a: f32,
    }
    ros_message!(
        ColorRGBA,
        "std_msgs",
        "ColorRGBA",
        "../ros_std/std_msgs/msg/ColorRGBA.msg",
        "RIHS01_77a7a5b9ae477306097665106e0413ba74440245b1f3d0c6d6405fe5c7813fe8"
    );

    impl ColorRGBA {
        pub const fn new(r: f32, g: f32, b: f32, a: f32) -> Self {
            Self { r, g, b, a }
        }
    }
}

/// `geometry_msgs` (ROS 2 Kilted), the types the kohonav stack uses.
pub mod geometry_msgs {
    use super::*;
    use crate::std_msgs::Header;

    /// `geometry_msgs/msg/Point`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
    ros_message!(
        Point,
        "geometry_msgs",
        "Point",
        "../ros_std/geometry_msgs/msg/Point.msg",
        "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"
    );

    /// `geometry_msgs/msg/Quaternion`. The default is the identity rotation
    /// (`w = 1`), as in the `.msg` file.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }
    ros_message!(
        Quaternion,
        "geometry_msgs",
        "Quaternion",
        "../ros_std/geometry_msgs/msg/Quaternion.msg",
        "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684"
    );

    impl Default for Quaternion {
        fn default() -> Self {
            Self::IDENTITY
        }
    }

    impl Quaternion {
        pub const IDENTITY: Self = Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };

        /// A rotation by `yaw` radians about the z axis.
        pub fn from_yaw(yaw: f64) -> Self {
            let (s, c) = (yaw / 2.0).sin_cos();
            Self {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            }
        }
    }

    /// `geometry_msgs/msg/Pose`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Pose {
        pub position: Point,
        pub orientation: Quaternion,
    }
    ros_message!(
        Pose,
        "geometry_msgs",
        "Pose",
        "../ros_std/geometry_msgs/msg/Pose.msg",
        "RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa"
    );

    /// `geometry_msgs/msg/PoseStamped`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct PoseStamped {
        pub header: Header,
        pub pose: Pose,
    }
    ros_message!(
        PoseStamped,
        "geometry_msgs",
        "PoseStamped",
        "../ros_std/geometry_msgs/msg/PoseStamped.msg",
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
    );

    /// `geometry_msgs/msg/PoseArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct PoseArray {
        pub header: Header,
        pub poses: Vec<Pose>,
    }
    ros_message!(
        PoseArray,
        "geometry_msgs",
        "PoseArray",
        "../ros_std/geometry_msgs/msg/PoseArray.msg",
        "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0"
    );

    /// `geometry_msgs/msg/Vector3`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Vector3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
    ros_message!(
        Vector3,
        "geometry_msgs",
        "Vector3",
        "../ros_std/geometry_msgs/msg/Vector3.msg",
        "RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"
    );
}

/// `nav_msgs` (ROS 2 Kilted), the types the kohonav stack uses.
pub mod nav_msgs {
    use super::*;
    use crate::builtin_interfaces::Time;
    use crate::geometry_msgs::Pose;
    use crate::std_msgs::Header;

    /// `nav_msgs/msg/MapMetaData`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct MapMetaData {
        pub map_load_time: Time,
        /// Metres per cell.
        pub resolution: f32,
        /// Cells.
        pub width: u32,
        /// Cells.
        pub height: u32,
        /// Real-world pose of the bottom left corner of cell (0, 0).
        pub origin: Pose,
    }
    ros_message!(
        MapMetaData,
        "nav_msgs",
        "MapMetaData",
        "../ros_std/nav_msgs/msg/MapMetaData.msg",
        "RIHS01_2772d4b2000ef2b35dbaeb80fd3946c1369f817fb4f75677d916d27c17d763c8"
    );

    /// `nav_msgs/msg/OccupancyGrid`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct OccupancyGrid {
        pub header: Header,
        pub info: MapMetaData,
        /// Row-major from cell (0, 0); index `x + y * width`. Conventionally 0
        /// free, 100 occupied, -1 unknown.
        pub data: Vec<i8>,
    }
    ros_message!(
        OccupancyGrid,
        "nav_msgs",
        "OccupancyGrid",
        "../ros_std/nav_msgs/msg/OccupancyGrid.msg",
        "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
    );
}

/// `sensor_msgs` (ROS 2 Kilted): only what `visualization_msgs/Marker` contains.
pub mod sensor_msgs {
    use super::*;
    use crate::std_msgs::Header;

    /// `sensor_msgs/msg/CompressedImage` (a marker's embedded texture).
    #[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
    pub struct CompressedImage {
        pub header: Header,
        /// e.g. `png`, `rgb8; jpeg compressed bgr8`.
        pub format: String,
        pub data: Vec<u8>,
    }
    ros_message!(
        CompressedImage,
        "sensor_msgs",
        "CompressedImage",
        "../ros_std/sensor_msgs/msg/CompressedImage.msg",
        "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a"
    );
}

/// `visualization_msgs` (ROS 2 Kilted): markers for RViz and Foxglove.
pub mod visualization_msgs {
    use super::*;
    use crate::builtin_interfaces::Duration;
    use crate::geometry_msgs::{Point, Pose, Vector3};
    use crate::sensor_msgs::CompressedImage;
    use crate::std_msgs::{ColorRGBA, Header};

    /// `visualization_msgs/msg/UVCoordinate`: a texture coordinate in `[0, 1]`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct UVCoordinate {
        pub u: f32,
        pub v: f32,
    }
    ros_message!(
        UVCoordinate,
        "visualization_msgs",
        "UVCoordinate",
        "../ros_std/visualization_msgs/msg/UVCoordinate.msg",
        "RIHS01_f27f7ed21fe360c6066944f856b801a0c0d1e94e815b6886444b42d90b196a26"
    );

    /// `visualization_msgs/msg/MeshFile`: a mesh sent inside the message.
    #[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
    pub struct MeshFile {
        pub filename: String,
        pub data: Vec<u8>,
    }
    ros_message!(
        MeshFile,
        "visualization_msgs",
        "MeshFile",
        "../ros_std/visualization_msgs/msg/MeshFile.msg",
        "RIHS01_7710ece15a148fb7c9b546364cfb215bb06098087bd6394fe5b73a493508f8c4"
    );

    /// `visualization_msgs/msg/Marker`, every field of the Kilted definition in its order
    /// (the texture and mesh fields included, empty when unused).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Marker {
        pub header: Header,
        /// With `id`, names the object across messages.
        pub ns: String,
        pub id: i32,
        /// [`Self::ARROW`] ... [`Self::ARROW_STRIP`].
        pub r#type: i32,
        /// [`Self::ADD`], [`Self::DELETE`] or [`Self::DELETEALL`].
        pub action: i32,
        pub pose: Pose,
        pub scale: Vector3,
        pub color: ColorRGBA,
        /// Zero: forever.
        pub lifetime: Duration,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        /// Empty, or one per point.
        pub colors: Vec<ColorRGBA>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<UVCoordinate>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }
    ros_message!(
        Marker,
        "visualization_msgs",
        "Marker",
        "../ros_std/visualization_msgs/msg/Marker.msg",
        "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0"
    );

    impl Marker {
        pub const ARROW: i32 = 0;
        pub const CUBE: i32 = 1;
        pub const SPHERE: i32 = 2;
        pub const CYLINDER: i32 = 3;
        pub const LINE_STRIP: i32 = 4;
        pub const LINE_LIST: i32 = 5;
        pub const CUBE_LIST: i32 = 6;
        pub const SPHERE_LIST: i32 = 7;
        pub const POINTS: i32 = 8;
        pub const TEXT_VIEW_FACING: i32 = 9;
        pub const MESH_RESOURCE: i32 = 10;
        pub const TRIANGLE_LIST: i32 = 11;
        pub const ARROW_STRIP: i32 = 12;

        pub const ADD: i32 = 0;
        pub const MODIFY: i32 = 0;
        pub const DELETE: i32 = 2;
        pub const DELETEALL: i32 = 3;
    }

    /// `visualization_msgs/msg/MarkerArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MarkerArray {
        pub markers: Vec<Marker>,
    }
    ros_message!(
        MarkerArray,
        "visualization_msgs",
        "MarkerArray",
        "../ros_std/visualization_msgs/msg/MarkerArray.msg",
        "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf"
    );
}

use builtin_interfaces::Time;
use std_msgs::Header;

/// `kohonav_msgs/msg/SensorReading`: one reading of one of the robot's three
/// range sensors (see `msg/SensorReading.msg`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorReading {
    /// `frame_id` names the sensor: [`Self::FRAME_LEFT`], [`Self::FRAME_AHEAD`]
    /// or [`Self::FRAME_RIGHT`].
    pub header: Header,
    /// The decision step; the same for the three readings of one step.
    pub step: u64,
    /// [`Self::EMPTY`], [`Self::WALL`] or [`Self::TARGET`].
    pub kind: u8,
    /// Free cells between the robot and the object; NaN when `kind` is EMPTY.
    pub distance: f32,
    /// How far the sensor sees, in cells.
    pub max_range: f32,
}
ros_message!(
    SensorReading,
    "kohonav_msgs",
    "SensorReading",
    "../msg/SensorReading.msg",
    "RIHS01_6faeb5ad90d18a93fe59cae2017c6060d4836276825392badf9c12e5e3e06d5a"
);

impl SensorReading {
    pub const EMPTY: u8 = 0;
    pub const WALL: u8 = 1;
    pub const TARGET: u8 = 2;

    /// `header.frame_id` of the sensor at heading −45°.
    pub const FRAME_LEFT: &'static str = "left";
    /// `header.frame_id` of the sensor along the heading.
    pub const FRAME_AHEAD: &'static str = "ahead";
    /// `header.frame_id` of the sensor at heading +45°.
    pub const FRAME_RIGHT: &'static str = "right";
    /// The three valid frame ids, in the order left, ahead, right.
    pub const FRAME_IDS: [&'static str; 3] =
        [Self::FRAME_LEFT, Self::FRAME_AHEAD, Self::FRAME_RIGHT];

    /// A reading that sees nothing (distance NaN).
    pub fn empty(stamp: Time, frame_id: &str, step: u64, max_range: f32) -> Self {
        Self {
            header: Header::new(stamp, frame_id),
            step,
            kind: Self::EMPTY,
            distance: f32::NAN,
            max_range,
        }
    }

    /// A reading that sees a wall or a target (`kind`) at `distance` free cells.
    pub fn seen(
        stamp: Time,
        frame_id: &str,
        step: u64,
        kind: u8,
        distance: f32,
        max_range: f32,
    ) -> Self {
        Self {
            header: Header::new(stamp, frame_id),
            step,
            kind,
            distance,
            max_range,
        }
    }
}

/// `kohonav_msgs/msg/Move`: the move made at one decision step.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Move {
    pub header: Header,
    /// The step of the readings this move was computed from.
    pub step: u64,
    /// [`Self::LEFT`], [`Self::AHEAD`] or [`Self::RIGHT`].
    pub r#move: u8,
}
ros_message!(
    Move,
    "kohonav_msgs",
    "Move",
    "../msg/Move.msg",
    "RIHS01_7173af349d702328d7fe2fc31e05e4cfa94e9a42a48f8647f44e5768008d8ea5"
);

impl Move {
    /// Turn 45° to the left, in place.
    pub const LEFT: u8 = 0;
    /// Advance one cell along the heading.
    pub const AHEAD: u8 = 1;
    /// Turn 45° to the right, in place.
    pub const RIGHT: u8 = 2;
}

/// `kohonav_msgs/msg/Outcome`: what a move led to.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Outcome {
    pub header: Header,
    /// The step whose move caused this outcome.
    pub step: u64,
    /// [`Self::NOTHING`], [`Self::CAPTURE`] or [`Self::COLLISION`].
    pub result: u8,
    /// Targets left after the move; [`Self::TARGETS_UNKNOWN`] when the robot
    /// cannot know.
    pub targets_remaining: i32,
}
ros_message!(
    Outcome,
    "kohonav_msgs",
    "Outcome",
    "../msg/Outcome.msg",
    "RIHS01_415ce19fa645bc6bfa8ab8f4f164486068679071d5ad270365cccd5d04c2f652"
);

impl Outcome {
    pub const NOTHING: u8 = 0;
    pub const CAPTURE: u8 = 1;
    pub const COLLISION: u8 = 2;
    /// `targets_remaining` when the robot cannot know (not a `.msg` constant).
    pub const TARGETS_UNKNOWN: i32 = -1;
}

/// `kohonav_msgs/msg/Beacon`: the robot halted and needs a human.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Beacon {
    pub header: Header,
    /// The last decision step taken (0 if none).
    pub step: u64,
    /// One of the reason constants.
    pub reason: u8,
    /// Human-readable explanation; may be empty.
    pub detail: String,
}
ros_message!(
    Beacon,
    "kohonav_msgs",
    "Beacon",
    "../msg/Beacon.msg",
    "RIHS01_80d24ba68ba47a7b70bb9d7d50b463ef780edaa098d040927ed3b1932f8bdc81"
);

impl Beacon {
    pub const MISSION_COMPLETE: u8 = 0;
    pub const STUCK: u8 = 1;
    pub const SENSOR_TIMEOUT: u8 = 2;
    pub const OPERATOR_HALT: u8 = 3;
    pub const FAULT: u8 = 4;
}

#[cfg(test)]
mod tests {
    use super::*;
    use geometry_msgs::Quaternion;

    #[test]
    fn time_from_and_to_nanos() {
        assert_eq!(Time::from_nanos(-1_700_000_000), Time::new(-2, 300_000_000));
        assert_eq!(Time::from_nanos(1_500_000_001), Time::new(1, 500_000_001));
        assert_eq!(Time::new(-2, 300_000_000).as_nanos(), -1_700_000_000);
        assert_eq!(Time::from_nanos(i64::MAX), Time::new(i32::MAX, 999_999_999));
        assert_eq!(Time::from_nanos(i64::MIN), Time::new(i32::MIN, 0));
    }

    #[test]
    fn defaults_follow_the_msg_files() {
        assert_eq!(Quaternion::default().w, 1.0);
        assert_eq!(Quaternion::from_yaw(0.0), Quaternion::IDENTITY);
        assert!(
            SensorReading::empty(Time::default(), "left", 0, 40.0)
                .distance
                .is_nan()
        );
    }
}
