//! Reading rules from a trained network ([`extract`]; the module docs say how): group the
//! neurons by their best-matching terms, then merge groups sensor by sensor while they agree.

use std::collections::BTreeMap;

use sim_world::Move;

use super::{Cond, Rule, RuleSet, best_term, overlap};
use crate::kohonen::move_probabilities;
use crate::{KohonenLearner, Result};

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_keeps_the_sum() {
        assert_eq!(round_to_thousand([1.0 / 3.0; 3]), [334, 333, 333]);
        assert_eq!(round_to_thousand([0.0004, 0.9992, 0.0004]), [1, 999, 0]);
        assert_eq!(round_to_thousand([0.0001, 0.9998, 0.0001]), [0, 1000, 0]);
        assert_eq!(round_to_thousand([0.0006, 0.9988, 0.0006]), [1, 999, 0]);
        assert_eq!(round_to_thousand([0.1236, 0.5, 0.3764]), [124, 500, 376]);
    }
}
