//! Hostile input from another process (kohonav_hostile) while the stack runs in lockstep: the
//! nodes keep running, count the bad input by kind, rate-limit their warnings, and the run
//! moves exactly as `kohonav experiment --runs 1`; the recorder under the same attack keeps
//! recording a readable bag; and a short soak (`kohonav_bench soak`) holds its bounds.
//!
//! kohonav_hostile sends only messages no node may accept: undecodable bytes, contract
//! violations (NaN / infinite / negative distances, unknown codes, wrong frame_ids, ...), and
//! valid messages of steps at least 10 before the controller's newest move or a million or
//! more after it (those only once the controller is synced). It discards, unsent, any random,
//! wrong-type or truncated payload that could pass for a current step, so the run must not
//! change; the contract violations it always sends (a node's check that let one through would
//! change the run), and none of them may pass the nodes' own checks. With `--burst` it counts
//! exactly: every contract violation sent to a lone controller or simulator must show up in its
//! bad-message counts.
//!
//! Run inside the loopback-only namespace: `launch_scripts/netns.sh cargo test --release -p
//! kohonav_tests --test hostile`. Domains 61..=69. The tests take a lock so that they run one
//! at a time (each floods the loopback; two at once on two cores would slow each other).

use std::collections::{BTreeMap, BTreeSet};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use kohonav_tests::{Run, bin, repo_root, require_loopback_only, scratch_dir, venv_python};
use serde_json::{Value, json};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn str_of<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key]
        .as_str()
        .unwrap_or_else(|| panic!("no string {key} in {v}"))
}

fn count(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or(0)
}

/// `kohonav experiment --policy P --runs 1 --seed S --json [extra]`: that run's steps per
/// target.
fn experiment_counts(policy: &str, seed: u64, extra: &[&str]) -> Vec<u64> {
    let out = Command::new(bin("kohonav"))
        .args(["experiment", "--policy", policy, "--runs", "1", "--json"])
        .args(["--seed", &seed.to_string()])
        .args(extra)
        .stderr(Stdio::null())
        .output()
        .expect("running kohonav experiment");
    assert!(out.status.success(), "kohonav experiment failed");
    let v: Value = serde_json::from_slice(&out.stdout).expect("experiment JSON");
    let p = &v["policies"][policy];
    assert_eq!(p["capped_runs"], 0, "seed {seed} must be a complete run");
    p["mean_steps_per_target"]
        .as_array()
        .expect("means")
        .iter()
        .map(|m| m.as_f64().expect("every target captured") as u64)
        .collect()
}

/// Lines a node logged at warn level.
fn warn_lines(log: &str) -> usize {
    log.lines().filter(|l| l.contains(" warn: ")).count()
}

/// The rate limit, line by line: a node's warning lines (`<bin> <secs> warn: <node>: <kind>:
/// ...`, seconds since its start) per kind. Every kind's lines must be at least a second
/// apart, except the one "N more suppressed; M in all" line the exit flush may add as that
/// kind's last. Returns the rate-limited (not flush) lines per kind.
fn check_rate_limited(log: &str, node: &str) -> BTreeMap<String, usize> {
    let mut times: BTreeMap<String, Vec<(f64, bool)>> = BTreeMap::new();
    for l in log.lines().filter(|l| l.contains(" warn: ")) {
        let (head, rest) = l.split_once(" warn: ").unwrap();
        let t: f64 = head
            .split_whitespace()
            .last()
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("{node}: no time in warning line {l:?}"));
        // The lines name the node (`/controller: `; before: `controller: `).
        let rest = rest
            .strip_prefix(&format!("/{node}: "))
            .or_else(|| rest.strip_prefix(&format!("{node}: ")))
            .unwrap_or(rest);
        let (kind, detail) = rest
            .split_once(": ")
            .unwrap_or_else(|| panic!("{node}: no kind in warning line {l:?}"));
        // The exit flush's line: only the counts, no detail.
        let flush = detail.ends_with(" in all")
            && detail
                .split_once(" more suppressed; ")
                .is_some_and(|(a, b)| {
                    a.parse::<u64>().is_ok()
                        && b.strip_suffix(" in all")
                            .is_some_and(|n| n.parse::<u64>().is_ok())
                });
        times.entry(kind.to_string()).or_default().push((t, flush));
    }
    for (kind, v) in &times {
        let flushes = v.iter().filter(|x| x.1).count();
        assert!(
            flushes <= 1 && (flushes == 0 || v.last().unwrap().1),
            "{node} {kind}: {flushes} exit-flush lines, or one before other lines: {v:?}"
        );
        let limited: Vec<f64> = v.iter().filter(|x| !x.1).map(|x| x.0).collect();
        for w in limited.windows(2) {
            // The log's times are rounded to the millisecond.
            assert!(
                w[1] - w[0] >= 0.999,
                "{node} {kind}: warning lines at {:.3} s and {:.3} s, less than a second apart\n{log}",
                w[0],
                w[1]
            );
        }
    }
    times
        .into_iter()
        .map(|(k, v)| (k, v.iter().filter(|x| !x.1).count()))
        .collect()
}

/// The contract-violation categories of kohonav_hostile: always sent, never discarded.
const CONTRACT: [&str; 9] = [
    "nan_distance",
    "inf_distance",
    "negative_distance",
    "unknown_kind",
    "wrong_frame_id",
    "bad_max_range",
    "unknown_result",
    "bad_targets_remaining",
    "unknown_move",
];

/// The hostile's contract violations: none discarded, none that the nodes' checks accept.
fn check_contract_categories(h: &Value) {
    assert_eq!(
        h["passed_validate"],
        json!({}),
        "contract violations that the nodes' validate() accepts: {h}"
    );
    for c in CONTRACT {
        assert_eq!(count(&h["discarded"], c), 0, "{c} discarded: {h}");
    }
}

/// Nanoseconds since the epoch (the clock the nodes stamp their messages with).
fn wall_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as i64
}

/// What the hostile sent to `topic`, summed over categories (`only`: these categories).
fn sent_to(report: &Value, topic: &str, only: Option<&[&str]>) -> u64 {
    report["sent"][topic]
        .as_object()
        .map(|m| {
            m.iter()
                .filter(|(k, _)| only.is_none_or(|o| o.contains(&k.as_str())))
                .map(|(_, v)| v.as_u64().unwrap_or(0))
                .sum()
        })
        .unwrap_or(0)
}

const SENSORS: [&str; 3] = [
    "/robot/sensors/left",
    "/robot/sensors/ahead",
    "/robot/sensors/right",
];

const STEP_TOPICS: [&str; 5] = [
    SENSORS[0],
    SENSORS[1],
    SENSORS[2],
    "/robot/outcome",
    "/robot/cmd_move",
];

/// tests/py/bag_steps.py: per step topic, the distinct steps of the stack's own messages
/// (valid, stamped within [from_ns, to_ns]) as the Python mcap readers decode them.
fn bag_steps(bag: &std::path::Path, from_ns: i64, to_ns: i64) -> Value {
    let out = Command::new(venv_python())
        .arg(repo_root().join("tests/py/bag_steps.py"))
        .arg(bag)
        .args(["--from-ns", &from_ns.to_string()])
        .args(["--to-ns", &to_ns.to_string()])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("running bag_steps.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "bag_steps.py failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| panic!("bag_steps.py printed no RESULT: {stdout}"));
    serde_json::from_str(line).expect("bag_steps.py JSON")
}

/// One attacked lockstep run of `policy`, seed 1, on `domain`; checks everything of (a).
fn attacked_run(policy: &str, domain: u16, world: &[&str]) {
    let expected = experiment_counts(policy, 1, world);
    let total: u64 = expected.iter().sum();
    let mut run = Run::new(&format!("hostile_{policy}"), domain);
    // The attack starts first and lasts until both nodes are done (SIGINT ends it).
    let hostile = run.spawn(
        "hostile",
        "kohonav_hostile",
        &["--duration", "40", "--rate-multiplier", "10", "--seed", "1"],
    );
    run.wait_for_log("hostile", "loopback only", Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(300));
    let mut plan = run.stack(
        &["controller", "simulator"],
        &[("policy", policy), ("seed", "1")],
    );
    plan.node_mut("simulator").unwrap().args(world);
    run.launch(&plan);
    let (ctl, sim) = (run.node("controller"), run.node("simulator"));
    run.expect_exit_ok(sim, Duration::from_secs(40));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    run.interrupt_ok(hostile);
    let h: Value = serde_json::from_str(&run.out("hostile"))
        .unwrap_or_else(|e| panic!("hostile report: {e}\n{}", run.out("hostile")));
    let s = run.json("simulator.json");
    let c = run.json("controller.json");

    // The key assertion: the run is exactly the experiment's.
    assert_eq!(str_of(&s, "stop_reason"), "mission_complete", "{s}");
    assert_eq!(str_of(&c, "stop_reason"), "mission_complete", "{c}");
    let got: Vec<u64> = s["steps_per_target"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(
        got, expected,
        "{policy} seed 1 under attack vs kohonav experiment\nhostile: {h}\ncontroller: {c}\nsimulator: {s}"
    );
    assert_eq!(count(&s, "steps"), total);
    assert_eq!(count(&c, "acts"), total, "one move per step: {c}");
    assert_eq!(count(&c, "outcomes_applied"), total, "{c}");
    assert_eq!(c["beacons"], serde_json::json!(["mission_complete"]), "{c}");
    assert_eq!(count(&c, "syncs"), 1, "synced once, to the simulator: {c}");

    // The attack covered the whole run: it saw the controller's last move.
    assert_eq!(h["last_live_step"].as_u64(), Some(total - 1), "{h}");
    assert_eq!(h["publish_errors"], 0, "{h}");
    let sent = count(&h, "total_sent");
    assert!(sent > 2000, "a flood: {h}");
    // Every contract violation went out, whatever the nodes' checks would say of it.
    check_contract_categories(&h);
    for (topic, cats) in [
        (SENSORS[0], &CONTRACT[..6]),
        (SENSORS[1], &CONTRACT[..6]),
        (SENSORS[2], &CONTRACT[..6]),
        ("/robot/outcome", &CONTRACT[6..8]),
        ("/robot/cmd_move", &CONTRACT[8..]),
    ] {
        for c in cats {
            assert!(
                count(&h["sent"][topic], c) > 0,
                "no {c} sent to {topic}: {h}"
            );
        }
    }

    // Bad input counted by kind.
    let cm = &c["messages"];
    for kind in [
        "bad_reading",
        "undecodable_reading",
        "stale_reading",
        "far_future_reading",
        "bad_outcome",
        "undecodable_outcome",
        "stale_outcome",
        "far_future_outcome",
    ] {
        assert!(
            count(cm, kind) > 0,
            "controller {kind} in {cm}\nhostile {h}"
        );
    }
    let sm = &s["messages"];
    for kind in [
        "bad_move",
        "undecodable_move",
        "stale_move",
        "far_future_move",
    ] {
        assert!(count(sm, kind) > 0, "simulator {kind} in {sm}\nhostile {h}");
    }
    // No more counted than sent (the nodes saw only part of the attack: it outlived them).
    let to_sensors: u64 = SENSORS.iter().map(|t| sent_to(&h, t, None)).sum();
    let ctl_readings: u64 = [
        "bad_reading",
        "undecodable_reading",
        "stale_reading",
        "far_future_reading",
    ]
    .iter()
    .map(|k| count(cm, k))
    .sum();
    assert!(ctl_readings <= to_sensors, "{cm} vs {h}");
    let ctl_outcomes: u64 = [
        "bad_outcome",
        "undecodable_outcome",
        "stale_outcome",
        "far_future_outcome",
    ]
    .iter()
    .map(|k| count(cm, k))
    .sum();
    assert!(
        ctl_outcomes <= sent_to(&h, "/robot/outcome", None),
        "{cm} vs {h}"
    );
    let sim_moves: u64 = ["bad_move", "undecodable_move", "far_future_move"]
        .iter()
        .map(|k| count(sm, k))
        .sum();
    assert!(
        sim_moves <= sent_to(&h, "/robot/cmd_move", None),
        "{sm} vs {h}"
    );

    // Rate-limited: at most one line per kind per second (plus the exit flush), far fewer
    // than the bad messages.
    let ctl_bad = ctl_readings + ctl_outcomes;
    let (cw, sw) = (
        warn_lines(&run.log("controller")),
        warn_lines(&run.log("simulator")),
    );
    check_rate_limited(&run.log("controller"), "controller");
    check_rate_limited(&run.log("simulator"), "simulator");
    assert!(
        cw * 10 < ctl_bad as usize,
        "{cw} warning lines for {ctl_bad} bad messages"
    );
    assert!(
        sw * 10 < sim_moves as usize,
        "{sw} warning lines for {sim_moves} bad moves"
    );
    eprintln!(
        "{policy}: {total} steps at {:.0} steps/s under attack; hostile sent {sent} ({} discarded as dangerous); \
         controller counted {ctl_bad} bad in {cw} warning lines, simulator {sim_moves} in {sw}",
        s["steps_per_s"].as_f64().unwrap(),
        h["discarded_dangerous"]
    );
}

#[test]
fn hostile_input_does_not_change_a_kohonen_run() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    attacked_run("kohonen", 61, &[]);
}

#[test]
fn hostile_input_does_not_change_a_fixed_run() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    attacked_run("fixed", 62, &[]);
}

/// Every contract violation is refused and counted, exactly: `kohonav_hostile --burst` sends
/// only contract violations (at the tempting steps) to a lone controller and to a lone
/// simulator, between valid handshakes whose answers prove that each node has taken all of
/// them; the nodes' bad-message counts must equal what was sent, and nothing else may happen.
#[test]
fn every_contract_violation_is_refused_and_counted() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    // 2.5 s of violations at 400 rounds/s (well within what a node drains: its readers keep
    // 100 samples), long enough for three rate-limited warning lines per kind.
    const ROUNDS: u64 = 1000;
    let rounds: &'static str = ROUNDS.to_string().leak();
    let burst = |aim: &'static str| {
        [
            "--burst",
            rounds,
            "--handshake",
            aim,
            "--rate-multiplier",
            "4",
            "--seed",
            "3",
        ]
    };
    let mut crun = Run::new("hostile_burst_controller", 65);
    let mut srun = Run::new("hostile_burst_simulator", 66);
    let ctl = crun.spawn(
        "controller",
        "kohonav_controller",
        &[
            "--policy",
            "fixed",
            // The burst refreshes no reading: no SENSOR_TIMEOUT (and re-sync) in the middle.
            "--sensor-timeout",
            "60",
            "--summary",
            crun.path("controller.json").to_str().unwrap(),
        ],
    );
    let sim = srun.spawn(
        "simulator",
        "kohonav_simulator",
        &[
            "--lockstep",
            "--summary",
            srun.path("simulator.json").to_str().unwrap(),
        ],
    );
    let ch = crun.spawn("hostile", "kohonav_hostile", &burst("controller"));
    let sh = srun.spawn("hostile", "kohonav_hostile", &burst("simulator"));
    crun.expect_exit_ok(ch, Duration::from_secs(40));
    srun.expect_exit_ok(sh, Duration::from_secs(40));
    // The last handshake was answered: each node has taken every violation. Stop them.
    crun.interrupt_ok(ctl);
    srun.interrupt_ok(sim);
    let parse = |r: &Run| -> Value {
        serde_json::from_str(&r.out("hostile"))
            .unwrap_or_else(|e| panic!("hostile report: {e}\n{}", r.out("hostile")))
    };
    let (hc, hs) = (parse(&crun), parse(&srun));
    for h in [&hc, &hs] {
        assert_eq!(h["publish_errors"], 0, "{h}");
        assert_eq!(count(h, "rounds"), ROUNDS, "{h}");
    }

    // The controller: every reading and outcome of the burst refused as bad, nothing else
    // dropped; the handshakes' three steps acted on.
    let c = crun.json("controller.json");
    let to_sensors: u64 = SENSORS.iter().map(|t| sent_to(&hc, t, None)).sum();
    let to_outcome = sent_to(&hc, "/robot/outcome", None);
    for t in SENSORS {
        for cat in &CONTRACT[..6] {
            assert!(count(&hc["sent"][t], cat) > 0, "no {cat} to {t}: {hc}");
        }
    }
    for cat in &CONTRACT[6..8] {
        assert!(
            count(&hc["sent"]["/robot/outcome"], cat) > 0,
            "no {cat}: {hc}"
        );
    }
    assert_eq!(count(&hc, "total_sent"), to_sensors + to_outcome, "{hc}");
    let cm = &c["messages"];
    assert_eq!(
        (count(cm, "bad_reading"), count(cm, "bad_outcome")),
        (to_sensors, to_outcome),
        "controller (bad readings, bad outcomes) vs the violations sent\ncontroller: {c}\nhostile: {hc}"
    );
    // Besides them only what the handshakes' re-sends may cause.
    let benign = [
        "duplicate_reading",
        "reading_of_answered_step",
        "move_resent",
        "duplicate_outcome",
    ];
    for (k, _) in cm.as_object().unwrap() {
        assert!(
            k == "bad_reading" || k == "bad_outcome" || benign.contains(&k.as_str()),
            "controller counted {k}: {c}"
        );
    }
    assert_eq!(count(&c, "first_step"), 1000, "{c}");
    assert_eq!(count(&c, "syncs"), 1, "{c}");
    assert_eq!(count(&c, "acts"), 3, "moves 1000, 1001, 1002 only: {c}");
    assert_eq!(count(&c, "outcomes_applied"), 2, "{c}");

    // The simulator: every move of the burst refused as bad; only the handshakes' two moves
    // executed.
    let s = srun.json("simulator.json");
    let to_moves = sent_to(&hs, "/robot/cmd_move", None);
    assert!(
        count(&hs["sent"]["/robot/cmd_move"], "unknown_move") == to_moves && to_moves == ROUNDS,
        "{hs}"
    );
    let sm = &s["messages"];
    assert_eq!(
        count(sm, "bad_move"),
        to_moves,
        "simulator bad moves vs the violations sent\nsimulator: {s}\nhostile: {hs}"
    );
    for (k, _) in sm.as_object().unwrap() {
        assert!(
            k == "bad_move" || k == "stale_move",
            "simulator counted {k}: {s}"
        );
    }
    assert_eq!(count(&s, "steps"), 2, "{s}");

    // Last, as a second line of defence: the hostile's own reading of the nodes' checks (the
    // counts above are what the nodes did).
    check_contract_categories(&hc);
    check_contract_categories(&hs);
    // The rate limit, exercised: each kind logged again and again while the burst lasted.
    let cl = check_rate_limited(&crun.log("controller"), "controller");
    let sl = check_rate_limited(&srun.log("simulator"), "simulator");
    for (lines, kind) in [
        (&cl, "bad_reading"),
        (&cl, "bad_outcome"),
        (&sl, "bad_move"),
    ] {
        assert!(
            lines.get(kind).is_some_and(|&n| n >= 2),
            "{kind}: {lines:?} rate-limited lines in a {} s burst",
            hc["duration_s"]
        );
    }
    eprintln!(
        "burst: controller refused {to_sensors} readings and {to_outcome} outcomes, simulator \
         {to_moves} moves, all counted ({} and {} handshake messages)",
        hc["handshake_sent"], hs["handshake_sent"]
    );
}

/// (b) The recorder under the same attack keeps recording; its bag is readable.
#[test]
fn recorder_under_attack_writes_a_readable_bag() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let expected = experiment_counts("fixed", 1, &[]);
    let total: u64 = expected.iter().sum();
    let mut run = Run::new("hostile_recorder", 63);
    let bag = run.path("bag");
    let hostile = run.spawn(
        "hostile",
        "kohonav_hostile",
        &["--duration", "40", "--seed", "2"],
    );
    let plan = run.stack(
        &["recorder", "controller", "simulator"],
        &[("policy", "fixed")],
    );
    run.launch(&plan.clone().only(&["recorder"]).unwrap());
    let rec = run.node("recorder");
    run.wait_for_log("recorder", "loopback only", Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(1000));
    // The run's messages are stamped within [from_ns, to_ns].
    let from_ns = wall_ns();
    run.launch(&plan.only(&["controller", "simulator"]).unwrap());
    let (ctl, sim) = (run.node("controller"), run.node("simulator"));
    run.expect_exit_ok(sim, Duration::from_secs(40));
    run.expect_exit_ok(ctl, Duration::from_secs(10));
    let to_ns = wall_ns();
    // The recorder stops by itself after MISSION_COMPLETE, under the flood.
    run.expect_exit_ok(rec, Duration::from_secs(20));
    run.interrupt_ok(hostile);
    let s = run.json("simulator.json");
    assert_eq!(str_of(&s, "stop_reason"), "mission_complete", "{s}");
    let got: Vec<u64> = s["steps_per_target"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(got, expected, "the recorded run is the experiment's");
    let h: Value = serde_json::from_str(&run.out("hostile")).expect("hostile report");
    check_contract_categories(&h);

    // Every step of the run on every step topic, read back with the Python mcap readers: the
    // stack's own messages (valid, stamped during the run) hold exactly steps 0..total-1 of
    // the moves and outcomes, and 0..=total of the readings (the last with the last outcome).
    let b = bag_steps(&bag, from_ns, to_ns);
    for t in STEP_TOPICS {
        let r = &b[t];
        let total = if SENSORS.contains(&t) {
            total + 1
        } else {
            total
        };
        let steps: BTreeSet<u64> = r["steps"]
            .as_array()
            .unwrap_or_else(|| panic!("{t}: no steps in {r}"))
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect();
        let missing: Vec<u64> = (0..total).filter(|k| !steps.contains(k)).collect();
        let extra: Vec<u64> = steps.range(total..).copied().collect();
        assert!(
            missing.is_empty() && extra.is_empty(),
            "{t}: of steps 0..{total} the bag lacks {} ({:?}...) and has {} more ({:?}...)",
            missing.len(),
            &missing[..missing.len().min(10)],
            extra.len(),
            &extra[..extra.len().min(10)]
        );
        assert_eq!(
            count(r, "conflicts"),
            0,
            "{t}: a step recorded twice differently"
        );
        // The attack is in the bag too.
        assert!(
            count(r, "foreign") + count(r, "undecodable") > 0,
            "{t}: nothing of the attack recorded: {r}"
        );
    }
    assert_eq!(
        count(&b["/robot/outcome"], "captures"),
        expected.len() as u64,
        "one CAPTURE outcome per target"
    );

    let out = Command::new(bin("kohonav"))
        .args(["bag", "info", "--json"])
        .arg(&bag)
        .output()
        .expect("kohonav bag info");
    assert!(
        out.status.success(),
        "kohonav bag info failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: Value = serde_json::from_slice(&out.stdout).expect("bag info JSON");
    let text = Command::new(bin("kohonav"))
        .args(["bag", "info"])
        .arg(&bag)
        .output()
        .expect("kohonav bag info");
    assert!(text.status.success());
    // The bag holds the run and the attack: undecodable messages among them.
    assert!(count(&info, "undecodable") > 0, "{info}");
    assert_eq!(
        info["beacons"][0]["reason"], "MISSION_COMPLETE",
        "{}",
        info["beacons"]
    );
    let own: u64 = STEP_TOPICS.iter().map(|t| count(&b[t], "own")).sum();
    let foreign: u64 = STEP_TOPICS.iter().map(|t| count(&b[t], "foreign")).sum();
    eprintln!(
        "recorder under attack: {} messages in the bag, {} undecodable; every step of {total} on \
         each of the 5 step topics ({own} own messages, {foreign} decodable foreign); hostile sent {}",
        info["messages"], info["undecodable"], h["total_sent"]
    );
}

/// Least-squares slope of `(t, y)`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = (
        points.iter().map(|p| p.0).sum::<f64>() / n,
        points.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// Samples before this many seconds after the soak's first one are warm-up: rustdds frees
/// acknowledged samples every 6 s, so the first cleaning cycle fills the writers' histories.
const SOAK_WARMUP_S: f64 = 6.0;
/// RSS slope bound after the warm-up, MiB/s. Measured on this machine (2 cores, load 10 from
/// other jobs, 2026-12-16): the capped nodes' least-squares slope over any 11 s window from
/// 10 s on reached 0.8 MiB/s (a rate burst raises the high-water mark of rustdds' 5-38 MB heap
/// sawtooth), and was as high with the arena cap on as off, so within 20 s no slope bound
/// separates the arena creep of minutes (~0.1 MiB/s) from that; the heap count below does.
/// This bound catches a leak of about 0.75 KiB per step at 2000 steps/s.
const SOAK_MAX_SLOPE_MIB_S: f64 = 1.5;

/// A short soak: `kohonav_bench soak --seconds 20` (simulator + controller + recorder). Judged
/// here from its raw samples: every node's RSS slope (least squares over the samples after the
/// warm-up) at most SOAK_MAX_SLOPE_MIB_S, and at most two glibc heaps mapped per node in any
/// sample (the nodes cap glibc at two arenas, `kohonav_node::limit_malloc_arenas`; without the
/// cap each node maps four or five, and that is what made RSS creep for minutes); also its own
/// verdict, the step-rate bound (steps per CPU-second of the three nodes: last third at most
/// 40% slower than the first here; 30% is the command's default) and no loss.
#[test]
fn short_soak_holds_its_bounds() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    require_loopback_only();
    let dir = scratch_dir("hostile_soak");
    let report = dir.join("soak.json");
    let out = Command::new(bin("kohonav_bench"))
        .args([
            "soak",
            "--seconds",
            "20",
            "--sample-every",
            "1",
            "--domain",
            "64",
            // The machine's two cores are shared: contention can cost a few windows some CPU.
            "--max-rate-decay-pct",
            "40",
        ])
        .arg("--work-dir")
        .arg(dir.join("work"))
        .arg("--json")
        .arg(&report)
        .env_remove("ROS_DOMAIN_ID")
        .output()
        .expect("kohonav_bench soak");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The report is written whatever the tool's verdict: the raw samples first, judged here.
    let v: Value = serde_json::from_str(
        &std::fs::read_to_string(&report)
            .unwrap_or_else(|e| panic!("soak report: {e}\n{stdout}\n{stderr}")),
    )
    .expect("soak report JSON");
    let samples = v["samples"].as_array().expect("samples");
    let t0 = samples[0]["t_s"].as_f64().unwrap();
    let mut judged = Vec::new();
    for node in ["simulator", "controller", "recorder"] {
        let heaps: Vec<u64> = samples
            .iter()
            .map(|s| {
                s["heaps"][node]
                    .as_u64()
                    .unwrap_or_else(|| panic!("{node}: no heap count in {s}"))
            })
            .collect();
        let most = *heaps.iter().max().unwrap();
        assert!(
            most <= 2,
            "{node} mapped {most} glibc heaps (more arenas than the cap of two): {heaps:?}"
        );
        let points: Vec<(f64, f64)> = samples
            .iter()
            .filter(|s| s["t_s"].as_f64().unwrap() >= t0 + SOAK_WARMUP_S)
            .map(|s| {
                let kib = s[node]
                    .as_f64()
                    .unwrap_or_else(|| panic!("{node}: no RSS in {s}"));
                (s["t_s"].as_f64().unwrap(), kib / 1024.0)
            })
            .collect();
        assert!(
            points.len() >= 8,
            "{node}: {} samples after warm-up",
            points.len()
        );
        let mib_s = slope(&points);
        assert!(
            mib_s <= SOAK_MAX_SLOPE_MIB_S,
            "{node}: RSS grew {mib_s:.2} MiB/s after the warm-up (bound {SOAK_MAX_SLOPE_MIB_S}): {points:?}"
        );
        judged.push(format!(
            "{node} {mib_s:+.3} MiB/s ({:.1} MiB/min) over {} samples, {most} heaps",
            mib_s * 60.0,
            points.len()
        ));
    }
    eprintln!("soak, judged from the samples: {}", judged.join("; "));
    assert!(out.status.success(), "soak failed:\n{stdout}\n{stderr}");
    assert_eq!(v["ok"], true, "{v}");
    assert_eq!(v["recorder"]["lost"], 0, "{v}");
    assert!(count(&v["recorder"], "published") > 0);
    let steps = count(&v, "steps");
    assert!(steps > 10_000, "{steps} steps in 20 s");
    for node in ["simulator", "controller", "recorder"] {
        let r = &v["rss"][node];
        assert!(count(r, "end_kib") > 0, "{node}: {r}");
        assert!(
            r["second_half_growth_kib"].as_f64().unwrap()
                <= r["allowed_growth_kib"].as_f64().unwrap(),
            "{node}: {r}"
        );
    }
    let decay = v["rate"]["decay_pct"].as_f64().unwrap();
    assert!(decay <= 40.0, "step rate decayed {decay:.1}%");
    eprintln!(
        "{}",
        stdout
            .lines()
            .filter(|l| !l.starts_with("SOAK"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}
