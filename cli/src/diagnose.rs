//! `kohonav diagnose`: the paired runs of [`crate::experiment`], instrumented step by step, to
//! see *why* one policy needs more steps per target than another.
//!
//! Every statistic is reported per policy and per segment of [`SEGMENTS`]. A step belongs to
//! the target being hunted when it was taken (target `k` = the step after the `k−1`-th
//! capture, up to and including the capture of target `k`). As in Figure 5
//! ([`crate::experiment::Summary`]), a run counts in a segment only if it captured every target
//! of the segment, so "steps per target" here is exactly the experiment's segment mean. Counts
//! are pooled over the runs counted (sums of counts, then one ratio), except where a statistic
//! says "mean over runs".
//!
//! The statistics (`d` is a reading's distance: free cells before the object):
//!
//! 1. **P(AHEAD | target ahead)**: among steps whose ahead sensor sees a target, the fraction
//!    whose move was AHEAD; per band of the ahead target's distance (`d = 0`, `1–5`, `6–15`,
//!    `16+`) and over all bands, with the number of such steps.
//! 2. **Target on one side only**: steps whose ahead sensor does not see a target and exactly
//!    one of left/right does. `toward` = fraction of those steps whose move was the turn
//!    toward it (LEFT for a left target), `away` = the opposite turn, `ahead` = AHEAD; the
//!    three add up to 1.
//! 3. **No target in sight, per target**: steps in which no sensor sees a target, divided by
//!    the targets of the segment; and P(AHEAD | no target in sight), the fraction of those
//!    steps whose move was AHEAD (1/3 for a uniformly random move).
//! 4. **Collisions per target**: AHEAD moves into a wall, divided by the targets.
//! 5. **Dithering per target**. A *dither* is a turn that reverses the turn of the run's
//!    previous step: LEFT right after RIGHT, or RIGHT right after LEFT. An *alternating run*
//!    is a maximal sequence of consecutive turns each of which is a dither of the one before
//!    (L R L R …, no AHEAD and no repeated turn in between); it is counted once, for the
//!    target hunted at its last turn, when its length (number of turns) is at least 4. So
//!    `L R L R A` has 3 dithers and 1 alternating run, `L L R L` 2 dithers and none. Both are
//!    divided by the targets of the segment.
//! 6. **Kohonen network only** (`-` / JSON `null` for the others). The winner of a step is
//!    [`learners::KohonenLearner::last_winner`] (the conscience winner, the neuron that chose
//!    the move). The step's input is `x = scale_and_mask(readings)`, classified into the
//!    *target* sub-cube (some component > 0), the *wall* sub-cube (none > 0, some < 0) or
//!    *empty* (all 0); two sub-classes of target states are also kept: *left only* and *right
//!    only* (the target states of statistic 2, `x = (s, 0, 0)` and `(0, 0, s)` with `s > 0`).
//!    - *never won in segment*: neurons that won no step of the segment, mean over runs;
//!    - *never won so far*: neurons that won no step from the run's first step to the end of
//!      the segment, mean over runs;
//!    - *distinct winners* per class: neurons that won at least one step of that class in the
//!      segment, mean over the runs that had a step of the class in the segment;
//!    - *top neuron share* per class: in each run, the wins of that run's most used neuron
//!      for the class; summed over runs and divided by the class's steps summed over runs.
//!      1.0 means one neuron answered every such state.
//!
//! Cheap: fixed-size counters per run (the Kohonen counters are allocated once per run), no
//! allocation per step; runs in parallel with rayon and merged in run order, so the result
//! does not depend on the thread schedule.

use std::fmt::Write;

use learners::training::{Step, run_observed};
use learners::{AnyPolicy, PolicyKind};
use serde::Serialize;
use sim_world::{Kind, Move, Outcome, World, scale_and_mask};

use crate::experiment::ExperimentConfig;
use crate::paper::SEGMENTS;

const NSEG: usize = SEGMENTS.len();

/// Distance bands of the ahead target: key and label.
pub const BANDS: [(&str, &str); 4] = [
    ("d0", "d = 0"),
    ("d1_5", "d = 1-5"),
    ("d6_15", "d = 6-15"),
    ("d16_plus", "d = 16+"),
];

/// The band of [`BANDS`] of a target `d` cells away (a NaN distance counts as far).
pub fn band(d: f32) -> usize {
    if d < 0.5 {
        0
    } else if d < 5.5 {
        1
    } else if d < 15.5 {
        2
    } else {
        3
    }
}

/// Which part of the sensor cube a scaled, masked input lies in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubCube {
    /// Some component > 0: a sensor sees a target (walls are masked to 0).
    Target,
    /// No component > 0, some < 0: only walls in sight.
    Wall,
    /// All components 0: nothing in sight.
    Empty,
}

pub fn sub_cube(x: [f32; 3]) -> SubCube {
    if x.iter().any(|&c| c > 0.0) {
        SubCube::Target
    } else if x.iter().any(|&c| c < 0.0) {
        SubCube::Wall
    } else {
        SubCube::Empty
    }
}

/// The input classes of statistic 6, in report order.
pub const CLASSES: [&str; 5] = ["target", "wall", "empty", "left_only", "right_only"];
const C_LEFT_ONLY: usize = 3;
const C_RIGHT_ONLY: usize = 4;

/// The classes of input `x`: its sub-cube, and left-only / right-only for those target states.
fn classes(x: [f32; 3]) -> (usize, Option<usize>) {
    match sub_cube(x) {
        SubCube::Target => {
            let sub = match (x[0] > 0.0, x[1] > 0.0, x[2] > 0.0) {
                (true, false, false) => Some(C_LEFT_ONLY),
                (false, false, true) => Some(C_RIGHT_ONLY),
                _ => None,
            };
            (0, sub)
        }
        SubCube::Wall => (1, None),
        SubCube::Empty => (2, None),
    }
}

/// Targets `lo+1..=hi` of segment `i` in a world of `targets` targets ([`crate::paper::Segment::range`]).
fn segment_range(i: usize, targets: usize) -> Option<(usize, usize)> {
    SEGMENTS[i].range(targets)
}

/// Pooled step counters of one segment (additive over runs).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub steps: u64,
    /// Targets of the segment, over the runs counted.
    pub targets: u64,
    /// Steps with a target ahead, per band of [`BANDS`], and those whose move was AHEAD.
    pub ahead_seen: [u64; 4],
    pub ahead_taken: [u64; 4],
    /// Steps with a target on exactly one side and none ahead, and what the move was.
    pub side_seen: u64,
    pub side_toward: u64,
    pub side_away: u64,
    pub side_ahead: u64,
    pub no_target_in_sight: u64,
    pub no_target_in_sight_ahead: u64,
    pub collisions: u64,
    pub dithers: u64,
    pub alternating_runs: u64,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.steps += o.steps;
        self.targets += o.targets;
        for b in 0..4 {
            self.ahead_seen[b] += o.ahead_seen[b];
            self.ahead_taken[b] += o.ahead_taken[b];
        }
        self.side_seen += o.side_seen;
        self.side_toward += o.side_toward;
        self.side_away += o.side_away;
        self.side_ahead += o.side_ahead;
        self.no_target_in_sight += o.no_target_in_sight;
        self.no_target_in_sight_ahead += o.no_target_in_sight_ahead;
        self.collisions += o.collisions;
        self.dithers += o.dithers;
        self.alternating_runs += o.alternating_runs;
    }
}

/// Neuron usage of one segment: one run's, or the sum over runs.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct NeuronCounts {
    pub runs: u64,
    pub neurons: u64,
    pub never_won_in_segment: u64,
    pub never_won_so_far: u64,
    /// Per class of [`CLASSES`]: distinct winners, wins of the most used neuron, steps, and
    /// runs with at least one step of the class.
    pub distinct: [u64; 5],
    pub top: [u64; 5],
    pub wins: [u64; 5],
    pub runs_with_class: [u64; 5],
}

impl NeuronCounts {
    fn add(&mut self, o: &NeuronCounts) {
        self.runs += o.runs;
        self.neurons += o.neurons;
        self.never_won_in_segment += o.never_won_in_segment;
        self.never_won_so_far += o.never_won_so_far;
        for c in 0..5 {
            self.distinct[c] += o.distinct[c];
            self.top[c] += o.top[c];
            self.wins[c] += o.wins[c];
            self.runs_with_class[c] += o.runs_with_class[c];
        }
    }
}

/// One segment of one run, or pooled over runs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SegmentCounts {
    pub runs: u64,
    pub counts: Counts,
    pub neurons: Option<NeuronCounts>,
}

/// What one run contributes: per segment, `None` if the run did not capture all its targets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDiagnosis {
    pub capped: bool,
    pub segments: [Option<SegmentCounts>; NSEG],
}

/// The Kohonen part of a run's tally.
#[derive(Debug, Clone)]
struct NeuronTally {
    n: usize,
    ever: Vec<bool>,
    ever_count: usize,
    /// `wins[(seg * 5 + class) * n + neuron]`.
    wins: Vec<u32>,
    /// Neurons that had never won when the segment's last target was captured.
    never_so_far: [Option<u64>; NSEG],
}

/// The counters of one run, fed one [`Step`] at a time.
#[derive(Debug, Clone)]
pub struct Tally {
    ranges: [Option<(usize, usize)>; NSEG],
    counts: [Counts; NSEG],
    prev_move: Option<Move>,
    /// Turns in the current alternating sequence, and the target hunted at its last turn.
    alt_len: u32,
    alt_target: usize,
    last_target: usize,
    neurons: Option<NeuronTally>,
}

fn opposite(mv: Move) -> Option<Move> {
    match mv {
        Move::Left => Some(Move::Right),
        Move::Right => Some(Move::Left),
        Move::Ahead => None,
    }
}

impl Tally {
    /// A tally for a run in a world of `targets` targets; `neurons` is the Kohonen network's
    /// size, `None` for the other policies.
    pub fn new(targets: usize, neurons: Option<usize>) -> Tally {
        Tally {
            ranges: std::array::from_fn(|i| segment_range(i, targets)),
            counts: Default::default(),
            prev_move: None,
            alt_len: 0,
            alt_target: 1,
            last_target: 1,
            neurons: neurons.map(|n| NeuronTally {
                n,
                ever: vec![false; n],
                ever_count: 0,
                wins: vec![0; NSEG * CLASSES.len() * n],
                never_so_far: [None; NSEG],
            }),
        }
    }

    fn in_segment(&self, s: usize, target: usize) -> bool {
        self.ranges[s].is_some_and(|(lo, hi)| lo < target && target <= hi)
    }

    /// Ends the current alternating sequence, counting it if it is long enough.
    fn close_alternation(&mut self) {
        if self.alt_len >= 4 {
            for s in 0..NSEG {
                if self.in_segment(s, self.alt_target) {
                    self.counts[s].alternating_runs += 1;
                }
            }
        }
        self.alt_len = 0;
    }

    /// Counts one step. `winner` is the Kohonen winner of the step (ignored for a tally made
    /// without neurons, and if out of range).
    pub fn record(&mut self, step: &Step, winner: Option<usize>) {
        let target = step.captured + 1;
        self.last_target = target;
        let [left, ahead, right] = step.readings;
        let is_target = |k: Kind| k == Kind::Target;
        let ahead_band = is_target(ahead.kind).then(|| band(ahead.distance));
        // Toward-move of a target on exactly one side (none ahead).
        let side = match (
            is_target(left.kind),
            is_target(ahead.kind),
            is_target(right.kind),
        ) {
            (true, false, false) => Some(Move::Left),
            (false, false, true) => Some(Move::Right),
            _ => None,
        };
        let none_in_sight = !step.readings.iter().any(|r| is_target(r.kind));
        let dither = opposite(step.mv).is_some_and(|o| self.prev_move == Some(o));
        for s in 0..NSEG {
            if !self.in_segment(s, target) {
                continue;
            }
            let c = &mut self.counts[s];
            c.steps += 1;
            if let Some(b) = ahead_band {
                c.ahead_seen[b] += 1;
                c.ahead_taken[b] += u64::from(step.mv == Move::Ahead);
            }
            if let Some(toward) = side {
                c.side_seen += 1;
                if step.mv == toward {
                    c.side_toward += 1;
                } else if step.mv == Move::Ahead {
                    c.side_ahead += 1;
                } else {
                    c.side_away += 1;
                }
            }
            c.no_target_in_sight += u64::from(none_in_sight);
            c.no_target_in_sight_ahead += u64::from(none_in_sight && step.mv == Move::Ahead);
            c.collisions += u64::from(step.outcome == Outcome::Collision);
            c.dithers += u64::from(dither);
        }
        match step.mv {
            Move::Ahead => self.close_alternation(),
            _ if dither => self.alt_len += 1,
            _ => {
                self.close_alternation();
                self.alt_len = 1;
            }
        }
        self.alt_target = target;
        self.prev_move = Some(step.mv);

        if let (Some(nt), Some(w)) = (self.neurons.as_mut(), winner)
            && w < nt.n
        {
            let (class, sub) = classes(scale_and_mask(&step.readings));
            if !nt.ever[w] {
                nt.ever[w] = true;
                nt.ever_count += 1;
            }
            for s in 0..NSEG {
                if !self.ranges[s].is_some_and(|(lo, hi)| lo < target && target <= hi) {
                    continue;
                }
                let base = s * CLASSES.len();
                nt.wins[(base + class) * nt.n + w] += 1;
                if let Some(sub) = sub {
                    nt.wins[(base + sub) * nt.n + w] += 1;
                }
            }
        }
        if let Some(nt) = self.neurons.as_mut()
            && step.outcome == Outcome::Capture
        {
            for s in 0..NSEG {
                if self.ranges[s].is_some_and(|(_, hi)| hi == target) {
                    nt.never_so_far[s] = Some((nt.n - nt.ever_count) as u64);
                }
            }
        }
    }

    /// The run's contribution, after its last step: `captured` targets, `capped` if it hit
    /// the step cap.
    pub fn finish(mut self, captured: usize, capped: bool) -> RunDiagnosis {
        self.alt_target = self.last_target;
        self.close_alternation();
        let segments = std::array::from_fn(|s| {
            let (lo, hi) = self.ranges[s]?;
            if captured < hi {
                return None;
            }
            let mut counts = self.counts[s].clone();
            counts.targets = (hi - lo) as u64;
            let neurons = self.neurons.as_ref().map(|nt| {
                let n = nt.n;
                let block = |c: usize| &nt.wins[(s * CLASSES.len() + c) * n..][..n];
                let mut nc = NeuronCounts {
                    runs: 1,
                    neurons: n as u64,
                    never_won_in_segment: (0..n)
                        .filter(|&i| (0..3).all(|c| block(c)[i] == 0))
                        .count() as u64,
                    never_won_so_far: nt.never_so_far[s].unwrap_or(0),
                    ..NeuronCounts::default()
                };
                for c in 0..CLASSES.len() {
                    let b = block(c);
                    nc.distinct[c] = b.iter().filter(|&&x| x > 0).count() as u64;
                    nc.top[c] = b.iter().copied().max().map_or(0, u64::from);
                    nc.wins[c] = b.iter().map(|&x| u64::from(x)).sum();
                    nc.runs_with_class[c] = u64::from(nc.wins[c] > 0);
                }
                nc
            });
            Some(SegmentCounts {
                runs: 1,
                counts,
                neurons,
            })
        });
        RunDiagnosis { capped, segments }
    }
}

/// Runs `policy` in `world` to the end (or `step_cap` steps), counting every step.
pub fn diagnose_run(mut world: World, mut policy: AnyPolicy, step_cap: u64) -> RunDiagnosis {
    let neurons = match &policy {
        AnyPolicy::Kohonen(net) => Some(net.neurons()),
        _ => None,
    };
    let mut tally = Tally::new(world.targets_remaining() as usize, neurons);
    let result = run_observed(&mut world, &mut policy, step_cap, |step, p| {
        let winner = match p {
            AnyPolicy::Kohonen(net) => net.last_winner(),
            _ => None,
        };
        tally.record(step, winner);
    });
    tally.finish(result.steps_per_target.len(), result.capped)
}

/// All runs of one policy, pooled.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyDiagnosis {
    pub kind: PolicyKind,
    pub runs: usize,
    pub capped_runs: usize,
    /// Per segment of [`SEGMENTS`]; `None` if no run counted in it.
    pub segments: Vec<Option<SegmentCounts>>,
}

impl PolicyDiagnosis {
    /// Pools `runs` in their order.
    pub fn pool(kind: PolicyKind, runs: &[RunDiagnosis]) -> PolicyDiagnosis {
        let segments = (0..NSEG)
            .map(|s| {
                let mut total: Option<SegmentCounts> = None;
                for seg in runs.iter().filter_map(|r| r.segments[s].as_ref()) {
                    let t = total.get_or_insert_with(|| SegmentCounts {
                        neurons: seg.neurons.as_ref().map(|_| NeuronCounts::default()),
                        ..SegmentCounts::default()
                    });
                    t.runs += seg.runs;
                    t.counts.add(&seg.counts);
                    if let (Some(tn), Some(sn)) = (t.neurons.as_mut(), seg.neurons.as_ref()) {
                        tn.add(sn);
                    }
                }
                total
            })
            .collect();
        PolicyDiagnosis {
            kind,
            runs: runs.len(),
            capped_runs: runs.iter().filter(|r| r.capped).count(),
            segments,
        }
    }
}

/// The paired runs of [`crate::experiment::run_experiment`] (run `r` of every policy in the
/// world of `RunSeeds::new(seed, r)`, the policy seeded likewise, with `config.params`), each
/// instrumented. `tick` is called once per finished run.
pub fn run_diagnosis(
    config: &ExperimentConfig,
    tick: &(dyn Fn() + Sync),
) -> anyhow::Result<Vec<PolicyDiagnosis>> {
    let per_policy = crate::experiment::paired_runs(config, tick, |kind, seeds| {
        let world = crate::experiment::world_of(config, seeds)?;
        let policy = AnyPolicy::new(kind, &config.params, seeds.policy)?;
        Ok(diagnose_run(world, policy, config.step_cap))
    })?;
    Ok(per_policy
        .iter()
        .map(|(kind, runs)| PolicyDiagnosis::pool(*kind, runs))
        .collect())
}

fn ratio(num: u64, den: u64) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

/// A probability with the number of steps it is over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fraction {
    pub p: Option<f64>,
    pub steps: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AheadStats {
    pub d0: Fraction,
    pub d1_5: Fraction,
    pub d6_15: Fraction,
    pub d16_plus: Fraction,
    pub all: Fraction,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OneSideStats {
    pub steps: u64,
    pub toward: Option<f64>,
    pub away: Option<f64>,
    pub ahead: Option<f64>,
}

/// One value per class of [`CLASSES`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerClass<T> {
    pub target: T,
    pub wall: T,
    pub empty: T,
    pub left_only: T,
    pub right_only: T,
}

impl<T> PerClass<T> {
    fn from_fn(f: impl Fn(usize) -> T) -> PerClass<T> {
        PerClass {
            target: f(0),
            wall: f(1),
            empty: f(2),
            left_only: f(3),
            right_only: f(4),
        }
    }

    fn get(&self, c: usize) -> &T {
        match c {
            0 => &self.target,
            1 => &self.wall,
            2 => &self.empty,
            3 => &self.left_only,
            _ => &self.right_only,
        }
    }
}

/// Statistic 6; every field `null` for a policy without neurons.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NeuronStats {
    pub neurons: Option<u64>,
    pub never_won_in_segment: Option<f64>,
    pub never_won_so_far: Option<f64>,
    pub distinct_winners: PerClass<Option<f64>>,
    pub top_neuron_share: PerClass<Option<f64>>,
    pub class_steps: PerClass<Option<u64>>,
}

/// The numbers of one segment of one policy (the `--json` document's leaves).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentStats {
    pub runs_counted: u64,
    pub targets: u64,
    pub steps_per_target: Option<f64>,
    pub ahead_given_target_ahead: AheadStats,
    pub one_side: OneSideStats,
    pub no_target_in_sight_per_target: Option<f64>,
    pub ahead_given_no_target_in_sight: Option<f64>,
    pub collisions_per_target: Option<f64>,
    pub dithers_per_target: Option<f64>,
    pub alternating_runs_per_target: Option<f64>,
    pub kohonen: NeuronStats,
}

impl SegmentCounts {
    pub fn stats(&self) -> SegmentStats {
        let c = &self.counts;
        let per_target = |x: u64| ratio(x, c.targets);
        let fraction = |b: usize| Fraction {
            p: ratio(c.ahead_taken[b], c.ahead_seen[b]),
            steps: c.ahead_seen[b],
        };
        let (seen, taken) = (c.ahead_seen.iter().sum(), c.ahead_taken.iter().sum());
        let n = self.neurons.as_ref();
        let mean = |f: fn(&NeuronCounts) -> u64| n.and_then(|n| ratio(f(n), n.runs));
        SegmentStats {
            runs_counted: self.runs,
            targets: c.targets,
            steps_per_target: per_target(c.steps),
            ahead_given_target_ahead: AheadStats {
                d0: fraction(0),
                d1_5: fraction(1),
                d6_15: fraction(2),
                d16_plus: fraction(3),
                all: Fraction {
                    p: ratio(taken, seen),
                    steps: seen,
                },
            },
            one_side: OneSideStats {
                steps: c.side_seen,
                toward: ratio(c.side_toward, c.side_seen),
                away: ratio(c.side_away, c.side_seen),
                ahead: ratio(c.side_ahead, c.side_seen),
            },
            no_target_in_sight_per_target: per_target(c.no_target_in_sight),
            ahead_given_no_target_in_sight: ratio(c.no_target_in_sight_ahead, c.no_target_in_sight),
            collisions_per_target: per_target(c.collisions),
            dithers_per_target: per_target(c.dithers),
            alternating_runs_per_target: per_target(c.alternating_runs),
            kohonen: NeuronStats {
                neurons: n.map(|n| n.neurons.checked_div(n.runs).unwrap_or(0)),
                never_won_in_segment: mean(|n| n.never_won_in_segment),
                never_won_so_far: mean(|n| n.never_won_so_far),
                distinct_winners: PerClass::from_fn(|k| {
                    n.and_then(|n| ratio(n.distinct[k], n.runs_with_class[k]))
                }),
                top_neuron_share: PerClass::from_fn(|k| n.and_then(|n| ratio(n.top[k], n.wins[k]))),
                class_steps: PerClass::from_fn(|k| n.map(|n| n.wins[k])),
            },
        }
    }
}

/// The `--json` document: `{"runs", "seed", "step_cap", "segments", "policies": {name: {...}}}`
/// with one [`SegmentStats`] (or `null`) per segment key.
pub fn json(config: &ExperimentConfig, diagnoses: &[PolicyDiagnosis]) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let mut policies = Map::new();
    for d in diagnoses {
        let mut segments = Map::new();
        for (seg, s) in SEGMENTS.iter().zip(&d.segments) {
            segments.insert(
                seg.key.to_string(),
                s.as_ref().map_or(Value::Null, |s| json!(s.stats())),
            );
        }
        policies.insert(
            d.kind.name().to_string(),
            json!({
                "label": d.kind.label(),
                "runs": d.runs,
                "capped_runs": d.capped_runs,
                "segments": segments,
            }),
        );
    }
    json!({
        "runs": config.runs,
        "seed": config.seed,
        "step_cap": config.step_cap,
        "sensor_noise": config.sensor_noise,
        "segments": SEGMENTS.iter().map(|s| json!({
            "key": s.key, "label": s.label, "targets": [s.targets.0, s.targets.1],
        })).collect::<Vec<_>>(),
        "policies": policies,
    })
}

fn num(x: Option<f64>, places: usize) -> String {
    x.map_or_else(|| "-".into(), |x| format!("{x:.places$}"))
}

fn int(x: Option<u64>) -> String {
    x.map_or_else(|| "-".into(), |x| x.to_string())
}

/// One table row: its label and how to print it from a segment's stats.
type Row = (String, Box<dyn Fn(&SegmentStats) -> String>);

fn rows() -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::new();
    let mut row = |label: &str, f: Box<dyn Fn(&SegmentStats) -> String>| {
        rows.push((label.to_string(), f));
    };
    row("runs counted", Box::new(|s| s.runs_counted.to_string()));
    row(
        "steps per target (= Figure 5)",
        Box::new(|s| num(s.steps_per_target, 1)),
    );
    type Pick = fn(&AheadStats) -> Fraction;
    let bands: [(&str, Pick); 5] = [
        ("all", |a| a.all),
        (BANDS[0].1, |a| a.d0),
        (BANDS[1].1, |a| a.d1_5),
        (BANDS[2].1, |a| a.d6_15),
        (BANDS[3].1, |a| a.d16_plus),
    ];
    for (label, pick) in bands {
        row(
            &format!("1 P(AHEAD | target ahead), {label}"),
            Box::new(move |s| num(pick(&s.ahead_given_target_ahead).p, 3)),
        );
    }
    for (label, pick) in bands {
        row(
            &format!("  steps, target ahead, {label}"),
            Box::new(move |s| pick(&s.ahead_given_target_ahead).steps.to_string()),
        );
    }
    row(
        "2 P(turn toward | target one side)",
        Box::new(|s| num(s.one_side.toward, 3)),
    );
    row(
        "  P(turn away | target one side)",
        Box::new(|s| num(s.one_side.away, 3)),
    );
    row(
        "  P(AHEAD | target one side)",
        Box::new(|s| num(s.one_side.ahead, 3)),
    );
    row(
        "  steps, target one side",
        Box::new(|s| s.one_side.steps.to_string()),
    );
    row(
        "3 steps with no target in sight / target",
        Box::new(|s| num(s.no_target_in_sight_per_target, 2)),
    );
    row(
        "  P(AHEAD | no target in sight)",
        Box::new(|s| num(s.ahead_given_no_target_in_sight, 3)),
    );
    row(
        "4 collisions / target",
        Box::new(|s| num(s.collisions_per_target, 2)),
    );
    row(
        "5 dithers (L<->R reversals) / target",
        Box::new(|s| num(s.dithers_per_target, 2)),
    );
    row(
        "  alternating runs (>= 4 turns) / target",
        Box::new(|s| num(s.alternating_runs_per_target, 3)),
    );
    row(
        "6 neurons never won in segment",
        Box::new(|s| num(s.kohonen.never_won_in_segment, 1)),
    );
    row(
        "  neurons never won, run so far",
        Box::new(|s| num(s.kohonen.never_won_so_far, 1)),
    );
    let labels = [
        "target",
        "wall",
        "empty",
        "left-only target",
        "right-only target",
    ];
    for (c, label) in labels.iter().enumerate() {
        row(
            &format!("  distinct winners, {label}"),
            Box::new(move |s| num(*s.kohonen.distinct_winners.get(c), 1)),
        );
    }
    for (c, label) in labels.iter().enumerate() {
        row(
            &format!("  top neuron share, {label}"),
            Box::new(move |s| num(*s.kohonen.top_neuron_share.get(c), 3)),
        );
    }
    for (c, label) in labels.iter().enumerate() {
        row(
            &format!("  steps, {label}"),
            Box::new(move |s| int(*s.kohonen.class_steps.get(c))),
        );
    }
    rows
}

/// One block per policy: rows are the statistics, columns the segments.
pub fn table(config: &ExperimentConfig, diagnoses: &[PolicyDiagnosis]) -> String {
    const LABEL: usize = 42;
    const COL: usize = 13;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Diagnosis: {} runs per policy, seed {}, step cap {}; counts pooled over the runs that \
         captured every target of the segment; statistics defined in `kohonav diagnose --help`",
        config.runs, config.seed, config.step_cap
    );
    if let Some(note) = crate::experiment::noise_note(config) {
        let _ = writeln!(
            out,
            "{note}; statistics over the readings the robot was told"
        );
    }
    let rows = rows();
    for d in diagnoses {
        let _ = writeln!(
            out,
            "\n{} ({}): {} runs, {} capped",
            d.kind,
            d.kind.label(),
            d.runs,
            d.capped_runs
        );
        let mut header = format!("{:<LABEL$}", "statistic");
        for seg in SEGMENTS {
            let _ = write!(header, " | {:>COL$}", seg.label);
        }
        let _ = writeln!(out, "{header}");
        let _ = writeln!(out, "{}", "-".repeat(header.chars().count()));
        let stats: Vec<Option<SegmentStats>> = d
            .segments
            .iter()
            .map(|s| s.as_ref().map(SegmentCounts::stats))
            .collect();
        for (label, f) in &rows {
            let mut line = format!("{label:<LABEL$}");
            for s in &stats {
                let cell = s.as_ref().map_or_else(|| "-".into(), f);
                let _ = write!(line, " | {cell:>COL$}");
            }
            let _ = writeln!(out, "{line}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::Reading;

    fn step(captured: usize, readings: [Reading; 3], mv: Move, outcome: Outcome) -> Step {
        Step {
            captured,
            readings,
            mv,
            outcome,
        }
    }

    #[test]
    fn bands_split_where_documented() {
        let b: Vec<usize> = [0.0, 1.0, 5.0, 6.0, 15.0, 16.0, 39.0, f32::NAN]
            .into_iter()
            .map(band)
            .collect();
        assert_eq!(b, [0, 1, 1, 2, 2, 3, 3, 3]);
    }

    #[test]
    fn segment_ranges_clip_like_the_summary() {
        assert_eq!(segment_range(0, 40), Some((0, 5)));
        assert_eq!(segment_range(3, 40), Some((39, 40)));
        assert_eq!(segment_range(0, 3), Some((0, 3)));
        assert_eq!(segment_range(1, 3), None);
        assert_eq!(segment_range(4, 3), Some((0, 3)));
    }

    #[test]
    fn a_run_counts_only_in_segments_it_finished() {
        let e = Reading::EMPTY;
        let mut t = Tally::new(40, None);
        for k in 0..6 {
            t.record(&step(k, [e; 3], Move::Ahead, Outcome::Capture), None);
        }
        t.record(&step(6, [e; 3], Move::Left, Outcome::Nothing), None);
        let d = t.finish(6, true);
        let first = d.segments[0].as_ref().unwrap();
        assert_eq!((first.counts.steps, first.counts.targets), (5, 5));
        assert!(d.segments[1..].iter().all(Option::is_none));
        assert!(d.capped);
    }
}
