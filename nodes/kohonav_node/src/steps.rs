//! The step window of docs/protocol.md: a message older than the current step is stale, one
//! more than [`MAX_AHEAD`] steps ahead of it is dropped as bad.

/// How far ahead of the current step a message may be.
pub const MAX_AHEAD: u64 = 1000;

/// Where a message's step falls relative to the receiver's current step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepClass {
    /// Older than the current step.
    Stale,
    /// The current step.
    Current,
    /// Ahead, by at most [`MAX_AHEAD`] steps.
    Ahead,
    /// More than [`MAX_AHEAD`] steps ahead.
    FarFuture,
}

pub fn classify(step: u64, current: u64) -> StepClass {
    if step < current {
        StepClass::Stale
    } else if step == current {
        StepClass::Current
    } else if step - current <= MAX_AHEAD {
        StepClass::Ahead
    } else {
        StepClass::FarFuture
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window() {
        assert_eq!(classify(4, 5), StepClass::Stale);
        assert_eq!(classify(5, 5), StepClass::Current);
        assert_eq!(classify(1005, 5), StepClass::Ahead);
        assert_eq!(classify(1006, 5), StepClass::FarFuture);
        assert_eq!(classify(u64::MAX, 0), StepClass::FarFuture);
    }
}
