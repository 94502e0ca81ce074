//! One rule, the rule set, and the rules file (docs/rules/README.md): its text, the parser
//! that reads it back (naming the line of any error), and the checks both share.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use sim_world::{Move, SENSOR_NAMES};

use super::{Cond, Term};
use crate::{Error, Result};

/// First word of a rules file, followed by [`VERSION`].
pub const MAGIC: &str = "kohonav-rules";
pub const VERSION: u32 = 1;

/// One rule: what each sensor reads (left, ahead, right), the move it prefers, all three move
/// probabilities, and its support.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rule {
    pub when: [Cond; 3],
    /// The most probable move.
    pub prefers: Move,
    /// P(LEFT), P(AHEAD), P(RIGHT) in thousandths; they sum to 1000.
    pub permille: [u16; 3],
    /// Neurons behind the rule.
    pub neurons: u32,
    /// Their share of the network's wins, in tenths of a percent.
    pub wins_permille: u32,
}

impl Rule {
    /// The move probabilities as fractions.
    pub fn probabilities(&self) -> [f32; 3] {
        self.permille.map(|p| f32::from(p) / 1000.0)
    }

    /// The rule's sensor clauses, e.g. `wall left near and target ahead far`; `any` for none.
    pub fn antecedent(&self) -> String {
        let clauses: Vec<String> = self
            .when
            .iter()
            .zip(SENSOR_NAMES)
            .filter_map(|(c, sensor)| {
                c.words().map(|(class, distance)| match distance {
                    Some(d) => format!("{class} {sensor} {d}"),
                    None => format!("{class} {sensor}"),
                })
            })
            .collect();
        if clauses.is_empty() {
            "any".into()
        } else {
            clauses.join(" and ")
        }
    }

    /// Everything after the antecedent: `-> AHEAD (0.990, 41 neurons, 12.3% of wins; LEFT
    /// 0.005, RIGHT 0.005)`.
    fn consequent(&self) -> String {
        let others: Vec<String> = Move::ALL
            .into_iter()
            .filter(|&m| m != self.prefers)
            .map(|m| format!("{} {}", move_word(m), fixed3(self.permille[m.index()])))
            .collect();
        format!(
            "-> {} ({}, {} {}, {}.{}% of wins; {})",
            move_word(self.prefers),
            fixed3(self.permille[self.prefers.index()]),
            self.neurons,
            if self.neurons == 1 {
                "neuron"
            } else {
                "neurons"
            },
            self.wins_permille / 10,
            self.wins_permille % 10,
            others.join(", ")
        )
    }

    /// The rule as one line of a rules file.
    pub fn text(&self) -> String {
        format!("{} {}", self.antecedent(), self.consequent())
    }

    fn check(&self) -> std::result::Result<(), String> {
        let sum: u32 = self.permille.iter().map(|&p| u32::from(p)).sum();
        if sum != 1000 {
            return Err(format!(
                "the move probabilities sum to {}, not 1",
                fixed3_u32(sum)
            ));
        }
        let top = *self.permille.iter().max().expect("three");
        if self.permille[self.prefers.index()] != top {
            return Err(format!(
                "{} is not the most probable move",
                move_word(self.prefers)
            ));
        }
        if self.wins_permille > 1000 {
            return Err("a share of wins above 100%".into());
        }
        Ok(())
    }
}

fn move_word(m: Move) -> &'static str {
    match m {
        Move::Left => "LEFT",
        Move::Ahead => "AHEAD",
        Move::Right => "RIGHT",
    }
}

fn fixed3(p: u16) -> String {
    fixed3_u32(u32::from(p))
}

fn fixed3_u32(p: u32) -> String {
    format!("{}.{:03}", p / 1000, p % 1000)
}
/// A list of rules and the `otherwise` rule that takes what they leave.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RuleSet {
    /// Where the rules came from (one line; empty if unknown).
    pub source: String,
    pub rules: Vec<Rule>,
    /// Fires with whatever membership the rules leave; its `when` names no sensor.
    pub otherwise: Rule,
}

/// Fixed lines written after the header; a parser skips them as comments.
const EXPLANATION: &str = "\
# Rules read from a trained Kohonen network (kohonav network rules; docs/rules/README.md).
# Terms per sensor (left, ahead, right), fuzzy on the scaled reading s = +-exp(-d/15): empty,
# or wall / target near (d = 0), mid (d = 5), far (d >= 15), or at any distance ('wall left').
# A sensor a rule does not name may read anything. A rule fires with the product of its terms'
# memberships; otherwise takes what the rules leave. Each rule: -> the move it prefers (its
# probability, the neurons behind the rule, their share of the network's wins; the others').
";

impl RuleSet {
    /// Checks what a parser checks, for a rule set that came another way (a state file).
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Error::InvalidRules(m);
        if self.source.contains(['\n', '\r']) {
            return Err(bad("the source is more than one line".into()));
        }
        for (i, r) in self.rules.iter().enumerate() {
            r.check().map_err(|e| bad(format!("rule {}: {e}", i + 1)))?;
            if self.rules[..i].iter().any(|q| q.when == r.when) {
                return Err(bad(format!("rule {}: {} twice", i + 1, r.antecedent())));
            }
        }
        if self.otherwise.when != [Cond::Any; 3] {
            return Err(bad("the otherwise rule names a sensor".into()));
        }
        self.otherwise
            .check()
            .map_err(|e| bad(format!("otherwise: {e}")))
    }

    /// The rules file: header, explanation, `from:` line (if any source), rules, otherwise.
    pub fn to_text(&self) -> String {
        let mut s = format!("{MAGIC} {VERSION}\n{EXPLANATION}");
        if !self.source.is_empty() {
            let _ = writeln!(s, "from: {}", self.source);
        }
        for r in &self.rules {
            let _ = writeln!(s, "{}", r.text());
        }
        let _ = writeln!(s, "otherwise {}", self.otherwise.consequent());
        s
    }

    /// Parses a rules file. Blank lines and lines starting with `#` are skipped; any error
    /// names its line.
    pub fn parse(text: &str) -> Result<RuleSet> {
        let err = |line: usize, message: String| Error::RulesFile { line, message };
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
        let header = format!("{MAGIC} {VERSION}");
        match lines.next() {
            Some((_, l)) if l == header => {}
            Some((_, l)) if l.starts_with(MAGIC) => {
                return Err(err(
                    1,
                    format!("unsupported version {l:?} (this build reads {header:?})"),
                ));
            }
            _ => {
                return Err(err(
                    1,
                    format!("not a kohonav rules file (the first line must be {header:?})"),
                ));
            }
        }
        let mut source: Option<String> = None;
        let mut rules: Vec<(usize, Rule)> = Vec::new();
        let mut otherwise: Option<(usize, Rule)> = None;
        let mut last = 1;
        for (n, line) in lines {
            last = n;
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(rest) = line.strip_prefix("from:") {
                if source.is_some() {
                    return Err(err(n, "a second 'from:' line".into()));
                }
                source = Some(rest.trim().to_string());
                continue;
            }
            let (lhs, rhs) = line.split_once("->").ok_or_else(|| {
                err(
                    n,
                    "expected 'TERMS -> MOVE (...)', 'otherwise -> MOVE (...)' or 'from: ...'"
                        .into(),
                )
            })?;
            let lhs = lhs.trim();
            let is_otherwise = lhs == "otherwise";
            let when = if is_otherwise {
                [Cond::Any; 3]
            } else {
                parse_antecedent(lhs).map_err(|m| err(n, m))?
            };
            let rule = parse_consequent(when, rhs.trim()).map_err(|m| err(n, m))?;
            rule.check().map_err(|m| err(n, m))?;
            if is_otherwise {
                if let Some((first, _)) = otherwise {
                    return Err(err(
                        n,
                        format!("a second otherwise rule (first on line {first})"),
                    ));
                }
                otherwise = Some((n, rule));
            } else {
                if let Some((first, _)) = rules.iter().find(|(_, r)| r.when == rule.when) {
                    return Err(err(
                        n,
                        format!("'{}' again (first on line {first})", rule.antecedent()),
                    ));
                }
                rules.push((n, rule));
            }
        }
        let Some((_, otherwise)) = otherwise else {
            return Err(err(last, "no otherwise rule in the file".into()));
        };
        Ok(RuleSet {
            source: source.unwrap_or_default(),
            rules: rules.into_iter().map(|(_, r)| r).collect(),
            otherwise,
        })
    }
}

fn parse_antecedent(text: &str) -> std::result::Result<[Cond; 3], String> {
    let mut when = [Cond::Any; 3];
    if text == "any" {
        return Ok(when);
    }
    for clause in text.split(" and ") {
        let words: Vec<&str> = clause.split_whitespace().collect();
        let (class, sensor, distance) = match words.as_slice() {
            [c, s] => (*c, *s, None),
            [c, s, d] => (*c, *s, Some(*d)),
            _ => {
                return Err(format!(
                    "'{clause}' is not a sensor term (e.g. 'empty left', 'wall ahead near', 'target right far')"
                ));
            }
        };
        let k = SENSOR_NAMES
            .iter()
            .position(|&s| s == sensor)
            .ok_or_else(|| {
                format!("unknown sensor '{sensor}' in '{clause}' (left, ahead or right)")
            })?;
        let cond = match (class, distance) {
            ("wall", None) => Cond::Wall,
            ("target", None) => Cond::Target,
            _ => Cond::Is(Term::from_words(class, distance).ok_or_else(|| {
                match (class, distance) {
                    ("empty", Some(_)) => format!("'{clause}': empty takes no distance"),
                    ("wall" | "target", Some(d)) => {
                        format!("unknown distance '{d}' in '{clause}' (near, mid or far)")
                    }
                    _ => format!("unknown term '{class}' in '{clause}' (empty, wall or target)"),
                }
            })?),
        };
        if when[k] != Cond::Any {
            return Err(format!("the {sensor} sensor is named twice"));
        }
        when[k] = cond;
    }
    Ok(when)
}

/// `MOVE (P, N neurons, W% of wins; MOVE P, MOVE P)`.
fn parse_consequent(when: [Cond; 3], text: &str) -> std::result::Result<Rule, String> {
    let shape = "expected 'MOVE (P, N neurons, W% of wins; MOVE P, MOVE P)'";
    let (mv, rest) = text.split_once(' ').ok_or(shape)?;
    let prefers = parse_move(mv)?;
    let inner = rest
        .trim()
        .strip_prefix('(')
        .and_then(|r| r.strip_suffix(')'))
        .ok_or(shape)?;
    let (support, others) = inner.split_once(';').ok_or(shape)?;
    let parts: Vec<&str> = support.split(',').map(str::trim).collect();
    let [p, neurons, wins] = parts.as_slice() else {
        return Err(shape.into());
    };
    let mut permille = [None; 3];
    permille[prefers.index()] = Some(parse_fixed(p, 3).ok_or_else(|| bad_number(p))?);
    let neurons = neurons
        .strip_suffix(" neurons")
        .or_else(|| neurons.strip_suffix(" neuron"))
        .and_then(|n| n.parse::<u32>().ok())
        .ok_or_else(|| format!("'{neurons}' is not a neuron count ('41 neurons')"))?;
    let wins_permille = wins
        .strip_suffix("% of wins")
        .and_then(|w| parse_fixed(w, 1))
        .ok_or_else(|| format!("'{wins}' is not a share of wins ('12.3% of wins')"))?;
    for other in others.split(',').map(str::trim) {
        let (m, p) = other
            .split_once(' ')
            .ok_or_else(|| format!("'{other}' is not 'MOVE P'"))?;
        let m = parse_move(m)?;
        if permille[m.index()].is_some() {
            return Err(format!("{} has two probabilities", move_word(m)));
        }
        permille[m.index()] = Some(parse_fixed(p.trim(), 3).ok_or_else(|| bad_number(p))?);
    }
    let [Some(l), Some(a), Some(r)] = permille else {
        return Err("every move needs a probability".into());
    };
    let permille = [l, a, r].map(|p| u16::try_from(p).unwrap_or(u16::MAX));
    Ok(Rule {
        when,
        prefers,
        permille,
        neurons,
        wins_permille,
    })
}

fn bad_number(p: &str) -> String {
    format!("'{p}' is not a probability with at most 3 decimals")
}

fn parse_move(word: &str) -> std::result::Result<Move, String> {
    Move::ALL
        .into_iter()
        .find(|&m| move_word(m) == word)
        .ok_or_else(|| format!("unknown move '{word}' (LEFT, AHEAD or RIGHT)"))
}

/// A non-negative decimal with at most `decimals` places, in units of `10^-decimals`.
fn parse_fixed(text: &str, decimals: u32) -> Option<u32> {
    let (whole, frac) = text.split_once('.').unwrap_or((text, ""));
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if whole.is_empty() || !digits(whole) || !digits(frac) || frac.len() > decimals as usize {
        return None;
    }
    let scale = 10u32.pow(decimals);
    let frac_units = if frac.is_empty() {
        0
    } else {
        frac.parse::<u32>().ok()? * 10u32.pow(decimals - frac.len() as u32)
    };
    whole
        .parse::<u32>()
        .ok()?
        .checked_mul(scale)?
        .checked_add(frac_units)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_numbers() {
        assert_eq!(parse_fixed("0.990", 3), Some(990));
        assert_eq!(parse_fixed("1", 3), Some(1000));
        assert_eq!(parse_fixed("0.5", 3), Some(500));
        assert_eq!(parse_fixed("12.3", 1), Some(123));
        assert_eq!(parse_fixed("0.1234", 3), None);
        assert_eq!(parse_fixed(".5", 3), None);
        assert_eq!(parse_fixed("-1", 3), None);
        assert_eq!(parse_fixed("1e3", 3), None);
    }
}
