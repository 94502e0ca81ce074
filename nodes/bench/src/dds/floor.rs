//! The floors of the `dds` benchmark: the Rust↔Rust ping-pong of one message (the floor of an
//! exchange), a step's exchange with no work in it (the floor of a step), and the fan-out
//! breakdown (2..5 replies per request: what each extra message costs).

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use serde_json::{Value, json};

use super::bench::{Bench, exited, interrupted, result_line};
use super::{join, us};
use crate::pingpong::Shape;
use crate::stats::median;

impl Bench {
    /// One ping-pong run of `shape`, secured or not: the client's RTT summary. A run that
    /// hangs (the client waits for an answer that never comes) is run again, up to twice,
    /// and counted in [`Bench::hung`].
    pub(super) fn pingpong(&mut self, shape: Shape, secure: bool) -> Result<Value> {
        for _ in 0..2 {
            if let Some(r) = self.pingpong_once(shape, secure)? {
                return Ok(r);
            }
        }
        self.pingpong_once(shape, secure)?
            .ok_or_else(|| anyhow!("ping-pong {} hung three times", shape.name()))
    }

    /// One ping-pong run; `None` if the client did not finish in time.
    pub(super) fn pingpong_once(&mut self, shape: Shape, secure: bool) -> Result<Option<Value>> {
        let busy = self.quiet();
        let d = self.domain();
        let s = |v: &str| v.to_string();
        let how = match shape {
            Shape::Fan(fan) => vec![s("--fan"), fan.to_string()],
            Shape::Step => vec![s("--step")],
        };
        let sec = if secure { "-sec" } else { "" };
        let mut how = how;
        if secure {
            how.push(s("--secure"));
        }
        let mut server = vec![s("pong-server"), s("--domain"), d.to_string()];
        server.extend(how.iter().cloned());
        let mut server = self.own(&server)?;
        self.security(&mut server, secure)?;
        let mut server = self.spawn(&format!("pong-{}{sec}", shape.name()), server, d)?;
        let mut client = vec![s("ping-client"), s("--domain"), d.to_string()];
        client.extend(how);
        client.extend([s("--n"), self.args.pings.to_string()]);
        let mut client = self.own(&client)?;
        self.security(&mut client, secure)?;
        let name = format!("ping-{}{sec}", shape.name());
        let mut client = self.spawn(&name, client, d)?;
        // Start-up, matching and the pings at 5 ms each are far less.
        let limit = Duration::from_secs(30) + Duration::from_millis(5) * self.args.pings as u32;
        let Ok(st) = exited(&mut client, limit) else {
            eprintln!("{} did not finish within {limit:?}: run again", client.name);
            self.hung.push(client.name.clone());
            return Ok(None);
        };
        let r = result_line(&self.work, self.run_no, &name)?;
        if !st.success() {
            bail!("{} failed: {st}", client.name);
        }
        let _ = exited(&mut server, Duration::from_secs(3))
            .or_else(|_| interrupted(&mut server, Duration::from_secs(3)));
        let want = secure.then_some("/kohonav/bench_ping");
        if r["enclave"].as_str() != want {
            bail!(
                "{}: enclave {} where {want:?} was wanted",
                client.name,
                r["enclave"]
            );
        }
        let mut r = r;
        r["busy_before"] = json!(busy);
        Ok(Some(r))
    }
}

/// (iii): the median of the 1-reply ping-pong runs' median RTTs, printed and into `report`.
pub(super) fn report_rtt(rtt_runs: &[Value], report: &mut Value) -> f64 {
    let rtt_meds: Vec<f64> = rtt_runs
        .iter()
        .filter_map(|r| r["median_us"].as_f64())
        .collect();
    let rtt = median(&rtt_meds);
    let rtt_p99 = median(
        &rtt_runs
            .iter()
            .filter_map(|r| r["p99_us"].as_f64())
            .collect::<Vec<_>>(),
    );
    println!(
        "\n(iii) ping-pong, Rust <-> Rust, one Move out and one SensorReading back: RTT median {} (runs {}), p99 {}",
        us(rtt),
        join(&rtt_meds, 0),
        us(rtt_p99)
    );
    report["pingpong_rtt_us"] = json!({"median": rtt, "runs": rtt_meds, "p99": rtt_p99});
    rtt
}

/// The step exchange (a step's messages, no work): the median of its runs' median RTTs.
pub(super) fn report_step_exchange(runs: &[Value], report: &mut Value) -> f64 {
    let meds: Vec<f64> = runs
        .iter()
        .filter_map(|r| r["median_us"].as_f64())
        .collect();
    let floor = median(&meds);
    println!(
        "      a step's exchange with no work in it (outcome, three readings and the pose out on the protocol's topics, one move back): RTT median {} (runs {})",
        us(floor),
        join(&meds, 0)
    );
    report["step_exchange_us"] = json!({"median": floor, "runs": meds});
    floor
}

/// The fan-out breakdown: what each extra message of an exchange costs.
pub(super) fn fan_out(b: &mut Bench, rtt: f64, report: &mut Value) -> Result<()> {
    let mut fan_medians = BTreeMap::new();
    fan_medians.insert(1usize, rtt);
    for fan in 2..=b.args.max_fan.max(1) {
        let mut med = Vec::new();
        for _ in 0..b.args.reps.clamp(1, 3) {
            med.push(
                b.pingpong(Shape::Fan(fan), false)?["median_us"]
                    .as_f64()
                    .unwrap_or(f64::NAN),
            );
        }
        let m = median(&med);
        println!(
            "      1 request -> {fan} replies: RTT median {} (runs {})",
            us(m),
            join(&med, 0)
        );
        fan_medians.insert(fan, m);
    }
    if fan_medians.len() >= 2 {
        let (xs, ys): (Vec<f64>, Vec<f64>) =
            fan_medians.iter().map(|(f, m)| (*f as f64, *m)).unzip();
        let slope = ols_slope(&xs, &ys);
        println!(
            "      each extra message per exchange: about {} (least-squares slope over 1..{} replies)",
            us(slope),
            b.args.max_fan,
        );
        report["fan_out_us"] = json!(fan_medians);
        report["extra_message_us"] = json!(slope);
    }
    Ok(())
}

pub(super) fn ols_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let num: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    num / den
}
