//! The lockstep loops of the `dds` benchmark: simulator + controller (the Rust one of
//! launch/train.launch.yaml, the rclpy fixed controller, or the instrumented Rust one), with or
//! without the recorder, secured or not; their steps/s against the floors and the compute alone.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use kohonav::launch::{LaunchFile, Plan};
use serde_json::{Value, json};

use super::bench::{Bench, exited, interrupted, result_line};
use super::recorder::{count_bag, recorder_loss};
use super::secure::check_secured;
use super::{Case, Controller, DdsArgs, join, us};
use crate::repo_root;
use crate::stats::median;

impl Bench {
    pub(super) fn python(&self, script: &str, args: &[String]) -> Result<Command> {
        let root = repo_root();
        let py = root.join(".venv-ros/bin/python");
        if !py.exists() {
            bail!("{} missing: run launch_scripts/setup_ros.sh", py.display());
        }
        let mut c = Command::new(py);
        c.arg(root.join("tests/py").join(script))
            .args(args)
            .env("PYTHONUNBUFFERED", "1")
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
            .env(
                "FASTDDS_DEFAULT_PROFILES_FILE",
                root.join("tests/fastdds/heartbeat_100ms.xml"),
            );
        Ok(c)
    }

    /// The nodes of launch/train.launch.yaml for one lockstep run on domain `d`, with the
    /// flags this benchmark has always given them: the controller without a state file or
    /// summary (a save every 1000 moves would be timed too), the simulator with the run's step
    /// limit, progress lines every --window steps, its summary at `summary` and --sim-args.
    pub(super) fn stack(
        &self,
        d: u16,
        steps: u64,
        policy: &str,
        summary: &Path,
        bag: &Path,
    ) -> Result<Plan> {
        let file = repo_root().join("launch/train.launch.yaml");
        let args = [
            ("domain", d.to_string()),
            ("run_dir", self.work.display().to_string()),
            ("seed", self.args.seed.to_string()),
            ("policy", policy.to_string()),
            ("max_steps", steps.to_string()),
        ]
        .map(|(k, v)| (k.to_string(), v));
        let mut plan = LaunchFile::read(&file)
            .and_then(|f| f.plan(&args))
            .with_context(|| format!("in {}", file.display()))?;
        plan.node_mut("recorder")?
            .set_param("out", &bag.display().to_string());
        plan.node_mut("controller")?
            .remove_param("state")
            .remove_param("summary");
        let sim_args: Vec<&str> = self.args.sim_args.split_whitespace().collect();
        plan.node_mut("simulator")?
            .set_param("summary", &summary.display().to_string())
            .args(&["--progress-every", &self.args.window.to_string()])
            .args(&["--progress-interval", "0"])
            .args(&sim_args);
        plan.check_executables(&self.bins)?;
        Ok(plan)
    }

    /// The controller of a lockstep run: the file's Rust controller, the rclpy fixed
    /// controller or the instrumented Rust one.
    pub(super) fn controller(
        &self,
        controller: Controller,
        plan: &Plan,
        d: u16,
    ) -> Result<Command> {
        let seed = self.args.seed.to_string();
        Ok(match controller {
            Controller::Rust(_) => plan.node("controller")?.command(&self.bins),
            Controller::Rclpy => self.python(
                "fixed_controller.py",
                &[
                    "--seed".into(),
                    seed,
                    "--idle".into(),
                    "3".into(),
                    "--timing".into(),
                ],
            )?,
            Controller::Probe => self.own(&[
                "probe-controller".into(),
                "--domain".into(),
                d.to_string(),
                "--seed".into(),
                seed,
            ])?,
        })
    }

    /// One lockstep run: simulator + a controller (Rust with `policy`, or the rclpy fixed
    /// controller), optionally with the recorder, optionally every node secured. Steps/s and
    /// what was published/recorded.
    pub(super) fn lockstep(&mut self, case: Case) -> Result<Value> {
        let Case {
            controller,
            record,
            secure,
        } = case;
        let busy = self.quiet();
        let d = self.domain();
        let steps = match controller {
            Controller::Rclpy => self.args.rclpy_steps,
            _ => self.args.steps,
        };
        let tag = format!(
            "{}{}{}",
            controller.tag(),
            if record { "-rec" } else { "" },
            if secure { "-sec" } else { "" }
        );
        let summary = self
            .work
            .join(format!("{:03}-{tag}-summary.json", self.run_no + 1));
        let bag = self.work.join(format!("{:03}-{tag}-bag", self.run_no + 1));
        let _ = std::fs::remove_dir_all(&bag);
        let _ = std::fs::remove_file(&summary);
        let plan = self.stack(d, steps, controller.policy(), &summary, &bag)?;

        let mut recorder = None;
        let mut node_logs = Vec::new();
        if record {
            let mut c = plan.node("recorder")?.command(&self.bins);
            self.security(&mut c, secure)?;
            recorder = Some(self.spawn(&format!("{tag}-recorder"), c, d)?);
            node_logs.push(("recorder", self.err_log(&format!("{tag}-recorder"))));
            // Let the recorder's readers be discovered before the run starts.
            std::thread::sleep(Duration::from_millis(1500));
        }
        let ctl_name = format!("{tag}-controller");
        let mut ctl_cmd = self.controller(controller, &plan, d)?;
        if secure && let Controller::Rclpy | Controller::Probe = controller {
            bail!("only the Rust nodes run secured (rclpy's Fast DDS has no security plugins)");
        }
        self.security(&mut ctl_cmd, secure)?;
        let mut ctl = self.spawn(&ctl_name, ctl_cmd, d)?;
        node_logs.push(("controller", self.err_log(&ctl_name)));
        let ctl_run_no = self.run_no;
        let t0 = Instant::now();
        let sim_name = format!("{tag}-simulator");
        let mut sim_cmd = plan.node("simulator")?.command(&self.bins);
        self.security(&mut sim_cmd, secure)?;
        let mut sim = self.spawn(&sim_name, sim_cmd, d)?;
        let sim_err = self.err_log(&sim_name);
        node_logs.push(("simulator", sim_err.clone()));
        let st = exited(&mut sim, Duration::from_secs(300))?;
        let wall = t0.elapsed().as_secs_f64();
        if !st.success() {
            bail!("{} exited with {st}", sim.name);
        }
        let sum: Value = serde_json::from_str(
            &std::fs::read_to_string(&summary)
                .with_context(|| format!("reading {}", summary.display()))?,
        )
        .with_context(|| format!("parsing {}", summary.display()))?;
        let ctl_result = match controller {
            Controller::Rclpy | Controller::Probe => {
                let _ = exited(&mut ctl, Duration::from_secs(10))
                    .or_else(|_| interrupted(&mut ctl, Duration::from_secs(5)))?;
                result_line(&self.work, ctl_run_no, &ctl_name).ok()
            }
            Controller::Rust(_) => {
                let _ = interrupted(&mut ctl, Duration::from_secs(5));
                None
            }
        };
        if secure {
            for (node, log) in &node_logs {
                check_secured(node, log)?;
            }
        }
        let mut out = json!({"summary": sum, "wall_s": wall, "controller_result": ctl_result, "busy_before": busy, "secured": secure});
        if let Some(mut rec) = recorder {
            let st = interrupted(&mut rec, Duration::from_secs(15))?;
            if !st.success() {
                bail!("{} exited with {st}", rec.name);
            }
            out["recorded"] = json!(count_bag(&bag)?);
        }
        add_rates(&mut out, &sim_err, wall, &summary)?;
        Ok(out)
    }
}

/// The whole run's and the steady-state steps/s of a lockstep run, into `out`.
pub(super) fn add_rates(out: &mut Value, sim_err: &Path, wall: f64, summary: &Path) -> Result<()> {
    let log = std::fs::read_to_string(sim_err).unwrap_or_default();
    let points = progress_points(&log);
    let (whole, how) = steps_per_s(&out["summary"], wall)
        .ok_or_else(|| anyhow!("no step count in {}", summary.display()))?;
    out["whole_run_steps_per_s"] = json!(whole);
    if let Some(&(t1, s1)) = points.first() {
        // Start-up: discovery, matching (and, secured, authentication) and the first window.
        out["first_progress_s"] = json!(t1);
        out["first_progress_step"] = json!(s1);
    }
    // Steady state: from the first progress line (discovery, matching and the first
    // window are behind it) to the last.
    match (points.first(), points.last()) {
        (Some(&(t1, s1)), Some(&(t2, s2))) if s2 > s1 && t2 > t1 => {
            out["steps_per_s"] = json!((s2 - s1) as f64 / (t2 - t1));
            out["measured_by"] = json!(format!(
                "simulator log: steps {s1}..{s2} over their timestamps (start-up excluded)"
            ));
        }
        _ => {
            out["steps_per_s"] = json!(whole);
            out["measured_by"] = json!(how);
        }
    }
    Ok(())
}

/// Looks for a number under any of `keys`, anywhere in `v`.
pub(super) fn find_number(v: &Value, keys: &[&str]) -> Option<f64> {
    match v {
        Value::Object(m) => {
            for k in keys {
                if let Some(x) = m.get(*k).and_then(Value::as_f64) {
                    return Some(x);
                }
            }
            m.values().find_map(|x| find_number(x, keys))
        }
        _ => None,
    }
}

/// Steps/s from the simulator's summary: its own rate if it reports one, else its steps over
/// its run time, else (marked) over the process's whole wall time, start-up included.
pub(super) fn steps_per_s(summary: &Value, wall: f64) -> Option<(f64, &'static str)> {
    if let Some(r) = find_number(
        summary,
        &["steps_per_s", "steps_per_sec", "steps_per_second"],
    ) {
        return Some((r, "simulator summary: steps_per_s"));
    }
    let steps = find_number(summary, &["steps", "steps_done", "step_count"])?;
    if let Some(t) = find_number(
        summary,
        &[
            "elapsed_s",
            "run_s",
            "duration_s",
            "wall_s",
            "seconds",
            "loop_s",
        ],
    ) {
        return Some((steps / t, "simulator summary: steps / elapsed"));
    }
    Some((
        steps / wall,
        "steps / process wall time (includes start-up)",
    ))
}

/// `(seconds since start, step)` of the simulator's log lines
/// `kohonav_simulator  0.320 info: progress: step 500, targets 32/40, 1954 steps/s`.
pub(super) fn progress_points(log: &str) -> Vec<(f64, u64)> {
    log.lines()
        .filter_map(|l| {
            let (head, rest) = l.split_once(" info: progress: step ")?;
            let t: f64 = head.split_whitespace().last()?.parse().ok()?;
            let step: u64 = rest.split(',').next()?.trim().parse().ok()?;
            Some((t, step))
        })
        .collect()
}

/// Compute alone: the same world and policy stepped in-process, no DDS.
pub(super) fn compute_floors(args: &DdsArgs, report: &mut Value) -> Result<BTreeMap<String, f64>> {
    let mut compute = BTreeMap::new();
    for kind in [learners::PolicyKind::Fixed, learners::PolicyKind::Kohonen] {
        let c = compute_floor(kind, args.seed, args.steps)?;
        compute.insert(kind.name().to_string(), c);
    }
    println!(
        "\ncompute alone (world + policy in one process, no DDS): {}",
        compute
            .iter()
            .map(|(k, v)| format!("{k} {:.1} µs/step", v))
            .collect::<Vec<_>>()
            .join(", ")
    );
    report["compute_us_per_step"] = json!(compute);
    Ok(compute)
}

/// µs per step of `kind` stepping the seed's world in this process (the best of 5 runs of
/// the same run, capped at `cap` steps).
pub(super) fn compute_floor(kind: learners::PolicyKind, seed: u64, cap: u64) -> Result<f64> {
    let config = sim_world::WorldConfig::default();
    let params = learners::PolicyParams::default();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let r = learners::training::train_run(
            &config,
            kind,
            &params,
            sim_world::RunSeeds::new(seed, 0),
            cap,
        )?;
        let per = t.elapsed().as_secs_f64() * 1e6 / r.total_steps.max(1) as f64;
        best = best.min(per);
    }
    Ok(best)
}

/// One lockstep case's results, printed and into `report`; its median steady steps/s.
pub(super) fn report_case(
    case: Case,
    runs: &[Value],
    (rtt, floor): (f64, f64),
    compute: &BTreeMap<String, f64>,
    report: &mut Value,
) -> f64 {
    let name = case.label();
    let of = |f: &dyn Fn(&Value) -> Option<f64>| runs.iter().filter_map(f).collect::<Vec<f64>>();
    let sps = of(&|r| r["steps_per_s"].as_f64());
    let whole = of(&|r| r["whole_run_steps_per_s"].as_f64());
    let steps = of(&|r| r["summary"]["steps"].as_f64());
    let m = median(&sps);
    let step_us = 1e6 / m;
    let what = match (case.controller, case.record) {
        (Controller::Rclpy, _) => "(ii)",
        (Controller::Probe, _) => "(v)",
        (_, true) => "(iv)",
        _ => "(i)",
    };
    println!(
        "{what} lockstep {name}: {m:.0} steps/s steady (runs {}), {} per step = {:.2} x RTT = {:.2} x the step exchange; whole run incl. start-up {:.0} steps/s; {:.0} steps per run",
        join(&sps, 0),
        us(step_us),
        step_us / rtt,
        step_us / floor,
        median(&whole),
        median(&steps)
    );
    if let (Controller::Rust(p), false) = (case.controller, case.record)
        && let Some(c) = compute.get(p)
    {
        println!(
            "      of which world + policy compute {c:.1} µs; the rest, {}, is DDS and the two processes' scheduling",
            us(step_us - c)
        );
    }
    if let Controller::Rclpy | Controller::Probe = case.controller {
        print_step_breakdown(case.controller, runs);
    }
    let mut loss = Vec::new();
    if case.record {
        for r in runs {
            let l = recorder_loss(r);
            println!("      recorder: {}", l["text"].as_str().unwrap_or(""));
            loss.push(l);
        }
    }
    report["lockstep"][&name] = json!({"steps_per_s_median": m, "steps_per_s_runs": sps, "whole_run_steps_per_s_median": median(&whole), "step_us": step_us, "step_over_rtt": step_us / rtt, "step_over_step_exchange": step_us / floor, "recorder": loss, "runs": runs});
    m
}

/// Where a step goes, as the rclpy or the instrumented controller timed it (medians).
pub(super) fn print_step_breakdown(controller: Controller, runs: &[Value]) {
    let med =
        |f: &dyn Fn(&Value) -> Option<f64>| median(&runs.iter().filter_map(f).collect::<Vec<_>>());
    let t = |k: &str| med(&|r| r["controller_result"]["timing"][k].as_f64());
    println!(
        "      where a step goes, seen by the {} controller (medians): move sent -> first input {} (the simulator's turn and the transport both ways), first -> last of the 4 inputs {}, last input -> move sent {} (of which publish {}); own clock {:.0} steps/s",
        if let Controller::Rclpy = controller {
            "rclpy"
        } else {
            "instrumented Rust"
        },
        us(t("sent_to_first_input_us")),
        us(t("first_to_last_input_us")),
        us(t("last_input_to_sent_us")),
        us(t("publish_call_us")),
        med(&|r| r["controller_result"]["steps_per_s"].as_f64())
    );
}
