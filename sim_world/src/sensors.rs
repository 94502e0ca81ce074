//! What the three sensors report and how the robot scales it (docs/algorithm.md, §3 of the paper).

use serde::{Deserialize, Serialize};

/// Class of the first object on a line of sight. Codes are those of `SensorReading.msg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Kind {
    Empty = 0,
    Wall = 1,
    Target = 2,
}

impl Kind {
    pub fn from_code(code: u8) -> Option<Kind> {
        match code {
            0 => Some(Kind::Empty),
            1 => Some(Kind::Wall),
            2 => Some(Kind::Target),
            _ => None,
        }
    }
}

/// One sensor's report: the class of the first object and the number of free cells before
/// it (`distance` is NaN for `Empty`). `f32`, so a real range sensor fits the same type.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    pub kind: Kind,
    pub distance: f32,
}

impl Reading {
    pub const EMPTY: Reading = Reading {
        kind: Kind::Empty,
        distance: f32::NAN,
    };

    pub fn wall(distance: u32) -> Reading {
        Reading {
            kind: Kind::Wall,
            distance: distance as f32,
        }
    }

    pub fn target(distance: u32) -> Reading {
        Reading {
            kind: Kind::Target,
            distance: distance as f32,
        }
    }
}

/// How many line-of-sight sensors the robot has: the one place the count is written (the
/// protocol's sensor topics, the nodes' readers and writers and the bags follow it).
pub const SENSOR_COUNT: usize = 3;

/// The readings of one step, in the order left (heading −45°), ahead, right (+45°).
pub type Readings = [Reading; SENSOR_COUNT];

/// Frame names of the sensors, in [`Readings`] order.
pub const SENSOR_NAMES: [&str; SENSOR_COUNT] = ["left", "ahead", "right"];

/// Distance scale of the sensor transform, `s = ±exp(−d/15)`.
pub const DISTANCE_SCALE: f32 = 15.0;

/// `0` for nothing seen, `+exp(−d/15)` for a target, `−exp(−d/15)` for a wall. Negative or
/// non-finite distances of a non-empty reading are treated as 0 and infinity respectively;
/// callers that take outside input validate it first.
pub fn scale_reading(reading: Reading) -> f32 {
    let magnitude = |d: f32| {
        let d = if d.is_nan() || d < 0.0 { 0.0 } else { d };
        // libm, not the platform's exp: identical bits on every machine.
        libm::expf(-d / DISTANCE_SCALE)
    };
    match reading.kind {
        Kind::Empty => 0.0,
        Kind::Target => magnitude(reading.distance),
        Kind::Wall => -magnitude(reading.distance),
    }
}

/// Scaled sensor vector `(L, A, R)` with the paper's masking: when any sensor sees a target,
/// every sensor that sees a wall reads 0. Points then lie only in `[−1,0]³` and `[0,1]³`.
pub fn scale_and_mask(readings: &Readings) -> [f32; SENSOR_COUNT] {
    let any_target = readings.iter().any(|r| r.kind == Kind::Target);
    readings.map(|r| {
        if any_target && r.kind == Kind::Wall {
            0.0
        } else {
            scale_reading(r)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 1 prints readings to two places, and not consistently rounded: d = 1 gives
    /// exp(−1/15) = 0.9355, printed 0.93, while d = 5 gives 0.7165, printed 0.72. Half a unit
    /// of the last printed place plus that slip (0.0055) is within 0.01.
    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() <= 0.01
    }

    #[test]
    fn table1_distances_scale_as_printed() {
        // The paper's Table 1 checks: d = 24 → 0.20, 2 → 0.87, 5 → 0.72, 1 → 0.93, 0 → 1.00.
        for (d, s) in [(24, 0.20), (2, 0.87), (5, 0.72), (1, 0.93), (0, 1.00)] {
            assert!(close(scale_reading(Reading::target(d)), s), "target d={d}");
            assert!(close(scale_reading(Reading::wall(d)), -s), "wall d={d}");
        }
        assert_eq!(scale_reading(Reading::EMPTY), 0.0);
    }

    #[test]
    fn table1_rows_with_masking() {
        // Rows of the paper's Table 1 (figure5.json, table1_sensor_scaling). The printed
        // distances leave the masked walls' distances blank; any wall distance must give 0.
        let rows: [(Readings, [f32; 3]); 4] = [
            (
                [Reading::wall(3), Reading::target(24), Reading::wall(9)],
                [0.0, 0.20, 0.0],
            ),
            (
                [Reading::target(24), Reading::wall(1), Reading::target(2)],
                [0.20, 0.0, 0.87],
            ),
            (
                [Reading::wall(0), Reading::target(2), Reading::target(5)],
                [0.0, 0.87, 0.72],
            ),
            (
                [Reading::wall(7), Reading::target(0), Reading::wall(2)],
                [0.0, 1.00, 0.0],
            ),
        ];
        for (readings, expected) in rows {
            let s = scale_and_mask(&readings);
            for k in 0..3 {
                assert!(
                    close(s[k], expected[k]),
                    "{readings:?} -> {s:?}, want {expected:?}"
                );
            }
        }
    }

    #[test]
    fn masking_only_when_a_target_is_seen() {
        let walls = [Reading::wall(0), Reading::wall(5), Reading::EMPTY];
        let s = scale_and_mask(&walls);
        assert!(s[0] < -0.99 && s[1] < -0.7 && s[2] == 0.0, "{s:?}");
        let mixed = [Reading::wall(0), Reading::EMPTY, Reading::target(3)];
        let s = scale_and_mask(&mixed);
        assert_eq!(s[0], 0.0);
        assert!(s[2] > 0.8);
        // Masked points live in the two sub-cubes.
        for r in [walls, mixed] {
            let s = scale_and_mask(&r);
            assert!(s.iter().all(|&v| v <= 0.0) || s.iter().all(|&v| v >= 0.0));
        }
    }
}
