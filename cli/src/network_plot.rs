//! The Kohonen network drawn like the paper's Figures 2–4: the neuron chain in the sensor cube,
//! shown as three orthogonal projections, each neuron coloured by its state value (or its
//! activity), with a tick toward its preferred move (left, ahead or right).

use std::fmt::Write;

use learners::KohonenLearner;

use crate::svg;

/// What colours the neurons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colouring {
    /// State value V_i: blue −1, white 0, red +1 (Figure 4).
    Value,
    /// State activity a_i: white 0 to black 1 (Figure 3).
    Activity,
}

const PANEL: f64 = 300.0;
const GAP: f64 = 40.0;
const TOP: f64 = 50.0;

fn value_colour(v: f32) -> String {
    let v = v.clamp(-1.0, 1.0);
    let (r, g, b) = if v >= 0.0 {
        (255.0, 255.0 * (1.0 - v), 255.0 * (1.0 - v))
    } else {
        (255.0 * (1.0 + v), 255.0 * (1.0 + v), 255.0)
    };
    format!("rgb({:.0},{:.0},{:.0})", r, g, b)
}

fn activity_colour(a: f32) -> String {
    let g = 255.0 * (1.0 - a.clamp(0.0, 1.0));
    format!("rgb({g:.0},{g:.0},{g:.0})")
}

/// SVG of `net`. `title` goes on top (e.g. the state file's name and step count).
pub fn network_svg(net: &KohonenLearner, colouring: Colouring, title: &str) -> String {
    let n = net.neurons();
    let panels = [
        ("L", 0usize, "A", 1usize),
        ("R", 2, "A", 1),
        ("L", 0, "R", 2),
    ];
    let width = 3.0 * PANEL + 4.0 * GAP;
    let height = PANEL + TOP + 70.0;
    let mut s = svg::page_start(width, height, 24.0, title);
    let values = net.state_values();
    let activity = &net.activities()[..n];
    for (p, &(xn, xi, yn, yi)) in panels.iter().enumerate() {
        let ox = GAP + p as f64 * (PANEL + GAP);
        let px = |v: f32| ox + (f64::from(v) + 1.0) / 2.0 * PANEL;
        let py = |v: f32| TOP + (1.0 - f64::from(v)) / 2.0 * PANEL;
        let _ = writeln!(s, r#"<g class="panel" id="panel-{xn}{yn}">"#);
        let _ = writeln!(
            s,
            r##"<rect x="{ox}" y="{TOP}" width="{PANEL}" height="{PANEL}" fill="none" stroke="#888"/>"##
        );
        // Axes through the origin: the cube's sub-cubes meet there.
        let _ = writeln!(
            s,
            r##"<line x1="{ox}" x2="{}" y1="{y0}" y2="{y0}" stroke="#ddd"/><line x1="{x0}" x2="{x0}" y1="{TOP}" y2="{}" stroke="#ddd"/>"##,
            ox + PANEL,
            TOP + PANEL,
            y0 = py(0.0),
            x0 = px(0.0)
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{xn} →</text>"#,
            ox + PANEL / 2.0,
            TOP + PANEL + 18.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{yn} ↑</text>"#,
            ox - 4.0,
            TOP + 12.0
        );
        let pts: Vec<String> = (0..n)
            .map(|i| {
                let w = net.weight(i);
                format!("{:.1},{:.1}", px(w[xi]), py(w[yi]))
            })
            .collect();
        let _ = writeln!(
            s,
            r##"<polyline class="chain" fill="none" stroke="#999" stroke-width="0.8" points="{}"/>"##,
            pts.join(" ")
        );
        for i in 0..n {
            let w = net.weight(i);
            let (cx, cy) = (px(w[xi]), py(w[yi]));
            let mv = net.move_values(i);
            let best = (0..3).max_by(|&a, &b| mv[a].total_cmp(&mv[b])).unwrap_or(1);
            // Left, ahead, right as a tick to the left, up, right of the neuron.
            let (dx, dy) = [(-6.0, 0.0), (0.0, -6.0), (6.0, 0.0)][best];
            let _ = writeln!(
                s,
                r#"<line class="move" x1="{cx:.1}" y1="{cy:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="1"/>"#,
                cx + dx,
                cy + dy
            );
            let fill = match colouring {
                Colouring::Value => value_colour(values[i]),
                Colouring::Activity => activity_colour(activity[i]),
            };
            let _ = writeln!(
                s,
                r#"<circle class="neuron" cx="{cx:.1}" cy="{cy:.1}" r="2.6" fill="{fill}" stroke="black" stroke-width="0.4"/>"#
            );
        }
        s.push_str("</g>\n");
    }
    let legend = match colouring {
        Colouring::Value => {
            "colour: state value V_i (blue −1, white 0, red +1); tick: preferred move (left, ahead = up, right)"
        }
        Colouring::Activity => {
            "colour: state activity a_i (white 0, black 1); tick: preferred move (left, ahead = up, right)"
        }
    };
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{legend}</text>"#,
        width / 2.0,
        height - 14.0
    );
    s.push_str("</svg>\n");
    s
}
