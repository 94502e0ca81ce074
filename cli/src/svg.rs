//! What kohonav's SVG pictures share: the page start and text escaping.

use std::fmt::Write;

/// The start of a `width` × `height` SVG page: the root element (sans-serif, 12 px), a white
/// background, and `title` centred at height `title_y` in 14 px. Close it with `</svg>`.
pub(crate) fn page_start(width: f64, height: f64, title_y: f64, title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="{width}" height="{height}" fill="white"/>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{title_y}" text-anchor="middle" font-size="14">{}</text>"#,
        width / 2.0,
        escape(title)
    );
    s
}

/// `text` with `&`, `<` and `>` escaped for SVG text content.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
