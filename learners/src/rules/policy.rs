//! The rules as a policy ([`RulesPolicy`]): each rule fires with the product of its named
//! sensors' memberships, and the move is drawn from the firing-weighted mean of the rules'
//! probabilities. It does not learn.

use serde::{Deserialize, Serialize};
use sim_world::rng::{KohonavRng, rng_from_seed, unit_f64};
use sim_world::{Move, Outcome, Readings, scale_and_mask};

use super::{Cond, RuleSet};
use crate::kohonen::pick_move;
use crate::{Policy, Result};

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
