//! The learner state loader (`--resume`): any bytes give a checked state or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fn check(bytes: &[u8]) {
    if let Ok(policy) = learners::state::from_bytes(bytes) {
        // A state that loads is consistent, so it must save and load again.
        let again = learners::state::from_bytes(&learners::state::to_bytes(&policy)).expect("reload");
        assert_eq!(again.kind(), policy.kind());
    }
}

fuzz_target!(|data: &[u8]| {
    // As a whole file, and as a payload behind a valid header and checksum, so the fuzzer gets
    // past the checksum into the JSON and the consistency checks.
    check(data);
    let mut wrapped = format!(
        "{} {}\n{:016x}\n",
        learners::state::MAGIC,
        learners::state::VERSION,
        learners::state::checksum(data)
    )
    .into_bytes();
    wrapped.extend_from_slice(data);
    check(&wrapped);
});
