//! Surviving faults: a controller killed with SIGKILL mid-run and restarted with `--resume`
//! continues from its last saved state and the mission completes; the state file is never
//! half-written, whenever the kill lands; a recorder killed with SIGKILL leaves an MCAP file
//! the streaming readers read up to its last complete chunk, and `kohonav_recorder recover`
//! turns it into a complete bag (summary, index, metadata.yaml with the real counts).
//!
//! A controller killed with SIGKILL cannot say goodbye: its DDS participant stays in the
//! simulator's graph for the participant lease (50 s), and its reliable readers never
//! acknowledge again. rustdds lets a reliable writer run at most 8192 unacknowledged samples
//! ahead of its slowest matched reader, so without `kohonav_node::RenewingPublisher` the run
//! would stall 8192 steps after the kill until the lease expired. The controller crash test
//! runs 30 000 steps, so the simulator has to renew its writers several times (asserted); a
//! recorder killed beside a lockstep run makes both the simulator and the controller renew.
//!
//! The random choices of the controller tests (kill moments) come from a seed they print;
//! `KOHONAV_TEST_SEED=S` repeats them.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test -p kohonav_tests
//! --release --test crash` (after `cargo build --workspace --release`). Domains 71..=79.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use kohonav_tests::{Run, bin, repo_root, scratch_dir, venv_python};
use learners::AnyPolicy;
use serde_json::Value;
use sim_world::rng::{KohonavRng, below, rng_from_seed};

fn str_of<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("no string {key} in {v}"))
}

fn u64_of(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no count {key} in {v}"))
}

/// Loads state-file bytes as `--resume` does (header, version, checksum, consistent arrays);
/// the Kohonen learner's steps.
fn load_bytes(bytes: &[u8]) -> Result<u64, String> {
    match learners::state::from_bytes(bytes) {
        Ok(AnyPolicy::Kohonen(k)) => Ok(k.steps()),
        Ok(p) => Err(format!("a {} state, not kohonen", p.kind())),
        Err(e) => Err(format!("{} bytes that do not load: {e}", bytes.len())),
    }
}

/// The learner steps in the state file at `path`, which must exist and load.
fn load_state(path: &Path) -> Result<u64, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    load_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// The learner steps in the state file, None while there is none yet; a file that is there
/// but does not load fails the test (it is a torn save, not "not yet").
fn poll_steps(path: &Path) -> Option<u64> {
    match std::fs::read(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => panic!("reading {}: {e}", path.display()),
        Ok(bytes) => Some(
            load_bytes(&bytes)
                .unwrap_or_else(|e| panic!("torn state file {}: {e}", path.display())),
        ),
    }
}

/// The `.tmp` an atomic save writes before its rename.
fn tmp_of(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// The test's random choices: from `KOHONAV_TEST_SEED` or else the clock, printed so that a
/// failure can be repeated.
fn test_rng(test: &str) -> KohonavRng {
    let seed = match std::env::var("KOHONAV_TEST_SEED") {
        Ok(s) => s
            .parse()
            .unwrap_or_else(|_| panic!("KOHONAV_TEST_SEED={s:?} is not a u64")),
        Err(_) => SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64,
    };
    eprintln!("{test}: random choices from seed {seed} (KOHONAV_TEST_SEED={seed} repeats them)");
    rng_from_seed(seed)
}

/// The step controller `name` first followed the driver at (its log line): in lockstep, the
/// step the driver was waiting at, so the controller before it made the moves of 0..that.
fn followed_from(run: &Run, name: &str) -> u64 {
    run.wait_for(
        &format!("{name} to follow the driver"),
        Duration::from_secs(30),
        |r| {
            r.log(name).lines().find_map(|l| {
                let n = l.split("following the driver from step ").nth(1)?;
                Some(n.trim().parse().expect("a step number"))
            })
        },
    )
}

/// The simulator's last progress line's step.
fn progress_step(run: &Run) -> u64 {
    run.log("simulator")
        .lines()
        .rev()
        .find_map(|l| {
            l.split("progress: step ")
                .nth(1)?
                .split(',')
                .next()?
                .parse()
                .ok()
        })
        .unwrap_or(0)
}

const SAVE_EVERY: u64 = 500;
/// World of the controller crash test: seed 3, a 300x300 torus with 300 targets, stopped at
/// step 30 000 (far from the last capture), so the resumed controller runs for more than three
/// of the 8192-sample reliable windows the killed one leaves behind. (On 120x120 with 200
/// targets the corrected Kohonen reading sometimes finished the mission within 30 000 steps;
/// here no run of `kohonav experiment --size 300 --targets 300 --seed 3 --runs 20` captures
/// more than 146 targets in 60 000 steps.)
const SEED: &str = "3";
const TARGETS: &str = "300";
const SIZE: &str = "300";
const CRASH_RUN_STEPS: u64 = 30_000;

/// The lockstep simulator of the long crash runs (the world above), stopping at `max_steps`,
/// with a progress line every 100 steps and its summary in `simulator.json`.
fn spawn_long_run(run: &mut Run, max_steps: u64) -> usize {
    run.launch(&long_run(run, &["simulator"], max_steps));
    run.node("simulator")
}

/// The nodes `nodes` of launch/train.launch.yaml on the world of the long crash runs.
fn long_run(run: &Run, nodes: &[&str], max_steps: u64) -> kohonav::launch::Plan {
    let max = max_steps.to_string();
    let mut plan = run.stack(
        nodes,
        &[("seed", SEED), ("targets", TARGETS), ("max_steps", &max)],
    );
    plan.node_mut("simulator").unwrap().args(&[
        "--size",
        SIZE,
        "--progress-every",
        "100",
        "--progress-interval",
        "0",
    ]);
    plan
}

/// kill -9 the controller three times in one lockstep run, each time a new one `--resume`s:
/// right after a save, in the middle of the next save (the latest moment before it is in the
/// file: the controller's test pause holds it between the complete `.tmp` and the rename) and
/// at a random moment. Each kill loses at most --save-every N moves of learning (the moves
/// made since the state in the file), exactly N when it lands mid-save; the last controller
/// takes the run to its end.
#[test]
fn killed_controller_resumes_from_its_last_save_and_the_run_completes() {
    let mut rng = test_rng("controller crash");
    let mut run = Run::new("crash_controller", 71);
    let state = run.path("learner.state");
    let tmp = tmp_of(&state);
    let state_s = state.to_str().unwrap().to_string();
    let every = SAVE_EVERY.to_string();
    let sim = spawn_long_run(&mut run, CRASH_RUN_STEPS);
    let resume = |run: &mut Run, name: &str, extra: &[&str]| {
        // --stuck-steps 0: the run must reach --max-steps; a learner that goes 20,000 steps
        // without a capture (possible for some kill moments, it failed one CI run at step
        // 29516) would end it with STUCK, which is not what this test is about.
        let mut args = vec![
            "--resume",
            "--state",
            &state_s,
            "--save-every",
            every.as_str(),
            "--stuck-steps",
            "0",
        ];
        args.extend_from_slice(extra);
        run.spawn(name, "kohonav_controller", &args)
    };
    let c1 = run.spawn(
        "controller1",
        "kohonav_controller",
        &[
            "--policy",
            "kohonen",
            "--seed",
            SEED,
            "--state",
            &state_s,
            "--save-every",
            &every,
            "--stuck-steps",
            "0",
        ],
    );

    // Kill 1, right after a save: as soon as the first save (step 500) is in the file.
    run.wait_for("the save of step 500", Duration::from_secs(30), |r| {
        assert!(
            !r.log("controller1").contains("MISSION_COMPLETE"),
            "the run ended before the first save reached the file\n{}",
            r.logs()
        );
        poll_steps(&state).filter(|&s| s >= SAVE_EVERY)
    });
    run.kill9(c1);
    let saved1 = load_state(&state).expect("the state file loads after kill -9");
    // What a killed learner had learned (the steps of the state it started from plus its
    // moves) against the state in the file after the kill.
    let mut kills = Vec::new();
    let mut lost = |when: &str, learned: u64, saved: u64| {
        assert!(
            saved <= learned && learned - saved <= SAVE_EVERY,
            "kill {when}: the learner had {learned} steps, the file holds {saved}: lost more \
             than --save-every {SAVE_EVERY}"
        );
        kills.push(format!("{when} {} ({saved} of {learned})", learned - saved));
    };

    // Kill 2, mid-save: controller 2's first save is complete in the .tmp, not yet renamed.
    let before = std::fs::read(&state).unwrap();
    let c2 = resume(
        &mut run,
        "controller2",
        &["--test-pause-before-rename", "60"],
    );
    run.wait_for_log(
        "controller2",
        "test pause before the rename",
        Duration::from_secs(30),
    );
    run.kill9(c2);
    let k1 = followed_from(&run, "controller2");
    assert!(
        std::fs::read(&state).unwrap() == before,
        "a kill before the rename left the previous save in the file"
    );
    let in_tmp = load_state(&tmp).expect("the interrupted save's complete .tmp is left behind");
    lost("right after a save", k1, saved1);

    // Kill 3, at a random moment: past a random step between one and three saves after
    // controller 3 started (on the simulator's 100-step progress lines), plus 0-30 ms.
    let c3 = resume(&mut run, "controller3", &[]);
    let k2 = followed_from(&run, "controller3");
    lost("mid-save", saved1 + (k2 - k1), saved1);
    // Controller 2 blocked in its first save: after N moves the driver got no move.
    assert_eq!(
        (k2 - k1, in_tmp),
        (SAVE_EVERY, saved1 + SAVE_EVERY),
        "controller 2's moves and the learner steps of its first save"
    );
    let kill_after = k2 + SAVE_EVERY + u64::from(below(&mut rng, 2 * SAVE_EVERY as u32));
    let extra_ms = below(&mut rng, 30);
    run.wait_until(
        &format!("step {kill_after}"),
        Duration::from_secs(30),
        |r| progress_step(r) >= kill_after,
    );
    std::thread::sleep(Duration::from_millis(u64::from(extra_ms)));
    run.kill9(c3);
    let saved3 = load_state(&state).expect("the state file loads after kill -9");

    let summary4 = run.path("controller4.json");
    let c4 = resume(
        &mut run,
        "controller4",
        &["--summary", summary4.to_str().unwrap()],
    );
    let k3 = followed_from(&run, "controller4");
    lost("at a random moment", saved1 + (k3 - k2), saved3);
    run.expect_exit_ok(sim, Duration::from_secs(120));
    run.interrupt_ok(c4);
    let s = run.json("simulator.json");
    let c4 = run.json("controller4.json");
    assert_eq!(str_of(&s, "stop_reason"), "max_steps", "{s}");
    assert_eq!(u64_of(&s, "steps"), CRASH_RUN_STEPS, "{s}");
    // The killed controllers' readers held each simulator writer up 8192 samples after a
    // kill; the simulator replaced them instead of stalling for the lease.
    let renewals = u64_of(&s, "writer_renewals");
    assert!(
        renewals >= 5,
        "no writer renewals in a 30 000-step run after a kill: {s}"
    );
    assert_eq!(c4["resumed"], true);
    assert_eq!(str_of(&c4, "policy"), "kohonen");
    assert_eq!(u64_of(&c4, "first_step"), k3);
    let acts4 = u64_of(&c4, "acts");
    assert_eq!(
        u64_of(&s, "steps"),
        k3 + acts4,
        "every step of the run got exactly one move: {s}\n{c4}"
    );
    // Controller 4 learned on top of the saved state: its final state is saved + its moves.
    let final_steps = load_state(&state).expect("final state");
    assert_eq!(
        final_steps,
        saved3 + acts4,
        "controller 4 started from the saved state"
    );
    assert!(!tmp.exists(), "the stale .tmp was replaced by later saves");
    eprintln!(
        "controller crash: driver steps at the kills {k1}, {k2} (mid-save), {k3} (random: past \
         step {kill_after} + {extra_ms} ms); steps of learning lost per kill: {}, --save-every \
         {SAVE_EVERY}; the last controller made {acts4} moves; run complete at step {}, {} \
         captures, {renewals} simulator writers renewed",
        kills.join(", "),
        u64_of(&s, "steps"),
        s["targets_captured"]
    );
}

/// A reader polling the state file in a loop as fast as it can, beside the run (as a backup
/// or a second controller's `--resume` would): any read of the file that does not load is a
/// torn save; so is the file vanishing once it exists, or its learner going back.
struct TightReader {
    stop: Arc<AtomicBool>,
    torn: Arc<AtomicU64>,
    thread: std::thread::JoinHandle<ReaderReport>,
}

#[derive(Debug, Default)]
struct ReaderReport {
    /// Reads that found the file.
    reads: u64,
    /// Reads that found it and could not load it, vanished or went back; the first few why.
    torn: u64,
    why: Vec<String>,
    /// The distinct learner steps seen.
    distinct: u64,
}

impl TightReader {
    fn start(path: PathBuf) -> TightReader {
        let stop = Arc::new(AtomicBool::new(false));
        let torn = Arc::new(AtomicU64::new(0));
        let (stop2, torn2) = (stop.clone(), torn.clone());
        let thread = std::thread::spawn(move || {
            let mut r = ReaderReport::default();
            let mut last: Option<u64> = None;
            let bad = |r: &mut ReaderReport, why: String| {
                r.torn += 1;
                torn2.fetch_add(1, Ordering::Relaxed);
                if r.why.len() < 5 {
                    r.why.push(why);
                }
            };
            while !stop2.load(Ordering::Relaxed) {
                match std::fs::read(&path) {
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                        if last.is_some() {
                            bad(&mut r, "the file vanished".into());
                        }
                    }
                    Err(e) => bad(&mut r, format!("read error {e}")),
                    Ok(bytes) => {
                        r.reads += 1;
                        match load_bytes(&bytes) {
                            Err(e) => bad(&mut r, e),
                            Ok(s) => {
                                if last.is_some_and(|l| s < l) {
                                    bad(&mut r, format!("went back from {last:?} to {s}"));
                                }
                                if last != Some(s) {
                                    r.distinct += 1;
                                }
                                last = Some(s);
                            }
                        }
                    }
                }
            }
            r
        });
        TightReader { stop, torn, thread }
    }

    fn torn_so_far(&self) -> u64 {
        self.torn.load(Ordering::Relaxed)
    }

    fn finish(self) -> ReaderReport {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().expect("the reader thread")
    }
}

/// kill -9 lands at random times while the controller saves after every move (`--save-every
/// 1`: each save starts as soon as the last is done), and once certainly mid-save (the
/// controller's test pause between the complete `.tmp` and the rename). A tight reader beside
/// the run never sees a file that does not load; after every kill the file loads and never
/// goes back, and each resumed controller starts from it. Real time (400 steps/s, a fixed
/// number of steps) so that a slow disk cannot let one controller run through the whole test
/// between two saves.
const MAX_STEPS: u64 = 3200;

#[test]
fn state_file_is_never_half_written() {
    let mut rng = test_rng("state file");
    let mut run = Run::new("crash_state_file", 72);
    let state = run.path("learner.state");
    let tmp = tmp_of(&state);
    let state_s = state.to_str().unwrap().to_string();
    let reader = TightReader::start(state.clone());
    let max = MAX_STEPS.to_string();
    let plan = run.stack(
        &["simulator"],
        &[("rate", "400"), ("seed", "2"), ("max_steps", &max)],
    );
    run.launch(&plan);
    let sim = run.node("simulator");
    let mut ctl = run.spawn(
        "controller0",
        "kohonav_controller",
        &[
            "--policy",
            "kohonen",
            "--seed",
            "2",
            "--state",
            &state_s,
            "--save-every",
            "1",
        ],
    );
    let resume = |run: &mut Run, name: &str, extra: &[&str]| {
        let mut args = vec!["--resume", "--state", state_s.as_str()];
        args.extend_from_slice(extra);
        run.spawn(name, "kohonav_controller", &args)
    };
    let mut last = 0;
    let mut history = Vec::new();
    let mut tmp_left = 0;
    for round in 1..=5 {
        // Once this controller has saved a random number of steps more, kill it: it saves
        // continuously (a new save as soon as the last is done), so the kill lands anywhere in
        // a save.
        let target = last + 1 + u64::from(below(&mut rng, 120));
        run.wait_for("the controller saving", Duration::from_secs(20), |_| {
            poll_steps(&state).filter(|&s| s >= target)
        });
        std::thread::sleep(Duration::from_micros(u64::from(below(&mut rng, 3000))));
        run.kill9(ctl);
        let steps = load_state(&state).unwrap_or_else(|e| {
            panic!("after kill -9 number {round} the state file does not load: {e}")
        });
        assert!(steps > last, "the state went back: {steps} after {last}");
        history.push(steps);
        tmp_left += u64::from(tmp.exists());
        last = steps;
        if round < 5 {
            ctl = resume(
                &mut run,
                &format!("controller{round}"),
                &["--save-every", "1"],
            );
        }
    }
    assert_eq!(
        reader.torn_so_far(),
        0,
        "the tight reader saw torn saves during the random kills"
    );
    // Kill 6, certainly mid-save: the resumed controller's first save waits before its
    // rename, and the kill lands there.
    let before = std::fs::read(&state).unwrap();
    let paused = resume(
        &mut run,
        "controller5",
        &["--save-every", "1", "--test-pause-before-rename", "60"],
    );
    run.wait_for_log(
        "controller5",
        "test pause before the rename",
        Duration::from_secs(20),
    );
    run.kill9(paused);
    assert!(
        std::fs::read(&state).unwrap() == before,
        "a kill before the rename left the previous complete save in the file"
    );
    let in_tmp = load_state(&tmp).expect("the interrupted save's complete .tmp is left behind");
    assert_eq!(
        in_tmp,
        last + 1,
        "the paused save is the resumed learner's first"
    );

    // The last controller resumes beside the stale .tmp; its saves replace it.
    let summary6 = run.path("controller6.json");
    let ctl = resume(
        &mut run,
        "controller6",
        &[
            "--save-every",
            "100",
            "--summary",
            summary6.to_str().unwrap(),
        ],
    );
    run.expect_exit_ok(sim, Duration::from_secs(45));
    run.interrupt_ok(ctl);
    let report = reader.finish();
    let s = run.json("simulator.json");
    assert!(
        u64_of(&s, "steps") == MAX_STEPS || str_of(&s, "stop_reason") == "mission_complete",
        "{s}"
    );
    let c = run.json("controller6.json");
    assert_eq!(c["resumed"], true);
    assert_eq!(load_state(&state), Ok(last + u64_of(&c, "acts")));
    assert!(!tmp.exists(), "the stale .tmp was replaced");
    assert_eq!(
        report.torn, 0,
        "the tight reader saw {} torn reads of the state file in {} reads: {:?}",
        report.torn, report.reads, report.why
    );
    // It read the file far more often than it changed, so it saw every save it could.
    assert!(
        report.reads > 10 * report.distinct,
        "the reader was not tight: {report:?}"
    );
    eprintln!(
        "state file: 5 kills at random times during per-move saves (learner steps saved at the \
         kills {history:?}; {tmp_left} of them left a .tmp, i.e. landed mid-save) and one kill \
         in a paused save (.tmp of step {in_tmp} left, file still at step {last}); a tight reader \
         loaded the file {} times ({} distinct states), never torn; the run went on to step {}",
        report.reads,
        report.distinct,
        u64_of(&s, "steps")
    );
}

/// kill -9 the recorder beside a lockstep run: its readers stay matched for their lease and
/// never acknowledge, so both the simulator's writers and the controller's move writer reach
/// the 8192-sample window; they renew instead of stalling, and the run reaches its step limit.
#[test]
fn killed_recorder_does_not_stall_the_run() {
    let mut run = Run::new("crash_recorder_in_stack", 74);
    let bag = run.path("bag");
    run.launch(&long_run(
        &run,
        &["recorder", "controller", "simulator"],
        20_000,
    ));
    let (rec, ctl, sim) = (
        run.node("recorder"),
        run.node("controller"),
        run.node("simulator"),
    );
    // Kill it once it is part of the run: the simulator is past step 3000 and the recorder has
    // flushed a chunk of received messages (every second by default).
    let mcap = bag.join("bag_0.mcap");
    run.wait_until(
        "step 3000 and a recorded chunk",
        Duration::from_secs(60),
        |r| {
            r.log("simulator").contains("progress: step 3000,")
                && std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 16 * 1024)
        },
    );
    run.kill9(rec);
    run.expect_exit_ok(sim, Duration::from_secs(120));
    run.interrupt_ok(ctl);
    let s = run.json("simulator.json");
    let c = run.json("controller.json");
    assert_eq!(str_of(&s, "stop_reason"), "max_steps", "{s}");
    assert_eq!(u64_of(&s, "steps"), 20_000, "{s}");
    let sim_renewals = u64_of(&s, "writer_renewals");
    let ctl_renewals = c["messages"]["publisher_renewed"].as_u64().unwrap_or(0);
    assert!(
        sim_renewals >= 5,
        "simulator writers not renewed after the kill: {s}"
    );
    assert!(
        ctl_renewals >= 1,
        "controller move writer not renewed after the kill: {c}"
    );
    eprintln!(
        "recorder killed after step 3000 of a 20,000-step lockstep run: the run completed, \
         {sim_renewals} simulator and {ctl_renewals} controller writers renewed"
    );
}

/// The streaming (non-seeking) reader of the `mcap` Python package over a file without a
/// summary: messages read before it stopped, and why it stopped.
fn python_stream_read(mcap: &Path) -> Value {
    const SCRIPT: &str = r#"
import json, sys
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Footer
n, err, footer = 0, None, False
first, last, pose_channels = None, None, set()
with open(sys.argv[1], "rb") as f:
    try:
        for r in StreamReader(f).records:
            if isinstance(r, Channel) and r.topic.endswith("/robot/pose"):
                pose_channels.add(r.id)
            elif isinstance(r, Message):
                n += 1
                if r.channel_id in pose_channels:
                    first = first or r.data
                    last = r.data
            elif isinstance(r, Footer):
                footer = True
    except Exception as e:
        err = f"{type(e).__name__}: {e}"
# The flood publisher numbers its poses in position.x: 0, 1, 2, ...
xs = None
if first is not None:
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import PoseStamped
    xs = [int(deserialize_message(d, PoseStamped).pose.position.x) for d in (first, last)]
print(json.dumps({"messages": n, "error": err, "footer": footer, "pose_x": xs}))
"#;
    let out = Command::new(venv_python())
        .arg("-c")
        .arg(SCRIPT)
        .arg(mcap)
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "python streaming reader: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("python JSON")
}

fn recover(bag: &Path) -> (bool, Value, String) {
    let out = Command::new(bin("kohonav_recorder"))
        .arg("recover")
        .arg(bag)
        .arg("--json")
        .env("ROS_DISTRO", "kilted")
        .output()
        .expect("kohonav_recorder recover");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let json = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out.status.success(), json, err)
}

/// tests/py/read_bag.py: every check of a complete bag (summary, indexes, metadata.yaml).
fn read_bag(bag: &Path) -> Value {
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py/read_bag.py"))
        .arg(bag)
        .output()
        .expect("read_bag.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let r: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "read_bag.py output {stdout:?}: {e}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert!(
        out.status.success() && r["ok"] == Value::Bool(true),
        "read_bag.py found problems in {}: {:#}",
        bag.display(),
        r["failures"]
    );
    r
}

/// metadata.yaml's top-level `message_count` and the sum of the per-topic counts.
fn metadata_counts(bag: &Path) -> (u64, u64) {
    let meta = kohonav_bag::metadata::MetadataFile::read(bag)
        .expect("metadata.yaml")
        .rosbag2_bagfile_information;
    let per_topic = meta
        .topics_with_message_count
        .iter()
        .map(|t| t.message_count)
        .sum();
    (meta.message_count, per_topic)
}

/// kill -9 the recorder while it records a flood: the truncated file is read up to its last
/// complete chunk, `recover` makes a complete bag of it, and recovering again changes nothing.
#[test]
fn killed_recorder_leaves_a_bag_that_recover_completes() {
    let mut run = Run::new("crash_recorder", 73);
    let bag = run.path("flood");
    let mcap = bag.join("flood_0.mcap");
    // Big chunks closed every 1.5 s: the open chunk's compressed bytes reach the file (the
    // writer's 256 KiB buffer overflows) long before the chunk is finished.
    let rec = run.spawn(
        "recorder",
        "kohonav_recorder",
        &[
            "--out",
            bag.to_str().unwrap(),
            "--chunk-size",
            "67108864",
            "--flush-interval",
            "1.5",
        ],
    );
    let publisher = run.spawn(
        "publisher",
        "kohonav_recorder_selftest_pub",
        &["--flood-rate", "10000", "--flood-seconds", "12"],
    );
    // Kill when at least two chunks are complete and part of the next one is on disk.
    let before = run.wait_for(
        "two complete chunks and a partial one in the file",
        Duration::from_secs(20),
        |_| {
            let bytes = std::fs::read(&mcap).ok()?;
            let r = kohonav::bag::read_records(&bytes);
            (r.chunks >= 2 && r.problem.is_some()).then_some((r.records.len(), r.chunks))
        },
    );
    run.kill9(rec);
    run.kill9(publisher);
    assert!(!bag.join("metadata.yaml").exists());
    let crashed_len = std::fs::metadata(&mcap).unwrap().len();

    // Readers of the truncated file: everything up to the last complete chunk.
    let bytes = std::fs::read(&mcap).unwrap();
    let tolerant = kohonav::bag::read_records(&bytes);
    assert!(!tolerant.footer);
    assert!(
        tolerant.problem.is_some(),
        "the file ends inside a chunk: {crashed_len} bytes"
    );
    assert!(tolerant.records.len() >= before.0 && tolerant.chunks >= before.1);
    let py = python_stream_read(&mcap);
    assert_eq!(py["footer"], false);
    assert!(
        py["error"].is_string(),
        "the Python reader stopped at the incomplete chunk: {py}"
    );
    assert_eq!(
        py["messages"].as_u64(),
        Some(tolerant.records.len() as u64),
        "Python streaming reader and kohonav's tolerant reader agree: {py}"
    );
    let x = |i: usize| {
        py["pose_x"][i]
            .as_u64()
            .unwrap_or_else(|| panic!("pose numbers: {py}"))
    };
    let (first_x, last_x) = (x(0), x(1));
    let published = last_x - first_x + 1;
    let poses = tolerant
        .records
        .iter()
        .filter(|r| r.topic.ends_with("/robot/pose"))
        .count() as u64;
    assert!(poses <= published, "{py}");
    // `kohonav bag info` refuses the truncated file (no footer).
    let info = Command::new(bin("kohonav"))
        .args(["bag", "info"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(!info.status.success());

    let (ok, r, err) = recover(&bag);
    assert!(ok, "recover failed: {err}");
    assert_eq!(r["intact"], false, "{r}");
    let recovered = u64_of(&r, "messages");
    assert_eq!(recovered, tolerant.records.len() as u64, "{r}");
    assert_eq!(u64_of(&r, "chunks_read"), tolerant.chunks as u64, "{r}");
    assert_eq!(u64_of(&r, "original_bytes"), crashed_len);
    let dropped = u64_of(&r, "dropped_bytes");
    assert!(dropped > 0, "{r}");
    assert_eq!(u64_of(&r, "kept_bytes") + dropped, crashed_len);
    assert!(
        err.contains(&format!("saved {recovered} messages")),
        "{err}"
    );
    assert!(err.contains(&format!("dropped {dropped} bytes")), "{err}");

    // The recovered bag is complete.
    let checked = read_bag(&bag);
    let in_file: u64 = checked["counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(in_file, recovered);
    assert_eq!(metadata_counts(&bag), (recovered, recovered));
    let info = Command::new(bin("kohonav"))
        .args(["bag", "info", "--json"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(
        info.status.success(),
        "kohonav bag info: {}",
        String::from_utf8_lossy(&info.stderr)
    );
    let bytes = std::fs::read(&mcap).unwrap();
    let reread = kohonav::bag::read_records(&bytes);
    assert!(reread.footer && reread.problem.is_none());
    assert_eq!(reread.records.len() as u64, recovered);
    let py = python_stream_read(&mcap);
    assert_eq!(py["footer"], true, "{py}");
    assert!(py["error"].is_null(), "{py}");
    assert_eq!(py["messages"].as_u64(), Some(recovered));

    // Recovering a complete bag changes nothing.
    let meta = std::fs::read(bag.join("metadata.yaml")).unwrap();
    let (ok, r2, err) = recover(&bag);
    assert!(ok, "{err}");
    assert_eq!(r2["intact"], true, "{r2}");
    assert_eq!(u64_of(&r2, "messages"), recovered);
    assert_eq!(std::fs::read(&mcap).unwrap(), bytes);
    assert_eq!(std::fs::read(bag.join("metadata.yaml")).unwrap(), meta);
    eprintln!(
        "recorder crash: killed with {} messages in {} complete chunks on disk ({crashed_len} \
         bytes); recovered {recovered} messages, dropped {dropped} bytes of the incomplete \
         chunk; {poses} of them poses, of the {published} (numbers {first_x}..={last_x}) the \
         publisher had sent up to the last recovered one",
        tolerant.records.len(),
        tolerant.chunks
    );
}

/// `recover` of something that is not a bag fails clearly and touches nothing.
#[test]
fn recover_refuses_what_is_not_an_mcap_bag() {
    let dir = scratch_dir("crash_recover_refuses");
    let bag = dir.join("junk");
    std::fs::create_dir_all(&bag).unwrap();
    let (ok, _, err) = recover(&bag);
    assert!(!ok);
    assert!(err.contains("holds no .mcap file"), "{err}");
    let file = bag.join("junk_0.mcap");
    std::fs::write(&file, b"this is not an MCAP file at all\n").unwrap();
    let (ok, _, err) = recover(&bag);
    assert!(!ok);
    assert!(err.contains("not an MCAP file"), "{err}");
    assert_eq!(
        std::fs::read(&file).unwrap(),
        b"this is not an MCAP file at all\n"
    );
    let entries: Vec<_> = std::fs::read_dir(&bag).unwrap().collect();
    assert_eq!(entries.len(), 1, "nothing written beside it");
    let (ok, _, err) = recover(&dir.join("missing"));
    assert!(!ok);
    assert!(err.contains("is not a bag directory"), "{err}");
}
