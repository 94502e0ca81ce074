//! Rules read from a trained Kohonen network, and the policy that runs them (issue #10, item 5;
//! docs/rules/README.md).
//!
//! **Terms.** Each sensor's scaled reading `s` (the learner's own input, `scale_and_mask`) has a
//! membership in seven fuzzy terms: `empty`, and `wall` or `target` at `near`, `mid` or `far`.
//! With `u = |s| = exp(−d/15)` and the knots `u(5)`, `u(15)`, `u(38)` (distances d in cells),
//! the memberships are piecewise linear in `s` and sum to 1 (a Ruspini partition): `near` is 1 at
//! d = 0 and falls to 0 at d = 5, `mid` peaks at d = 5 and is 0 at d = 0 and d ≥ 15, `far` is 1
//! from d = 15 out to d = 38 (the faintest reading on the 40-torus), and `empty` is 1 at s = 0
//! and falls to 0 at d = 38. A real reading is crisp in its class (wall or target) and fuzzy
//! only in its distance; a neuron's weight between the classes is partly `empty`.
//!
//! **Extraction** ([`extract`]). Each neuron goes to its best-matching term per sensor; neurons
//! with the same term triple form a group, whose move probabilities are the mean of its neurons'
//! (from the learner's own rule, [`move_probabilities`]) weighted by their win frequencies (the
//! conscience's moving average of how often each was the closest neuron). Then, sensor by
//! sensor (left, right, ahead; first dropping distances, then whole sensors; repeated until
//! nothing changes), groups that differ only there merge into one rule that names the sensor's
//! class without a distance (`target ahead`) or does not name the sensor: if every member with
//! at least `min_support` of the wins or of the neurons prefers the same move and is within
//! `merge_tolerance` of the merged probabilities (smaller members are absorbed), and the merged
//! rule overlaps no other, so rules never overlap. A merged rule may so cover term combinations
//! no neuron had. What is still below `min_support` in both goes to the `otherwise` rule (no
//! rule covers its neurons). Wins alone would favour where the robot was at the end of its run
//! (the frequencies forget with β = 1/1024) and drop the target states of a long last search.
//!
//! **Policy** ([`RulesPolicy`]). A rule fires with the product of its named sensors'
//! memberships; the `otherwise` rule gets what is left, `max(0, 1 − Σ firing)`, so it alone
//! decides when no rule fires. The move probabilities are the firing-weighted mean of the rules',
//! and the move is drawn from them with one uniform draw per step, as the learner draws its own.
//! It does not learn.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Readings, SENSOR_NAMES, scale_and_mask};

use crate::kohonen::{move_probabilities, pick_move};
use crate::{Error, KohonenLearner, Policy, Result};

/// First word of a rules file, followed by [`VERSION`].
pub const MAGIC: &str = "kohonav-rules";
pub const VERSION: u32 = 1;

/// `exp(−5/15)`: the scaled reading at d = 5, where `mid` peaks.
pub const U_MID: f32 = 0.716_531_3;
/// `exp(−15/15)`: from d = 15 on a reading is `far`.
pub const U_FAR: f32 = 0.367_879_45;
/// `exp(−38/15)`: the faintest reading a sensor gives on the 40-torus; `empty` ends here.
pub const U_FAINTEST: f32 = 0.079_393_94;

/// One sensor's fuzzy term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    Empty,
    WallNear,
    WallMid,
    WallFar,
    TargetNear,
    TargetMid,
    TargetFar,
}

impl Term {
    /// In membership order (the index into [`memberships`]).
    pub const ALL: [Term; 7] = [
        Term::Empty,
        Term::WallNear,
        Term::WallMid,
        Term::WallFar,
        Term::TargetNear,
        Term::TargetMid,
        Term::TargetFar,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// `empty`, `wall` or `target`.
    pub fn class(self) -> &'static str {
        match self {
            Term::Empty => "empty",
            Term::WallNear | Term::WallMid | Term::WallFar => "wall",
            _ => "target",
        }
    }

    /// `near`, `mid` or `far`; none for `empty`.
    pub fn distance(self) -> Option<&'static str> {
        match self {
            Term::Empty => None,
            Term::WallNear | Term::TargetNear => Some("near"),
            Term::WallMid | Term::TargetMid => Some("mid"),
            Term::WallFar | Term::TargetFar => Some("far"),
        }
    }

    fn from_words(class: &str, distance: Option<&str>) -> Option<Term> {
        Term::ALL
            .into_iter()
            .find(|t| t.class() == class && t.distance() == distance)
    }
}

/// Membership of the scaled reading `s` in each term, in [`Term::ALL`] order; they sum to 1.
/// A non-finite `s` (never given by `scale_and_mask`) counts as empty.
pub fn memberships(s: f32) -> [f32; 7] {
    let mut m = [0.0; 7];
    if !s.is_finite() {
        m[0] = 1.0;
        return m;
    }
    let u = s.abs().min(1.0);
    let (near, mid, far, empty) = if u > U_MID {
        let near = (u - U_MID) / (1.0 - U_MID);
        (near, 1.0 - near, 0.0, 0.0)
    } else if u > U_FAR {
        let mid = (u - U_FAR) / (U_MID - U_FAR);
        (0.0, mid, 1.0 - mid, 0.0)
    } else if u >= U_FAINTEST {
        (0.0, 0.0, 1.0, 0.0)
    } else {
        let far = u / U_FAINTEST;
        (0.0, 0.0, far, 1.0 - far)
    };
    m[0] = empty;
    let base = if s < 0.0 { 1 } else { 4 };
    m[base] = near;
    m[base + 1] = mid;
    m[base + 2] = far;
    m
}

/// The term `s` belongs to most (the first in [`Term::ALL`] order on a tie).
pub fn best_term(s: f32) -> Term {
    let m = memberships(s);
    let mut best = 0;
    for k in 1..7 {
        if m[k] > m[best] {
            best = k;
        }
    }
    Term::ALL[best]
}

/// What a rule asks of one sensor: a term, a class at any distance, or nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cond {
    Is(Term),
    /// A wall at any distance.
    Wall,
    /// A target at any distance.
    Target,
    /// Anything (the sensor is not named).
    Any,
}

impl Cond {
    /// The index of this condition's membership in [`Cond::memberships`].
    pub fn index(self) -> usize {
        match self {
            Cond::Is(t) => t.index(),
            Cond::Wall => 7,
            Cond::Target => 8,
            Cond::Any => 9,
        }
    }

    /// The membership of the scaled reading `s` in every condition, by [`Cond::index`]: the
    /// seven terms, then wall (the sum of its three), target (likewise) and any (1).
    pub fn memberships(s: f32) -> [f32; 10] {
        let t = memberships(s);
        [
            t[0],
            t[1],
            t[2],
            t[3],
            t[4],
            t[5],
            t[6],
            t[1] + t[2] + t[3],
            t[4] + t[5] + t[6],
            1.0,
        ]
    }

    /// Can a reading meet both?
    fn meets(self, other: Cond) -> bool {
        match (self, other) {
            (Cond::Any, _) | (_, Cond::Any) => true,
            (Cond::Is(a), Cond::Is(b)) => a == b,
            (Cond::Wall, Cond::Is(t)) | (Cond::Is(t), Cond::Wall) => t.class() == "wall",
            (Cond::Target, Cond::Is(t)) | (Cond::Is(t), Cond::Target) => t.class() == "target",
            (a, b) => a == b,
        }
    }

    /// The condition as the words of a clause around the sensor's name: `("wall", Some("near"))`
    /// for `wall left near`; none for [`Cond::Any`].
    pub fn words(self) -> Option<(&'static str, Option<&'static str>)> {
        match self {
            Cond::Any => None,
            Cond::Wall => Some(("wall", None)),
            Cond::Target => Some(("target", None)),
            Cond::Is(t) => Some((t.class(), t.distance())),
        }
    }

    /// The class-wide condition a distance term generalises to.
    fn class_of(self) -> Option<Cond> {
        match self {
            Cond::Is(t) if t.class() == "wall" => Some(Cond::Wall),
            Cond::Is(t) if t.class() == "target" => Some(Cond::Target),
            Cond::Wall | Cond::Target => Some(self),
            _ => None,
        }
    }
}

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

/// Do two antecedents fire together on some reading (every sensor the same term, or unnamed in
/// one of them)?
fn overlap(a: &[Cond; 3], b: &[Cond; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.meets(*y))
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

/// How [`extract`] groups, drops and merges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractOptions {
    /// A group of neurons with less than this percentage of the network's wins and of its
    /// neurons goes to the otherwise rule (unless a merge takes it).
    pub min_support_percent: f64,
    /// Groups merge only if each one's move probabilities are within this of the merged ones
    /// (largest difference); 1 merges whenever the preferred move is the same.
    pub merge_tolerance: f64,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            min_support_percent: 1.0,
            merge_tolerance: 0.15,
        }
    }
}

impl ExtractOptions {
    pub fn validate(&self) -> Result<()> {
        crate::error::check("min_support_percent", self.min_support_percent, 0.0, 100.0)?;
        crate::error::check("merge_tolerance", self.merge_tolerance, 0.0, 1.0)
    }

    fn describe(&self) -> String {
        format!(
            "min support {}% of wins or neurons, merge tolerance {}",
            self.min_support_percent, self.merge_tolerance
        )
    }
}

/// Neurons pooled under one antecedent: win-frequency support and support-weighted
/// probability mass.
#[derive(Debug, Clone)]
struct Group {
    when: [Cond; 3],
    support: f64,
    mass: [f64; 3],
    /// Unweighted sum of the probabilities, for a group whose neurons never won.
    plain: [f64; 3],
    neurons: u32,
}

impl Group {
    fn empty(when: [Cond; 3]) -> Group {
        Group {
            when,
            support: 0.0,
            mass: [0.0; 3],
            plain: [0.0; 3],
            neurons: 0,
        }
    }

    fn add(&mut self, other: &Group) {
        self.support += other.support;
        self.neurons += other.neurons;
        for k in 0..3 {
            self.mass[k] += other.mass[k];
            self.plain[k] += other.plain[k];
        }
    }

    fn probabilities(&self) -> [f64; 3] {
        if self.support > 0.0 {
            self.mass.map(|m| m / self.support)
        } else if self.neurons > 0 {
            self.plain.map(|m| m / f64::from(self.neurons))
        } else {
            [1.0 / 3.0; 3]
        }
    }

    fn prefers(&self) -> usize {
        argmax(&self.probabilities())
    }

    fn rule(&self, total_support: f64) -> Rule {
        let p = self.probabilities();
        let permille = round_to_thousand(p);
        let top = *permille.iter().max().expect("three");
        // The preferred move is the most probable after rounding; of moves that tie there, the
        // one that was most probable before.
        let mut prefers = None::<usize>;
        for k in 0..3 {
            if permille[k] == top && prefers.is_none_or(|b| p[k] > p[b]) {
                prefers = Some(k);
            }
        }
        let share = if total_support > 0.0 {
            self.support / total_support
        } else {
            0.0
        };
        Rule {
            when: self.when,
            prefers: Move::ALL[prefers.expect("some move is the most probable")],
            permille,
            neurons: self.neurons,
            wins_permille: (share * 1000.0).round().clamp(0.0, 1000.0) as u32,
        }
    }
}

/// Index of the first maximum.
fn argmax(p: &[f64; 3]) -> usize {
    let mut best = 0;
    for k in 1..3 {
        if p[k] > p[best] {
            best = k;
        }
    }
    best
}

/// Probabilities as thousandths summing to exactly 1000 (largest remainder; ties to the lower
/// index).
fn round_to_thousand(p: [f64; 3]) -> [u16; 3] {
    let scaled = p.map(|x| x.clamp(0.0, 1.0) * 1000.0);
    let mut out = scaled.map(|x| x.floor() as u16);
    let short = 1000 - out.iter().map(|&x| i32::from(x)).sum::<i32>();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| {
        let (ra, rb) = (scaled[a] - scaled[a].floor(), scaled[b] - scaled[b].floor());
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    for &k in order.iter().take(short.clamp(0, 3) as usize) {
        out[k] += 1;
    }
    out
}

/// The rules of a trained network (see the module docs). `network` describes it for the file's
/// `from:` line (the options are added). Deterministic: the same network gives the same rules.
pub fn extract(net: &KohonenLearner, options: &ExtractOptions, network: &str) -> Result<RuleSet> {
    options.validate()?;
    let offset = net.params().move_offset;
    let frequency = net.frequencies();
    let mut groups: BTreeMap<[Cond; 3], Group> = BTreeMap::new();
    let mut total_support = 0.0;
    for (i, &f) in frequency.iter().enumerate().take(net.neurons()) {
        let when = net.weight(i).map(|w| Cond::Is(best_term(w)));
        let p = move_probabilities(net.move_values(i), offset).map(f64::from);
        let f = f64::from(f);
        total_support += f;
        let g = groups.entry(when).or_insert_with(|| Group::empty(when));
        g.support += f;
        g.neurons += 1;
        for (k, &pk) in p.iter().enumerate() {
            g.mass[k] += f * pk;
            g.plain[k] += pk;
        }
    }
    let floor = options.min_support_percent / 100.0 * total_support;
    let neuron_floor = options.min_support_percent / 100.0 * net.neurons() as f64;
    let merger = Merger {
        tolerance: options.merge_tolerance,
        floor,
        neuron_floor,
    };
    // Small groups merge into their neighbours where they can; what is still small goes to the
    // otherwise rule. No merged rule overlaps a group it did not take, so the otherwise rule's
    // neurons are exactly those no rule covers.
    let groups = merger.merge(groups.into_values().collect());
    let mut otherwise = Group::empty([Cond::Any; 3]);
    let mut kept = Vec::new();
    for g in groups {
        if merger.supported(&g) {
            kept.push(g);
        } else {
            otherwise.add(&g);
        }
    }
    let mut rules: Vec<Rule> = kept.iter().map(|g| g.rule(total_support)).collect();
    rules.sort_by(|a, b| {
        b.wins_permille
            .cmp(&a.wins_permille)
            .then(b.neurons.cmp(&a.neurons))
            .then(a.when.cmp(&b.when))
    });
    let source = format!("{}; {}", network, options.describe()).replace(['\n', '\r'], " ");
    let set = RuleSet {
        source,
        rules,
        otherwise: otherwise.rule(total_support),
    };
    set.validate()?;
    Ok(set)
}

/// How groups merge (see [`Merger::merge`]).
struct Merger {
    tolerance: f64,
    /// Win frequency and neuron count below both of which a group need not agree to be merged
    /// (it is absorbed) and is not kept as a rule of its own.
    floor: f64,
    neuron_floor: f64,
}

impl Merger {
    /// Enough of the wins (how often the robot was there lately) or of the neurons (how much of
    /// the map the region took over the whole run)?
    fn supported(&self, g: &Group) -> bool {
        (g.support > 0.0 && g.support >= self.floor) || f64::from(g.neurons) >= self.neuron_floor
    }

    /// Sensor by sensor (left, right, ahead), until nothing changes: first the groups that
    /// differ only in that sensor's distance (same class) become one group that names only the
    /// class, then the groups that differ only in that sensor become one that does not name
    /// it. A merge is taken when it has a member with enough support, every such
    /// member prefers the same move and is within `tolerance` of the merged probabilities, and
    /// the merged group overlaps no other. The result is sorted by antecedent.
    fn merge(&self, mut groups: Vec<Group>) -> Vec<Group> {
        loop {
            let mut changed = false;
            for class_level in [true, false] {
                for k in [0, 2, 1] {
                    changed |= self.pass(&mut groups, k, class_level);
                }
            }
            if !changed {
                return groups;
            }
        }
    }

    /// One pass over sensor `k`; true if anything merged.
    fn pass(&self, groups: &mut Vec<Group>, k: usize, class_level: bool) -> bool {
        let mut blocks: BTreeMap<[Cond; 3], Vec<usize>> = BTreeMap::new();
        for (i, g) in groups.iter().enumerate() {
            let mut key = g.when;
            key[k] = if class_level {
                match g.when[k].class_of() {
                    Some(c) => c,
                    None => continue,
                }
            } else {
                Cond::Any
            };
            blocks.entry(key).or_default().push(i);
        }
        let mut live: Vec<Option<Group>> = groups.drain(..).map(Some).collect();
        let mut changed = false;
        for (key, members) in blocks {
            if members.len() < 2 {
                continue;
            }
            let mut m = Group::empty(key);
            for &i in &members {
                m.add(live[i].as_ref().expect("each group is in one block"));
            }
            let (prefers, p) = (m.prefers(), m.probabilities());
            let deciding: Vec<&Group> = members
                .iter()
                .map(|&i| live[i].as_ref().expect("live"))
                .filter(|g| self.supported(g))
                .collect();
            let agree = !deciding.is_empty()
                && deciding.iter().all(|g| {
                    let q = g.probabilities();
                    g.prefers() == prefers && (0..3).all(|j| (q[j] - p[j]).abs() <= self.tolerance)
                });
            let clash = live.iter().enumerate().any(|(i, g)| {
                !members.contains(&i) && g.as_ref().is_some_and(|g| overlap(&g.when, &key))
            });
            if agree && !clash {
                for &i in &members {
                    live[i] = None;
                }
                live.push(Some(m));
                changed = true;
            }
        }
        *groups = live.into_iter().flatten().collect();
        groups.sort_by_key(|g| g.when);
        changed
    }
}

/// The rules as a policy (see the module docs). Its only state is its random stream.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RulesPolicy {
    rules: RuleSet,
    rng: KohonavRng,
    #[serde(skip)]
    work: usize,
}

impl RulesPolicy {
    pub fn new(rules: RuleSet, seed: u64) -> Result<RulesPolicy> {
        rules.validate()?;
        Ok(RulesPolicy {
            rules,
            rng: rng_from_seed(seed),
            work: 0,
        })
    }

    pub fn rules(&self) -> &RuleSet {
        &self.rules
    }

    pub fn check_consistent(&self) -> Result<()> {
        self.rules.validate()
    }

    /// P(LEFT), P(AHEAD), P(RIGHT) for these readings: a function of the readings alone.
    pub fn probabilities(&self, readings: &Readings) -> [f32; 3] {
        self.probabilities_of(scale_and_mask(readings)).0
    }

    /// [`Self::probabilities`] on a scaled input, and the entries it read (memberships and
    /// rule terms): the same for every input.
    pub fn probabilities_of(&self, x: [f32; 3]) -> ([f32; 3], usize) {
        let m = x.map(Cond::memberships);
        // Sums in thousandths, divided once at the end.
        let mut acc = [0.0f32; 3];
        let mut fired = 0.0f32;
        for r in &self.rules.rules {
            let w = m[0][r.when[0].index()] * m[1][r.when[1].index()] * m[2][r.when[2].index()];
            for (a, &p) in acc.iter_mut().zip(&r.permille) {
                *a += w * f32::from(p);
            }
            fired += w;
        }
        let rest = (1.0 - fired).max(0.0);
        for (a, &p) in acc.iter_mut().zip(&self.rules.otherwise.permille) {
            *a += rest * f32::from(p);
        }
        let total = 1000.0 * (fired + rest);
        let work = 3 * 10 + 3 * (self.rules.rules.len() + 1);
        (acc.map(|a| a / total), work)
    }

    /// Entries read by the last `act` (see [`Self::probabilities_of`]).
    pub fn last_step_work(&self) -> usize {
        self.work
    }
}

impl Policy for RulesPolicy {
    fn act(&mut self, readings: &Readings) -> Move {
        let (p, work) = self.probabilities_of(scale_and_mask(readings));
        self.work = work;
        pick_move(p, unit_f64(&mut self.rng) as f32)
    }

    fn outcome(&mut self, _: Outcome) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::{Reading, scale_reading};

    #[test]
    fn knots_are_the_sensor_transform_at_their_distances() {
        assert_eq!(U_MID, scale_reading(Reading::target(5)));
        assert_eq!(U_FAR, scale_reading(Reading::target(15)));
        assert_eq!(U_FAINTEST, scale_reading(Reading::target(38)));
    }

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

    #[test]
    fn rounding_keeps_the_sum() {
        assert_eq!(round_to_thousand([1.0 / 3.0; 3]), [334, 333, 333]);
        assert_eq!(round_to_thousand([0.0004, 0.9992, 0.0004]), [1, 999, 0]);
        assert_eq!(round_to_thousand([0.0001, 0.9998, 0.0001]), [0, 1000, 0]);
        assert_eq!(round_to_thousand([0.0006, 0.9988, 0.0006]), [1, 999, 0]);
        assert_eq!(round_to_thousand([0.1236, 0.5, 0.3764]), [124, 500, 376]);
    }
}
