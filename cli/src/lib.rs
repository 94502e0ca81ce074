//! The experiments of kohonav: Figure 5 of Dekker & Piggott (1995), and the calibration sweeps
//! behind the defaults the paper leaves open.

pub mod bag;
pub mod bag_plot;
pub mod diagnose;
pub mod experiment;
pub mod launch;
pub mod network_plot;
pub mod paper;
pub mod plot;
pub mod report;
pub mod robustness;
pub mod stats;
pub mod study;
mod svg;
pub mod sweep;
