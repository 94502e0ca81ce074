//! The paper's own numbers (§7, Figure 5), from the project's copy of `figure5.json`.

use learners::PolicyKind;
use serde::Deserialize;

/// The segments of the 40 targets that the paper reports, in its order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    pub key: &'static str,
    pub label: &'static str,
    /// First and last target, 1-based and inclusive.
    pub targets: (usize, usize),
}

pub const SEGMENTS: [Segment; 5] = [
    Segment {
        key: "first_5",
        label: "targets 1-5",
        targets: (1, 5),
    },
    Segment {
        key: "middle_30",
        label: "targets 6-35",
        targets: (6, 35),
    },
    Segment {
        key: "last_5",
        label: "targets 36-40",
        targets: (36, 40),
    },
    Segment {
        key: "final",
        label: "target 40",
        targets: (40, 40),
    },
    Segment {
        key: "all_40",
        label: "all 40",
        targets: (1, 40),
    },
];

impl Segment {
    /// The segment's targets as the 0-based range `lo..hi` in a world of `targets` targets;
    /// `None` when the world has none of them.
    pub fn range(&self, targets: usize) -> Option<(usize, usize)> {
        let (lo, hi) = (self.targets.0 - 1, self.targets.1.min(targets));
        (lo < hi).then_some((lo, hi))
    }
}

#[derive(Debug, Deserialize)]
struct Figure5File {
    segments: std::collections::BTreeMap<String, PaperSegment>,
}

#[derive(Debug, Deserialize)]
struct PaperSegment {
    targets: [usize; 2],
    kohonen: f64,
    lion: f64,
    fixed: f64,
}

/// The paper's mean steps per target for `kind` in each of [`SEGMENTS`]. kohonav's variants of
/// the Kohonen learner, and the rules read from a network, are held to the paper's Kohonen
/// network.
pub fn paper_segments(kind: PolicyKind) -> [f64; 5] {
    let file: Figure5File = serde_json::from_str(include_str!("../paper/figure5.json"))
        .expect("the bundled figure5.json parses");
    SEGMENTS.map(|seg| {
        let s = &file.segments[seg.key];
        assert_eq!(
            (s.targets[0], s.targets[1]),
            seg.targets,
            "figure5.json segment {}",
            seg.key
        );
        match kind {
            PolicyKind::Lion => s.lion,
            PolicyKind::Fixed => s.fixed,
            _ => s.kohonen,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_numbers_are_the_papers() {
        assert_eq!(
            paper_segments(PolicyKind::Kohonen),
            [23.0, 27.0, 160.0, 276.0, 43.0]
        );
        assert_eq!(
            paper_segments(PolicyKind::Lion),
            [77.0, 20.0, 205.0, 554.0, 51.0]
        );
        assert_eq!(
            paper_segments(PolicyKind::Fixed),
            [11.0, 17.0, 134.0, 426.0, 31.0]
        );
        assert_eq!(
            paper_segments(PolicyKind::KohonenDither),
            paper_segments(PolicyKind::Kohonen)
        );
    }
}
