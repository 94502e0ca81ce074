//! MCAP schemas in `ros2msg` encoding, built the way rosbag2 builds them.
//!
//! rosbag2 (`rosbag2_cpp::LocalMessageDefinitionSource::get_full_text`, and
//! before it `rosbag2_storage_mcap`'s `MessageDefinitionCache`) writes:
//!
//! * the root type's `.msg` file verbatim (comments, blank lines and the final
//!   newline kept);
//! * then, depth first, each type it depends on that has not been written yet:
//!   `"\n"`, a line of 80 `=`, a line `MSG: <name>`, and that type's `.msg` text.
//!
//! The dependencies of one definition are the non-primitive field types of its
//! lines, named as written (`std_msgs/Header`) or, without a package, in the
//! package of the definition (`Pose` in geometry_msgs is `geometry_msgs/Pose`);
//! they are visited in sorted order (rosbag2 keeps them in a `std::set`), and
//! the name after `MSG:` is that `package/Name` form, without `/msg/`.

use std::collections::{BTreeSet, HashSet};

use crate::RosMessage;
use crate::builtin_interfaces::{Duration, Time};
use crate::geometry_msgs::{Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3};
use crate::nav_msgs::{MapMetaData, OccupancyGrid};
use crate::sensor_msgs::CompressedImage;
use crate::std_msgs::{ColorRGBA, Header};
use crate::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use crate::{Beacon, Move, Outcome, SensorReading};

/// The separator line rosbag2 writes before each dependency (80 `=`).
pub const SEPARATOR: &str =
    "================================================================================";

/// rosbag2's limit on nesting depth when resolving definitions.
const MAX_DEPTH: usize = 50;

/// Field types that are not messages (rosbag2's list).
const PRIMITIVE_TYPES: [&str; 14] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string",
];

struct Entry {
    package: &'static str,
    name: &'static str,
    text: &'static str,
}

const fn entry<T: RosMessage>() -> Entry {
    Entry {
        package: T::PACKAGE,
        name: T::NAME,
        text: T::DEFINITION,
    }
}

/// Every definition this crate bundles.
const BUNDLED: [Entry; 21] = [
    entry::<Time>(),
    entry::<Duration>(),
    entry::<Header>(),
    entry::<ColorRGBA>(),
    entry::<Point>(),
    entry::<Quaternion>(),
    entry::<Pose>(),
    entry::<Vector3>(),
    entry::<PoseStamped>(),
    entry::<PoseArray>(),
    entry::<MapMetaData>(),
    entry::<OccupancyGrid>(),
    entry::<CompressedImage>(),
    entry::<UVCoordinate>(),
    entry::<MeshFile>(),
    entry::<Marker>(),
    entry::<MarkerArray>(),
    entry::<SensorReading>(),
    entry::<Move>(),
    entry::<Outcome>(),
    entry::<Beacon>(),
];

/// Why a schema could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SchemaError {
    #[error("not a ROS message type name (expected pkg/Name or pkg/msg/Name): {0:?}")]
    BadTypeName(String),
    #[error("no bundled .msg definition for {0}")]
    NotBundled(String),
    #[error("definitions nest deeper than {MAX_DEPTH} levels under {0}")]
    TooDeep(String),
}

fn split_type_name(type_name: &str) -> Result<(&str, &str), SchemaError> {
    let bad = || SchemaError::BadTypeName(type_name.to_owned());
    let parts: Vec<&str> = type_name.split('/').collect();
    let (package, name) = match parts.as_slice() {
        [package, name] | [package, "msg", name] => (*package, *name),
        _ => return Err(bad()),
    };
    let ros_name = |s: &str| {
        s.starts_with(|c: char| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if ros_name(package) && ros_name(name) {
        Ok((package, name))
    } else {
        Err(bad())
    }
}

/// The bundled `.msg` text of a type, named `pkg/Name` or `pkg/msg/Name`.
pub fn definition(type_name: &str) -> Result<&'static str, SchemaError> {
    let (package, name) = split_type_name(type_name)?;
    BUNDLED
        .iter()
        .find(|e| e.package == package && e.name == name)
        .map(|e| e.text)
        .ok_or_else(|| SchemaError::NotBundled(type_name.to_owned()))
}

/// The message types a `.msg` text refers to, as rosbag2 finds them: for each
/// line, the leading run of `[A-Za-z0-9_/]` (after leading whitespace),
/// optionally followed by an array suffix `[...]`, then whitespace. Primitive
/// types are dropped, names without a package get `package`.
pub fn dependencies(text: &str, package: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.trim_start();
        let end = line
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '/'))
            .unwrap_or(line.len());
        let (ty, mut rest) = line.split_at(end);
        if ty.is_empty() {
            continue;
        }
        if let Some(after) = rest.strip_prefix('[') {
            match after.find(']') {
                Some(close) => rest = &after[close + 1..],
                None => continue,
            }
        }
        // A type must be followed by whitespace and a field name.
        if !rest.starts_with(char::is_whitespace) {
            continue;
        }
        if PRIMITIVE_TYPES.contains(&ty) {
            continue;
        }
        deps.insert(if ty.contains('/') {
            ty.to_owned()
        } else {
            format!("{package}/{ty}")
        });
    }
    deps
}

/// The complete `ros2msg` schema of `root` (`pkg/msg/Name` or `pkg/Name`), as
/// rosbag2 writes it into an MCAP schema record.
pub fn full_text(root: &str) -> Result<String, SchemaError> {
    let mut out = String::new();
    let mut seen = HashSet::new();
    append(root, MAX_DEPTH, &mut seen, &mut out).map_err(|e| match e {
        SchemaError::TooDeep(_) => SchemaError::TooDeep(root.to_owned()),
        e => e,
    })?;
    Ok(out)
}

fn append(
    type_name: &str,
    depth: usize,
    seen: &mut HashSet<String>,
    out: &mut String,
) -> Result<(), SchemaError> {
    if depth == 0 {
        return Err(SchemaError::TooDeep(type_name.to_owned()));
    }
    let (package, _) = split_type_name(type_name)?;
    let text = definition(type_name)?;
    out.push_str(text);
    for dep in dependencies(text, package) {
        if seen.insert(dep.clone()) {
            out.push('\n');
            out.push_str(SEPARATOR);
            out.push_str("\nMSG: ");
            out.push_str(&dep);
            out.push('\n');
            append(&dep, depth - 1, seen, out)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependencies_follow_rosbag2_rules() {
        let text = "# std_msgs/Header not_a_field\n\
                    std_msgs/Header header\n\
                    \n  Pose[] poses\n\
                    Point[3] corners\n\
                    Quaternion[<=2] q # comment\n\
                    uint8 CONST=1\n\
                    string<=5 bounded\n\
                    float64 w 1\n";
        let deps: Vec<String> = dependencies(text, "geometry_msgs").into_iter().collect();
        assert_eq!(
            deps,
            [
                "geometry_msgs/Point",
                "geometry_msgs/Pose",
                "geometry_msgs/Quaternion",
                "std_msgs/Header"
            ]
        );
    }

    #[test]
    fn type_names() {
        assert!(definition("std_msgs/Header").is_ok());
        assert!(definition("std_msgs/msg/Header").is_ok());
        assert_eq!(
            definition("std_msgs/srv/Header"),
            Err(SchemaError::BadTypeName("std_msgs/srv/Header".into()))
        );
        assert_eq!(
            definition("std_msgs/Nope"),
            Err(SchemaError::NotBundled("std_msgs/Nope".into()))
        );
        assert!(matches!(
            full_text("1bad/Name"),
            Err(SchemaError::BadTypeName(_))
        ));
    }

    #[test]
    fn every_bundled_definition_resolves() {
        for e in &BUNDLED {
            let root = format!("{}/msg/{}", e.package, e.name);
            let text = full_text(&root).unwrap();
            assert!(text.starts_with(e.text), "{root}");
        }
    }
}
