//! The per-step scans over the whole network, compiled for SSE2, AVX2 and AVX-512 and chosen at
//! run time. Each lane does the same IEEE operations in the same order on every path, so the
//! results are bit-identical whichever runs.

use multiversion::multiversion;

/// Defines each kernel from one body twice: the `multiversion` function the learner calls,
/// and, for the tests, one function per target compiled with exactly the target features
/// `multiversion` gives that clone (its AVX-512 target adds the Ice Lake set), so a test can
/// run every path the machine supports and compare the bits. (`multiversion` keeps its
/// clones private to the dispatcher.)
macro_rules! kernels {
    ($(
        $(#[$meta:meta])*
        pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    )*) => {
        $(
            $(#[$meta])*
            #[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2"))]
            pub fn $name($($arg: $ty),*) $(-> $ret)? $body
        )*

        #[cfg(test)]
        pub mod variants {
            $(
                #[allow(clippy::too_many_arguments)]
                pub mod $name {
                    // The kernel's helpers (not every kernel uses one).
                    #[allow(unused_imports)]
                    use super::super::*;
                    /// What the dispatcher falls back to: the build's baseline (SSE2).
                    pub fn baseline($($arg: $ty),*) $(-> $ret)? $body
                    #[cfg(target_arch = "x86_64")]
                    #[target_feature(enable = "avx2")]
                    pub fn avx2($($arg: $ty),*) $(-> $ret)? $body
                    #[cfg(target_arch = "x86_64")]
                    #[target_feature(enable = "avx512bitalg,avx512bw,avx512cd,avx512dq,avx512f,avx512ifma,avx512vbmi,avx512vbmi2,avx512vl,avx512vnni,avx512vpopcntdq,gfni,vaes,vpclmulqdq")]
                    pub fn avx512($($arg: $ty),*) $(-> $ret)? $body
                }
            )*
        }
    };
}

/// Lanes of the hand-split reductions: fixed, so sums and minima come out the same on every
/// machine while the compiler is free to vectorise each lane.
const LANES: usize = 16;

/// Lanes of the sum fused into the value pass.
const WIDE_LANES: usize = 16;

/// Activities and frequencies that decay below this are set to exactly 0. Left alone they
/// would pass through the subnormal floats, which cost about a hundred times a normal
/// operation on x86; flushing them in the code (not with a CPU flag) keeps every machine's
/// results identical. Their effect on any value is below 1e-30.
pub const FLUSH_BELOW: f32 = 1e-30;

#[inline(always)]
fn flush(x: f32) -> f32 {
    if x < FLUSH_BELOW { 0.0 } else { x }
}

#[inline(always)]
fn decay_negative(v: f32, factor: f32) -> f32 {
    if v < 0.0 { v * factor } else { v }
}

/// Negative decay, then any value within `±FLUSH_BELOW` set to 0: at the corrected reading
/// α stays high, so `1 − α/30` takes forgotten values into the subnormals within a run, and
/// shifts by tiny activities leave tiny values of either sign.
#[inline(always)]
pub fn decay_negative_flushed(v: f32, factor: f32) -> f32 {
    let d = if v < 0.0 { v * factor } else { v };
    if d.abs() < FLUSH_BELOW { 0.0 } else { d }
}

kernels! {
    /// Manhattan distance of every neuron to `x`, and that distance less the conscience bias
    /// `γ(1/N − f_i)`.
    #[allow(clippy::too_many_arguments)]
    pub fn distances(
        x: [f32; 3],
        wl: &[f32],
        wa: &[f32],
        wr: &[f32],
        f: &[f32],
        gamma: f32,
        inv_n: f32,
        dist: &mut [f32],
        biased: &mut [f32],
    ) {
        let n = dist.len();
        let (wl, wa, wr, f, biased) = (&wl[..n], &wa[..n], &wr[..n], &f[..n], &mut biased[..n]);
        for i in 0..n {
            let d = (x[0] - wl[i]).abs() + (x[1] - wa[i]).abs() + (x[2] - wr[i]).abs();
            dist[i] = d;
            biased[i] = d - gamma * (inv_n - f[i]);
        }
    }

    /// Index of the first minimum: each lane keeps its first minimum and its index (32-bit
    /// both, so they blend in one vector), then the lanes are merged, lowest index on ties.
    pub fn argmin(xs: &[f32]) -> usize {
        let mut best = [f32::INFINITY; LANES];
        let mut index = [0u32; LANES];
        let mut chunks = xs.chunks_exact(LANES);
        let mut base = 0u32;
        for chunk in &mut chunks {
            for k in 0..LANES {
                let better = chunk[k] < best[k];
                best[k] = if better { chunk[k] } else { best[k] };
                index[k] = if better { base + k as u32 } else { index[k] };
            }
            base += LANES as u32;
        }
        for (k, &x) in chunks.remainder().iter().enumerate() {
            if x < best[k] {
                best[k] = x;
                index[k] = base + k as u32;
            }
        }
        let mut k = 0;
        for lane in 1..LANES {
            if best[lane] < best[k] || (best[lane] == best[k] && index[lane] < index[k]) {
                k = lane;
            }
        }
        index[k] as usize
    }

    /// `w := αρ·x + (1 − αρ)·w` over one contiguous neighbourhood, `rho[j]` for `w[j]`; a
    /// weight within `±flush_below` is set to 0 (0 flushes nothing).
    pub fn pull(w: &mut [f32], rho: &[f32], alpha: f32, x: f32, flush_below: f32) {
        let rho = &rho[..w.len()];
        for (w, &r) in w.iter_mut().zip(rho) {
            let ar = alpha * r;
            let v = ar * x + (1.0 - ar) * *w;
            *w = if v.abs() < flush_below { 0.0 } else { v };
        }
    }

    /// `a := min(1, a + ρ)` over one contiguous neighbourhood.
    pub fn raise(a: &mut [f32], rho: &[f32]) {
        let rho = &rho[..a.len()];
        for (a, &r) in a.iter_mut().zip(rho) {
            *a = (*a + r).min(1.0);
        }
    }

    /// `a := max(a, ρ)` over one contiguous neighbourhood.
    pub fn raise_max(a: &mut [f32], rho: &[f32]) {
        let rho = &rho[..a.len()];
        for (a, &r) in a.iter_mut().zip(rho) {
            *a = a.max(r);
        }
    }

    pub fn sum(xs: &[f32]) -> f32 {
        let mut lanes = [0.0f32; LANES];
        let mut chunks = xs.chunks_exact(LANES);
        for chunk in &mut chunks {
            for k in 0..LANES {
                lanes[k] += chunk[k];
            }
        }
        for (k, &x) in chunks.remainder().iter().enumerate() {
            lanes[k] += x;
        }
        lanes.iter().sum()
    }

    /// `f := f − βf`, flushed.
    pub fn decay_frequencies(f: &mut [f32], beta: f32) {
        for x in f {
            *x = flush(*x - beta * *x);
        }
    }

    /// Negative decay, then `V := |V_i|a·V_i + (1 − |V_i|a)·V` (toward a non-positive `V_i`),
    /// clamped; then `a := decay·a`, flushed.
    pub fn values_toward(values: &mut [f32], activity: &mut [f32], vi: f32, neg: f32, decay: f32) {
        let k = vi.abs();
        let activity = &mut activity[..values.len()];
        for (v, a) in values.iter_mut().zip(activity.iter_mut()) {
            let ka = k * *a;
            *v = (ka * vi + (1.0 - ka) * decay_negative(*v, neg)).clamp(-1.0, 1.0);
            *a = flush(*a * decay);
        }
    }

    /// The last step's shift `V := k·a·c + (1 + s·k·a)·V`, clamped (see `shift_and_decay`);
    /// then this step's negative decay and `a := decay·a`, flushed. Returns the lane sum of the
    /// shifted values over [`WIDE_LANES`] lanes.
    #[allow(clippy::too_many_arguments)]
    pub fn shift_then_decay(
        values: &mut [f32],
        activity: &mut [f32],
        k: f32,
        c: f32,
        s: f32,
        neg: f32,
        decay: f32,
    ) -> f32 {
        let activity = &mut activity[..values.len()];
        let mut lanes = [0.0f32; WIDE_LANES];
        let mut vc = values.chunks_exact_mut(WIDE_LANES);
        let mut ac = activity.chunks_exact_mut(WIDE_LANES);
        for (vs, as_) in (&mut vc).zip(&mut ac) {
            for j in 0..WIDE_LANES {
                let ka = k * as_[j];
                let v = (ka * c + (1.0 + s * ka) * vs[j]).clamp(-1.0, 1.0);
                lanes[j] += v;
                vs[j] = decay_negative_flushed(v, neg);
                as_[j] = flush(as_[j] * decay);
            }
        }
        let (vr, ar) = (vc.into_remainder(), ac.into_remainder());
        for (j, (v, a)) in vr.iter_mut().zip(ar.iter_mut()).enumerate() {
            let ka = k * *a;
            let x = (ka * c + (1.0 + s * ka) * *v).clamp(-1.0, 1.0);
            lanes[j] += x;
            *v = decay_negative_flushed(x, neg);
            *a = flush(*a * decay);
        }
        lanes.iter().sum()
    }

    /// Negative decay, then `V := −|V_i|a·V̄ + (1 + |V_i|a)·V` (away from the mean `V̄`, for a
    /// positive `V_i`), clamped; then `a := decay·a`, flushed.
    pub fn values_away(
        values: &mut [f32],
        activity: &mut [f32],
        vi: f32,
        mean: f32,
        neg: f32,
        decay: f32,
    ) {
        let k = vi.abs();
        let activity = &mut activity[..values.len()];
        for (v, a) in values.iter_mut().zip(activity.iter_mut()) {
            let ka = k * *a;
            *v = (-ka * mean + (1.0 + ka) * decay_negative(*v, neg)).clamp(-1.0, 1.0);
            *a = flush(*a * decay);
        }
    }
}

/// Every path the machine supports gives the bits of the baseline path, on long random
/// inputs from the learner's domains with the edges it meets (exact 0, ±1, values at and
/// around the flush threshold, ties for the argmin, lengths off the lane count).
#[cfg(test)]
mod tests {
    use super::*;
    use sim_world::rng::{KohonavRng, below, rng_from_seed, unit_f64};

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Path {
        Dispatched,
        Baseline,
        Avx2,
        Avx512,
    }

    impl Path {
        fn supported(self) -> bool {
            match self {
                Path::Dispatched | Path::Baseline => true,
                #[cfg(target_arch = "x86_64")]
                Path::Avx2 => std::is_x86_feature_detected!("avx2"),
                #[cfg(target_arch = "x86_64")]
                Path::Avx512 => {
                    std::is_x86_feature_detected!("avx512bitalg")
                        && std::is_x86_feature_detected!("avx512bw")
                        && std::is_x86_feature_detected!("avx512cd")
                        && std::is_x86_feature_detected!("avx512dq")
                        && std::is_x86_feature_detected!("avx512f")
                        && std::is_x86_feature_detected!("avx512ifma")
                        && std::is_x86_feature_detected!("avx512vbmi")
                        && std::is_x86_feature_detected!("avx512vbmi2")
                        && std::is_x86_feature_detected!("avx512vl")
                        && std::is_x86_feature_detected!("avx512vnni")
                        && std::is_x86_feature_detected!("avx512vpopcntdq")
                        && std::is_x86_feature_detected!("gfni")
                        && std::is_x86_feature_detected!("vaes")
                        && std::is_x86_feature_detected!("vpclmulqdq")
                }
                #[cfg(not(target_arch = "x86_64"))]
                _ => false,
            }
        }
    }

    /// Calls kernel `$k` on path `$p`.
    macro_rules! on {
        ($p:expr, $k:ident($($a:expr),* $(,)?)) => {
            match $p {
                Path::Dispatched => $k($($a),*),
                Path::Baseline => variants::$k::baseline($($a),*),
                // SAFETY: only for paths whose features the CPU has (`Path::supported`).
                #[cfg(target_arch = "x86_64")]
                Path::Avx2 => unsafe { variants::$k::avx2($($a),*) },
                #[cfg(target_arch = "x86_64")]
                Path::Avx512 => unsafe { variants::$k::avx512($($a),*) },
                #[cfg(not(target_arch = "x86_64"))]
                _ => unreachable!(),
            }
        };
    }

    /// Lengths: below, at and off the 16 lanes, the network's 256 and 1024, and a long one.
    const LENGTHS: [usize; 8] = [1, 15, 16, 17, 255, 256, 1024, 100_003];

    fn uniform(rng: &mut KohonavRng, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * unit_f64(rng) as f32
    }

    /// A value in `[lo, hi]`, often one of the edges a run meets. No NaN: the learner never
    /// holds one, and Rust leaves a NaN's bits unspecified. A negative zero only with
    /// `neg_zero` (activities, frequencies and ρ are never −0, and f32::min/max may pick
    /// either zero).
    fn edgy(rng: &mut KohonavRng, lo: f32, hi: f32, neg_zero: bool) -> f32 {
        let v = match below(rng, 12) {
            0 => 0.0,
            1 => lo,
            2 => hi,
            3 => FLUSH_BELOW,
            4 => FLUSH_BELOW * 0.999,
            5 => -FLUSH_BELOW * 1.001,
            6 => f32::MIN_POSITIVE * 0.5,
            7 if neg_zero => -0.0,
            _ => uniform(rng, lo, hi),
        };
        if v < lo || v > hi {
            uniform(rng, lo, hi)
        } else {
            v
        }
    }

    fn vec(rng: &mut KohonavRng, n: usize, lo: f32, hi: f32, neg_zero: bool) -> Vec<f32> {
        (0..n).map(|_| edgy(rng, lo, hi, neg_zero)).collect()
    }

    fn bits(xs: &[f32]) -> Vec<u32> {
        xs.iter().map(|x| x.to_bits()).collect()
    }

    /// Every kernel on every supported path, the bits of its outputs keyed by kernel and
    /// length, for inputs drawn from `seed`.
    fn outputs(path: Path, seed: u64) -> Vec<(String, Vec<u32>)> {
        let mut rng = rng_from_seed(seed);
        let mut out = Vec::new();
        for n in LENGTHS {
            let mut put = |name: &str, b: Vec<u32>| out.push((format!("{name}[{n}]"), b));
            let x = [uniform(&mut rng, 0.0, 1.0), 0.0, 1.0];
            let w: Vec<Vec<f32>> = (0..3).map(|_| vec(&mut rng, n, -0.5, 1.5, true)).collect();
            let f = vec(&mut rng, n, 0.0, 1.0, false);
            let (mut dist, mut biased) = (vec![0.0; n], vec![0.0; n]);
            on!(
                path,
                distances(
                    x,
                    &w[0],
                    &w[1],
                    &w[2],
                    &f,
                    10.0,
                    1.0 / n as f32,
                    &mut dist,
                    &mut biased
                )
            );
            put("distances", [bits(&dist), bits(&biased)].concat());

            // Ties: few distinct values, so the first of equal minima must win in every lane.
            let coarse: Vec<f32> = (0..n).map(|_| below(&mut rng, 5) as f32 * 0.25).collect();
            put(
                "argmin",
                vec![
                    on!(path, argmin(&biased)) as u32,
                    on!(path, argmin(&coarse)) as u32,
                ],
            );

            let values = vec(&mut rng, n, -1.0, 1.0, true);
            put("sum", vec![on!(path, sum(&values)).to_bits()]);

            let rho = vec(&mut rng, n, 0.0, 1.0, false);
            let mut wp = w[0].clone();
            on!(
                path,
                pull(
                    &mut wp,
                    &rho,
                    uniform(&mut rng, 0.0, 1.0),
                    x[0],
                    FLUSH_BELOW
                )
            );
            put("pull", bits(&wp));

            let act = vec(&mut rng, n, 0.0, 1.0, false);
            let mut a = act.clone();
            on!(path, raise(&mut a, &rho));
            put("raise", bits(&a));
            let mut a = act.clone();
            on!(path, raise_max(&mut a, &rho));
            put("raise_max", bits(&a));

            let mut fr = f.clone();
            on!(path, decay_frequencies(&mut fr, 0.0001));
            put("decay_frequencies", bits(&fr));

            let (neg, decay) = (
                1.0 - uniform(&mut rng, 0.0, 0.1),
                uniform(&mut rng, 0.5, 1.0),
            );
            let (mut v, mut a) = (values.clone(), act.clone());
            on!(
                path,
                values_toward(&mut v, &mut a, -uniform(&mut rng, 0.0, 1.0), neg, decay)
            );
            put("values_toward", [bits(&v), bits(&a)].concat());

            let (mut v, mut a) = (values.clone(), act.clone());
            let mean = uniform(&mut rng, -1.0, 1.0);
            on!(
                path,
                values_away(
                    &mut v,
                    &mut a,
                    uniform(&mut rng, 0.0, 1.0),
                    mean,
                    neg,
                    decay
                )
            );
            put("values_away", [bits(&v), bits(&a)].concat());

            for (c, s) in [(1.0, -1.0), (-1.0, -1.0), (0.0, 1.0)] {
                let (mut v, mut a) = (values.clone(), act.clone());
                let k = uniform(&mut rng, 0.0, 1.0);
                let total = on!(path, shift_then_decay(&mut v, &mut a, k, c, s, neg, decay));
                put(
                    "shift_then_decay",
                    [bits(&v), bits(&a), vec![total.to_bits()]].concat(),
                );
            }
        }
        out
    }

    #[test]
    fn every_supported_path_gives_the_baseline_bits() {
        let paths = [Path::Dispatched, Path::Avx2, Path::Avx512];
        let checked: Vec<Path> = paths.into_iter().filter(|p| p.supported()).collect();
        eprintln!("kernel paths checked against the baseline: {checked:?}");
        for seed in [1, 2, 3] {
            let want = outputs(Path::Baseline, seed);
            for &path in &checked {
                let got = outputs(path, seed);
                assert_eq!(got.len(), want.len());
                for ((name, g), (_, w)) in got.iter().zip(&want) {
                    if let Some(i) = (0..g.len()).find(|&i| g[i] != w[i]) {
                        panic!(
                            "{path:?} {name} (seed {seed}): output {i} is {:#010x} ({}), baseline {:#010x} ({})",
                            g[i],
                            f32::from_bits(g[i]),
                            w[i],
                            f32::from_bits(w[i])
                        );
                    }
                    assert_eq!(g.len(), w.len(), "{path:?} {name}");
                }
            }
        }
    }
}
