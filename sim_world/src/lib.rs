//! The testbed of Dekker & Piggott (1995), §2: a toroidal grid with walls and targets, a robot
//! with eight headings and three moves, and three line-of-sight sensors (docs/algorithm.md).
//!
//! Pure and deterministic: no I/O, no clocks, no DDS. Every random choice takes a
//! [`KohonavRng`] that the caller seeds.

mod config;
mod error;
mod geometry;
pub mod noise;
mod render;
pub mod rng;
mod sensors;
mod tally;
mod world;

pub use config::{MAX_SIDE, MIN_SIDE, Orientations, WallConfig, WorldConfig};
pub use error::{Error, Result};
pub use geometry::{Heading, Pose};
pub use noise::{NoisySensors, SensorNoise, noise_stream_seed};
pub use rng::{KohonavRng, RunSeeds};
pub use sensors::{
    Kind, Reading, Readings, SENSOR_COUNT, SENSOR_NAMES, scale_and_mask, scale_reading,
};
pub use tally::StepsPerTarget;
pub use world::{Cell, MAX_ROBOTS, Move, Outcome, World};
