//! A small YAML emitter in the block style yaml-cpp writes (what rosbag2 uses for
//! `metadata.yaml` and for the `offered_qos_profiles` MCAP channel metadata):
//!
//! ```yaml
//! key: value
//! map:
//!   inner: 1
//! seq:
//!   - a: 1
//!     b: 2
//! empty_seq: []
//! ```
//!
//! Strings are written plain when that is unambiguous and double-quoted otherwise (the empty
//! string as `""`, and anything YAML would read as a number, bool or null, so every reader
//! gets a string back).

use std::fmt::Write;

#[derive(Clone, Debug, PartialEq)]
pub enum Yaml {
    Str(String),
    Int(i128),
    Bool(bool),
    Null,
    Map(Vec<(String, Yaml)>),
    Seq(Vec<Yaml>),
}

impl Yaml {
    pub fn str(s: impl Into<String>) -> Yaml {
        Yaml::Str(s.into())
    }

    pub fn int(v: impl Into<i128>) -> Yaml {
        Yaml::Int(v.into())
    }

    pub fn map<K: Into<String>>(entries: impl IntoIterator<Item = (K, Yaml)>) -> Yaml {
        Yaml::Map(entries.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }

    /// The document text, ending in a newline unless `trailing_newline` is false (yaml-cpp's
    /// `YAML::Dump` has none, its stream output to a file has one).
    pub fn to_text(&self, trailing_newline: bool) -> String {
        let mut out = String::new();
        match self {
            Yaml::Map(entries) if !entries.is_empty() => emit_map(entries, 0, &mut out),
            Yaml::Seq(items) if !items.is_empty() => emit_seq(items, 0, &mut out),
            scalar => {
                out.push_str(&inline(scalar));
                out.push('\n');
            }
        }
        if !trailing_newline {
            out.pop();
        }
        out
    }
}

/// Scalars and empty collections on one line.
fn inline(v: &Yaml) -> String {
    match v {
        Yaml::Str(s) => quote(s),
        Yaml::Int(i) => i.to_string(),
        Yaml::Bool(b) => b.to_string(),
        Yaml::Null => "~".into(),
        Yaml::Map(m) if m.is_empty() => "{}".into(),
        Yaml::Seq(s) if s.is_empty() => "[]".into(),
        _ => unreachable!("collections are emitted in block style"),
    }
}

fn is_block(v: &Yaml) -> bool {
    match v {
        Yaml::Map(m) => !m.is_empty(),
        Yaml::Seq(s) => !s.is_empty(),
        _ => false,
    }
}

fn emit_map(entries: &[(String, Yaml)], indent: usize, out: &mut String) {
    for (i, (k, v)) in entries.iter().enumerate() {
        // The first key of a map that is a sequence item follows the "- " on its line.
        if !(i == 0 && out.ends_with("- ")) {
            push_indent(indent, out);
        }
        out.push_str(&quote(k));
        out.push(':');
        emit_value(v, indent, out);
    }
}

fn emit_value(v: &Yaml, indent: usize, out: &mut String) {
    if is_block(v) {
        out.push('\n');
        match v {
            Yaml::Map(m) => emit_map(m, indent + 2, out),
            Yaml::Seq(s) => emit_seq(s, indent + 2, out),
            _ => unreachable!(),
        }
    } else {
        out.push(' ');
        out.push_str(&inline(v));
        out.push('\n');
    }
}

fn emit_seq(items: &[Yaml], indent: usize, out: &mut String) {
    for item in items {
        push_indent(indent, out);
        out.push_str("- ");
        match item {
            Yaml::Map(m) if !m.is_empty() => emit_map(m, indent + 2, out),
            Yaml::Seq(s) if !s.is_empty() => {
                out.push('\n');
                emit_seq(s, indent + 2, out);
            }
            scalar => {
                out.push_str(&inline(scalar));
                out.push('\n');
            }
        }
    }
}

fn push_indent(n: usize, out: &mut String) {
    out.extend(std::iter::repeat_n(' ', n));
}

/// Plain if safe, else a double-quoted YAML string.
fn quote(s: &str) -> String {
    if plain_ok(s) {
        return s.to_owned();
    }
    let mut q = String::with_capacity(s.len() + 2);
    q.push('"');
    for c in s.chars() {
        match c {
            '"' => q.push_str("\\\""),
            '\\' => q.push_str("\\\\"),
            '\n' => q.push_str("\\n"),
            '\t' => q.push_str("\\t"),
            '\r' => q.push_str("\\r"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                let _ = write!(q, "\\x{:02x}", c as u32);
            }
            c => q.push(c),
        }
    }
    q.push('"');
    q
}

fn plain_ok(s: &str) -> bool {
    let Some(first) = s.chars().next() else {
        return false;
    };
    if !(first.is_ascii_alphabetic() || first == '/' || first == '_') {
        return false;
    }
    if !s
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '.' | '-' | '+'))
    {
        return false;
    }
    // Words YAML 1.1 / 1.2 readers turn into bools or null.
    !matches!(
        s.to_ascii_lowercase().as_str(),
        "true" | "false" | "yes" | "no" | "on" | "off" | "y" | "n" | "null" | "nan" | "inf"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_style_like_yaml_cpp() {
        let doc = Yaml::map([(
            "top",
            Yaml::map([
                ("version", Yaml::int(9)),
                ("empty", Yaml::str("")),
                ("files", Yaml::Seq(vec![Yaml::str("a_0.mcap")])),
                (
                    "topics",
                    Yaml::Seq(vec![Yaml::map([
                        (
                            "topic_metadata",
                            Yaml::map([("name", Yaml::str("/robot/pose"))]),
                        ),
                        ("message_count", Yaml::int(3)),
                    ])]),
                ),
                ("none", Yaml::Seq(vec![])),
                ("num", Yaml::str("0")),
                ("flag", Yaml::Bool(false)),
            ]),
        )]);
        let text = doc.to_text(true);
        assert_eq!(
            text,
            "top:\n  version: 9\n  empty: \"\"\n  files:\n    - a_0.mcap\n  topics:\n    - topic_metadata:\n        name: /robot/pose\n      message_count: 3\n  none: []\n  num: \"0\"\n  flag: false\n"
        );
        let seq = Yaml::Seq(vec![Yaml::map([
            ("a", Yaml::int(1)),
            ("b", Yaml::map([("c", Yaml::int(2))])),
        ])]);
        assert_eq!(seq.to_text(false), "- a: 1\n  b:\n    c: 2");
        assert_eq!(Yaml::Seq(vec![]).to_text(false), "[]");
    }

    #[test]
    fn quoting() {
        assert_eq!(quote("kilted"), "kilted");
        assert_eq!(quote("yes"), "\"yes\"");
        assert_eq!(quote("12"), "\"12\"");
        assert_eq!(quote("a: b"), "\"a: b\"");
        assert_eq!(quote("x\"\n"), "\"x\\\"\\n\"");
    }
}
