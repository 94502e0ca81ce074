//! README claims that had no test of their own: what a node announces on the network, the full
//! seed-1 run of `train.sh` replayed move for move, `train.sh`'s exit status when a node fails,
//! `kohonav_replay`'s renewal of a writer a dead reader holds up, and bad state files
//! refused before any DDS traffic.
//!
//! What the nodes announce is read off the wire: `tests/py/spdp_listen.py` joins the domain's
//! discovery multicast without a DDS participant of its own and decodes every SPDP
//! announcement (participant GUID prefix and locators).
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release --test claims` (after `cargo build --workspace --release`). Domains 81..=89.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use kohonav_tests::{Proc, Run, bin, repo_root, require_loopback_only, scratch_dir, venv_python};
use serde_json::{Value, json};

/// The address of a locator `ip:port` as spdp_listen.py prints it.
fn ip(locator: &str) -> &str {
    locator.rsplit_once(':').map_or(locator, |(ip, _)| ip)
}

/// Runs spdp_listen.py on `domain` (prefixed by `wrap`, e.g. a nested namespace): it starts
/// `cmds` once it listens, stops them with SIGINT once `until` participants have announced
/// themselves, and reports. Returns the RESULT json; the started processes' stderr is in
/// `dir/<i>.log`.
fn listen(wrap: &[&str], domain: u16, cmds: &[Vec<String>], until: usize, dir: &Path) -> Value {
    let py = venv_python();
    let script = repo_root().join("tests/py/spdp_listen.py");
    let mut argv: Vec<String> = wrap.iter().map(|s| s.to_string()).collect();
    argv.extend([py.display().to_string(), script.display().to_string()]);
    argv.extend(
        [
            "--domain",
            &domain.to_string(),
            "--until-participants",
            &until.to_string(),
            "--linger",
            "0.5",
            "--timeout",
            "30",
            "--cmds",
            &serde_json::to_string(cmds).unwrap(),
            "--cmd-log",
        ]
        .map(String::from),
    );
    argv.push(dir.display().to_string());
    let out = Command::new(&argv[0])
        .args(&argv[1..])
        .env("ROS_DISTRO", "kilted")
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::null())
        .output()
        .expect("running spdp_listen.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let logs = || {
        let mut s = format!("stderr: {}\n", String::from_utf8_lossy(&out.stderr));
        for (i, cmd) in cmds.iter().enumerate() {
            let log = std::fs::read_to_string(dir.join(format!("{i}.log"))).unwrap_or_default();
            s += &format!("--- {cmd:?}\n{log}\n");
        }
        s
    };
    assert!(
        out.status.success(),
        "spdp_listen.py: {}\n{}",
        out.status,
        logs()
    );
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| panic!("no RESULT from spdp_listen.py: {stdout}\n{}", logs()));
    serde_json::from_str(line).unwrap()
}

fn strings(argv: &[&str]) -> Vec<String> {
    argv.iter().map(|s| s.to_string()).collect()
}

fn bin_str(name: &str) -> String {
    bin(name).display().to_string()
}

/// The four nodes, each as it would run for real, on `domain` (with `extra` flags).
fn four_nodes(domain: u16, extra: &[&str], dir: &Path) -> Vec<Vec<String>> {
    let d = domain.to_string();
    let bag = repo_root().join("bags/samples/fixed-seed1-targets10/bag");
    let out = dir.join("bag");
    let mut cmds = vec![
        // A slow real-time clock: alive and nearly idle while the listener listens.
        strings(&[&bin_str("kohonav_simulator"), "--domain", &d, "--rate", "2"]),
        strings(&[&bin_str("kohonav_controller"), "--domain", &d]),
        strings(&[
            &bin_str("kohonav_recorder"),
            "--domain",
            &d,
            "--out",
            &out.display().to_string(),
        ]),
        strings(&[
            &bin_str("kohonav_replay"),
            &bag.display().to_string(),
            "--domain",
            &d,
            "--rate",
            "0.001",
            "--topics",
            "/robot/pose",
        ]),
    ];
    for c in &mut cmds {
        c.extend(strings(extra));
    }
    cmds
}

/// README: "Every node is localhost-only by default (the DDS participant uses 127.0.0.1 only);
/// `--network` opens it to every interface, explicitly."
///
/// In a namespace nested inside the loopback-only one, with a second interface (a veth pair,
/// 10.99.0.1, whose other end is in the same namespace: nothing leaves it), the four nodes
/// start and the test reads what each participant announces in SPDP. By default every
/// announced locator is 127.0.0.1 (unicast) or the discovery group 239.255.0.1, and no socket
/// is bound to 10.99.0.1; with `--network` each announces 10.99.0.1 too. (rustdds binds its
/// receive sockets to 0.0.0.0 either way, so this is about what peers are told and where the
/// node sends, not a firewall: the loopback-only namespace is what guarantees isolation.)
#[test]
fn nodes_announce_only_loopback_unless_network() {
    require_loopback_only();
    let setup = "set -e; ip link set lo up; ip link set lo multicast on; \
                 ip route add 224.0.0.0/4 dev lo; \
                 ip link add v0 type veth peer name v1; ip addr add 10.99.0.1/24 dev v0; \
                 ip link set v1 up; ip link set v0 up; exec \"$@\"";
    let wrap = ["unshare", "--net", "--", "bash", "-c", setup, "bash"];
    for (domain, extra) in [(81u16, &[][..]), (82, &["--network"][..])] {
        let network = !extra.is_empty();
        let dir = scratch_dir(&format!("claims-announce-{domain}"));
        let cmds = four_nodes(domain, extra, &dir);
        let r = listen(&wrap, domain, &cmds, cmds.len(), &dir);
        let parts = r["participants"].as_object().unwrap();
        assert_eq!(parts.len(), 4, "network {network}: {r:#}");
        for (prefix, p) in parts {
            let locs = &p["locators"];
            for kind in ["metatraffic_unicast", "default_unicast"] {
                let addrs: Vec<&str> = locs[kind]
                    .as_array()
                    .unwrap_or_else(|| panic!("{prefix}: no {kind} locator: {p}"))
                    .iter()
                    .map(|l| ip(l.as_str().unwrap()))
                    .collect();
                if network {
                    assert!(
                        addrs.contains(&"10.99.0.1"),
                        "--network: {prefix} {kind} {addrs:?}"
                    );
                } else {
                    assert!(
                        !addrs.is_empty() && addrs.iter().all(|a| *a == "127.0.0.1"),
                        "{prefix} {kind} announces {addrs:?}: {p}"
                    );
                }
            }
            if !network {
                for (kind, list) in locs.as_object().unwrap() {
                    for l in list.as_array().unwrap() {
                        let a = ip(l.as_str().unwrap());
                        assert!(
                            a == "127.0.0.1" || a == "239.255.0.1",
                            "{prefix} {kind}: {l}"
                        );
                    }
                }
            }
        }
        let mut announced: Vec<&str> = parts
            .values()
            .flat_map(|p| p["locators"].as_object().unwrap().values())
            .flat_map(|l| {
                l.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| ip(x.as_str().unwrap()))
            })
            .collect();
        announced.sort_unstable();
        announced.dedup();
        let mut bound: Vec<&str> = r["children"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|c| c["bound"].as_array().unwrap().iter())
            .map(|b| ip(b.as_str().unwrap()))
            .collect();
        bound.sort_unstable();
        bound.dedup();
        eprintln!(
            "network {network}: 4 participants announce {announced:?}; sockets bound to {bound:?}"
        );
        for c in r["children"].as_array().unwrap() {
            assert_eq!(c["stopped"], json!(true), "exited early: {c}");
            assert_eq!(c["status"], json!(0), "{c}");
            let bound: Vec<&str> = c["bound"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| ip(b.as_str().unwrap()))
                .collect();
            assert!(!bound.is_empty(), "{c}");
            assert_eq!(
                bound.contains(&"10.99.0.1"),
                network,
                "sockets bound to 10.99.0.1 with network {network}: {c}"
            );
        }
    }
}

/// `launch_scripts/train.sh ARGS` with `--bag-dir dir`, run to its end. cargo is taken off PATH
/// so the script does not build (the test harness holds the build directory's lock); it checks
/// that the binaries exist instead.
fn train_cmd(args: &[&str], dir: &Path) -> Command {
    let path: Vec<PathBuf> = std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
        .filter(|d| !d.join("cargo").exists())
        .collect();
    let mut c = Command::new(repo_root().join("launch_scripts/train.sh"));
    c.args(args)
        .arg("--bag-dir")
        .arg(dir)
        .env("PATH", std::env::join_paths(path).unwrap())
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::null());
    c
}

/// The run directory train.sh made under `dir` (it makes exactly one).
fn run_dir(dir: &Path) -> Option<PathBuf> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    (runs.len() == 1).then(|| runs.pop().unwrap())
}

fn json_file(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn text(o: &Output) -> String {
    format!(
        "status {}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// README: "`launch_scripts/train.sh --seed 1` stepped the 1581 steps of seed 1" and
/// "Replayed in lockstep into a fresh controller of the recorded policy and seed, each
/// sample's moves are reproduced exactly (1581 of 1581 on the full seed-1 run of `train.sh
/// --seed 1`)". The whole main job, then its bag into a fresh seed-1 Kohonen controller with
/// `kohonav_replay --compare --lockstep`: every recorded move agrees, none missing.
#[test]
fn full_seed1_train_run_replays_move_for_move() {
    require_loopback_only();
    let dir = scratch_dir("claims-train-seed1");
    let started = Instant::now();
    let out = train_cmd(&["--seed", "1", "--domain", "83"], &dir)
        .output()
        .expect("running train.sh");
    let train_s = started.elapsed().as_secs_f64();
    assert!(out.status.success(), "train.sh failed: {}", text(&out));
    let run = run_dir(&dir).expect("one run directory");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let bag = run.join("bag");
    assert!(
        stdout.contains(&format!("bag: {}", bag.display())),
        "{stdout}"
    );
    let sim = json_file(&run.join("simulator.json"));
    assert_eq!(sim["steps"], json!(1581), "README's seed-1 run: {sim}");
    assert_eq!(sim["targets_captured"], json!(40), "{sim}");

    // The bag holds the whole run: every move, the readings of every step and the one after
    // the last move, every outcome (a step the simulator re-sent is in it twice). The replay
    // below checks that no step is missing.
    let info = kohonav::bag::info(&bag, None).unwrap();
    let count = |topic: &str| {
        info.topics
            .iter()
            .find(|t| t.topic == topic)
            .map_or(0, |t| t.count)
    };
    // A lost datagram shows in the namespace's UDP receive-buffer errors (shared with the other
    // tests running beside this one).
    let udp = std::fs::read_to_string("/proc/net/snmp")
        .unwrap_or_default()
        .lines()
        .filter(|l| l.starts_with("Udp:"))
        .collect::<Vec<_>>()
        .join("\n");
    let recorder_log = format!(
        "{}\n/proc/net/snmp:\n{udp}",
        std::fs::read_to_string(run.join("logs/recorder.log")).unwrap_or_default()
    );
    assert_eq!(info.steps, 1581, "moves in the bag\n{recorder_log}");
    for topic in [
        "/robot/sensors/left",
        "/robot/sensors/ahead",
        "/robot/sensors/right",
    ] {
        assert!(
            count(topic) >= 1582,
            "{topic}: {} readings of 1582 steps in the bag\n{recorder_log}",
            count(topic)
        );
    }
    assert!(
        count("/robot/outcome") >= 1581,
        "{} outcomes of 1581\n{recorder_log}",
        count("/robot/outcome")
    );
    assert_eq!(
        json!(info.steps_per_target),
        sim["steps_per_target"],
        "{recorder_log}"
    );

    let started = Instant::now();
    let mut controller = Proc::spawn(
        "controller",
        Command::new(bin("kohonav_controller"))
            .args(["--domain", "84", "--policy", "kohonen", "--seed", "1"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("replay-controller.log")).unwrap()),
    );
    let summary = dir.join("replay.json");
    let mut replay = Proc::spawn(
        "replay",
        Command::new(bin("kohonav_replay"))
            .arg(&bag)
            .args(["--domain", "84", "--compare", "--lockstep", "--summary"])
            .arg(&summary)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("replay.log")).unwrap()),
    );
    let status = replay
        .wait_timeout(Duration::from_secs(120))
        .expect("the replay finishes");
    assert!(status.success(), "replay: {status}");
    let s = json_file(&summary);
    let cmp = &s["compare"];
    assert_eq!(cmp["compared"], json!(1581), "{s:#}");
    assert_eq!(cmp["agreed"], json!(1581), "{s:#}");
    assert_eq!(cmp["missing"], json!(0), "{s:#}");
    assert_eq!(cmp["first_disagreement"], Value::Null, "{s:#}");
    assert!(
        controller
            .wait_timeout(Duration::from_secs(10))
            .is_some_and(|s| s.success()),
        "the replayed controller did not finish the mission"
    );
    eprintln!(
        "train.sh --seed 1: {train_s:.1} s; lockstep replay of 1581 moves: {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

/// The pid of the process whose command line is `name ...` and mentions `needle`.
fn pid_of(name: &str, needle: &str) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let pid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        let args: Vec<String> = cmdline
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        (args.first()?.ends_with(name) && args.iter().any(|a| a.contains(needle))).then_some(pid)
    })
}

/// README: "Exit status non-zero if any node failed." train.sh on a slow real-time clock; the
/// controller is killed (SIGKILL) mid-run: the script ends the run, exits 1 and names the
/// controller, and only the controller.
#[test]
fn train_sh_exits_non_zero_when_a_node_fails() {
    require_loopback_only();
    let dir = scratch_dir("claims-train-killed");
    let mut train = Proc::spawn(
        "train.sh",
        train_cmd(&["--seed", "1", "--rate", "50", "--domain", "85"], &dir)
            .stdout(std::fs::File::create(dir.join("train.out")).unwrap())
            .stderr(std::fs::File::create(dir.join("train.err")).unwrap()),
    );
    let err = || std::fs::read_to_string(dir.join("train.err")).unwrap_or_default();
    let end = Instant::now() + Duration::from_secs(30);
    // Wait until the controller follows the simulator, then kill it.
    let (run, pid) = loop {
        assert!(Instant::now() < end, "the run did not start:\n{}", err());
        std::thread::sleep(Duration::from_millis(20));
        let Some(run) = run_dir(&dir) else { continue };
        let log = std::fs::read_to_string(run.join("logs/controller.log")).unwrap_or_default();
        if !log.contains("following the driver") {
            continue;
        }
        let state = run.join("learner.state").display().to_string();
        if let Some(pid) = pid_of("kohonav_controller", &state) {
            break (run, pid);
        }
    };
    let killed = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = train
        .wait_timeout(Duration::from_secs(30))
        .unwrap_or_else(|| panic!("train.sh did not end after the kill:\n{}", err()));
    let err = err();
    assert_eq!(status.code(), Some(1), "train.sh: {status}\n{err}");
    // The launcher's report, as train.sh shows it.
    assert!(
        err.contains("train.sh: the run ended: controller failed"),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "train.sh: controller failed: killed by SIGKILL (9) (log: {}/logs/controller.log)",
            run.display()
        )),
        "{err}"
    );
    for other in ["simulator", "recorder"] {
        assert!(
            !err.contains(&format!("{other} failed")),
            "{other} is named too:\n{err}"
        );
    }
    let sim = json_file(&run.join("simulator.json"));
    assert!(
        sim["steps"].as_u64().unwrap() < 1581,
        "the run was stopped early: {sim}"
    );
}

/// README: "`kohonav_replay` renews its writers too (`writer_renewals` in its summary)". A
/// controller reads the replayed left readings and is killed with SIGKILL: it stays matched
/// for its lease and never acknowledges again, so the writer's window fills. The replay renews
/// the writer instead of losing writes, logs and counts the renewals (`publisher_renewed`,
/// `writer_renewals` in its summary), and stops on SIGINT at once.
/// (`tests/tests/replay_renew.rs` checks that a live reader gets every message meanwhile.)
#[test]
fn replay_renews_a_writer_a_dead_reader_holds_up() {
    let mut run = Run::new("claims-replay-dead-reader", 86);
    let bag = repo_root().join("bags/samples/fixed-seed1-targets10/bag");
    let controller = run.spawn("controller", "kohonav_controller", &["--policy", "fixed"]);
    let summary = run.path("replay.json");
    let replay = run.spawn(
        "replay",
        "kohonav_replay",
        &[
            bag.to_str().unwrap(),
            "--fast",
            "--loop",
            "--topics",
            "/robot/sensors/left",
            "--summary",
            summary.to_str().unwrap(),
        ],
    );
    // Readings arrive, so the reader is matched and acknowledging; then it dies.
    run.wait_for_log(
        "controller",
        "following the driver",
        Duration::from_secs(20),
    );
    run.kill9(controller);
    let killed = Instant::now();
    run.wait_for_log("replay", "publisher_renewed", Duration::from_secs(30));
    let first_renewal_s = killed.elapsed().as_secs_f64();
    let status = run.procs[replay].interrupt(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "the replay did not stop cleanly on SIGINT: {status:?}\n{}",
        run.logs()
    );
    let s = run.json("replay.json");
    let renewals = s["writer_renewals"].as_u64().unwrap_or(0);
    assert!(renewals > 0, "no renewal counted: {s:#}");
    assert_eq!(s["warnings"]["publisher_renewed"], json!(renewals), "{s:#}");
    for lost in ["not_published", "publish_failed"] {
        assert!(s["warnings"][lost].is_null(), "{lost}: {s:#}");
    }
    assert_eq!(s["stopped_by"], json!("SIGINT"), "{s:#}");
    let log = run.log("replay");
    assert!(
        log.lines()
            .any(|l| l.contains("publisher_renewed") && l.contains("/robot/sensors/left")),
        "the renewal line names the topic:\n{log}"
    );
    eprintln!(
        "replay: first renewal {first_renewal_s:.1} s after the kill; {renewals} renewals, {} published",
        s["published"]["/robot/sensors/left"]
    );
}

/// README: "A corrupt, truncated or foreign state file is refused before any DDS traffic."
/// While spdp_listen.py listens on the domain, controllers are started with `--resume` on a
/// state with one byte changed, one cut in half, one of a future format version and a file
/// that is not a state at all: each exits 1 with its reason, and no participant announces
/// itself. The control: the good state, resumed the same way, is heard at once.
#[test]
fn bad_state_files_are_refused_before_any_dds_traffic() {
    require_loopback_only();
    let dir = scratch_dir("claims-bad-state");
    let good = dir.join("good.state");
    let out = Command::new(bin("kohonav"))
        .args(["run", "--seed", "1", "--state-out"])
        .arg(&good)
        .output()
        .unwrap();
    assert!(out.status.success(), "kohonav run: {}", text(&out));
    let bytes = std::fs::read(&good).unwrap();
    let header = "KOHONAV-LEARNER-STATE 1\n";
    assert!(bytes.starts_with(header.as_bytes()));

    let mut corrupt = bytes.clone();
    let mid = bytes.len() / 2;
    corrupt[mid] = if corrupt[mid] == b'1' { b'2' } else { b'1' };
    let future = [
        b"KOHONAV-LEARNER-STATE 2\n".as_slice(),
        &bytes[header.len()..],
    ]
    .concat();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("corrupt", corrupt, "checksum"),
        (
            "truncated",
            bytes[..mid].to_vec(),
            "learner state is corrupt",
        ),
        (
            "future",
            future,
            "learner state format version 2 is not supported",
        ),
        (
            "foreign",
            std::fs::read(repo_root().join("bags/samples/fixed-seed1-targets10/bag/metadata.yaml"))
                .unwrap(),
            "not a kohonav learner state file",
        ),
    ];
    let controller = |state: &Path| {
        strings(&[
            &bin_str("kohonav_controller"),
            "--domain",
            "87",
            "--resume",
            "--state",
            &state.display().to_string(),
        ])
    };
    let mut cmds = Vec::new();
    for (name, content, _) in &cases {
        let p = dir.join(format!("{name}.state"));
        std::fs::write(&p, content).unwrap();
        cmds.push(controller(&p));
    }
    let r = listen(&[], 87, &cmds, 0, &dir);
    for (i, (name, _, reason)) in cases.iter().enumerate() {
        let c = &r["children"][i];
        assert_eq!(c["status"], json!(1), "{name}: {c}");
        let log = std::fs::read_to_string(dir.join(format!("{i}.log"))).unwrap();
        assert!(
            log.contains("is not a usable learner state") && log.contains(reason),
            "{name}: {log}"
        );
        assert!(!log.contains("panicked"), "{name}: {log}");
    }
    assert_eq!(
        r["rtps_datagrams"],
        json!(0),
        "DDS traffic from a refused controller: {r:#}"
    );

    // The control: the same listener hears a controller that accepts its state.
    let r = listen(&[], 87, &[controller(&good)], 1, &dir);
    assert_eq!(r["participants"].as_object().unwrap().len(), 1, "{r:#}");
    assert_eq!(r["children"][0]["stopped"], json!(true), "{r:#}");
    assert_eq!(r["children"][0]["status"], json!(0), "{r:#}");
}
