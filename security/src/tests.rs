use std::os::unix::fs::PermissionsExt;
use std::sync::atomic::{AtomicU32, Ordering};

use super::*;

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> TempDir {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("kohonav-security-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn keystore_with(enclave: &str, options: &EnclaveOptions) -> (TempDir, PathBuf) {
    let ks = TempDir::new();
    create_keystore(&ks.0).unwrap();
    let dir = create_enclave(&ks.0, enclave, options).unwrap();
    (ks, dir)
}

fn date(s: &str) -> NaiveDate {
    NaiveDate::parse_from_str(s, "%Y-%m-%d").unwrap()
}

#[test]
fn a_new_enclave_verifies() {
    let (ks, dir) = keystore_with("/kohonav/simulator", &EnclaveOptions::default());
    assert_eq!(dir, ks.0.join("enclaves/kohonav/simulator"));
    let e = verify_enclave(&dir).unwrap();
    assert_eq!(e.subject, "CN=/kohonav/simulator");
    assert!(e.not_before <= Utc::now() && e.not_after > Utc::now());
    for key in [ks.0.join("private/ca.key.pem"), dir.join("key.pem")] {
        let mode = fs::metadata(&key).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{}", key.display());
        assert!(
            fs::read_to_string(&key)
                .unwrap()
                .starts_with("-----BEGIN PRIVATE KEY-----")
        );
    }
    // SROS2's relative links.
    assert_eq!(
        fs::read_link(dir.join("identity_ca.cert.pem")).unwrap(),
        Path::new("../../../public/identity_ca.cert.pem")
    );
    assert_eq!(
        fs::read_link(dir.join("governance.p7s")).unwrap(),
        Path::new("../../governance.p7s")
    );
    let p7s = fs::read_to_string(dir.join("permissions.p7s")).unwrap();
    assert!(p7s.contains("multipart/signed"), "{p7s}");
    assert!(p7s.contains("Content-Type: text/plain"), "{p7s}");
}

#[test]
fn refuses_an_existing_keystore_and_enclave() {
    let (ks, _) = keystore_with("/kohonav/controller", &EnclaveOptions::default());
    assert!(matches!(
        create_keystore(&ks.0),
        Err(Error::KeystoreExists(_))
    ));
    let again = create_enclave(&ks.0, "/kohonav/controller", &EnclaveOptions::default());
    assert!(matches!(again, Err(Error::EnclaveExists(_))), "{again:?}");
    let not_a_keystore = TempDir::new();
    let e = create_enclave(
        &not_a_keystore.0,
        "/kohonav/controller",
        &EnclaveOptions::default(),
    );
    assert!(matches!(e, Err(Error::NotAKeystore(..))), "{e:?}");
    for bad in ["kohonav/controller", "/kohonav//controller", "/a/b-c"] {
        let e = create_enclave(&ks.0, bad, &EnclaveOptions::default());
        assert!(matches!(e, Err(Error::BadEnclave(..))), "{bad}: {e:?}");
    }
    let e = create_enclave(&ks.0, "/kohonav/hostile", &EnclaveOptions::default());
    assert!(matches!(e, Err(Error::UnknownRole(_))), "{e:?}");
}

/// Flips one character of the signed XML inside the S/MIME file at `path`.
fn tamper(path: &Path) {
    let real = fs::canonicalize(path).unwrap();
    let mut text = fs::read_to_string(&real).unwrap();
    let at = text.find("<dds").unwrap() + 1;
    text.replace_range(at..at + 1, "D");
    fs::write(&real, text).unwrap();
}

#[test]
fn a_tampered_document_is_a_signature_error_naming_the_file() {
    for file in ["permissions.p7s", "governance.p7s"] {
        let (_ks, dir) = keystore_with("/kohonav/recorder", &EnclaveOptions::default());
        tamper(&dir.join(file));
        match verify_enclave(&dir) {
            Err(e @ Error::Signature { .. }) => {
                assert!(e.to_string().contains(file), "{e}");
            }
            other => panic!("{file}: {other:?}"),
        }
    }
}

#[test]
fn an_enclave_from_another_ca_is_a_chain_error() {
    let (_ks, dir) = keystore_with("/kohonav/controller", &EnclaveOptions::default());
    let (_other, foreign) = keystore_with("/kohonav/controller", &EnclaveOptions::default());
    fs::remove_file(dir.join("cert.pem")).unwrap();
    fs::copy(foreign.join("cert.pem"), dir.join("cert.pem")).unwrap();
    let e = verify_enclave(&dir).unwrap_err();
    assert!(matches!(e, Error::Chain { .. }), "{e:?}");
    assert!(e.to_string().contains("cert.pem"), "{e}");
}

#[test]
fn another_key_is_a_key_error() {
    let (_ks, dir) = keystore_with("/kohonav/replay", &EnclaveOptions::default());
    let (_other, foreign) = keystore_with("/kohonav/replay", &EnclaveOptions::default());
    fs::remove_file(dir.join("key.pem")).unwrap();
    fs::copy(foreign.join("key.pem"), dir.join("key.pem")).unwrap();
    let e = verify_enclave(&dir).unwrap_err();
    assert!(matches!(e, Error::KeyMismatch(_)), "{e:?}");
}

#[test]
fn an_expired_enclave_is_an_expiry_error() {
    let options = EnclaveOptions {
        not_after: Some(date("2020-01-01")),
        ..Default::default()
    };
    let (_ks, dir) = keystore_with("/kohonav/simulator", &options);
    let e = verify_enclave(&dir).unwrap_err();
    assert!(matches!(e, Error::Expired { .. }), "{e:?}");
    assert!(e.to_string().contains("cert.pem"), "{e}");
    let xml = fs::read_to_string(dir.join("permissions.xml")).unwrap();
    assert!(
        xml.contains("<not_after>2020-01-01T23:59:59Z</not_after>"),
        "{xml}"
    );
    assert!(
        xml.contains("<not_before>2019-01-01T00:00:00Z</not_before>"),
        "{xml}"
    );
}

#[test]
fn validity_must_not_be_empty() {
    let ks = TempDir::new();
    create_keystore(&ks.0).unwrap();
    let options = EnclaveOptions {
        not_before: Some(date("2030-01-02")),
        not_after: Some(date("2030-01-01")),
        ..Default::default()
    };
    let e = create_enclave(&ks.0, "/kohonav/replay", &options);
    assert!(matches!(e, Err(Error::BadValidity { .. })), "{e:?}");
}

fn grant(role: Role) -> Grant {
    Grant::new(role, "n", "", &[]).unwrap()
}

fn has(list: &[String], topic: &str) -> bool {
    list.iter().any(|t| t == topic)
}

#[test]
fn each_role_gets_exactly_its_topics() {
    let robot = |list: &[String]| -> Vec<String> {
        let mut v: Vec<String> = list
            .iter()
            .filter(|t| t.starts_with("rt/robot/") || t.starts_with("rt/world/"))
            .cloned()
            .collect();
        v.sort();
        v
    };
    let c = grant(Role::Controller);
    assert_eq!(robot(&c.publish), ["rt/robot/beacon", "rt/robot/cmd_move"]);
    assert_eq!(
        robot(&c.subscribe),
        [
            "rt/robot/beacon",
            "rt/robot/outcome",
            "rt/robot/sensors/ahead",
            "rt/robot/sensors/left",
            "rt/robot/sensors/right"
        ]
    );
    let s = grant(Role::Simulator);
    assert_eq!(
        robot(&s.subscribe),
        ["rt/robot/beacon", "rt/robot/cmd_move"]
    );
    assert_eq!(robot(&s.publish).len(), 9);
    assert!(!has(&s.publish, "rt/robot/cmd_move"));
    let r = grant(Role::Recorder);
    assert!(robot(&r.publish).is_empty());
    assert_eq!(robot(&r.subscribe).len(), topics::ALL.len());
    let p = grant(Role::Replay);
    assert_eq!(robot(&p.publish).len(), topics::ALL.len());
    assert_eq!(
        robot(&p.subscribe),
        ["rt/robot/beacon", "rt/robot/cmd_move"]
    );
    let none = grant(Role::None);
    assert!(robot(&none.publish).is_empty() && robot(&none.subscribe).is_empty());
    // The ROS infrastructure of every node.
    for g in [&c, &s, &r, &p, &none] {
        assert!(has(&g.publish, "ros_discovery_info") && has(&g.subscribe, "ros_discovery_info"));
        assert!(has(&g.publish, "rt/rosout") && has(&g.publish, "rt/parameter_events"));
        assert!(has(&g.subscribe, "rq/n/get_parametersRequest"));
        assert!(has(&g.publish, "rr/n/set_parameters_atomicallyReply"));
    }
}

#[test]
fn namespace_and_exclude_shape_the_grant() {
    let g = Grant::new(
        Role::Controller,
        "controller",
        "/fleet/r1/",
        &["robot/cmd_move".to_owned()],
    )
    .unwrap();
    assert!(!g.publish.iter().any(|t| t.contains("cmd_move")));
    assert!(has(&g.publish, "rt/fleet/r1/robot/beacon"));
    assert!(has(
        &g.subscribe,
        "rq/fleet/r1/controller/list_parametersRequest"
    ));
    let e = Grant::new(Role::Controller, "c", "", &["/robot/nope".to_owned()]);
    assert!(matches!(e, Err(Error::UnknownTopic(_))), "{e:?}");
    let e = Grant::new(Role::Controller, "c", "a b", &[]);
    assert!(matches!(e, Err(Error::BadNamespace(_))), "{e:?}");
}

#[test]
fn the_written_permissions_hold_the_grant() {
    let (_ks, dir) = keystore_with("/kohonav/controller", &EnclaveOptions::default());
    let xml = fs::read_to_string(dir.join("permissions.xml")).unwrap();
    let publish = &xml[xml.find("<publish>").unwrap()..xml.find("</publish>").unwrap()];
    assert!(
        publish.contains("<topic>rt/robot/cmd_move</topic>"),
        "{xml}"
    );
    assert!(!publish.contains("rt/robot/sensors"), "{xml}");
    assert!(xml.contains("<subject_name>CN=/kohonav/controller</subject_name>"));
    assert!(xml.contains("<default>DENY</default>"));

    let (_ks, dir) = keystore_with("/kohonav/recorder", &EnclaveOptions::default());
    let xml = fs::read_to_string(dir.join("permissions.xml")).unwrap();
    let publish = &xml[xml.find("<publish>").unwrap()..xml.find("</publish>").unwrap()];
    assert!(!publish.contains("rt/robot/"), "{xml}");
    assert!(xml.contains("<topic>rt/robot/cmd_move</topic>"), "{xml}");
}
