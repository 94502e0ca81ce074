//! The bag reader (kohonav_bag) behind `kohonav bag info/evaluate/plot/recover`, the recorder
//! and the replay: any bytes give a bag or an error; the CLI's reports over what it read.
#![no_main]

use kohonav::bag::recorded_steps;
use kohonav_bag::{Bag, read_records};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The tolerant read recovery uses: whatever it keeps lies within the input.
    let read = read_records(data);
    assert!(read.kept_bytes <= data.len() as u64);
    if let Ok(bag) = Bag::from_bytes("fuzz.mcap".into(), data) {
        let _ = recorded_steps(&bag);
        let _ = kohonav::bag::map(&bag);
        let _ = kohonav::bag::trajectory(&bag, 40);
    }
});
