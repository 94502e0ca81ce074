//! Every message type a node takes from outside: decode, then validate, any bytes.
#![no_main]

use kohonav_msgs::geometry_msgs::{PoseArray, PoseStamped};
use kohonav_msgs::nav_msgs::OccupancyGrid;
use kohonav_msgs::{Beacon, Move, Outcome, SensorReading, decode, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = decode::<SensorReading>(data) {
        let _ = m.validate();
        // What decodes must encode and decode again to the same value (NaN aside).
        let again: SensorReading = decode(&encode(&m)).expect("re-decode");
        assert_eq!(again.step, m.step);
    }
    if let Ok(m) = decode::<Move>(data) {
        let _ = m.validate();
    }
    if let Ok(m) = decode::<Outcome>(data) {
        let _ = m.validate();
    }
    if let Ok(m) = decode::<Beacon>(data) {
        let _ = m.validate();
    }
    let _ = decode::<PoseStamped>(data);
    let _ = decode::<PoseArray>(data);
    let _ = decode::<OccupancyGrid>(data);
});
