//! Text (like the paper's Figure 1) and SVG pictures of a world.

use std::fmt::Write;

use crate::{Cell, World};

/// Pixels per cell in the SVG rendering.
const CELL_PX: u32 = 12;

impl World {
    /// One line per row: `#` wall, `o` target, `.` free, each robot as an arrow of its
    /// heading. [`World::from_text`] reads a one-robot world back.
    pub fn render_text(&self) -> String {
        let mut out = String::with_capacity(self.cells().len() * 2);
        for y in 0..self.height() {
            for x in 0..self.width() {
                let robot = self.robots().iter().find(|r| (r.x, r.y) == (x, y));
                let ch = if let Some(robot) = robot {
                    robot.heading.arrow()
                } else {
                    match self.cell(x, y) {
                        Cell::Free => '.',
                        Cell::Wall => '#',
                        Cell::Target => 'o',
                    }
                };
                out.push(ch);
            }
            out.push('\n');
        }
        out
    }

    /// A standalone SVG: walls black, targets grey circles, each robot a triangle with its
    /// three lines of sight drawn to the first object each one sees.
    pub fn render_svg(&self) -> String {
        let (w, h) = (self.width() * CELL_PX, self.height() * CELL_PX);
        let mut svg = String::new();
        let _ = writeln!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#
        );
        let _ = writeln!(
            svg,
            r#"<rect class="background" width="{w}" height="{h}" fill="white" stroke="black"/>"#
        );
        let c = CELL_PX as f64;
        for y in 0..self.height() {
            for x in 0..self.width() {
                let (px, py) = (f64::from(x) * c, f64::from(y) * c);
                match self.cell(x, y) {
                    Cell::Wall => {
                        let _ = writeln!(
                            svg,
                            r#"<rect class="wall" x="{px}" y="{py}" width="{c}" height="{c}" fill="black"/>"#
                        );
                    }
                    Cell::Target => {
                        let r = c * 0.4;
                        let _ = writeln!(
                            svg,
                            r#"<circle class="target" cx="{}" cy="{}" r="{r}" fill="grey"/>"#,
                            px + c / 2.0,
                            py + c / 2.0
                        );
                    }
                    Cell::Free => {}
                }
            }
        }
        for (k, &robot) in self.robots().iter().enumerate() {
            let (cx, cy) = (
                f64::from(robot.x) * c + c / 2.0,
                f64::from(robot.y) * c + c / 2.0,
            );
            for heading in [robot.heading.left(), robot.heading, robot.heading.right()] {
                let reading = self.look_of(k, heading);
                let cells = if reading.distance.is_nan() {
                    f64::from(self.sensor_range())
                } else {
                    f64::from(reading.distance) + 1.0
                };
                let (dx, dy) = heading.delta();
                // Drawn unwrapped: a line that leaves the picture continues on the opposite edge.
                let _ = writeln!(
                    svg,
                    r#"<line class="sight" x1="{cx}" y1="{cy}" x2="{}" y2="{}" stroke="red" stroke-width="1" stroke-dasharray="3,2"/>"#,
                    cx + f64::from(dx) * cells * c,
                    cy + f64::from(dy) * cells * c
                );
            }
            // Triangle pointing along the heading (SVG y grows downwards, like the grid's).
            let yaw = robot.heading.yaw();
            let point =
                |angle: f64, radius: f64| (cx + radius * angle.cos(), cy - radius * angle.sin());
            let tip = point(yaw, c * 0.6);
            let l = point(yaw + 2.5, c * 0.5);
            let r = point(yaw - 2.5, c * 0.5);
            let _ = writeln!(
                svg,
                r#"<polygon class="robot" points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="blue"/>"#,
                tip.0, tip.1, l.0, l.1, r.0, r.1
            );
        }
        svg.push_str("</svg>\n");
        svg
    }
}
