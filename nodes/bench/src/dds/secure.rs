//! The secured part of the `dds` benchmark: a keystore made with `kohonav security`, every
//! participant secured as rcl does it, the check that a node really ran secured, and the
//! table of the secured runs against the unsecured ones.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, anyhow, bail};
use kohonav_node::security;
use serde_json::{Value, json};

use super::bench::Bench;
use super::{join, join_u, us};
use crate::stats::median;

/// The enclaves of the secured runs: the nodes' defaults (`/kohonav/<node>`) and the
/// ping-pong peers', with the roles whose grants cover the topics they use.
pub(super) const ENCLAVES: [(&str, &str); 5] = [
    ("/kohonav/simulator", "simulator"),
    ("/kohonav/controller", "controller"),
    ("/kohonav/recorder", "recorder"),
    ("/kohonav/bench_pong", "simulator"),
    ("/kohonav/bench_ping", "controller"),
];

impl Bench {
    /// A keystore in the work directory with every enclave of [`ENCLAVES`], made with
    /// `kohonav security` (the tool the README tells users to run).
    pub(super) fn make_keystore(&mut self) -> Result<PathBuf> {
        let dir = self.work.join("keystore");
        let kohonav = self.bins.join("kohonav");
        let run = |args: &[&str]| -> Result<()> {
            let out = Command::new(&kohonav)
                .arg("security")
                .args(args)
                .stdin(Stdio::null())
                .output()
                .with_context(|| format!("running {}", kohonav.display()))?;
            if !out.status.success() {
                bail!(
                    "kohonav security {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&out.stderr).trim()
                );
            }
            Ok(())
        };
        let d = dir.display().to_string();
        run(&["create-keystore", &d])?;
        for (enclave, role) in ENCLAVES {
            run(&["create-enclave", &d, enclave, "--role", role])?;
        }
        self.keystore = Some(dir.clone());
        Ok(dir)
    }

    pub(super) fn keystore(&self) -> Result<&Path> {
        self.keystore
            .as_deref()
            .ok_or_else(|| anyhow!("no keystore: a secured run before make_keystore"))
    }

    /// `cmd` runs secured as rcl does it: enforce, the keystore, its node's default enclave
    /// (`/kohonav/<node name>`, [`kohonav_node::security::resolve`]).
    /// Unsecured: none of the variables, whatever this process's environment says.
    pub(super) fn security(&self, cmd: &mut Command, secure: bool) -> Result<()> {
        cmd.env_remove(security::ENCLAVE_OVERRIDE_VAR);
        if secure {
            cmd.env(security::ENABLE_VAR, "true")
                .env(security::STRATEGY_VAR, "Enforce")
                .env(security::KEYSTORE_VAR, self.keystore()?);
        } else {
            cmd.env_remove(security::ENABLE_VAR)
                .env_remove(security::STRATEGY_VAR)
                .env_remove(security::KEYSTORE_VAR);
        }
        Ok(())
    }
}

/// A secured run counts only if the node said it ran secured, with its default enclave.
pub(super) fn check_secured(node: &str, log: &Path) -> Result<()> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let want = format!("security: enclave /kohonav/{node} (enforce)");
    if !text.contains(&want) {
        bail!(
            "the secured run's {node} did not log '{want}' (see {}): it did not run secured",
            log.display()
        );
    }
    Ok(())
}

/// The secured ping-pong and step-exchange runs, one of each per repetition.
#[derive(Default)]
pub(super) struct SecuredFloors {
    pub(super) rtt: Vec<Value>,
    pub(super) step: Vec<Value>,
}

/// One side of the security comparison: its runs of the ping-pong, the step exchange and the
/// lockstep loop.
pub(super) struct Floors<'a> {
    pub(super) rtt: &'a [Value],
    pub(super) step: &'a [Value],
    pub(super) lockstep: &'a [Value],
}

/// One side's medians: steps/s, the step's time, the two floors and the step over each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Cost {
    steps_per_s: f64,
    step_us: f64,
    rtt_us: f64,
    step_exchange_us: f64,
}

impl Cost {
    pub(super) fn of(f: &Floors) -> Cost {
        let med = |runs: &[Value], key: &str| {
            median(
                &runs
                    .iter()
                    .filter_map(|r| r[key].as_f64())
                    .collect::<Vec<_>>(),
            )
        };
        let steps_per_s = med(f.lockstep, "steps_per_s");
        Cost {
            steps_per_s,
            step_us: 1e6 / steps_per_s,
            rtt_us: med(f.rtt, "median_us"),
            step_exchange_us: med(f.step, "median_us"),
        }
    }

    pub(super) fn over_rtt(self) -> f64 {
        self.step_us / self.rtt_us
    }

    pub(super) fn over_step_exchange(self) -> f64 {
        self.step_us / self.step_exchange_us
    }

    /// The row's numbers in the table's column order.
    pub(super) fn row(self) -> [f64; 6] {
        [
            self.steps_per_s,
            self.step_us,
            self.rtt_us,
            self.over_rtt(),
            self.step_exchange_us,
            self.over_step_exchange(),
        ]
    }

    pub(super) fn json(self) -> Value {
        json!({"steps_per_s": self.steps_per_s, "step_us": self.step_us, "pingpong_rtt_us": self.rtt_us, "step_over_rtt": self.over_rtt(), "step_exchange_us": self.step_exchange_us, "step_over_step_exchange": self.over_step_exchange()})
    }
}

/// Secured/unsecured steps/s of each repetition (the two runs of a repetition are neighbours
/// in time, so a busy spell touches both).
pub(super) fn paired_ratios(unsecured: &[Value], secured: &[Value]) -> Vec<f64> {
    unsecured
        .iter()
        .zip(secured)
        .filter_map(|(u, s)| Some(s["steps_per_s"].as_f64()? / u["steps_per_s"].as_f64()?))
        .collect()
}

/// The security table: the unsecured and the secured loop and floors, and their ratios.
pub(super) fn report_security(unsecured: Floors, secured: Floors) -> Value {
    let (u, s) = (Cost::of(&unsecured), Cost::of(&secured));
    let paired = paired_ratios(unsecured.lockstep, secured.lockstep);
    let ratio: Vec<f64> = u.row().iter().zip(s.row()).map(|(u, s)| s / u).collect();
    println!(
        "\nsecurity cost: lockstep rust-fixed, ping-pong and step exchange, each unsecured and with every participant secured (DDS Security, enforce), medians of the same repetitions:"
    );
    println!(
        "  {:<18} {:>9} {:>9} {:>14} {:>9} {:>14} {:>14}",
        "", "steps/s", "step", "ping-pong RTT", "step/RTT", "step exchange", "step/exchange"
    );
    for (name, c) in [("unsecured", u), ("secured", s)] {
        let [sps, step, rtt, over_rtt, ex, over_ex] = c.row();
        println!(
            "  {name:<18} {sps:>9.0} {:>9} {:>14} {over_rtt:>9.2} {:>14} {over_ex:>14.2}",
            us(step),
            us(rtt),
            us(ex)
        );
    }
    let r = |i: usize| format!("{:.2}x", ratio[i]);
    println!(
        "  {:<18} {:>9} {:>9} {:>14} {:>9} {:>14} {:>14}",
        "secured/unsecured",
        r(0),
        r(1),
        r(2),
        r(3),
        r(4),
        r(5)
    );
    let of = |runs: &[Value], key: &str| -> Vec<f64> {
        runs.iter().filter_map(|r| r[key].as_f64()).collect()
    };
    let steps_of = |runs: &[Value]| -> BTreeSet<u64> {
        runs.iter()
            .filter_map(|r| r["summary"]["steps"].as_u64())
            .collect()
    };
    let (u_steps, s_steps) = (steps_of(unsecured.lockstep), steps_of(secured.lockstep));
    let same_steps = u_steps == s_steps && u_steps.len() == 1;
    let (u_start, s_start) = (
        median(&of(unsecured.lockstep, "first_progress_s")),
        median(&of(secured.lockstep, "first_progress_s")),
    );
    println!(
        "  secured/unsecured steps/s of each repetition: {} (median {:.2}); steps/s of the runs: unsecured {}, secured {}",
        join(&paired, 2),
        median(&paired),
        join(&of(unsecured.lockstep, "steps_per_s"), 0),
        join(&of(secured.lockstep, "steps_per_s"), 0)
    );
    println!(
        "  start-up (the simulator's first progress line, step {}): unsecured {u_start:.2} s, secured {s_start:.2} s (authentication and key exchange with every peer); steps per run {}",
        median(&of(secured.lockstep, "first_progress_step")),
        if same_steps {
            format!(
                "the same in every run, secured or not ({})",
                join_u(&u_steps)
            )
        } else {
            format!(
                "DIFFER: unsecured {}, secured {}",
                join_u(&u_steps),
                join_u(&s_steps)
            )
        }
    );
    json!({"unsecured": u.json(), "secured": s.json(), "first_progress_s": {"unsecured": u_start, "secured": s_start}, "same_steps": same_steps, "secured_over_unsecured": {"steps_per_s": ratio[0], "step_us": ratio[1], "pingpong_rtt_us": ratio[2], "step_over_rtt": ratio[3], "step_exchange_us": ratio[4], "step_over_step_exchange": ratio[5], "steps_per_s_paired_median": median(&paired), "steps_per_s_paired": paired}})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(key: &str, xs: &[f64]) -> Vec<Value> {
        xs.iter().map(|x| json!({ key: x })).collect()
    }

    #[test]
    fn cost_is_the_medians_and_the_step_over_each_floor() {
        let lockstep = runs("steps_per_s", &[1000.0, 4000.0, 2000.0]);
        let rtt = runs("median_us", &[100.0, 250.0, 200.0]);
        let step = runs("median_us", &[400.0, 250.0, 300.0]);
        let c = Cost::of(&Floors {
            rtt: &rtt,
            step: &step,
            lockstep: &lockstep,
        });
        assert_eq!(c.steps_per_s, 2000.0);
        assert_eq!(c.step_us, 500.0);
        assert_eq!(c.rtt_us, 200.0);
        assert_eq!(c.over_rtt(), 2.5);
        assert_eq!(c.over_step_exchange(), 500.0 / 300.0);
    }

    #[test]
    fn paired_ratios_are_per_repetition() {
        let u = runs("steps_per_s", &[2000.0, 1000.0]);
        let s = runs("steps_per_s", &[1000.0, 1000.0]);
        assert_eq!(paired_ratios(&u, &s), vec![0.5, 1.0]);
    }

    #[test]
    fn a_secured_run_without_its_enclave_line_is_refused() {
        let dir = std::env::temp_dir().join(format!("kohonav-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("sim.err");
        std::fs::write(&log, "kohonav_simulator 0.1 info: progress: step 100\n").unwrap();
        assert!(check_secured("simulator", &log).is_err());
        std::fs::write(
            &log,
            "kohonav_simulator 0.0 info: /simulator: security: enclave /kohonav/simulator (enforce), /k/enclaves/kohonav/simulator\n",
        )
        .unwrap();
        check_secured("simulator", &log).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
