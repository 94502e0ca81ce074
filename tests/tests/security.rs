//! DDS Security in the node stack (issue #13): kohonav's own nodes secured with SROS2-style
//! keystores made by `kohonav security create-keystore` / `create-enclave`, against unsecured,
//! foreign, under-privileged and broken participants, and what an observer on the loopback
//! sees of a secured run.
//!
//! Every secured node runs as rcl would: `ROS_SECURITY_ENABLE=true`,
//! `ROS_SECURITY_STRATEGY=Enforce`, `ROS_SECURITY_KEYSTORE=<keystore>`, its enclave its default
//! `/kohonav/<node>` or `--ros-args --enclave E` / `ROS_SECURITY_ENCLAVE_OVERRIDE`.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test --release -p
//! kohonav_tests --test security`. Domains 40..=48 (the packet capture keeps only the ports of
//! its own domain, so concurrent tests on other domains do not reach it).

#[path = "rclpy_support/mod.rs"]
mod support;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use kohonav::bag::Bag;
use kohonav_msgs::{Move, SensorReading};
use kohonav_tests::bin;
use serde_json::{Value, json};
use support::{Stack, s, u};

/// Every run here is the lockstep Kohonen run of this seed (all 40 targets).
const SEED: u64 = 1;
const SEED_ARGS: [(&str, &str); 2] = [("seed", "1"), ("policy", "kohonen")];

/// `kohonav experiment --policy kohonen --runs 1 --seed SEED --json`: the steps of each target.
fn expected_steps() -> Vec<u64> {
    let out = Command::new(bin("kohonav"))
        .args(["experiment", "--policy", "kohonen", "--runs", "1", "--json"])
        .args(["--seed", &SEED.to_string()])
        .stderr(Stdio::null())
        .output()
        .expect("running kohonav experiment");
    assert!(out.status.success(), "kohonav experiment failed");
    let v: Value = serde_json::from_slice(&out.stdout).expect("experiment JSON");
    let p = &v["policies"]["kohonen"];
    assert_eq!(p["capped_runs"], 0, "seed {SEED} must be a complete run");
    p["mean_steps_per_target"]
        .as_array()
        .expect("means")
        .iter()
        .map(|m| m.as_f64().expect("every target captured") as u64)
        .collect()
}

/// A keystore made by `kohonav security`, in `dir`.
struct Keystore(PathBuf);

impl Keystore {
    /// `create-keystore DIR`, then `create-enclave DIR E` for the simulator, controller and
    /// recorder.
    fn for_stack(dir: &Path) -> Keystore {
        let ks = Keystore::empty(dir);
        for node in kohonav_tests::stack_nodes() {
            ks.enclave(&format!("/kohonav/{node}"), &[]);
        }
        ks
    }

    fn empty(dir: &Path) -> Keystore {
        security(&[OsStr::new("create-keystore"), dir.as_os_str()]);
        Keystore(dir.to_path_buf())
    }

    /// `create-enclave DIR ENCLAVE EXTRA...`.
    fn enclave(&self, enclave: &str, extra: &[&str]) -> PathBuf {
        let mut args = vec![
            OsStr::new("create-enclave"),
            self.0.as_os_str(),
            OsStr::new(enclave),
        ];
        args.extend(extra.iter().map(OsStr::new));
        security(&args);
        self.enclave_dir(enclave)
    }

    fn enclave_dir(&self, enclave: &str) -> PathBuf {
        self.0
            .join("enclaves")
            .join(enclave.trim_start_matches('/'))
    }

    /// The environment of an enforcing node of this keystore.
    fn env(&self) -> Vec<(String, String)> {
        [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", self.0.to_str().unwrap()),
        ]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
    }

    /// Every node of `plan` secured with this keystore (each its default enclave).
    fn secure(&self, plan: &mut kohonav::launch::Plan) {
        for n in &mut plan.nodes {
            n.env.extend(self.env());
        }
    }
}

/// `kohonav security ARGS`, which must succeed.
fn security(args: &[&OsStr]) {
    let out = Command::new(bin("kohonav"))
        .arg("security")
        .args(args)
        .output()
        .expect("running kohonav security");
    assert!(
        out.status.success(),
        "kohonav security {args:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A node binary on the stack's domain with `args` and `env` (no launch file).
fn node_cmd(st: &Stack, binary: &str, args: &[&str], env: &[(String, String)]) -> Command {
    let mut c = Command::new(bin(binary));
    c.arg("--domain")
        .arg(st.domain.to_string())
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .env("ROS_DISTRO", "kilted")
        .env_remove("ROS_DOMAIN_ID")
        .stdin(Stdio::null());
    c
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

fn json_file(st: &Stack, file: &str) -> Value {
    let p = st.dir.join(file);
    serde_json::from_str(&read(&p))
        .unwrap_or_else(|e| panic!("{}: {e}\n{}", p.display(), st.logs()))
}

/// What process `name` of the stack wrote to stderr so far.
fn err(st: &Stack, name: &str) -> String {
    read(&st.dir.join(format!("{name}.err")))
}

fn wait_for_err(st: &Stack, name: &str, what: &str, timeout: Duration) {
    let end = Instant::now() + timeout;
    while !err(st, name).contains(what) {
        assert!(
            Instant::now() < end,
            "no {what:?} in {name}.err within {timeout:?}\n{}",
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn wait_ok(st: &mut Stack, name: &str, timeout: Duration) {
    let status = st.wait(name, timeout);
    assert!(
        status.success(),
        "{name} exited with {status}\n{}",
        st.logs()
    );
    assert!(!err(st, name).contains("panicked"), "{name} panicked");
}

fn interrupt_ok(st: &mut Stack, name: &str) {
    match st.interrupt(name, Duration::from_secs(10)) {
        Some(status) => assert!(
            status.success(),
            "{name} on SIGINT: {status}\n{}",
            st.logs()
        ),
        None => panic!("{name} did not stop on SIGINT\n{}", st.logs()),
    }
}

/// The training stack (recorder, controller, simulator) of seed SEED on the stack's domain,
/// secured with `ks` if given.
fn launch_training(st: &mut Stack, ks: Option<&Keystore>) {
    let mut args = SEED_ARGS.to_vec();
    if ks.is_some() {
        // Secured peers match late (a handshake per pair): the simulator's first step and the
        // controller's first move wait for their two subscribers, so the recorder misses none.
        args.push(("wait_for_subscribers", "2"));
    }
    let mut plan = st.plan(&["recorder", "controller", "simulator"], &args);
    if let Some(ks) = ks {
        ks.secure(&mut plan);
    }
    st.launch(&plan);
}

/// Waits for the training stack's end; checks it is the experiment's run, move for move, with
/// nothing but the stack's own messages in it; the (simulator, controller) summaries.
fn finish_training(st: &mut Stack, expected: &[u64]) -> (Value, Value) {
    wait_ok(st, "simulator", Duration::from_secs(90));
    wait_ok(st, "controller", Duration::from_secs(15));
    wait_ok(st, "recorder", Duration::from_secs(30));
    let sim = json_file(st, "simulator.json");
    let ctl = json_file(st, "controller.json");
    let total: u64 = expected.iter().sum();
    assert_eq!(s(&sim, "stop_reason"), "mission_complete", "{sim}");
    assert_eq!(s(&ctl, "stop_reason"), "mission_complete", "{ctl}");
    let got: Vec<u64> = sim["steps_per_target"]
        .as_array()
        .unwrap_or_else(|| panic!("no steps_per_target: {sim}"))
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(
        got, expected,
        "seed {SEED}: per-target steps vs kohonav experiment"
    );
    assert_eq!(u(&sim, "steps"), total, "{sim}");
    assert_eq!(u(&ctl, "acts"), total, "one move per step: {ctl}");
    assert_eq!(u(&ctl, "outcomes_applied"), total, "{ctl}");
    assert_eq!(u(&ctl, "syncs"), 1, "{ctl}");
    assert_eq!(ctl["beacons"], json!(["mission_complete"]), "{ctl}");
    assert_only_own_messages(&sim, &ctl);
    (sim, ctl)
}

/// No foreign or odd message reached either node: all the nodes counted is what the
/// simulator's own re-sends of a step (`resends`) cause. A re-send is four messages (the
/// previous step's outcome and the three readings), each counted once by the controller (a
/// stale or duplicate outcome, a reading of the answered step or a duplicate reading); its
/// answer, the move sent again (`move_resent`), is the controller's own and follows only a
/// reading of the step it answered.
fn assert_only_own_messages(sim: &Value, ctl: &Value) {
    assert_no_foreign_move(sim);
    let resends = u(sim, "resends");
    let received = [
        "stale_outcome",
        "duplicate_reading",
        "reading_of_answered_step",
        "duplicate_outcome",
    ];
    let answered = "move_resent";
    counted(ctl, &[&received[..], &[answered]].concat());
    let dup: u64 = received.iter().map(|k| count_of(ctl, k)).sum();
    assert!(
        dup <= 4 * resends,
        "{dup} duplicates, {resends} re-sends: {ctl}"
    );
    let again = count_of(ctl, answered);
    let of_answered = count_of(ctl, "reading_of_answered_step");
    assert!(
        again <= of_answered,
        "{again} moves sent again, {of_answered} readings of answered steps: {ctl}"
    );
}

/// The simulator (summary `sim`) counted no move but stale ones, no more than its re-sends.
fn assert_no_foreign_move(sim: &Value) {
    let stale = counted(sim, &["stale_move"]);
    let resends = u(sim, "resends");
    assert!(
        stale <= resends,
        "{stale} stale moves, {resends} re-sends: {sim}"
    );
}

/// The sum of a node's bad-message counts (`messages` of its summary `v`), all of which must
/// be of the kinds `allowed`.
fn counted(v: &Value, allowed: &[&str]) -> u64 {
    let m = v["messages"]
        .as_object()
        .unwrap_or_else(|| panic!("no messages in {v}"));
    for k in m.keys() {
        assert!(allowed.contains(&k.as_str()), "counted {k}: {v}");
    }
    m.values().map(|n| n.as_u64().unwrap()).sum()
}

/// How many `kind` messages summary `v` counted (none: 0).
fn count_of(v: &Value, kind: &str) -> u64 {
    v["messages"][kind].as_u64().unwrap_or(0)
}

/// A secured node logs its enclave once it is up.
fn assert_secured(st: &Stack, name: &str, enclave: &str) {
    let log = err(st, name);
    assert!(
        log.contains(&format!("security: enclave {enclave} (enforce)")),
        "{name} is not secured with {enclave}:\n{log}"
    );
}

/// A secured lockstep run of recorder, controller and simulator (each its own enclave of a
/// fresh keystore, Enforce) moves exactly as `kohonav experiment --runs 1` of its seed (all
/// 40 targets, per-target steps equal) and the bag records every move: one Move per step,
/// steps 0..total (and the controller's re-sent moves again), and the readings of every step.
#[test]
fn secured_lockstep_run_moves_as_the_experiment_and_is_recorded() {
    let expected = expected_steps();
    let total: u64 = expected.iter().sum();
    let mut st = Stack::new("security_lockstep", 40);
    let ks = Keystore::for_stack(&st.dir.join("keystore"));
    launch_training(&mut st, Some(&ks));
    let (sim, ctl) = finish_training(&mut st, &expected);
    for node in &kohonav_tests::stack_nodes() {
        assert_secured(&st, node, &format!("/kohonav/{node}"));
    }
    let bag = Bag::open(&st.dir.join("bag")).unwrap_or_else(|e| panic!("the bag: {e}"));
    let mut steps: Vec<u64> = bag
        .on("/robot/cmd_move")
        .map(|r| {
            kohonav_msgs::decode::<Move>(&r.data)
                .expect("a recorded Move")
                .step
        })
        .collect();
    let recorded = steps.len();
    steps.sort_unstable();
    steps.dedup();
    assert_eq!(
        steps,
        (0..total).collect::<Vec<_>>(),
        "a move of every step, recorded"
    );
    // A move the controller re-sent (on a re-sent step) is recorded again.
    let resent = ctl["messages"]["move_resent"].as_u64().unwrap_or(0);
    assert_eq!(
        recorded as u64,
        total + resent,
        "one recorded move per step, and the re-sent"
    );
    let readings = readings(&bag).count() as u64;
    assert!(
        readings >= 3 * total,
        "{readings} readings recorded for {total} steps"
    );
    eprintln!(
        "secured lockstep: {total} steps at {:.0} steps/s, {recorded} moves and {readings} readings recorded",
        sim["steps_per_s"].as_f64().unwrap_or(0.0)
    );
}

/// The recorded readings of the three sensors.
fn readings(bag: &Bag) -> impl Iterator<Item = &kohonav::bag::Record> {
    bag.records
        .iter()
        .filter(|r| r.topic.contains("/robot/sensors/"))
}

/// Waits until the intruder is up (its publishers created), before the stack starts.
fn start_intruder(st: &mut Stack, stop_file: &Path) {
    let cmd = st.py_cmd(
        "sec_intruder.py",
        &[
            "--duration",
            "120",
            "--stop-file",
            stop_file.to_str().unwrap(),
        ],
    );
    st.spawn("intruder", cmd);
    let end = Instant::now() + Duration::from_secs(20);
    while !read(&st.dir.join("intruder.out")).contains("INTRUDING") {
        assert!(
            Instant::now() < end,
            "sec_intruder.py did not start\n{}",
            st.logs()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The intruder's RESULT, after its stop file.
fn stop_intruder(st: &mut Stack, stop_file: &Path) -> Value {
    std::fs::write(stop_file, b"").unwrap();
    let status = st.wait("intruder", Duration::from_secs(20));
    assert!(status.success(), "sec_intruder.py: {status}\n{}", st.logs());
    st.result("intruder")
}

/// Unsecured participants on a secured stack's domain, all through its run (two secured runs
/// side by side, one with each: the two unsecured peers would read each other): an rclpy node
/// (tests/py/sec_intruder.py) that subscribes to every robot and world topic, raises a latched
/// OPERATOR_HALT and publishes valid moves and readings for the steps 0, 1, 2, ... in turn,
/// and `kohonav_hostile` flooding the step topics with garbage and contract violations. The
/// rclpy node receives no message and matches no reader; the run is still the experiment's,
/// move for move, and neither node counts a single foreign message. The control: the same
/// rclpy node against the unsecured stack (in real time) receives its messages and halts it.
#[test]
fn unsecured_participants_get_nothing_and_change_nothing() {
    let expected = expected_steps();
    // Two secured runs side by side, one with each unsecured peer (the rclpy node would
    // receive the hostile's own messages, both being unsecured).
    let mut hst = Stack::new("security_unsecured_hostile", 41);
    let mut rst = Stack::new("security_unsecured_rclpy", 48);
    let hks = Keystore::for_stack(&hst.dir.join("keystore"));
    let rks = Keystore::for_stack(&rst.dir.join("keystore"));
    let stop = rst.dir.join("intruder.stop");
    // At the step rate: this is about what unsecured messages can change (nothing), not about
    // a flood. A 10x flood (1000 rounds/s) once left the secured simulator stuck on rustdds's
    // security-plugins lock under the full suite's load (README, Security: denial of service).
    let hostile = node_cmd(
        &hst,
        "kohonav_hostile",
        &["--duration", "120", "--rate-multiplier", "1", "--seed", "1"],
        &[],
    );
    hst.spawn("hostile", hostile);
    wait_for_err(&hst, "hostile", "loopback only", Duration::from_secs(10));
    start_intruder(&mut rst, &stop);
    launch_training(&mut hst, Some(&hks));
    launch_training(&mut rst, Some(&rks));
    let (hsim, hctl) = finish_training(&mut hst, &expected);
    let (rsim, rctl) = finish_training(&mut rst, &expected);
    let r = stop_intruder(&mut rst, &stop);
    interrupt_ok(&mut hst, "hostile");
    let h: Value = serde_json::from_str(&read(&hst.dir.join("hostile.out")))
        .unwrap_or_else(|e| panic!("hostile report: {e}\n{}", hst.logs()));
    assert_eq!(
        r["received_total"], 0,
        "the unsecured rclpy node read the robot: {r}"
    );
    assert_eq!(r["max_matched_subscriptions"], 0, "{r}");
    assert!(u(&r["sent"], "moves") > 100, "{r}");
    assert_eq!(h["publish_errors"], 0, "{h}");
    assert!(u(&h, "total_sent") > 1000, "a flood: {h}");
    assert_eq!(
        h["last_live_step"],
        Value::Null,
        "the hostile saw no move of the secured controller: {h}"
    );
    eprintln!(
        "unsecured rclpy: sent {} moves, {} readings, a latched OPERATOR_HALT, got {}; the \
         secured run beside it: {} steps, messages {} / {}",
        r["sent"]["moves"],
        r["sent"]["readings"],
        r["received_total"],
        rsim["steps"],
        rsim["messages"],
        rctl["messages"]
    );
    eprintln!(
        "unsecured hostile: sent {} ({} discarded); the secured run beside it: {} steps, \
         messages {} / {}",
        h["total_sent"],
        h["discarded_dangerous"],
        hsim["steps"],
        hsim["messages"],
        hctl["messages"]
    );

    // The control: without security the same intruder reads the robot and halts it. The
    // stack runs in real time (20 Hz, over a minute for the mission), so that it is still
    // running when Fast DDS and rustdds have discovered each other.
    let mut open = Stack::new("security_unsecured_peers_control", 42);
    let stop = open.dir.join("intruder.stop");
    let plan = open.plan(
        &["controller", "simulator"],
        &[SEED_ARGS[0], SEED_ARGS[1], ("rate", "20")],
    );
    open.launch(&plan);
    start_intruder(&mut open, &stop);
    wait_ok(&mut open, "simulator", Duration::from_secs(30));
    wait_ok(&mut open, "controller", Duration::from_secs(15));
    let r = stop_intruder(&mut open, &stop);
    let sim = json_file(&open, "simulator.json");
    assert_eq!(s(&sim, "stop_reason"), "operator_halt", "{sim}");
    assert!(u(&r, "received_total") > 0, "{r}");
    assert!(u(&r, "max_matched_subscriptions") > 0, "{r}");
    eprintln!(
        "control (unsecured): the intruder got {} messages and halted the simulator at step {}",
        r["received_total"], sim["steps"]
    );
}

/// A controller whose enclave comes from a second keystore (another identity CA, same
/// enclave name) is refused by the secured simulator: in 5 s the foreign controller gets no
/// reading (0 syncs, 0 moves) and the simulator makes no step; the stack's own controller,
/// started next, then drives it to --max-steps, every step its move.
#[test]
fn a_participant_of_another_identity_ca_is_refused() {
    let mut st = Stack::new("security_foreign_ca", 43);
    let ks = Keystore::for_stack(&st.dir.join("keystore"));
    let other = Keystore::empty(&st.dir.join("other_keystore"));
    other.enclave("/kohonav/controller", &[]);
    let mut plan = st.plan(&["simulator"], &[("seed", "1"), ("max_steps", "200")]);
    ks.secure(&mut plan);
    st.launch(&plan);
    // The stack's controller, as the launch file starts it, but with the other keystore.
    let foreign_summary = st.dir.join("foreign.json");
    let foreign = node_cmd(
        &st,
        "kohonav_controller",
        &[
            "--seed",
            "1",
            "--summary",
            foreign_summary.to_str().unwrap(),
        ],
        &other.env(),
    );
    st.spawn("foreign", foreign);
    wait_for_err(&st, "foreign", "security: enclave", Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(5));
    assert!(st.running("simulator"), "{}", st.logs());
    interrupt_ok(&mut st, "foreign");
    let f = json_file(&st, "foreign.json");
    assert_eq!(
        u(&f, "syncs"),
        0,
        "the foreign controller got a reading: {f}"
    );
    assert_eq!(u(&f, "acts"), 0, "{f}");

    let mut own = st.plan(&["controller"], &SEED_ARGS);
    ks.secure(&mut own);
    st.launch(&own);
    wait_ok(&mut st, "simulator", Duration::from_secs(60));
    let sim = json_file(&st, "simulator.json");
    assert_eq!(s(&sim, "stop_reason"), "max_steps", "{sim}");
    assert_eq!(u(&sim, "steps"), 200, "{sim}");
    interrupt_ok(&mut st, "controller");
    let c = json_file(&st, "controller.json");
    assert!(
        u(&c, "acts") >= 200,
        "the stack's own controller made the moves: {c}"
    );
    assert_no_foreign_move(&sim);
    eprintln!(
        "foreign CA: {f}\nsimulator then: {} steps by its own controller",
        sim["steps"]
    );
}

/// A node of `st` that must be refused its writer on `topic` by its own DDS Security plugin:
/// exit 1 within 5 s with an `error:` line saying `Not allowed to create the topic <topic>`.
fn assert_writer_refused(st: &mut Stack, name: &str, topic: &str) {
    let status = st
        .proc(name)
        .wait_timeout(Duration::from_secs(5))
        .unwrap_or_else(|| panic!("{name} still runs\n{}", st.logs()));
    let log = err(st, name);
    assert_eq!(status.code(), Some(1), "{name}: {status}\n{log}");
    let line = log
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("{name}: no error line:\n{log}"));
    assert!(
        line.contains(&format!("Not allowed to create the topic {topic}")),
        "{name}: {line}"
    );
    eprintln!("{name}: {line}");
}

/// Valid identity (a certificate of the stack's CA), but permissions without a topic; what
/// refuses it is the intruder's own DDS Security plugin (rustdds checks a participant's
/// permissions when it creates a topic), so a compliant participant cannot even try; the
/// secured remote's check of a non-compliant one is not exercised here. An intruder
/// controller whose enclave (`create-enclave --role controller --exclude /robot/cmd_move`,
/// started with `--ros-args --enclave /kohonav/intruder`) does not grant /robot/cmd_move
/// exits 1 at once (`error: ... Not allowed to create the topic rt/robot/cmd_move`), and the
/// secured simulator makes no step. A `kohonav_inject` whose enclave lacks /robot/beacon
/// (`--exclude /robot/beacon`, `ROS_SECURITY_ENCLAVE_OVERRIDE=/kohonav/inject`) cannot send
/// its OPERATOR_HALT (`Not allowed to create the topic rt/robot/beacon`). The stack's own
/// controller then drives the simulator to --max-steps, unhalted, no foreign move counted.
#[test]
fn permissions_without_cmd_move_or_beacon_cannot_drive_or_halt() {
    let mut st = Stack::new("security_permissions", 44);
    let ks = Keystore::for_stack(&st.dir.join("keystore"));
    ks.enclave(
        "/kohonav/intruder",
        &["--role", "controller", "--exclude", "/robot/cmd_move"],
    );
    // The grant of an enclave names the node of its last component: kohonav_inject's is
    // `inject`.
    ks.enclave(
        "/kohonav/inject",
        &["--role", "controller", "--exclude", "/robot/beacon"],
    );
    let mut plan = st.plan(&["simulator"], &[("seed", "1"), ("max_steps", "200")]);
    ks.secure(&mut plan);
    st.launch(&plan);
    wait_for_err(
        &st,
        "simulator",
        "security: enclave",
        Duration::from_secs(10),
    );

    let intruder = node_cmd(
        &st,
        "kohonav_controller",
        &[
            "--ros-args",
            "-r",
            "__node:=intruder",
            "--enclave",
            "/kohonav/intruder",
        ],
        &ks.env(),
    );
    st.spawn("intruder", intruder);
    assert_writer_refused(&mut st, "intruder", "rt/robot/cmd_move");

    let mut env = ks.env();
    env.push((
        "ROS_SECURITY_ENCLAVE_OVERRIDE".into(),
        "/kohonav/inject".into(),
    ));
    let inject = node_cmd(
        &st,
        "kohonav_inject",
        &["send", "beacon:operator_halt:test"],
        &env,
    );
    st.spawn("inject", inject);
    assert_writer_refused(&mut st, "inject", "rt/robot/beacon");
    assert!(st.running("simulator"), "{}", st.logs());

    let mut own = st.plan(&["controller"], &SEED_ARGS);
    ks.secure(&mut own);
    st.launch(&own);
    wait_ok(&mut st, "simulator", Duration::from_secs(60));
    interrupt_ok(&mut st, "controller");
    let sim = json_file(&st, "simulator.json");
    assert_eq!(s(&sim, "stop_reason"), "max_steps", "not halted: {sim}");
    assert_eq!(u(&sim, "steps"), 200, "{sim}");
    assert_no_foreign_move(&sim);
}

/// Flips one byte inside the signed XML text of `file` in the enclave (a symlink into the
/// keystore is replaced by the modified copy): `from` becomes `to`.
fn tamper(enclave_dir: &Path, file: &str, from: &str, to: &str) {
    let path = enclave_dir.join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        text.contains(from),
        "no {from:?} in {}:\n{text}",
        path.display()
    );
    let changed = text.replacen(from, to, 1);
    std::fs::remove_file(&path).unwrap();
    std::fs::write(&path, changed).unwrap();
}

/// A simulator that must be refused: exit 1 within 3 s with an `error:` line that contains
/// every one of `names`.
fn assert_refused(st: &mut Stack, name: &str, enclave: &str, names: &[&str], ks: &Keystore) {
    let mut env = ks.env();
    env.push(("ROS_SECURITY_ENCLAVE_OVERRIDE".into(), enclave.into()));
    let cmd = node_cmd(
        st,
        "kohonav_simulator",
        &["--lockstep", "--max-steps", "1"],
        &env,
    );
    let t0 = Instant::now();
    st.spawn(name, cmd);
    let status = st.wait(name, Duration::from_secs(10));
    let elapsed = t0.elapsed();
    let log = err(st, name);
    assert_eq!(status.code(), Some(1), "{name}: {status}\n{log}");
    let line = log
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("{name}: no error line:\n{log}"));
    for n in names {
        assert!(line.contains(n), "{name}: {n:?} not in {line:?}");
    }
    assert!(
        elapsed < Duration::from_secs(3),
        "{name}: refused only after {elapsed:?}"
    );
    eprintln!(
        "{name}: exit 1 after {:.2} s: {line}",
        elapsed.as_secs_f64()
    );
}

/// Broken enclaves under Enforce: a governance.p7s or permissions.p7s whose signed XML was
/// changed after signing (a byte of it), and a certificate (and grant) that expired in 2021,
/// are each refused before DDS: the simulator exits 1 within 3 s with an `error:` line naming
/// the file and the fault (`signature`, `expired`). The same keystore's good enclave starts secured.
#[test]
fn tampered_or_expired_enclaves_are_refused_with_a_clear_error() {
    let mut st = Stack::new("security_tampered", 45);
    let ks = Keystore::for_stack(&st.dir.join("keystore"));
    let gov = ks.enclave("/kohonav/tampered_gov", &["--role", "simulator"]);
    let perm = ks.enclave("/kohonav/tampered_perm", &["--role", "simulator"]);
    ks.enclave(
        "/kohonav/expired",
        &[
            "--role",
            "simulator",
            "--not-before",
            "2020-01-01",
            "--not-after",
            "2021-01-01",
        ],
    );
    // The attacks one would make: let unauthenticated participants in; extend the grant.
    tamper(
        &gov,
        "governance.p7s",
        "<allow_unauthenticated_participants>false",
        "<allow_unauthenticated_participants>true",
    );
    let perm_text = read(&perm.join("permissions.p7s"));
    let year = perm_text
        .split("<not_after>")
        .nth(1)
        .map(|t| &t[..4])
        .unwrap_or_else(|| panic!("no <not_after> in permissions.p7s:\n{perm_text}"));
    let later = format!("<not_after>{}", year.parse::<u32>().unwrap() + 100);
    tamper(
        &perm,
        "permissions.p7s",
        &format!("<not_after>{year}"),
        &later,
    );

    assert_refused(
        &mut st,
        "gov",
        "/kohonav/tampered_gov",
        &["governance.p7s", "signature"],
        &ks,
    );
    assert_refused(
        &mut st,
        "perm",
        "/kohonav/tampered_perm",
        &["permissions.p7s", "signature"],
        &ks,
    );
    assert_refused(
        &mut st,
        "expired",
        "/kohonav/expired",
        &["cert.pem", "expired"],
        &ks,
    );

    let mut plan = st.plan(&["simulator"], &[("seed", "1")]);
    ks.secure(&mut plan);
    st.launch(&plan);
    wait_for_err(
        &st,
        "simulator",
        "security: enclave /kohonav/simulator (enforce)",
        Duration::from_secs(10),
    );
    interrupt_ok(&mut st, "simulator");
}

/// The captured UDP payloads of `lo_capture.py`'s file, concatenated.
fn captured(path: &Path) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::with_capacity(bytes.len());
    let mut rest = &bytes[..];
    while let Some((len, tail)) = rest.split_first_chunk::<4>() {
        let n = u32::from_le_bytes(*len) as usize;
        assert!(tail.len() >= n, "{} is cut short", path.display());
        out.extend_from_slice(&tail[..n]);
        out.push(0xA5); // between datagrams, so no needle spans two of them by accident
        rest = &tail[n..];
    }
    out
}

/// Known plaintext of a recorded run: the CDR bodies (after the 4-byte encapsulation header)
/// of every 40th recorded reading and every 20th move, each unique by its stamp.
fn known_plaintext(bag_dir: &Path) -> Vec<(String, Vec<u8>)> {
    let bag = Bag::open(bag_dir).unwrap_or_else(|e| panic!("{}: {e}", bag_dir.display()));
    let mut out = Vec::new();
    for r in readings(&bag).step_by(40) {
        let m: SensorReading = kohonav_msgs::decode(&r.data).expect("a recorded reading");
        out.push((format!("{} step {}", r.topic, m.step), r.data[4..].to_vec()));
    }
    for r in bag.on("/robot/cmd_move").step_by(20) {
        let m: Move = kohonav_msgs::decode(&r.data).expect("a recorded move");
        out.push((format!("move step {}", m.step), r.data[4..].to_vec()));
    }
    assert!(out.len() > 50, "{} known plaintexts", out.len());
    out
}

fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

const SECURED_CAPTURE_DOMAIN: u16 = 46;

/// What an observer on the loopback sees. A raw AF_PACKET socket on `lo`
/// (tests/py/lo_capture.py) captures every UDP datagram of the run's domain while a secured
/// and an unsecured training run (same seed, each recorded) go on side by side. Known
/// plaintext from each run's own bag (the CDR bodies of 1 in 40 readings and 1 in 20 moves,
/// every one unique by its stamp): none of it occurs in the secured run's datagrams; all of it
/// occurs in the unsecured run's (the control: the check does see plaintext).
#[test]
fn captured_packets_of_a_secured_run_hold_no_plaintext_readings_or_moves() {
    let expected = expected_steps();
    let mut sec = Stack::new("security_capture", SECURED_CAPTURE_DOMAIN);
    let mut open = Stack::new("security_capture_control", 47);
    let ks = Keystore::for_stack(&sec.dir.join("keystore"));
    for st in [&mut sec, &mut open] {
        let out = st.dir.join("capture.bin");
        let cmd = st.py_cmd(
            "lo_capture.py",
            &[
                "--domain",
                &st.domain.to_string(),
                "--out",
                out.to_str().unwrap(),
            ],
        );
        st.spawn("capture", cmd);
    }
    for st in [&sec, &open] {
        let end = Instant::now() + Duration::from_secs(20);
        while !read(&st.dir.join("capture.out")).contains("CAPTURING") {
            assert!(
                Instant::now() < end,
                "lo_capture.py did not start\n{}",
                st.logs()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    launch_training(&mut sec, Some(&ks));
    launch_training(&mut open, None);
    finish_training(&mut sec, &expected);
    finish_training(&mut open, &expected);
    let mut seen = Vec::new();
    for st in [&mut sec, &mut open] {
        interrupt_ok(st, "capture");
        let r = st.result("capture");
        assert!(u(&r, "datagrams") > 1000, "{r}");
        let cap = captured(&st.dir.join("capture.bin"));
        let known = known_plaintext(&st.dir.join("bag"));
        let found: Vec<&str> = known
            .iter()
            .filter(|(_, k)| contains(&cap, k))
            .map(|(what, _)| what.as_str())
            .collect();
        seen.push((found.len(), known.len(), r));
        if st.domain == SECURED_CAPTURE_DOMAIN {
            assert!(
                found.is_empty(),
                "plaintext in the secured run's packets: {found:?}"
            );
        } else {
            assert_eq!(
                found.len(),
                known.len(),
                "the unsecured control missed plaintext"
            );
        }
    }
    eprintln!(
        "capture: secured run {} of {} known plaintexts in {}; unsecured {} of {} in {}",
        seen[0].0, seen[0].1, seen[0].2, seen[1].0, seen[1].1, seen[1].2
    );
}
