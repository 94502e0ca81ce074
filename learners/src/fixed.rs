use sim_world::rng::{KohonavRng, below, rng_from_seed};
use sim_world::{Kind, Move, Outcome, Readings};

use crate::Policy;

/// The paper's fixed behaviour (§2; docs/algorithm.md): toward a visible target, ahead first, then left,
/// then right; otherwise a uniformly random move. It does not learn.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FixedBehaviour {
    rng: KohonavRng,
}

impl FixedBehaviour {
    pub fn new(seed: u64) -> FixedBehaviour {
        FixedBehaviour {
            rng: rng_from_seed(seed),
        }
    }
}

impl Policy for FixedBehaviour {
    fn act(&mut self, [left, ahead, right]: &Readings) -> Move {
        if ahead.kind == Kind::Target {
            Move::Ahead
        } else if left.kind == Kind::Target {
            Move::Left
        } else if right.kind == Kind::Target {
            Move::Right
        } else {
            Move::ALL[below(&mut self.rng, 3) as usize]
        }
    }

    fn outcome(&mut self, _: Outcome) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::Reading;

    #[test]
    fn goes_for_visible_targets_in_order_ahead_left_right() {
        let mut p = FixedBehaviour::new(1);
        let t = Reading::target(3);
        let w = Reading::wall(1);
        let e = Reading::EMPTY;
        assert_eq!(p.act(&[t, t, t]), Move::Ahead);
        assert_eq!(p.act(&[t, w, t]), Move::Left);
        assert_eq!(p.act(&[e, e, t]), Move::Right);
        let mut counts = [0; 3];
        for _ in 0..3000 {
            counts[p.act(&[w, e, w]).index()] += 1;
        }
        assert!(
            counts.iter().all(|&c| (900..1100).contains(&c)),
            "{counts:?}"
        );
    }
}
