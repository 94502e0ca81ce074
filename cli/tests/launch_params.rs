//! `kohonav launch` refuses a `param:` name the node does not declare with exit status 2,
//! naming the launch file, the node and the parameter, before it starts anything. The nodes
//! are shell scripts in a scratch `--bin-dir` (no DDS): each would leave a file if started.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

const TRAIN: &str = include_str!("../../launch/train.launch.yaml");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kohonav-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("bin")).unwrap();
    std::fs::create_dir_all(dir.join("run")).unwrap();
    for exe in [
        "kohonav_recorder",
        "kohonav_controller",
        "kohonav_simulator",
    ] {
        let p = dir.join("bin").join(exe);
        let marker = dir.join("run").join(format!("{exe}.started"));
        std::fs::write(&p, format!("#!/bin/sh\ntouch {}\n", marker.display())).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    dir
}

fn launch(file: &Path, dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .arg("launch")
        .arg(file)
        .args([
            "domain:=7",
            &format!("run_dir:={}", dir.join("run").display()),
        ])
        .arg("--bin-dir")
        .arg(dir.join("bin"))
        .arg("--log-dir")
        .arg(dir.join("run/logs"))
        .output()
        .expect("running kohonav launch")
}

#[test]
fn an_undeclared_param_is_exit_2_naming_it_and_nothing_starts() {
    let dir = scratch("launch-params");
    let file = dir.join("bad.launch.yaml");
    let bad = TRAIN.replace(
        "{name: stuck_steps, value: $(var stuck_steps)}",
        "{name: no_such_param, value: 1}",
    );
    assert_ne!(
        bad, TRAIN,
        "the controller's stuck_steps entry is in the file"
    );
    std::fs::write(&file, bad).unwrap();
    let out = launch(&file, &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(&format!(
            "error: in {}: node controller: kohonav_controller has no parameter 'no_such_param' (its parameters: ",
            file.display()
        )),
        "{err}"
    );
    assert!(
        err.contains("stuck_steps") && err.contains("use_sim_time"),
        "{err}"
    );
    let run: Vec<_> = std::fs::read_dir(dir.join("run")).unwrap().collect();
    assert!(run.is_empty(), "nothing started, no log directory: {run:?}");

    // The file as committed starts its (stand-in) nodes: the check passes every param of it.
    let good = dir.join("good.launch.yaml");
    std::fs::write(&good, TRAIN).unwrap();
    let out = launch(&good, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("run/kohonav_simulator.started").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
