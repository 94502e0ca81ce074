use serde::{Deserialize, Serialize};

/// One of eight headings, 45° apart, clockwise from north. Grid `y` grows downwards
/// (row order of the text rendering), so north is `dy = -1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Heading(u8);

impl Heading {
    pub const N: Heading = Heading(0);
    pub const NE: Heading = Heading(1);
    pub const E: Heading = Heading(2);
    pub const SE: Heading = Heading(3);
    pub const S: Heading = Heading(4);
    pub const SW: Heading = Heading(5);
    pub const W: Heading = Heading(6);
    pub const NW: Heading = Heading(7);
    pub const ALL: [Heading; 8] = [
        Self::N,
        Self::NE,
        Self::E,
        Self::SE,
        Self::S,
        Self::SW,
        Self::W,
        Self::NW,
    ];

    /// `index` modulo 8.
    pub fn from_index(index: u8) -> Heading {
        Heading(index % 8)
    }

    pub fn index(self) -> u8 {
        self.0
    }

    /// 45° counter-clockwise.
    pub fn left(self) -> Heading {
        Heading((self.0 + 7) % 8)
    }

    /// 45° clockwise.
    pub fn right(self) -> Heading {
        Heading((self.0 + 1) % 8)
    }

    /// The cell step `(dx, dy)`; diagonal headings step diagonally.
    pub fn delta(self) -> (i32, i32) {
        const D: [(i32, i32); 8] = [
            (0, -1),
            (1, -1),
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
        ];
        D[self.0 as usize]
    }

    /// Angle in radians, counter-clockwise from +x with y pointing up (ROS convention, REP 103).
    pub fn yaw(self) -> f64 {
        // N is +90°, each clockwise step is −45°.
        std::f64::consts::FRAC_PI_2 - f64::from(self.0) * std::f64::consts::FRAC_PI_4
    }

    pub fn arrow(self) -> char {
        ['↑', '↗', '→', '↘', '↓', '↙', '←', '↖'][self.0 as usize]
    }
}

/// The robot's cell and heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Pose {
    pub x: u32,
    pub y: u32,
    pub heading: Heading,
}
