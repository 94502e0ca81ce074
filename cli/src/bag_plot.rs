//! `kohonav bag plot`: the recorded world with the robot's trajectory, captures and collisions
//! marked, and the steps per target beneath.

use std::collections::BTreeMap;
use std::fmt::Write;

use kohonav_msgs::{Outcome, decode};

use crate::bag::{Bag, map, steps_per_target, trajectory};
use crate::svg;
use kohonav_protocol::topics;

const CELL: f64 = 12.0;
const BARS_H: f64 = 140.0;

pub fn bag_svg(bag: &Bag, title: &str) -> anyhow::Result<String> {
    let (w, h, walls) = map(bag).ok_or_else(|| {
        anyhow::anyhow!(
            "{} has no {} to draw on",
            bag.mcap_path.display(),
            topics::MAP.path
        )
    })?;
    let outcomes: BTreeMap<u64, Outcome> = bag
        .on(topics::OUTCOME.path)
        .filter_map(|r| decode::<Outcome>(&r.data).ok())
        .map(|o| (o.step, o))
        .collect();
    let path = trajectory(bag, h);
    let per_target = steps_per_target(&outcomes);
    let (mw, mh) = (f64::from(w) * CELL, f64::from(h) * CELL);
    let width = mw.max(400.0) + 40.0;
    let height = 40.0 + mh + 30.0 + BARS_H + 30.0;
    let mut s = svg::page_start(width, height, 24.0, title);
    let (ox, oy) = (20.0, 40.0);
    let _ = writeln!(
        s,
        r#"<g class="map"><rect x="{ox}" y="{oy}" width="{mw}" height="{mh}" fill="none" stroke="black"/>"#
    );
    for (y, row) in walls.iter().enumerate() {
        for (x, &wall) in row.iter().enumerate() {
            if wall {
                let _ = writeln!(
                    s,
                    r#"<rect class="wall" x="{}" y="{}" width="{CELL}" height="{CELL}" fill="black"/>"#,
                    ox + x as f64 * CELL,
                    oy + y as f64 * CELL
                );
            }
        }
    }
    s.push_str("</g>\n");
    let centre = |(x, y): (i64, i64)| (ox + (x as f64 + 0.5) * CELL, oy + (y as f64 + 0.5) * CELL);
    // One path for the whole trajectory; a step across an edge of the torus starts a new piece.
    let mut d = String::new();
    let mut last: Option<(i64, i64)> = None;
    for &p in &path {
        let (cx, cy) = centre(p);
        let joined = last.is_some_and(|q| (p.0 - q.0).abs() <= 1 && (p.1 - q.1).abs() <= 1);
        let _ = write!(d, "{}{cx:.1},{cy:.1} ", if joined { "L" } else { "M" });
        last = Some(p);
    }
    let _ = writeln!(
        s,
        r##"<path class="trajectory" d="{}" fill="none" stroke="#1f77b4" stroke-width="1.2" stroke-opacity="0.6"/>"##,
        d.trim_end()
    );
    // The pose published with step k+1 is where move k left the robot.
    for (&step, o) in &outcomes {
        let Some(&p) = path.get(step as usize + 1).or(path.last()) else {
            continue;
        };
        let (cx, cy) = centre(p);
        match o.result {
            Outcome::CAPTURE => {
                let _ = writeln!(
                    s,
                    r##"<circle class="capture" cx="{cx:.1}" cy="{cy:.1}" r="4" fill="#2ca02c" stroke="black" stroke-width="0.5"/>"##
                );
            }
            Outcome::COLLISION => {
                let _ = writeln!(
                    s,
                    r##"<path class="collision" d="M{:.1},{:.1} l6,6 m0,-6 l-6,6" stroke="#d62728" stroke-width="1.5"/>"##,
                    cx - 3.0,
                    cy - 3.0
                );
            }
            _ => {}
        }
    }
    // Steps per target beneath, as bars on a log scale.
    let by = oy + mh + 30.0;
    let _ = writeln!(
        s,
        r#"<g class="steps-per-target"><text x="{ox}" y="{}">steps per target (log scale; {} targets)</text>"#,
        by - 8.0,
        per_target.len()
    );
    let max = per_target.iter().copied().max().unwrap_or(1).max(2) as f64;
    let bw = (mw / per_target.len().max(1) as f64).min(24.0);
    for (k, &n) in per_target.iter().enumerate() {
        let bh = (n.max(1) as f64).ln() / max.ln() * BARS_H;
        let _ = writeln!(
            s,
            r##"<rect class="bar" x="{:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="#888"><title>target {}: {n} steps</title></rect>"##,
            ox + k as f64 * bw,
            by + BARS_H - bh,
            bw * 0.8,
            k + 1
        );
    }
    s.push_str("</g>\n</svg>\n");
    Ok(s)
}
