//! The learner state loader (`--resume`): any bytes give a checked state or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(policy) = learners::state::from_bytes(data) {
        // A state that loads is consistent, so it must save and load again.
        let again = learners::state::from_bytes(&learners::state::to_bytes(&policy)).expect("reload");
        assert_eq!(again.kind(), policy.kind());
    }
});
