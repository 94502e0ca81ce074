//! The `dds` benchmark: spawns the node binaries, the rclpy controller and its own ping-pong
//! peers as separate processes (all in this loopback-only namespace), and prints medians.
//!
//! One module per part: `bench` runs the processes, `floor` the ping-pong floors and the
//! fan-out, `lockstep` the Rust, rclpy and instrumented controllers' loops, `recorder` the
//! recorder's loss, `secure` the secured runs; this one picks the parts and prints the summary.

mod bench;
mod floor;
mod lockstep;
pub(crate) mod recorder;
mod secure;

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::{Value, json};

use crate::pingpong::Shape;
use bench::Bench;
use floor::{fan_out, report_rtt, report_step_exchange};
use lockstep::{compute_floors, report_case};
use recorder::recorder_loss;
use secure::{Floors, SecuredFloors, report_security};

#[derive(Args, Debug, Clone)]
pub struct DdsArgs {
    /// Repetitions of every measurement (medians are over these).
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Lockstep steps per Rust run.
    #[arg(long, default_value_t = 4000)]
    steps: u64,
    /// Lockstep steps per rclpy-controller run.
    #[arg(long, default_value_t = 2000)]
    rclpy_steps: u64,
    /// Timed round trips per ping-pong run.
    #[arg(long, default_value_t = 2000)]
    pings: usize,
    /// Largest number of replies per request in the fan-out breakdown (1 = skip it).
    #[arg(long, default_value_t = 5)]
    max_fan: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The simulator logs a progress line every this many steps; the steady-state rate is
    /// taken from the first such line to the last.
    #[arg(long, default_value_t = 100)]
    window: u64,
    /// Run only these parts (comma-separated): pingpong (the fan-out breakdown), rust, rclpy,
    /// recorder, probe (the instrumented Rust controller), secure (the ping-pong, the step
    /// exchange and the Rust fixed lockstep loop secured, beside the unsecured ones). The
    /// 1-reply ping-pong and the step exchange always run.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Skip the secured runs.
    #[arg(long)]
    no_secure: bool,
    /// Skip the rclpy-controller runs.
    #[arg(long)]
    no_rclpy: bool,
    /// Skip the recorder runs.
    #[arg(long)]
    no_recorder: bool,
    /// Where to keep logs, summaries and bags (default: target/bench-dds).
    #[arg(long)]
    work_dir: Option<PathBuf>,
    /// Also write the results as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Extra flags for every kohonav_simulator run (e.g. "--size 80 --targets 160" for
    /// longer runs); default: the paper's world.
    #[arg(long, default_value = "", allow_hyphen_values = true)]
    sim_args: String,
    /// Before each run, wait up to this many seconds for the machine to be quiet (other
    /// processes' CPU use below --busy-max); runs that start busy are flagged.
    #[arg(long, default_value_t = 15.0)]
    wait_idle: f64,
    /// Machine-wide CPU busy fraction (0..1) below which the machine counts as quiet.
    #[arg(long, default_value_t = 0.2)]
    busy_max: f64,
    /// Directory of the kohonav_* binaries (default: this binary's directory).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

impl DdsArgs {
    /// What is refused before the namespace and any DDS.
    pub fn check(&self) -> Result<()> {
        crate::check_bin_dir(&self.bin_dir)
    }
}

/// One lockstep case: its controller, with or without the recorder, secured or not.
#[derive(Clone, Copy)]
struct Case {
    controller: Controller,
    record: bool,
    secure: bool,
}

impl Case {
    fn new(controller: Controller, record: bool) -> Case {
        Case {
            controller,
            record,
            secure: false,
        }
    }

    fn label(self) -> String {
        format!(
            "{}{}{}",
            self.controller.tag(),
            if self.record { " + recorder" } else { "" },
            if self.secure { " secured" } else { "" }
        )
    }
}

#[derive(Clone, Copy)]
enum Controller {
    Rust(&'static str),
    Rclpy,
    /// `kohonav_bench probe-controller`: the fixed behaviour, instrumented.
    Probe,
}

impl Controller {
    /// The policy of the launch file's controller (only the Rust one is started from it).
    fn policy(self) -> &'static str {
        match self {
            Controller::Rust(p) => p,
            Controller::Rclpy | Controller::Probe => "fixed",
        }
    }

    fn tag(self) -> String {
        match self {
            Controller::Rust(p) => format!("rust-{p}"),
            Controller::Rclpy => "rclpy-fixed".into(),
            Controller::Probe => "probe-fixed".into(),
        }
    }
}

/// The lockstep case the secured one is compared with: the Rust fixed controller, whose
/// compute is least, so the step is most nearly DDS.
const SECURED_BASE: Case = Case {
    controller: Controller::Rust("fixed"),
    record: false,
    secure: false,
};

/// Whether `--only` and `--no-secure` leave the secured runs.
fn secure_part(args: &DdsArgs) -> bool {
    !args.no_secure && (args.only.is_empty() || args.only.iter().any(|o| o == "secure"))
}

/// The lockstep cases `--only`, `--no-rclpy`, `--no-recorder` and `--no-secure` leave.
fn cases(args: &DdsArgs) -> Vec<Case> {
    let part = |p: &str| args.only.is_empty() || args.only.iter().any(|o| o == p);
    let mut cases: Vec<Case> = Vec::new();
    if part("rust") {
        cases.extend([
            Case::new(Controller::Rust("fixed"), false),
            Case::new(Controller::Rust("kohonen"), false),
        ]);
    }
    if !args.no_rclpy && part("rclpy") {
        cases.push(Case::new(Controller::Rclpy, false));
    }
    if part("probe") {
        cases.push(Case::new(Controller::Probe, false));
    }
    if !args.no_recorder && part("recorder") {
        cases.push(Case::new(Controller::Rust("fixed"), true));
    }
    if secure_part(args) {
        if !part("rust") {
            cases.push(SECURED_BASE);
        }
        cases.push(Case {
            secure: true,
            ..SECURED_BASE
        });
    }
    cases
}

pub fn run(args: DdsArgs) -> Result<()> {
    let (work, bins) = crate::work_and_bins(&args.work_dir, "bench-dds", &args.bin_dir)?;
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    println!(
        "kohonav_bench dds: {} reps, up to {} Rust / {} rclpy lockstep steps per run{}, {} pings per run; {cores} cores; logs in {}",
        args.reps,
        args.steps,
        args.rclpy_steps,
        if args.sim_args.is_empty() {
            String::from(" (the paper's world)")
        } else {
            format!(" (simulator {})", args.sim_args)
        },
        args.pings,
        work.display()
    );
    let mut b = Bench {
        args: args.clone(),
        work,
        bins,
        next_domain: 99,
        run_no: 0,
        busy_runs: 0,
        max_busy: 0.0,
        quiet_calls: 0,
        keystore: None,
        hung: Vec::new(),
    };
    let secure = secure_part(&args);
    if secure {
        let dir = b.make_keystore()?;
        println!("secured runs: keystore {}", dir.display());
    }
    let mut report = json!({"reps": args.reps, "steps": args.steps, "rclpy_steps": args.rclpy_steps, "cores": cores, "sim_args": args.sim_args});
    let cases = cases(&args);

    // Repetitions interleave the ping-pong floor and every lockstep case, so that a busy or a
    // quiet spell of the machine touches all of them alike.
    let mut rtt_runs: Vec<Value> = Vec::new();
    let mut step_exchange_runs: Vec<Value> = Vec::new();
    let mut secured_floor_runs = SecuredFloors::default();
    let mut case_runs: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for rep in 0..args.reps {
        eprintln!("rep {}/{}", rep + 1, args.reps);
        rtt_runs.push(b.pingpong(Shape::Fan(1), false)?);
        step_exchange_runs.push(b.pingpong(Shape::Step, false)?);
        if secure {
            secured_floor_runs
                .rtt
                .push(b.pingpong(Shape::Fan(1), true)?);
            secured_floor_runs.step.push(b.pingpong(Shape::Step, true)?);
        }
        for &case in &cases {
            let r = b.lockstep(case)?;
            case_runs.entry(case.label()).or_default().push(r);
        }
    }
    let rtt = report_rtt(&rtt_runs, &mut report);
    let floor = report_step_exchange(&step_exchange_runs, &mut report);
    let part = |p: &str| args.only.is_empty() || args.only.iter().any(|o| o == p);
    if part("pingpong") || part("fan") {
        fan_out(&mut b, rtt, &mut report)?;
    }
    let compute = compute_floors(&args, &mut report)?;

    println!();
    let mut rates = BTreeMap::new();
    for &case in &cases {
        if case.secure {
            continue;
        }
        let name = case.label();
        let m = report_case(case, &case_runs[&name], (rtt, floor), &compute, &mut report);
        rates.insert(name, m);
    }
    print_summary(&b, (rtt, floor), &rates, &case_runs, &mut report);
    if secure {
        let unsecured = Floors {
            rtt: &rtt_runs,
            step: &step_exchange_runs,
            lockstep: &case_runs[&SECURED_BASE.label()],
        };
        let secured = Floors {
            rtt: &secured_floor_runs.rtt,
            step: &secured_floor_runs.step,
            lockstep: &case_runs[&Case {
                secure: true,
                ..SECURED_BASE
            }
            .label()],
        };
        report["security"] = report_security(unsecured, secured);
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)?;
        println!("  results written to {}", path.display());
    }
    Ok(())
}

/// The summary lines: the floor, each case against its targets, the recorder's loss, how
/// busy the machine was.
fn print_summary(
    b: &Bench,
    (rtt, floor): (f64, f64),
    rates: &BTreeMap<String, f64>,
    case_runs: &BTreeMap<String, Vec<Value>>,
    report: &mut Value,
) {
    println!("\nsummary:");
    println!("  ping-pong RTT (the floor of one exchange): {}", us(rtt));
    println!(
        "  step exchange (the floor of a step: its messages, no work): {}",
        us(floor)
    );
    for (name, m) in rates {
        let step_us = 1e6 / m;
        println!(
            "  {name}: {m:.0} steps/s, {}/step; step/RTT {:.2} (target <= 1.5: {}); step / step exchange {:.2}; >= 2000 steps/s: {}",
            us(step_us),
            step_us / rtt,
            if step_us / rtt <= 1.5 {
                "met"
            } else {
                "MISSED"
            },
            step_us / floor,
            if *m >= 2000.0 { "met" } else { "MISSED" }
        );
    }
    if let (Some(r), Some(p)) = (rates.get("rust-fixed"), rates.get("rclpy-fixed")) {
        println!(
            "  Rust controller / rclpy controller (fixed behaviour): {:.2}x the steps/s",
            r / p
        );
        report["rust_over_rclpy"] = json!(r / p);
    }
    if let Some(runs) = case_runs.get("rust-fixed + recorder") {
        let (lost, exp) = runs.iter().map(recorder_loss).fold((0, 0), |(l, e), x| {
            (
                l + x["lost"].as_u64().unwrap_or(0),
                e + x["expected"].as_u64().unwrap_or(0),
            )
        });
        println!(
            "  recorder loss: {lost} of {exp} step messages over {} runs ({:.3}%)",
            runs.len(),
            100.0 * lost as f64 / exp.max(1) as f64
        );
    }
    println!(
        "  machine: {} of {} runs started with other load above {:.0}% CPU (highest {:.0}%){}",
        b.busy_runs,
        b.run_no_runs(),
        100.0 * b.args.busy_max,
        100.0 * b.max_busy,
        if b.busy_runs > 0 {
            "; those numbers are pessimistic"
        } else {
            ""
        }
    );
    if !b.hung.is_empty() {
        println!(
            "  ping-pong runs that hung (an answer never came) and were run again: {}",
            b.hung.join(", ")
        );
    }
    report["hung_pingpong_runs"] = json!(b.hung);
    report["busy_runs"] = json!(b.busy_runs);
    report["max_busy"] = json!(b.max_busy);
}

fn us(x: f64) -> String {
    format!("{x:.0} µs")
}

fn join(v: &[f64], decimals: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.decimals$}"))
        .collect::<Vec<_>>()
        .join("/")
}

fn join_u(v: &BTreeSet<u64>) -> String {
    v.iter().map(u64::to_string).collect::<Vec<_>>().join("/")
}
