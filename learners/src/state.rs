//! Saved learner state: a versioned, self-checking file format, so a controller can stop and
//! `--resume` exactly where it was.
//!
//! Layout: the line `KOHONAV-LEARNER-STATE <version>\n`, a line with the FNV-1a 64 checksum of
//! the payload in hex, then the payload (JSON of [`AnyPolicy`]). A file with another header,
//! another version, a wrong checksum or inconsistent arrays is refused whole.

use std::path::Path;

use crate::{AnyPolicy, Error, PolicyKind, Result};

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

/// The policy in the state file at `path`; with `kind`, it must be a policy of that kind.
/// Every error names the file.
pub fn load(path: &Path, kind: Option<PolicyKind>) -> Result<AnyPolicy> {
    let bytes = std::fs::read(path).map_err(|e| Error::StateRead {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let policy = from_bytes(&bytes).map_err(|e| Error::StateUnusable {
        path: path.to_path_buf(),
        reason: Box::new(e),
    })?;
    match kind {
        Some(expected) if expected != policy.kind() => Err(Error::StateKind {
            path: path.to_path_buf(),
            found: policy.kind(),
            expected,
        }),
        _ => Ok(policy),
    }
}

fn split_line(bytes: &[u8]) -> Option<(&[u8], &[u8])> {
    let i = bytes.iter().position(|&b| b == b'\n')?;
    Some((&bytes[..i], &bytes[i + 1..]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PolicyParams;

    #[test]
    fn load_names_the_file_and_checks_the_kind() {
        let dir = std::env::temp_dir().join(format!("learners_state_load_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lion.state");
        let lion = AnyPolicy::new(PolicyKind::Lion, &PolicyParams::default(), 3).unwrap();
        std::fs::write(&path, to_bytes(&lion)).unwrap();
        assert_eq!(load(&path, None).unwrap().kind(), PolicyKind::Lion);
        assert_eq!(
            load(&path, Some(PolicyKind::Lion)).unwrap().kind(),
            PolicyKind::Lion
        );
        let e = load(&path, Some(PolicyKind::Kohonen))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!("{} holds a lion learner, not kohonen", path.display())
        );
        let missing = dir.join("nope.state");
        let e = load(&missing, None).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "cannot read the state file {}: ",
                missing.display()
            )),
            "{e}"
        );
        let corrupt = dir.join("corrupt.state");
        std::fs::write(&corrupt, b"KOHONAV-LEARNER-STATE 1\n0000000000000000\n{}").unwrap();
        let e = load(&corrupt, None).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "{} is not a usable learner state: ",
                corrupt.display()
            )) && e.contains("checksum"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
