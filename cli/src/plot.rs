//! Figure 5 as SVG: steps per target for each policy on a log axis, with the paper's segment
//! means marked as dashed bars over their targets.

use std::fmt::Write;

use learners::PolicyKind;

use crate::experiment::PolicyOutcome;
use crate::paper::{SEGMENTS, paper_segments};
use crate::svg;

const W: f64 = 760.0;
const H: f64 = 460.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 180.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 50.0;

pub(crate) fn colour(kind: PolicyKind) -> &'static str {
    match kind {
        PolicyKind::Kohonen => "#1f77b4",
        PolicyKind::Lion => "#d62728",
        PolicyKind::Fixed => "#2ca02c",
        PolicyKind::KohonenDither => "#9467bd",
        PolicyKind::KohonenGate => "#ff7f0e",
        PolicyKind::Kohonen2d => "#8c564b",
        PolicyKind::Rules => "#e377c2",
    }
}

pub fn figure5_svg(outcomes: &[PolicyOutcome], runs: u32, seed: u64) -> String {
    let targets = outcomes
        .iter()
        .map(|o| o.summary.mean_steps_per_target.len())
        .max()
        .unwrap_or(40)
        .max(2);
    // Log axis spanning every plotted value and the paper's numbers, in whole decades.
    let mut lo = f64::INFINITY;
    let mut hi: f64 = 1.0;
    for o in outcomes {
        for &v in o
            .summary
            .mean_steps_per_target
            .iter()
            .filter(|v| v.is_finite() && **v > 0.0)
        {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        for v in paper_segments(o.kind) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let (dlo, dhi) = (
        lo.min(hi).log10().floor(),
        hi.log10().ceil().max(lo.log10().floor() + 1.0),
    );
    let x = |t: f64| LEFT + (t - 1.0) / (targets as f64 - 1.0) * (W - LEFT - RIGHT);
    let y = |v: f64| TOP + (dhi - v.log10()) / (dhi - dlo) * (H - TOP - BOTTOM);
    let title = format!(
        "Steps per target (mean of {runs} runs, seed {seed}); dashed: the paper's segment means"
    );
    let mut s = svg::page_start(W, H, 22.0, &title);
    // Axes, decade grid lines and labels.
    let _ = writeln!(
        s,
        r#"<g class="axes" stroke="black" fill="none"><path d="M{LEFT},{TOP} V{} H{}"/></g>"#,
        H - BOTTOM,
        W - RIGHT
    );
    let mut d = dlo;
    while d <= dhi + 1e-9 {
        let v = 10f64.powf(d);
        let _ = writeln!(
            s,
            r##"<line x1="{LEFT}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{v}</text>"##,
            W - RIGHT,
            LEFT - 6.0,
            y(v) + 4.0,
            y = y(v)
        );
        d += 1.0;
    }
    for t in [1, 5, 10, 15, 20, 25, 30, 35, 40]
        .into_iter()
        .filter(|&t| t <= targets)
    {
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{t}</text>"#,
            x(t as f64),
            H - BOTTOM + 18.0
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">target</text>"#,
        (LEFT + W - RIGHT) / 2.0,
        H - 12.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(18,{}) rotate(-90)" text-anchor="middle">steps (log scale)</text>"#,
        (TOP + H - BOTTOM) / 2.0
    );
    for (row, o) in outcomes.iter().enumerate() {
        let c = colour(o.kind);
        let pts: Vec<String> = o
            .summary
            .mean_steps_per_target
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite() && **v > 0.0)
            .map(|(k, &v)| format!("{:.1},{:.1}", x(k as f64 + 1.0), y(v)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline class="policy {}" fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
            o.kind.name(),
            pts.join(" ")
        );
        for (seg, v) in SEGMENTS
            .iter()
            .zip(paper_segments(o.kind))
            // Each of the paper's curves once: a variant's is its base learner's.
            .filter(|_| o.kind.in_paper())
        {
            if seg.key == "all_40" {
                continue;
            }
            let (a, b) = (seg.targets.0 as f64, seg.targets.1 as f64);
            let (xa, xb) = if a == b {
                (x(a) - 6.0, x(b) + 6.0)
            } else {
                (x(a), x(b))
            };
            let _ = writeln!(
                s,
                r#"<line class="paper {}" x1="{xa:.1}" x2="{xb:.1}" y1="{yv:.1}" y2="{yv:.1}" stroke="{c}" stroke-width="2" stroke-dasharray="6,4"/>"#,
                o.kind.name(),
                yv = y(v)
            );
        }
        let ly = TOP + 20.0 + 22.0 * row as f64;
        let lx = W - RIGHT + 14.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" x2="{}" y1="{ly}" y2="{ly}" stroke="{c}" stroke-width="2"/><text x="{}" y="{}">{}</text>"#,
            lx + 20.0,
            lx + 26.0,
            ly + 4.0,
            o.kind.label().replace(['(', ')'], "")
        );
    }
    s.push_str("</svg>\n");
    s
}
