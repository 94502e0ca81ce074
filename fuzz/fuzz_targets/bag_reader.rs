//! The bag reader behind `kohonav bag info/evaluate/plot`: any bytes give a bag or an error.
#![no_main]

use kohonav::bag::{Bag, recorded_steps};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(bag) = Bag::from_bytes("fuzz.mcap".into(), data) {
        let _ = recorded_steps(&bag);
        let _ = kohonav::bag::map(&bag);
        let _ = kohonav::bag::trajectory(&bag, 40);
    }
});
