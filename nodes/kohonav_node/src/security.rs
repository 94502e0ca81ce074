//! DDS Security, switched on as rcl switches it on: `ROS_SECURITY_ENABLE=true`,
//! `ROS_SECURITY_STRATEGY=Enforce` (anything else is Permissive), `ROS_SECURITY_KEYSTORE`, and
//! the enclave from `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave`, else
//! kohonav's default `/kohonav/<node name>` (rcl's default is `/`, an enclave kohonav's
//! keystores do not have). The enclave is the SROS2 directory
//! `<keystore>/enclaves/<enclave>/` with `cert.pem`, `key.pem`, `identity_ca.cert.pem`,
//! `permissions_ca.cert.pem`, `governance.p7s` and `permissions.p7s`.
//!
//! Everything is decided and checked before the participant exists ([`resolve`]): under
//! Enforce a missing keystore or enclave, or one that does not verify (a bad signature, a
//! certificate from another CA or out of its validity), is an error and no DDS traffic
//! happens; under Permissive it is a warning and the node starts unsecured, as rcl does.

use std::path::{Path, PathBuf};

pub const ENABLE_VAR: &str = "ROS_SECURITY_ENABLE";
pub const STRATEGY_VAR: &str = "ROS_SECURITY_STRATEGY";
pub const KEYSTORE_VAR: &str = "ROS_SECURITY_KEYSTORE";
pub const ENCLAVE_OVERRIDE_VAR: &str = "ROS_SECURITY_ENCLAVE_OVERRIDE";

/// What a node does when its security files are missing or do not verify.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and start unsecured.
    Permissive,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Enforce => "enforce",
            Strategy::Permissive => "permissive",
        }
    }
}

/// The enclave a secured node joins with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecureEnclave {
    /// E.g. `/kohonav/simulator`.
    pub name: String,
    /// `<keystore>/enclaves/kohonav/simulator`.
    pub dir: PathBuf,
    pub strategy: Strategy,
}

/// Why a secured node may not start (Enforce).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SecurityError(pub String);

/// The enclave to use (`None`: unsecured), from the environment `var` gives, the node's
/// `--enclave` and its name. Under Enforce every problem is an error; under Permissive a
/// warning, and `None`.
pub fn resolve(
    var: impl Fn(&str) -> Option<String>,
    enclave_arg: Option<&str>,
    node_name: &str,
) -> Result<Option<SecureEnclave>, SecurityError> {
    // rcl compares exactly: only "true" enables security, only "Enforce" enforces.
    if var(ENABLE_VAR).as_deref() != Some("true") {
        return Ok(None);
    }
    let strategy = if var(STRATEGY_VAR).as_deref() == Some("Enforce") {
        Strategy::Enforce
    } else {
        Strategy::Permissive
    };
    let fail = |why: String| match strategy {
        Strategy::Enforce => Err(SecurityError(format!(
            "{ENABLE_VAR}=true with {STRATEGY_VAR}=Enforce: {why}"
        ))),
        Strategy::Permissive => {
            log::warn!("security: {why}; starting UNSECURED ({STRATEGY_VAR} is not Enforce)");
            Ok(None)
        }
    };
    let Some(keystore) = var(KEYSTORE_VAR).filter(|k| !k.is_empty()) else {
        return fail(format!("{KEYSTORE_VAR} is not set"));
    };
    let name = var(ENCLAVE_OVERRIDE_VAR)
        .filter(|e| !e.is_empty())
        .or_else(|| enclave_arg.map(str::to_string))
        .unwrap_or_else(|| format!("/kohonav/{node_name}"));
    let Some(relative) = name.strip_prefix('/').filter(|r| valid_enclave_path(r)) else {
        return fail(format!(
            "enclave {name:?} is not an absolute path of ROS names like /kohonav/simulator"
        ));
    };
    let dir = Path::new(&keystore).join("enclaves").join(relative);
    if !dir.is_dir() {
        return fail(format!(
            "enclave {name}: no directory {} in keystore {keystore} (make one with `kohonav security create-enclave {keystore} {name}`)",
            dir.display()
        ));
    }
    // The same checks rustdds makes when it builds the participant, made here so that each
    // failure names its file and the node stops before any DDS traffic.
    if let Err(e) = kohonav_security::verify_enclave(&dir) {
        return fail(format!("enclave {name} ({}): {e}", dir.display()));
    }
    Ok(Some(SecureEnclave {
        name,
        dir,
        strategy,
    }))
}

/// `kohonav/simulator`: non-empty components of letters, digits and `_`, none starting
/// with a digit (ROS name tokens), so that the enclave cannot point out of the keystore.
fn valid_enclave_path(relative: &str) -> bool {
    relative.is_empty()
        || relative.split('/').all(|part| {
            !part.is_empty()
                && !part.starts_with(|c: char| c.is_ascii_digit())
                && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let map: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| map.get(k).cloned()
    }

    #[test]
    fn only_exactly_true_enables_security() {
        for off in [&[][..], &[(ENABLE_VAR, "1")], &[(ENABLE_VAR, "True")]] {
            assert_eq!(resolve(env(off), None, "simulator").unwrap(), None);
        }
    }

    #[test]
    fn enforce_refuses_what_permissive_warns_about() {
        let missing = [
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/nonexistent/keystore"),
        ];
        let err = resolve(env(&missing), None, "simulator").unwrap_err();
        assert!(err.0.contains("/kohonav/simulator"), "{err}");
        assert!(err.0.contains("create-enclave"), "{err}");
        let no_keystore = [(ENABLE_VAR, "true"), (STRATEGY_VAR, "Enforce")];
        let err = resolve(env(&no_keystore), None, "simulator").unwrap_err();
        assert!(err.0.contains(KEYSTORE_VAR), "{err}");
        // Permissive (anything but "Enforce"): unsecured, no error.
        let permissive = [
            (ENABLE_VAR, "true"),
            (KEYSTORE_VAR, "/nonexistent/keystore"),
        ];
        assert_eq!(resolve(env(&permissive), None, "simulator").unwrap(), None);
        let lower = [
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "enforce"),
            (KEYSTORE_VAR, "/nonexistent"),
        ];
        assert_eq!(resolve(env(&lower), None, "simulator").unwrap(), None);
    }

    #[test]
    fn the_override_wins_over_the_argument_and_paths_stay_in_the_keystore() {
        let vars = [
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/ks"),
            (ENCLAVE_OVERRIDE_VAR, "/kohonav/other"),
        ];
        let err = resolve(env(&vars), Some("/kohonav/mine"), "simulator").unwrap_err();
        assert!(err.0.contains("/kohonav/other"), "{err}");
        let vars = [
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/ks"),
        ];
        for bad in ["kohonav/sim", "/../etc", "/a//b", "/1a"] {
            let err = resolve(env(&vars), Some(bad), "simulator").unwrap_err();
            assert!(err.0.contains("not an absolute path"), "{bad}: {err}");
        }
    }
}
