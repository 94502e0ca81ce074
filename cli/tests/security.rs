//! `kohonav security` as a user runs it: a keystore with the stack's four enclaves.

use std::path::Path;
use std::process::{Command, Output};

fn kohonav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args(args)
        .output()
        .expect("kohonav runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn keystore_with_the_four_enclaves() {
    let dir = std::env::temp_dir().join(format!("kohonav-keystore-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let ks = dir.to_str().unwrap();

    let out = kohonav(&["security", "create-keystore", ks]);
    assert!(out.status.success(), "{}", stderr(&out));
    for f in [
        "public/ca.cert.pem",
        "public/identity_ca.cert.pem",
        "public/permissions_ca.cert.pem",
        "private/ca.key.pem",
        "enclaves/governance.xml",
        "enclaves/governance.p7s",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }

    for node in kohonav_protocol::graph::graph()
        .nodes
        .iter()
        .map(|n| n.name.as_str())
    {
        let enclave = format!("/kohonav/{node}");
        let out = kohonav(&["security", "create-enclave", ks, &enclave]);
        assert!(out.status.success(), "{node}: {}", stderr(&out));
        let enclave_dir = dir.join("enclaves/kohonav").join(node);
        for f in [
            "cert.pem",
            "key.pem",
            "permissions.xml",
            "permissions.p7s",
            "governance.p7s",
            "identity_ca.cert.pem",
            "permissions_ca.cert.pem",
        ] {
            assert!(enclave_dir.join(f).is_file(), "{node}: {f}");
        }
        let out = kohonav(&["security", "verify-enclave", enclave_dir.to_str().unwrap()]);
        assert!(out.status.success(), "{node}: {}", stderr(&out));
        let shown = String::from_utf8_lossy(&out.stdout);
        assert!(shown.contains(&format!("CN={enclave}")), "{shown}");
    }
    let permissions = |node: &str| {
        std::fs::read_to_string(
            dir.join("enclaves/kohonav")
                .join(node)
                .join("permissions.xml"),
        )
        .unwrap()
    };
    let publish =
        |xml: &str| xml[xml.find("<publish>").unwrap()..xml.find("</publish>").unwrap()].to_owned();
    assert!(publish(&permissions("controller")).contains("<topic>rt/robot/cmd_move</topic>"));
    assert!(!publish(&permissions("recorder")).contains("rt/robot/"));

    // An existing keystore is refused, as is an existing enclave.
    let out = kohonav(&["security", "create-keystore", ks]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).starts_with("error: creating keystore"),
        "{}",
        stderr(&out)
    );
    assert!(
        stderr(&out).contains("already holds a keystore"),
        "{}",
        stderr(&out)
    );
    let out = kohonav(&["security", "create-enclave", ks, "/kohonav/controller"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));

    // A bad --role or date does not parse (2); an enclave whose name is no role fails (1).
    let out = kohonav(&["security", "create-enclave", ks, "/x/y", "--role", "pilot"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("unknown role 'pilot'"),
        "{}",
        stderr(&out)
    );
    let out = kohonav(&[
        "security",
        "create-enclave",
        ks,
        "/x/y",
        "--not-after",
        "soon",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let out = kohonav(&["security", "create-enclave", ks, "/kohonav/pilot"]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("unknown role 'pilot'"),
        "{}",
        stderr(&out)
    );

    // An expired enclave, and one with --role none and an exclusion.
    let out = kohonav(&[
        "security",
        "create-enclave",
        ks,
        "/old/controller",
        "--not-after",
        "2020-01-01",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let old = dir.join("enclaves/old/controller");
    let out = kohonav(&["security", "verify-enclave", old.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("expired"), "{}", stderr(&out));
    let out = kohonav(&[
        "security",
        "create-enclave",
        ks,
        "/guest/controller",
        "--exclude",
        "/robot/cmd_move",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let guest =
        std::fs::read_to_string(Path::new(&dir).join("enclaves/guest/controller/permissions.xml"))
            .unwrap();
    assert!(
        !guest.contains("cmd_move") && guest.contains("rt/robot/beacon"),
        "{guest}"
    );

    let _ = std::fs::remove_dir_all(&dir);
}
