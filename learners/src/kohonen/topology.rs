//! How the neurons are arranged (docs/algorithm.md, "The two-dimensional map"): the paper's
//! chain or a grid, what distance on the map means, the neighbourhoods it cuts at the map's
//! edges with their ρ tables, and the grid's starting weights.

use serde::{Deserialize, Serialize};

use super::{KohonenLearner, RhoShape};

/// How the neurons are arranged: what "distance on the map" `d` means for both neighbourhoods
/// (docs/algorithm.md, "The two-dimensional map"). Neither arrangement wraps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Topology {
    /// The paper's chain: `d = |i − j|`.
    #[default]
    Chain,
    /// A `side × side` grid, neuron `i` at column `i mod side`, row `i div side`; `d` is the
    /// Euclidean distance between grid points. The paper's radii `r` and `r_a` (chain units)
    /// become grid radii by `radii`.
    Grid {
        side: usize,
        init: GridInit,
        radii: GridRadii,
    },
}

/// Where the grid's weights start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridInit {
    /// Across the sensor cube's diagonal plane `A = (L + R)/2`: column x sets L and row y sets
    /// R, each from −1 to 1, so the grid's diagonal is the chain's diagonal.
    Plane,
    /// The paper's chain folded row by row (boustrophedon): every weight where the chain has
    /// it, on the main diagonal; row neighbours are chain neighbours, and column neighbours at
    /// most 31 apart on the chain, inside its starting neighbourhood (r = 32).
    Snake,
}

/// What the chain's radii `r` and `r_a` mean on the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridRadii {
    /// The grid radius whose disc holds the number of neurons nearest the chain's `2⌊r⌋ − 1`
    /// (ties to the larger): r = 32, 6 and r_a = 12 become 5, 2 and 3 (69, 9 and 25 neurons,
    /// for the chain's 63, 11 and 23).
    SameNeurons,
    /// The chain's `⌊r⌋` as the grid distance (r_a = 12 then raises nearly every neuron).
    SameDistance,
}

/// The 16 × 16 map of policy `kohonen-2d`: the folded chain, chosen over the plane on seed 2
/// (docs/algorithm.md, "The two-dimensional map").
pub const KOHONEN_2D: Topology = Topology::Grid {
    side: 16,
    init: GridInit::Snake,
    radii: GridRadii::SameNeurons,
};

/// Grid points `(dx, dy)` with `dx² + dy² < rr²`: the neurons of an uncut grid neighbourhood.
pub fn grid_disc_size(rr: usize) -> usize {
    let rr = rr.max(1);
    (0..rr)
        .map(|dy| {
            let h = grid_half_width(rr, dy);
            if dy == 0 { 2 * h + 1 } else { 2 * (2 * h + 1) }
        })
        .sum()
}

/// The largest `k` with `k² + dy² < rr²`, for `dy < rr`: the half-width of the disc's row `dy`
/// (integers only, so every machine cuts the same disc).
fn grid_half_width(rr: usize, dy: usize) -> usize {
    let mut k = 0;
    while (k + 1) * (k + 1) + dy * dy < rr * rr {
        k += 1;
    }
    k
}

impl Topology {
    pub fn is_chain(&self) -> bool {
        *self == Topology::Chain
    }

    /// The distance on the map between neurons `i` and `j`.
    pub fn distance(self, i: usize, j: usize) -> f32 {
        match self {
            Topology::Chain => i.abs_diff(j) as f32,
            Topology::Grid { side, .. } => {
                let (dx, dy) = ((i % side).abs_diff(j % side), (i / side).abs_diff(j / side));
                ((dx * dx + dy * dy) as f32).sqrt()
            }
        }
    }

    /// The integer radius `R` the neighbourhood of chain radius `r` has on this map: on the
    /// chain its own `⌊r⌋`, at least 1; on the grid by [`GridRadii`].
    pub fn map_radius(self, r: f32) -> usize {
        let rr = (r.floor() as usize).max(1);
        match self {
            Topology::Chain
            | Topology::Grid {
                radii: GridRadii::SameDistance,
                ..
            } => rr,
            Topology::Grid {
                radii: GridRadii::SameNeurons,
                ..
            } => {
                let want = 2 * rr - 1;
                let mut g = 1;
                while grid_disc_size(g) < want {
                    g += 1;
                }
                // grid_disc_size(g) ≥ want > grid_disc_size(g − 1): the nearer, ties to g.
                if g > 1 && want - grid_disc_size(g - 1) < grid_disc_size(g) - want {
                    g - 1
                } else {
                    g
                }
            }
        }
    }

    /// `ρ` of `shape` over the neighbourhood of chain radius `r`, indexed as
    /// [`Topology::for_each_span`] expects: on the chain for offsets `−(⌊r⌋−1)..=⌊r⌋−1`; on the
    /// grid for the `(2R−1)²` offsets of the square around the disc of radius `R`, row by row.
    pub(super) fn rho_table(self, r: f32, shape: RhoShape) -> Vec<f32> {
        match self {
            Topology::Chain => rho_table(r, shape),
            Topology::Grid { .. } => {
                let rr = self.map_radius(r) as i64;
                let mut t = Vec::with_capacity(((2 * rr - 1) * (2 * rr - 1)) as usize);
                for dy in -(rr - 1)..rr {
                    for dx in -(rr - 1)..rr {
                        let d = ((dx * dx + dy * dy) as f32).sqrt();
                        t.push(shape.rho_at(d, rr as usize));
                    }
                }
                t
            }
        }
    }

    /// Calls `f(lo, hi, off)` for each contiguous run `lo..=hi` of neuron indices in the
    /// neighbourhood of `i` of map radius `rr` ([`Topology::map_radius`], cut at the map's
    /// edges), `off` being where `lo` falls in [`Topology::rho_table`]: one run on the chain,
    /// one per grid row on the grid.
    pub(super) fn for_each_span(
        self,
        i: usize,
        rr: usize,
        n: usize,
        mut f: impl FnMut(usize, usize, usize),
    ) {
        match self {
            Topology::Chain => {
                let (lo, hi, off) = KohonenLearner::neighbourhood(i, rr as f32, n);
                f(lo, hi, off);
            }
            Topology::Grid { side, .. } => {
                let width = 2 * rr - 1;
                let (x, y) = (i % side, i / side);
                for row in y.saturating_sub(rr - 1)..=(y + rr - 1).min(side - 1) {
                    let h = grid_half_width(rr, row.abs_diff(y));
                    let (x_lo, x_hi) = (x.saturating_sub(h), (x + h).min(side - 1));
                    let off = (row + rr - 1 - y) * width + (x_lo + rr - 1 - x);
                    f(row * side + x_lo, row * side + x_hi, off);
                }
            }
        }
    }

    /// The grid's starting weights, one array per sensor (`None` for the chain).
    pub(super) fn grid_weights(self) -> Option<[Vec<f32>; 3]> {
        let Topology::Grid { side, init, .. } = self else {
            return None;
        };
        let n = side * side;
        let step = |k: usize, of: usize| -1.0 + 2.0 * k as f32 / (of - 1) as f32;
        let weight = |i: usize| {
            let (x, y) = (i % side, i / side);
            match init {
                GridInit::Plane => {
                    let (u, v) = (step(x, side), step(y, side));
                    [u, 0.5 * (u + v), v]
                }
                GridInit::Snake => {
                    let along = if y % 2 == 0 { x } else { side - 1 - x };
                    [step(y * side + along, n); 3]
                }
            }
        };
        Some([0, 1, 2].map(|k| (0..n).map(|i| weight(i)[k]).collect()))
    }
}

/// `ρ(i, j, r)` of `shape` for `j − i` from `−(⌊r⌋−1)` to `⌊r⌋−1`.
fn rho_table(r: f32, shape: RhoShape) -> Vec<f32> {
    let rr = (r.floor() as i64).max(1);
    (-(rr - 1)..rr)
        .map(|d| shape.rho(d.unsigned_abs() as usize, rr as usize))
        .collect()
}

impl KohonenLearner {
    /// The neighbourhood `|i − j| < ⌊r⌋` of `i` on the unwrapped chain as `lo..=hi`, and the
    /// offset into a [`rho_table`] of that radius at which `lo` falls.
    fn neighbourhood(i: usize, r: f32, n: usize) -> (usize, usize, usize) {
        let rr = (r.floor() as usize).max(1);
        let lo = i.saturating_sub(rr - 1);
        let hi = (i + rr - 1).min(n - 1);
        (lo, hi, lo + rr - 1 - i)
    }
}
