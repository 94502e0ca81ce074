//! The `kohonav` command as a user runs it.

use std::process::{Command, Output};

use serde_json::Value;

fn kohonav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args(args)
        .output()
        .expect("kohonav runs")
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("--json prints JSON")
}

#[test]
fn figure5_experiment_1000_runs() {
    let svg = std::env::temp_dir().join(format!("kohonav-fig5-{}.svg", std::process::id()));
    let out = kohonav(&[
        "experiment",
        "--policy",
        "all",
        "--runs",
        "1000",
        "--seed",
        "1",
        "--json",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    let doc = json_of(&out);
    assert_eq!(doc["runs"], 1000);
    assert_eq!(doc["seed"], 1);
    // `all`: the paper's three systems, every variant of kohonav's and the committed rules
    // (docs/rules/seed3.rules).
    let names: Vec<&str> = doc["policies"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    for kind in learners::PolicyKind::ALL {
        assert!(
            names.contains(&kind.name()),
            "{kind} missing from {names:?}"
        );
    }
    assert!(names.contains(&"rules"), "rules missing from {names:?}");
    assert_eq!(names.len(), learners::PolicyKind::ALL.len() + 1);
    for &name in &names {
        let p = &doc["policies"][name];
        let means = p["mean_steps_per_target"]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: {p}"));
        assert_eq!(means.len(), 40, "{name}");
        assert!(
            means
                .iter()
                .all(|m| m.as_f64().is_some_and(|m| m.is_finite() && m >= 1.0)),
            "{name}: {means:?}"
        );
        for seg in ["first_5", "middle_30", "last_5", "final", "all_40"] {
            assert!(
                p["segments"][seg].as_f64().is_some_and(f64::is_finite),
                "{name} {seg}"
            );
        }
    }
    // The calibrated world: the fixed behaviour's all-40 mean within ±20% of the paper's 31.
    let fixed = doc["policies"]["fixed"]["segments"]["all_40"]
        .as_f64()
        .unwrap();
    assert!(
        (31.0 * 0.8..=31.0 * 1.2).contains(&fixed),
        "fixed all_40 = {fixed}"
    );
    assert_eq!(doc["policies"]["fixed"]["capped_runs"], 0);

    // The reproduction study's acceptance figures for the default reading (README, "Reproducing
    // Figure 5"), and the plausibility recomputed here from the JSON's own per-run steps.
    let seg = |name: &str, key: &str| doc["policies"][name]["segments"][key].as_f64().unwrap();
    assert!(
        seg("kohonen", "all_40") <= 70.0,
        "{}",
        seg("kohonen", "all_40")
    );
    assert!(seg("kohonen", "middle_30") <= 35.0);
    assert!(seg("lion", "middle_30") <= 26.0);
    for name in ["kohonen", "lion", "fixed", "kohonen-2d"] {
        let p = &doc["policies"][name];
        let runs: Vec<Vec<u64>> = serde_json::from_value(p["per_run_steps"].clone()).unwrap();
        assert_eq!(runs.len(), 1000, "{name}");
        let capped = runs.iter().filter(|r| r.len() < 40).count();
        assert_eq!(Some(capped as u64), p["capped_runs"].as_u64(), "{name}");
        let paper: Vec<f64> = SEGMENTS
            .iter()
            .map(|(k, _, _)| p["paper_segments"][k].as_f64().unwrap())
            .collect();
        let mine = subset_plausibility(&runs, &paper, 20_000);
        for (i, (key, _, _)) in SEGMENTS.iter().enumerate() {
            let reported = p["plausibility"][key].as_f64().unwrap();
            // Two independent 20000-draw estimates of one probability: 5 sigma of their
            // difference at worst p = 0.5.
            assert!(
                (reported - mine[i]).abs() < 5.0 * (2.0 * 0.25 / 20_000.0f64).sqrt(),
                "{name} {key}: reported {reported}, recomputed {}",
                mine[i]
            );
            if name == "kohonen" {
                assert!(reported >= 0.05, "kohonen {key} plausibility {reported}");
            }
        }
    }

    let svg_text = std::fs::read_to_string(&svg).expect("--plot wrote the SVG");
    std::fs::remove_file(&svg).ok();
    assert!(svg_text.starts_with("<svg") && svg_text.trim_end().ends_with("</svg>"));
    // One line per policy of `all`, and four dashed paper segments per system of the paper
    // (first 5, middle 30, last 5, final): a variant, and the rules, are held to the paper's
    // Kohonen column, drawn once.
    assert_eq!(
        svg_text.matches("<polyline class=\"policy").count(),
        names.len()
    );
    assert_eq!(svg_text.matches("class=\"paper").count(), 4 * 3);
}

/// The Figure 5 segments: key and first and last target (1-based).
const SEGMENTS: [(&str, usize, usize); 5] = [
    ("first_5", 1, 5),
    ("middle_30", 6, 35),
    ("last_5", 36, 40),
    ("final", 40, 40),
    ("all_40", 1, 40),
];

/// The plausibility statistic written again from its definition, with its own generator
/// (xorshift64*): per segment, the fraction of `draws` subsets of 10 distinct runs whose mean is
/// at or below `paper`, a run that never finished the segment failing its subset.
fn subset_plausibility(runs: &[Vec<u64>], paper: &[f64], draws: u32) -> Vec<f64> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = |n: usize| {
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as usize % n
    };
    let mut hits = vec![0u32; SEGMENTS.len()];
    for _ in 0..draws {
        let mut pick: Vec<usize> = Vec::with_capacity(10);
        while pick.len() < 10 {
            let r = next(runs.len());
            if !pick.contains(&r) {
                pick.push(r);
            }
        }
        for (i, &(_, lo, hi)) in SEGMENTS.iter().enumerate() {
            let means: Option<Vec<f64>> = pick
                .iter()
                .map(|&r| {
                    let steps = &runs[r];
                    (steps.len() >= hi).then(|| {
                        steps[lo - 1..hi].iter().sum::<u64>() as f64 / (hi - lo + 1) as f64
                    })
                })
                .collect();
            if let Some(m) = means
                && m.iter().sum::<f64>() / 10.0 <= paper[i]
            {
                hits[i] += 1;
            }
        }
    }
    hits.iter()
        .map(|&h| f64::from(h) / f64::from(draws))
        .collect()
}

#[test]
fn the_spec_reading_reproduces_the_first_calibration() {
    // kohonav's Kohonen learner before the reading study: 149.3 ± 13.9 over all 40 at seed 1.
    let doc = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "1000",
        "--seed",
        "1",
        "--reading",
        "spec",
        "--json",
    ]));
    let k = &doc["policies"]["kohonen"];
    assert_eq!(doc["kohonen_reading"], "spec");
    let all = k["segments"]["all_40"].as_f64().unwrap();
    let ci = k["segments_ci95"]["all_40"].as_f64().unwrap();
    assert_eq!(
        (format!("{all:.1}"), format!("{ci:.1}")),
        ("149.3".into(), "13.9".into())
    );
    assert_eq!(k["capped_runs"], 14);
    // One switch overridden on top of a preset is no longer that preset.
    let doc = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "2",
        "--reading",
        "spec",
        "--activity-rule",
        "max",
        "--json",
    ]));
    assert_eq!(doc["kohonen_reading"], Value::Null);
    assert_eq!(doc["kohonen_params"]["activity_rule"], "max");
}

#[test]
fn the_reading_study_orders_cells_by_fit_and_confirms_the_best() {
    let doc = json_of(&kohonav(&[
        "study",
        "readings",
        "--runs",
        "40",
        "--seed",
        "3",
        "--confirm-seed",
        "4",
        "--top",
        "2",
        "--rho-weight",
        "one_minus_square,square_of_one_minus",
        "--activity-rule",
        "add_capped,max",
        "--json",
    ]));
    let search = doc["search"].as_array().unwrap();
    let confirm = doc["confirm"].as_array().unwrap();
    assert_eq!((search.len(), confirm.len()), (4, 2));
    let fits: Vec<f64> = search.iter().map(|c| c["fit"].as_f64().unwrap()).collect();
    assert!(fits.windows(2).all(|w| w[0] <= w[1]), "{fits:?}");
    for (c, s) in confirm.iter().zip(search) {
        assert_eq!(c["params"], s["params"]);
        assert_eq!((c["seed"].as_u64(), s["seed"].as_u64()), (Some(4), Some(3)));
    }
    // A cell is the experiment of its reading: the best cell's segments again.
    let best = &search[0]["params"];
    let doc = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "40",
        "--seed",
        "3",
        "--reading",
        "spec",
        "--rho-weight",
        best["rho_weight"].as_str().unwrap(),
        "--activity-rule",
        best["activity_rule"].as_str().unwrap(),
        "--json",
    ]));
    let seg = &doc["policies"]["kohonen"]["segments"];
    let cell = search[0]["segments"].as_array().unwrap();
    for (i, (key, _, _)) in SEGMENTS.iter().enumerate() {
        assert_eq!(seg[key].as_f64(), cell[i].as_f64(), "{key}");
    }
}

#[test]
fn one_run_is_reproducible_and_matches_its_table() {
    let a = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "1",
        "--seed",
        "7",
        "--json",
    ]));
    let b = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "1",
        "--seed",
        "7",
        "--json",
    ]));
    assert_eq!(a, b);
    let c = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen",
        "--runs",
        "1",
        "--seed",
        "8",
        "--json",
    ]));
    assert_ne!(a["policies"], c["policies"]);
    let table = kohonav(&[
        "experiment",
        "--policy",
        "fixed",
        "--runs",
        "3",
        "--seed",
        "7",
    ]);
    assert!(table.status.success());
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(
        text.contains("Figure 5") && text.contains("all 40") && text.contains("/ 31"),
        "{text}"
    );
}

#[test]
fn kohonen_2d_runs_wherever_a_policy_is_named() {
    // Several policies on the same paired worlds, each once, in the order given.
    let doc = json_of(&kohonav(&[
        "experiment",
        "--policy",
        "kohonen-2d,kohonen,kohonen-2d",
        "--runs",
        "2",
        "--seed",
        "7",
        "--json",
    ]));
    let names: Vec<&String> = doc["policies"].as_object().unwrap().keys().collect();
    assert_eq!(names.len(), 2, "{names:?}");
    let grid = &doc["policies"]["kohonen-2d"];
    assert_eq!(grid["label"], "Kohonen network, 16×16 map");
    let grid_runs: Vec<Vec<u64>> = serde_json::from_value(grid["per_run_steps"].clone()).unwrap();
    let chain_runs: Vec<Vec<u64>> =
        serde_json::from_value(doc["policies"]["kohonen"]["per_run_steps"].clone()).unwrap();
    assert_ne!(grid_runs, chain_runs, "the 2-D map ran the chain");

    // `run` is run 0 of the experiment, and its state file holds a kohonen-2d learner.
    let dir = std::env::temp_dir().join(format!("kohonav-2d-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state = dir.join("k2d.state");
    let out = kohonav(&[
        "run",
        "--policy",
        "kohonen-2d",
        "--seed",
        "7",
        "--state-out",
        state.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success() && text.starts_with("kohonen-2d seed 7:"),
        "{text}"
    );
    assert!(
        text.contains(&format!("steps per target: {:?}", grid_runs[0])),
        "{text} vs {:?}",
        grid_runs[0]
    );
    refused(
        &[
            "bag",
            "evaluate",
            dir.to_str().unwrap(),
            "--policy",
            "kohonen",
            "--state",
            state.to_str().unwrap(),
        ],
        "holds a kohonen-2d learner, not kohonen",
    );
    refused(&["run", "--policy", "all"], "choose one policy");
    std::fs::remove_dir_all(&dir).ok();
}

/// Runs `args`, expecting a clear error: non-zero exit, the `needle` in stderr, no panic.
fn refused(args: &[&str], needle: &str) {
    let out = kohonav(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn bad_arguments_get_clear_messages() {
    refused(&["experiment", "--runs", "0"], "--runs must be at least 1");
    refused(
        &["experiment", "--size", "5"],
        "world too small for its targets",
    );
    refused(
        &[
            "experiment",
            "--walls",
            "400",
            "--wall-min",
            "40",
            "--wall-max",
            "40",
        ],
        "world too small for its targets",
    );
    refused(
        &["experiment", "--alpha-half-life", "-5"],
        "must not be negative",
    );
    refused(&["experiment", "--radius-half-life", "NaN"], "finite");
    refused(
        &["experiment", "--policy", "tiger"],
        "invalid value 'tiger'",
    );
    refused(&["experiment", "--runs", "-3"], "invalid value '-3'");
    refused(
        &["experiment", "--wall-min", "9", "--wall-max", "2"],
        "min_len",
    );
    refused(
        &["experiment", "--step-cap", "0"],
        "--step-cap must be at least 1",
    );
    refused(
        &[
            "experiment",
            "--plot",
            "/nonexistent-dir/x.svg",
            "--runs",
            "1",
        ],
        "writing the plot",
    );
    refused(&["sweep", "walls", "--lengths", "3to9"], "not MIN-MAX");
    refused(
        &["experiment", "--reading", "paper"],
        "expected one of spec, corrected",
    );
    refused(
        &["experiment", "--rho-weight", "cubic"],
        "expected one of one_minus_square, square_of_one_minus",
    );
    refused(
        &["study", "readings", "--runs", "1", "--confirm-seed", "1"],
        "--confirm-seed must differ from --seed",
    );
    refused(
        &[
            "study",
            "readings",
            "--runs",
            "1",
            "--alpha-half-life",
            "100,-1",
        ],
        "must not be negative",
    );
}

#[test]
fn world_command_draws_the_seeds_world() {
    let out = kohonav(&["world", "--seed", "1"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().count(), 40);
    assert_eq!(text.matches('o').count(), 40);
    assert_eq!(text.chars().filter(|c| "↑↗→↘↓↙←↖".contains(*c)).count(), 1);
}

#[test]
fn a_saved_network_is_drawn_like_figures_2_to_4() {
    let dir = std::env::temp_dir().join(format!("kohonav-net-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state = dir.join("k.state");
    let out = kohonav(&[
        "run",
        "--policy",
        "kohonen",
        "--seed",
        "3",
        "--state-out",
        state.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("40 targets"));
    for colour in ["value", "activity"] {
        let svg = dir.join(format!("net-{colour}.svg"));
        let out = kohonav(&[
            "network",
            "plot",
            state.to_str().unwrap(),
            "--out",
            svg.to_str().unwrap(),
            "--colour",
            colour,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
        assert_eq!(text.matches(r#"class="panel""#).count(), 3);
        assert_eq!(text.matches(r#"class="chain""#).count(), 3);
        assert_eq!(text.matches(r#"class="neuron""#).count(), 3 * 256);
        assert_eq!(text.matches(r#"class="move""#).count(), 3 * 256);
    }
    // A Lion state is refused, and so is a file that is not a state.
    let lion = dir.join("l.state");
    assert!(
        kohonav(&[
            "run",
            "--policy",
            "lion",
            "--seed",
            "3",
            "--state-out",
            lion.to_str().unwrap()
        ])
        .status
        .success()
    );
    refused(
        &[
            "network",
            "plot",
            lion.to_str().unwrap(),
            "--out",
            "/dev/null",
        ],
        "only a Kohonen network",
    );
    let junk = dir.join("junk.state");
    std::fs::write(&junk, b"{\"not\": \"a state\"}").unwrap();
    refused(
        &[
            "network",
            "plot",
            junk.to_str().unwrap(),
            "--out",
            "/dev/null",
        ],
        "not a kohonav learner state file",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bag_commands_refuse_what_is_not_a_bag() {
    let dir = std::env::temp_dir().join(format!("kohonav-notbag-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all").unwrap();
    refused(&["bag", "info", junk.to_str().unwrap()], "not an MCAP file");
    refused(
        &["bag", "info", dir.join("missing").to_str().unwrap()],
        "does not exist",
    );
    let empty = dir.join("empty_bag");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        &["bag", "info", empty.to_str().unwrap()],
        "holds no .mcap file",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Figure 5 as the README shows it: the whole table of the 1000-run experiment of every policy
/// of seed 1 (every policy, segment, interval and plausibility) against the committed output in
/// docs/calibration/figure5_1000runs.txt, so any change to any number is seen. After a
/// deliberate change: `KOHONAV_BLESS=1 cargo test --release -p kohonav --test cli figure5`,
/// then update the README's tables from the file.
#[test]
fn figure5_table_matches_the_committed_output() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs/calibration/figure5_1000runs.txt");
    let command = "$ cargo run --release -p kohonav -- experiment --policy all --runs 1000 --seed 1 --plot docs/figure5.svg";
    let out = kohonav(&[
        "experiment",
        "--policy",
        "all",
        "--runs",
        "1000",
        "--seed",
        "1",
    ]);
    assert!(out.status.success());
    let actual = format!("{command}\n{}", String::from_utf8(out.stdout).unwrap());
    if std::env::var_os("KOHONAV_BLESS").is_some() {
        std::fs::write(&path, &actual).unwrap();
        panic!("{} blessed; rerun without KOHONAV_BLESS", path.display());
    }
    let expected = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        actual,
        expected,
        "Figure 5 changed; see {} and the test's docs",
        path.display()
    );
}

/// The committed rules (`--policy all`) are what docs/rules/make_rules.sh makes: the network of
/// `kohonav run --seed 3` and `kohonav network rules` on it. Reading rules twice gives the same
/// bytes, the file runs as a policy everywhere a policy is named, and bad rules are refused.
#[test]
fn rules_from_a_network_are_reproducible_and_run_as_a_policy() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("kohonav-rules-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let state = dir.join("seed3.state");
    let s = state.to_str().unwrap();
    assert!(
        kohonav(&["run", "--seed", "3", "--state-out", s])
            .status
            .success()
    );
    assert_eq!(
        std::fs::read(&state).unwrap(),
        std::fs::read(root.join("docs/rules/seed3.state")).unwrap(),
        "docs/rules/seed3.state is not kohonav run --seed 3's network: rerun docs/rules/make_rules.sh"
    );
    let committed = std::fs::read_to_string(root.join("docs/rules/seed3.rules")).unwrap();
    let printed = |extra: &[&str]| {
        let mut args = vec!["network", "rules", s];
        args.extend_from_slice(extra);
        let out = kohonav(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let text = printed(&[]);
    assert_eq!(
        text, committed,
        "docs/rules/seed3.rules is stale: rerun docs/rules/make_rules.sh"
    );
    assert_eq!(printed(&[]), text, "twice, the same bytes");
    let file = dir.join("seed3.rules");
    let f = file.to_str().unwrap();
    assert_eq!(printed(&["--out", f]), "");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), text);
    let doc: Value = serde_json::from_str(&printed(&["--json"])).unwrap();
    let rules = doc["rules"].as_array().unwrap();
    let rule_lines: Vec<&str> = text
        .lines()
        .filter(|l| l.contains(" -> ") && !l.starts_with('#') && !l.starts_with("otherwise"))
        .collect();
    assert_eq!(rules.len(), rule_lines.len());
    for (r, line) in rules.iter().zip(rule_lines) {
        assert_eq!(r["text"], line);
        let p = &r["probabilities"];
        let sum: f64 = ["left", "ahead", "right"]
            .iter()
            .map(|k| p[k].as_f64().unwrap())
            .sum();
        assert!((sum - 1.0).abs() < 1e-6, "{r}");
    }
    let neurons: u64 = rules
        .iter()
        .chain([&doc["otherwise"]])
        .map(|r| r["neurons"].as_u64().unwrap())
        .sum();
    assert_eq!(neurons, 256);
    // Other options, other rules: fewer with a higher support threshold.
    let fewer = printed(&["--min-support", "3"]);
    assert!(fewer.lines().count() < text.lines().count(), "{fewer}");

    // As a policy: one run, alone and beside the network; the same run twice.
    let rules_policy = format!("rules:{f}");
    let one = |policy: &str| {
        json_of(&kohonav(&[
            "experiment",
            "--policy",
            policy,
            "--runs",
            "3",
            "--seed",
            "5",
            "--json",
        ]))
    };
    let a = one(&rules_policy);
    let b = one(&format!("kohonen,{rules_policy}"));
    assert_eq!(a["policies"]["rules"], b["policies"]["rules"]);
    assert!(b["policies"]["kohonen"]["per_run_steps"].is_array());
    assert_eq!(a["policies"]["rules"]["paper_segments"]["all_40"], 43.0);
    let out = kohonav(&["run", "--policy", &rules_policy, "--seed", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run0: Vec<u64> =
        serde_json::from_value(a["policies"]["rules"]["per_run_steps"][0].clone()).unwrap();
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(&format!("{run0:?}")),
        "kohonav run is run 0 of the experiment"
    );

    // Refused: a rules policy without its file, a missing file, a malformed one, two rules
    // policies in one invocation, a rules state where a network is needed, bad options.
    refused(&["experiment", "--policy", "rules"], "needs its rules file");
    refused(
        &["experiment", "--policy", "kohonen,rules:"],
        "needs its rules file",
    );
    refused(
        &["experiment", "--policy", "rules:/no/such.rules"],
        "reading the rules file /no/such.rules",
    );
    let bad = dir.join("bad.rules");
    std::fs::write(&bad, "kohonav-rules 1\n# ok\nwall left near -> AHEAD (0.5, 1 neuron, 1.0% of wins; LEFT 0.2, RIGHT 0.2)\n").unwrap();
    refused(
        &[
            "experiment",
            "--policy",
            &format!("rules:{}", bad.display()),
        ],
        "line 3: the move probabilities sum to 0.900, not 1",
    );
    refused(
        &["run", "--policy", &format!("rules:{}", bad.display())],
        "line 3",
    );
    refused(
        &["experiment", "--policy", &format!("all,{rules_policy}")],
        "lists rules twice",
    );
    refused(&["run", "--policy", "kohonen,fixed"], "choose one policy");
    refused(
        &["experiment", "--policy", "tiger"],
        "unknown policy \"tiger\"",
    );
    let rstate = dir.join("rules.state");
    assert!(
        kohonav(&[
            "run",
            "--policy",
            &rules_policy,
            "--state-out",
            rstate.to_str().unwrap()
        ])
        .status
        .success()
    );
    refused(
        &["network", "rules", rstate.to_str().unwrap()],
        "holds a rules learner; only a Kohonen network",
    );
    refused(
        &["network", "rules", s, "--min-support", "-1"],
        "min_support_percent",
    );
    refused(
        &["network", "rules", s, "--merge-tolerance", "2"],
        "merge_tolerance",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `kohonav … | head`: a reader that goes away ends kohonav by SIGPIPE, quietly, not with a
/// panic. The JSON of 1000 runs (about 150 KB) overfills the 64 KB pipe, so the write after the
/// reader closes is certain.
#[cfg(unix)]
#[test]
fn a_closed_stdout_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_kohonav"))
        .args([
            "experiment",
            "--policy",
            "fixed",
            "--runs",
            "1000",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // 13: SIGPIPE on Linux.
    assert_eq!(out.status.signal(), Some(13), "{:?}: {err}", out.status);
}

/// `kohonav bag recover` on a copy of a sample bag cut inside its last chunk, as a recorder
/// killed mid-chunk leaves it (no summary, footer or metadata.yaml): the recovered bag reads
/// back with `bag info`, holds the sample's messages up to the last whole chunk unchanged, and
/// loses only the cut chunk.
#[test]
fn bag_recover_completes_a_truncated_sample_bag() {
    let sample = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../bags/samples/fixed-seed1-rate100/bag/bag_0.mcap");
    let bytes = std::fs::read(&sample).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    assert!(
        summary.chunk_indexes.len() > 2,
        "the sample has several chunks"
    );
    let last_start = last.chunk_start_offset as usize;
    let cut = last_start + last.chunk_length as usize / 2;
    // What the mcap crate's streaming reader reads before the cut chunk.
    let kept: usize = mcap::MessageStream::new(&bytes[..last_start])
        .unwrap()
        .take_while(Result::is_ok)
        .count();
    assert!(kept > 0);

    let dir = std::env::temp_dir().join(format!("kohonav-recover-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bag = dir.join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    std::fs::write(bag.join("bag_0.mcap"), &bytes[..cut]).unwrap();
    let bag_arg = bag.to_str().unwrap();
    let info = kohonav(&["bag", "info", bag_arg]);
    assert!(!info.status.success(), "the cut bag is refused");
    assert!(String::from_utf8_lossy(&info.stderr).contains("truncated"));

    let r = json_of(&kohonav(&["bag", "recover", bag_arg, "--json"]));
    assert_eq!(r["intact"], false, "{r}");
    assert_eq!(r["messages"], kept, "{r}");
    assert_eq!(r["chunks_read"], summary.chunk_indexes.len() - 1, "{r}");
    assert_eq!(r["original_bytes"], cut, "{r}");
    assert_eq!(r["kept_bytes"], last_start, "{r}");
    assert_eq!(r["dropped_bytes"], cut - last_start, "{r}");

    let recovered = json_of(&kohonav(&["bag", "info", bag_arg, "--json"]));
    let original = json_of(&kohonav(&[
        "bag",
        "info",
        sample.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(recovered["messages"], kept);
    let count = |info: &Value, topic: &str| {
        info["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == topic)
            .map_or(0, |t| t["count"].as_u64().unwrap())
    };
    for t in recovered["topics"].as_array().unwrap() {
        let topic = t["topic"].as_str().unwrap();
        assert!(
            count(&recovered, topic) <= count(&original, topic),
            "{topic}"
        );
    }
    // The messages kept are the sample's first ones, unchanged.
    let (a, b) = (
        kohonav::bag::Bag::open(&bag).unwrap(),
        kohonav::bag::Bag::open(&sample).unwrap(),
    );
    assert_eq!(a.records.len(), kept);
    for (got, want) in a.records.iter().zip(&b.records) {
        assert_eq!(
            (
                &got.topic,
                got.log_time,
                got.publish_time,
                got.sequence,
                &got.data
            ),
            (
                &want.topic,
                want.log_time,
                want.publish_time,
                want.sequence,
                &want.data
            )
        );
    }
    // metadata.yaml was written with the real counts.
    let meta = kohonav_bag::metadata::MetadataFile::read(&bag)
        .unwrap()
        .rosbag2_bagfile_information;
    assert_eq!(meta.message_count, kept as u64);
    let per_topic: u64 = meta
        .topics_with_message_count
        .iter()
        .map(|t| t.message_count)
        .sum();
    assert_eq!(per_topic, kept as u64);
    // A complete bag is left as it is.
    let again = json_of(&kohonav(&["bag", "recover", bag_arg, "--json"]));
    assert_eq!(again["intact"], true, "{again}");
    std::fs::remove_dir_all(&dir).unwrap();
}
