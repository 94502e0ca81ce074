//! The committed sample bags (bags/samples/, made by bags/make_samples.sh) through the offline
//! bag commands: `kohonav bag info` against what the recorder and simulator reported when the
//! bags were written, damaged copies, and the pictures, parsed by a real XML parser. No DDS.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use kohonav_tests::{bin, repo_root, scratch_dir, venv_python};
use serde_json::Value;

const POLICIES: [&str; 3] = ["kohonen", "lion", "fixed"];

fn sample_dir(policy: &str) -> PathBuf {
    repo_root().join(format!("bags/samples/{policy}-seed1-targets10"))
}

fn kohonav(args: &[&str]) -> Output {
    Command::new(bin("kohonav")).args(args).output().unwrap()
}

fn json_of(out: Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn python_json(script: &str, args: &[&Path]) -> Value {
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py").join(script))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn bag_info_matches_what_the_recorder_and_simulator_reported() {
    for policy in POLICIES {
        let dir = sample_dir(policy);
        let bag = dir.join("bag");
        let info = json_of(kohonav(&["bag", "info", bag.to_str().unwrap(), "--json"]));
        let recorded = python_json("bag_metadata.py", &[&bag.join("metadata.yaml")]);
        assert_eq!(info["messages"], recorded["message_count"], "{policy}");
        for t in info["topics"].as_array().unwrap() {
            assert_eq!(
                recorded["topics"][t["topic"].as_str().unwrap()],
                t["count"],
                "{policy} {t}"
            );
        }
        assert_eq!(
            info["topics"].as_array().unwrap().len(),
            recorded["topics"].as_object().unwrap().len(),
            "{policy}"
        );
        let sim = read_json(&dir.join("simulator.json"));
        assert_eq!(info["steps"], sim["steps"], "{policy}");
        assert_eq!(
            info["steps_per_target"], sim["steps_per_target"],
            "{policy}"
        );
        assert_eq!(info["collisions"], sim["collisions"], "{policy}");
        assert_eq!(info["captures"], 10, "{policy}");
        assert_eq!(info["undecodable"], 0, "{policy}");
        let beacons = info["beacons"].as_array().unwrap();
        assert_eq!(
            beacons.last().unwrap()["reason"],
            "MISSION_COMPLETE",
            "{policy}"
        );
        // The bare .mcap reads the same.
        let mcap = bag.join("bag_0.mcap");
        let bare = json_of(kohonav(&["bag", "info", mcap.to_str().unwrap(), "--json"]));
        assert_eq!(bare["messages"], info["messages"]);
        // The text form says the same.
        let text =
            String::from_utf8(kohonav(&["bag", "info", bag.to_str().unwrap()]).stdout).unwrap();
        assert!(
            text.contains("MISSION_COMPLETE") && text.contains("/robot/cmd_move"),
            "{text}"
        );
    }
}

/// A controller answering its simulator's re-sent readings sends the step's move again, and
/// the recorder keeps both copies: `bag info` counts the step once and the copy as re-sent.
#[test]
fn a_re_sent_move_counts_its_step_once() {
    let bag = sample_dir("kohonen").join("bag/bag_0.mcap");
    let bytes = std::fs::read(&bag).unwrap();
    let out = scratch_dir("bag_resent_move").join("resent.mcap");
    let mut writer = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&out).unwrap(),
    ))
    .unwrap();
    let mut copied = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        writer.write(&m).unwrap();
        // The 2nd and 3rd moves, again 1 ms later, as a re-send lands in the bag.
        if m.channel.topic.ends_with("/cmd_move") && m.sequence > 1 && copied < 2 {
            let again = mcap::Message {
                log_time: m.log_time + 1_000_000,
                ..m.clone()
            };
            writer.write(&again).unwrap();
            copied += 1;
        }
    }
    writer.finish().unwrap();
    assert_eq!(copied, 2);
    let info = |p: &Path| json_of(kohonav(&["bag", "info", p.to_str().unwrap(), "--json"]));
    let (before, after) = (info(&bag), info(&out));
    assert_eq!(after["steps"], before["steps"], "{after}");
    assert_eq!(before["resent_moves"], 0);
    assert_eq!(after["resent_moves"], 2);
    assert_eq!(after["messages"], before["messages"].as_u64().unwrap() + 2);
    assert_eq!(after["undecodable"], 0);
    let text = String::from_utf8(kohonav(&["bag", "info", out.to_str().unwrap()]).stdout).unwrap();
    assert!(
        text.contains("re-sent:    2 moves sent again for a step already answered"),
        "{text}"
    );
}

#[test]
fn damaged_bags_fail_with_a_clear_message() {
    let dir = scratch_dir("bag-samples-damaged");
    let bytes = std::fs::read(sample_dir("fixed").join("bag/bag_0.mcap")).unwrap();
    let cut = dir.join("truncated.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let not_mcap = dir.join("notes.mcap");
    std::fs::write(&not_mcap, b"just some text, not a recording\n").unwrap();
    for (path, needle) in [(&cut, "truncated"), (&not_mcap, "not an MCAP file")] {
        for cmd in [
            vec!["bag", "info"],
            vec!["bag", "evaluate"],
            vec!["bag", "plot"],
        ] {
            let mut args = cmd.clone();
            args.push(path.to_str().unwrap());
            if cmd[1] == "plot" {
                args.extend(["--out", "/dev/null"]);
            }
            let out = kohonav(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "{args:?} succeeded");
            assert!(
                err.contains(needle) && !err.contains("panicked"),
                "{args:?}: {err}"
            );
        }
    }
}

#[test]
fn offline_evaluation_reproduces_each_recorded_policy() {
    for policy in POLICIES {
        let bag = sample_dir(policy).join("bag");
        let e = json_of(kohonav(&[
            "bag",
            "evaluate",
            bag.to_str().unwrap(),
            "--policy",
            policy,
            "--seed",
            "1",
            "--json",
        ]));
        assert_eq!(e["agreement"], 1.0, "{policy}: {e}");
        assert_eq!(
            e["compared"],
            json_of(kohonav(&["bag", "info", bag.to_str().unwrap(), "--json"]))["steps"]
        );
    }
    // Another seed is another learner: it does not reproduce the recording.
    let bag = sample_dir("kohonen").join("bag");
    let e = json_of(kohonav(&[
        "bag",
        "evaluate",
        bag.to_str().unwrap(),
        "--policy",
        "kohonen",
        "--seed",
        "2",
        "--json",
    ]));
    assert!(e["agreement"].as_f64().unwrap() < 1.0, "{e}");
    assert!(
        e["mean_winner_value_target_seen"].as_f64().unwrap()
            > e["mean_winner_value_no_target"].as_f64().unwrap(),
        "{e}"
    );
}

#[test]
fn pictures_of_the_sample_bags_are_well_formed_with_the_expected_elements() {
    let dir = scratch_dir("bag-samples-pictures");
    let mut files = Vec::new();
    let mut expected = Vec::new();
    for policy in POLICIES {
        let bag = sample_dir(policy).join("bag");
        let svg = dir.join(format!("{policy}.svg"));
        let out = kohonav(&[
            "bag",
            "plot",
            bag.to_str().unwrap(),
            "--out",
            svg.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let sim = read_json(&sample_dir(policy).join("simulator.json"));
        expected.push((svg.clone(), sim["collisions"].as_u64().unwrap()));
        files.push(svg);
    }
    let net = dir.join("net.svg");
    let state = sample_dir("kohonen").join("learner.state");
    let out = kohonav(&[
        "network",
        "plot",
        state.to_str().unwrap(),
        "--out",
        net.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    files.push(net.clone());
    let paths: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    let parsed = python_json("svg_check.py", &paths);
    for (svg, collisions) in expected {
        let p = &parsed[svg.to_str().unwrap()];
        assert_eq!(p["ok"], true, "{p}");
        assert_eq!(
            p["classes"]["trajectory"],
            1,
            "{}: one trajectory",
            svg.display()
        );
        assert_eq!(
            p["classes"]["capture"],
            10,
            "{}: one mark per capture",
            svg.display()
        );
        assert_eq!(
            p["classes"]["collision"].as_u64().unwrap_or(0),
            collisions,
            "{}",
            svg.display()
        );
        assert_eq!(
            p["classes"]["bar"],
            10,
            "{}: steps of each target",
            svg.display()
        );
        assert!(p["classes"]["wall"].as_u64().unwrap() > 0);
    }
    let n = &parsed[net.to_str().unwrap()];
    assert_eq!(n["ok"], true);
    assert_eq!(n["classes"]["panel"], 3);
    assert_eq!(n["classes"]["neuron"], 3 * 256);
}
