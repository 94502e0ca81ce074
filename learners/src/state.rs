//! Saved learner state: a versioned, self-checking file format, so a controller can stop and
//! `--resume` exactly where it was.
//!
//! Layout: the line `KOHONAV-LEARNER-STATE <version>\n`, a line with the FNV-1a 64 checksum of
//! the payload in hex, then the payload (JSON of [`AnyPolicy`]). A file with another header,
//! another version, a wrong checksum or inconsistent arrays is refused whole.

use crate::{AnyPolicy, Error, Result};

pub const MAGIC: &str = "KOHONAV-LEARNER-STATE";
pub const VERSION: u32 = 1;

/// The payload checksum of a state file (FNV-1a, 64 bits).
pub fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The policy's whole state as the bytes of a state file.
pub fn to_bytes(policy: &AnyPolicy) -> Vec<u8> {
    let payload = serde_json::to_vec(policy).expect("learner state serialises");
    let mut out = format!("{MAGIC} {VERSION}\n{:016x}\n", checksum(&payload)).into_bytes();
    out.extend_from_slice(&payload);
    out
}

/// A policy from the bytes of a state file, checked before it is returned.
pub fn from_bytes(bytes: &[u8]) -> Result<AnyPolicy> {
    let not_ours = || Error::NotAStateFile { expected: MAGIC };
    let (first, rest) = split_line(bytes).ok_or_else(not_ours)?;
    let first = std::str::from_utf8(first).map_err(|_| not_ours())?;
    let version = first
        .strip_prefix(MAGIC)
        .and_then(|v| v.strip_prefix(' '))
        .ok_or_else(not_ours)?;
    let version: u32 = version.parse().map_err(|_| not_ours())?;
    if version != VERSION {
        return Err(Error::StateVersion {
            found: version,
            supported: VERSION,
        });
    }
    let (sum, payload) = split_line(rest)
        .ok_or_else(|| Error::CorruptState("truncated before the checksum".into()))?;
    let sum = std::str::from_utf8(sum)
        .ok()
        .and_then(|s| u64::from_str_radix(s, 16).ok())
        .ok_or_else(|| Error::CorruptState("unreadable checksum line".into()))?;
    if checksum(payload) != sum {
        return Err(Error::CorruptState(
            "checksum mismatch (truncated or altered file)".into(),
        ));
    }
    let policy: AnyPolicy =
        serde_json::from_slice(payload).map_err(|e| Error::CorruptState(e.to_string()))?;
    policy.check_consistent()?;
    Ok(policy)
}

fn split_line(bytes: &[u8]) -> Option<(&[u8], &[u8])> {
    let i = bytes.iter().position(|&b| b == b'\n')?;
    Some((&bytes[..i], &bytes[i + 1..]))
}
