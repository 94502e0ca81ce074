//! The ranges of the nodes' numeric options, which are also their ROS parameters' ranges
//! (`rcl_interfaces/msg/IntegerRange`, `FloatingPointRange`). An option states its range once,
//! on its clap argument (`#[arg(long, add = SECS)]`, feature `clap`); the node shell reads it
//! back to check the value and to declare the parameter (kohonav_node::params).

use std::fmt;

/// An inclusive integer range, as `rcl_interfaces/msg/IntegerRange` states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntRange {
    pub from: i64,
    pub to: i64,
}

impl IntRange {
    pub const fn new(from: i64, to: i64) -> IntRange {
        IntRange { from, to }
    }

    pub fn contains(&self, v: impl Into<i128>) -> bool {
        (i128::from(self.from)..=i128::from(self.to)).contains(&v.into())
    }
}

impl fmt::Display for IntRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..={}", self.from, self.to)
    }
}

/// An unsigned count that must fit a ROS integer parameter.
pub const COUNT: IntRange = IntRange::new(0, i64::MAX);
/// A `u32` option.
pub const U32: IntRange = IntRange::new(0, u32::MAX as i64);

/// A floating-point range, closed at both ends or open at `from` (`(0, 100000]`). ROS's
/// `FloatingPointRange` is closed; an open `from` is stated to ROS as the next double above it,
/// which admits exactly the values the open range does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatRange {
    pub from: f64,
    pub to: f64,
    pub from_open: bool,
}

impl FloatRange {
    /// `[from, to]`.
    pub const fn closed(from: f64, to: f64) -> FloatRange {
        FloatRange {
            from,
            to,
            from_open: false,
        }
    }

    /// `(from, to]`.
    pub const fn above(from: f64, to: f64) -> FloatRange {
        FloatRange {
            from,
            to,
            from_open: true,
        }
    }

    /// False for NaN.
    pub fn contains(&self, v: f64) -> bool {
        let above_from = if self.from_open {
            v > self.from
        } else {
            v >= self.from
        };
        above_from && v <= self.to
    }
}

impl fmt::Display for FloatRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Plain digits, but not the 309 of f64::MAX.
        let num = |v: f64| {
            if v.abs() < 1e15 {
                v.to_string()
            } else {
                format!("{v:e}")
            }
        };
        let open = if self.from_open { '(' } else { '[' };
        write!(f, "{open}{}, {}]", num(self.from), num(self.to))
    }
}

/// A duration option in seconds.
pub const SECS: FloatRange = FloatRange::closed(0.0, 1e6);
/// A duration option that must be more than 0 s.
pub const POSITIVE_SECS: FloatRange = FloatRange::above(0.0, 1e6);

// Unstable clap API (workspace Cargo.toml says why it is used).
#[cfg(feature = "clap")]
impl clap::builder::ArgExt for IntRange {}
#[cfg(feature = "clap")]
impl clap::builder::ArgExt for FloatRange {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges() {
        const RATE: FloatRange = FloatRange::above(0.0, 100.0);
        assert!(COUNT.contains(i64::MAX) && !COUNT.contains(u64::MAX) && !COUNT.contains(-1));
        assert!(!RATE.contains(0.0) && RATE.contains(f64::MIN_POSITIVE));
        assert!(RATE.contains(100.0) && !RATE.contains(100.1) && !RATE.contains(f64::NAN));
        assert!(SECS.contains(0.0) && !SECS.contains(-0.1));
        assert_eq!(RATE.to_string(), "(0, 100]");
        assert_eq!(SECS.to_string(), "[0, 1000000]");
        assert_eq!(
            FloatRange::above(0.0, f64::MAX).to_string(),
            "(0, 1.7976931348623157e308]"
        );
        assert_eq!(U32.to_string(), "0..=4294967295");
    }
}
