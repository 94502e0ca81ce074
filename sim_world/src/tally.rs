//! Steps per target, counted once for the training runs, the simulator node and the bag
//! reports.

/// Steps taken for each target, in capture order: the steps since the previous capture (or
/// since the start), the capturing step included. Fed with the 0-based numbers of the steps
/// whose move captured a target, in increasing order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StepsPerTarget {
    steps: Vec<u64>,
    /// The first step of the hunt for the next target.
    start: u64,
}

impl StepsPerTarget {
    /// An empty tally with room for `targets` captures.
    pub fn with_capacity(targets: usize) -> Self {
        StepsPerTarget {
            steps: Vec::with_capacity(targets),
            start: 0,
        }
    }

    /// The move of step `step` captured a target. A step number at or below an earlier
    /// capture's (bad input, e.g. a damaged bag) counts as one step and does not move the start.
    pub fn capture(&mut self, step: u64) {
        let next = step.saturating_add(1);
        self.steps.push(next.saturating_sub(self.start).max(1));
        self.start = self.start.max(next);
    }

    /// Targets captured so far.
    pub fn captured(&self) -> usize {
        self.steps.len()
    }

    pub fn as_slice(&self) -> &[u64] {
        &self.steps
    }

    pub fn into_vec(self) -> Vec<u64> {
        self.steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_the_steps_since_the_previous_capture() {
        let mut t = StepsPerTarget::with_capacity(3);
        assert_eq!(t.captured(), 0);
        // Captures by the moves of steps 4, 5 and 15: 5 steps (0..=4), 1, 10.
        for step in [4, 5, 15] {
            t.capture(step);
        }
        assert_eq!(t.as_slice(), [5, 1, 10]);
        assert_eq!(t.captured(), 3);
        // Out of order or at the end of the step range: counted, never a panic.
        t.capture(2);
        t.capture(u64::MAX);
        t.capture(u64::MAX);
        assert_eq!(t.into_vec(), [5, 1, 10, 1, u64::MAX - 16, 1]);
    }
}
