use thiserror::Error;

/// Everything that can go wrong building or loading a world.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum Error {
    #[error("invalid world configuration: {0}")]
    InvalidConfig(String),
    #[error(
        "world too small for its targets: after {attempts} wall layouts the robot could reach at most \
         {reachable} free cells besides its own, but {targets} targets{} are needed \
         (use fewer or shorter walls, fewer targets, or a larger grid)",
        if *robots == 0 { String::new() } else { format!(" and {robots} more robots") }
    )]
    TooFewReachableCells {
        attempts: u32,
        reachable: usize,
        targets: usize,
        /// Robots besides the first that needed a reachable cell too.
        robots: usize,
    },
    #[error("invalid robot: {0}")]
    InvalidRobot(String),
    #[error("invalid sensor noise: {0}")]
    InvalidSensorNoise(String),
    #[error("cannot parse world text, line {line}: {message}")]
    Parse { line: usize, message: String },
}

pub type Result<T> = std::result::Result<T, Error>;
