//! The names a node lives under, without DDS: the ROS domain id and the namespace.

use std::fmt;

use kohonav_protocol::ranges::IntRange;
use thiserror::Error;

/// A name or domain id that is not valid.
#[derive(Debug, Error)]
pub enum NameError {
    #[error("invalid ROS domain id {0:?}: it must be an integer in 0..=232")]
    InvalidDomain(String),
    #[error(
        "ROS_DOMAIN_ID={0:?} is not a valid ROS domain id (an integer in 0..=232); fix it or pass --domain"
    )]
    InvalidDomainEnv(String),
    #[error("invalid namespace {ns:?}: {why}")]
    InvalidNamespace { ns: String, why: &'static str },
}

/// Highest ROS 2 domain id (the DDS port formula leaves 0..=232 on Linux).
pub use kohonav_protocol::graph::MAX_DOMAIN;

/// A ROS domain id, as a range (`--domain`'s, and its parameter's).
pub const DOMAIN: IntRange = IntRange::new(0, MAX_DOMAIN as i64);

/// A domain id from text: an integer in `0..=232`.
pub fn parse_domain(s: &str) -> Result<u16, NameError> {
    s.trim()
        .parse::<u16>()
        .ok()
        .filter(|d| DOMAIN.contains(*d))
        .ok_or_else(|| NameError::InvalidDomain(s.to_string()))
}

/// The domain id when no `--domain` is given: `ROS_DOMAIN_ID` if set (it must be valid), else 0.
pub fn default_domain() -> Result<u16, NameError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => parse_domain(&v).map_err(|_| NameError::InvalidDomainEnv(v)),
        Err(_) => Ok(0),
    }
}

/// The optional namespace every node and topic name sits under, normalised to `""` (none) or
/// `/a` / `/a/b`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct Namespace(String);

impl Namespace {
    /// No namespace: `/robot/sensors/left` stays `/robot/sensors/left`.
    pub fn root() -> Namespace {
        Namespace(String::new())
    }

    /// `robot1`, `/robot1` or `/fleet/robot1`; `""` and `"/"` mean none. Each token is a ROS
    /// name token: a letter or `_` first, then letters, digits and `_`, no `__`.
    pub fn parse(s: &str) -> Result<Namespace, NameError> {
        let bad = |why| {
            Err(NameError::InvalidNamespace {
                ns: s.to_string(),
                why,
            })
        };
        let trimmed = s.strip_prefix('/').unwrap_or(s);
        if trimmed.is_empty() {
            return Ok(Namespace::root());
        }
        if trimmed.ends_with('/') {
            return bad("it must not end with '/'");
        }
        for token in trimmed.split('/') {
            let mut chars = token.chars();
            match chars.next() {
                None => return bad("it must not contain '//'"),
                Some(c) if c.is_ascii_alphabetic() || c == '_' => {}
                Some(_) => return bad("each part must start with a letter or '_'"),
            }
            if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return bad("only letters, digits, '_' and '/' are allowed");
            }
            if token.contains("__") {
                return bad("ROS names must not contain '__'");
            }
        }
        Ok(Namespace(format!("/{trimmed}")))
    }

    pub fn is_root(&self) -> bool {
        self.0.is_empty()
    }

    /// `""` or `/a/b`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// A protocol topic (e.g. `topics::SENSORS[0].path`) under this namespace.
    pub fn topic(&self, path: &str) -> String {
        debug_assert!(path.starts_with('/'));
        format!("{}{path}", self.0)
    }

    /// The namespace as ros2-client's `NodeName` wants it (`/` for none).
    pub fn node_namespace(&self) -> &str {
        if self.0.is_empty() { "/" } else { &self.0 }
    }
}

impl fmt::Display for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.node_namespace())
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains() {
        assert_eq!(parse_domain("0").unwrap(), 0);
        assert_eq!(parse_domain(" 232 ").unwrap(), 232);
        for bad in ["233", "-1", "x", "", "70000"] {
            assert!(parse_domain(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn namespaces() {
        assert!(Namespace::parse("").unwrap().is_root());
        assert!(Namespace::parse("/").unwrap().is_root());
        let ns = Namespace::parse("robot1").unwrap();
        assert_eq!(ns, Namespace::parse("/robot1").unwrap());
        assert_eq!(
            ns.topic(crate::topics::SENSORS[0].path),
            "/robot1/robot/sensors/left"
        );
        assert_eq!(ns.node_namespace(), "/robot1");
        assert_eq!(
            Namespace::root().topic(crate::topics::MAP.path),
            crate::topics::MAP.path
        );
        assert_eq!(Namespace::root().node_namespace(), "/");
        assert_eq!(
            Namespace::parse("fleet/r_2").unwrap().as_str(),
            "/fleet/r_2"
        );
        for bad in ["a//b", "a/", "1a", "a-b", "a__b", "a b", "/a/"] {
            assert!(Namespace::parse(bad).is_err(), "{bad}");
        }
    }
}
