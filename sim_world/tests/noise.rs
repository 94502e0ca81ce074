//! The sensor-noise model: its rates, measured over many readings, match its settings within
//! sampling error; it changes only what the robot is told, never the world; a world without
//! noise reads and serialises exactly as before.

use sim_world::{
    Heading, Kind, Move, NoisySensors, Outcome, Reading, SensorNoise, World, noise_stream_seed,
};

const N: u64 = 200_000;

/// `count` successes of `n` trials lie within 4 standard deviations of a binomial(n, p).
fn within_4_sigma(what: &str, count: u64, n: u64, p: f64) {
    let (mean, sd) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
    assert!(
        (count as f64 - mean).abs() <= 4.0 * sd,
        "{what}: {count} of {n}, expected {mean:.0} ± {:.0} (4σ)",
        4.0 * sd
    );
}

fn noise(sigma: f32, miss: f32, swap: f32) -> SensorNoise {
    SensorNoise { sigma, miss, swap }
}

#[test]
fn missed_detections_and_swapped_classes_occur_at_their_rates() {
    // miss alone, then swap alone, then both (swap is then a rate among the detections).
    for (setting, seed) in [
        (noise(0.0, 0.1, 0.0), 1),
        (noise(0.0, 0.0, 0.02), 2),
        (noise(1.0, 0.3, 0.1), 3),
    ] {
        let mut model = NoisySensors::new(setting, seed, 40).unwrap();
        for truth in [Reading::wall(10), Reading::target(10)] {
            let (mut missed, mut swapped) = (0, 0);
            for _ in 0..N {
                let r = model.corrupt(truth);
                match r.kind {
                    Kind::Empty => {
                        missed += 1;
                        assert!(r.distance.is_nan(), "a missed reading has no distance");
                    }
                    k if k != truth.kind => swapped += 1,
                    _ => {}
                }
            }
            let label = format!("{setting} on {:?}", truth.kind);
            within_4_sigma(&format!("{label}: missed"), missed, N, setting.miss.into());
            within_4_sigma(
                &format!("{label}: swapped among the detected"),
                swapped,
                N - missed,
                setting.swap.into(),
            );
        }
    }
}

/// Φ, the standard normal distribution function.
fn phi(x: f64) -> f64 {
    0.5 * (1.0 + libm::erf(x / std::f64::consts::SQRT_2))
}

#[test]
fn distance_errors_have_the_standard_deviation_of_rounded_gaussian_noise() {
    // Truth 20 cells of a 40-cell sensor (reported range 0..=39): clamping is at least 19 cells
    // (6σ for σ = 3) away, so it does not bite. The error is round(σz): its exact standard
    // deviation is the rounded normal's, sqrt(Σ k² P(k)) with P(k) = Φ((k+½)/σ) − Φ((k−½)/σ)
    // (about sqrt(σ² + 1/12)). Tolerance: 4 standard errors of the sample mean (for the bias)
    // and of the sample standard deviation (delta method, sqrt((μ4 − s⁴) / (4 n s²))).
    for (sigma, seed) in [(0.5f32, 4), (1.0, 5), (3.0, 6)] {
        let s = f64::from(sigma);
        let (mut var, mut m4) = (0.0, 0.0);
        for k in -40i32..=40 {
            let k = f64::from(k);
            let p = phi((k + 0.5) / s) - phi((k - 0.5) / s);
            var += k * k * p;
            m4 += k.powi(4) * p;
        }
        let want_sd = var.sqrt();
        let se_mean = want_sd / (N as f64).sqrt();
        let se_sd = ((m4 - var * var) / (4.0 * N as f64 * var)).sqrt();

        let mut model = NoisySensors::new(noise(sigma, 0.0, 0.0), seed, 40).unwrap();
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..N {
            let r = model.corrupt(Reading::wall(20));
            assert_eq!(r.kind, Kind::Wall);
            assert_eq!(
                r.distance,
                r.distance.round(),
                "whole cells: {}",
                r.distance
            );
            let e = f64::from(r.distance) - 20.0;
            sum += e;
            sum2 += e * e;
        }
        let mean = sum / N as f64;
        let sd = ((sum2 - N as f64 * mean * mean) / (N - 1) as f64).sqrt();
        assert!(
            mean.abs() <= 4.0 * se_mean,
            "σ={sigma}: mean error {mean:.4}, tolerance {:.4}",
            4.0 * se_mean
        );
        assert!(
            (sd - want_sd).abs() <= 4.0 * se_sd,
            "σ={sigma}: sample sd {sd:.4}, want {want_sd:.4} ± {:.4}",
            4.0 * se_sd
        );
    }
}

#[test]
fn noisy_distances_stay_whole_and_within_the_sensors_range() {
    let mut model = NoisySensors::new(noise(3.0, 0.0, 0.0), 7, 40).unwrap();
    let (mut at_zero, mut at_max) = (0, 0);
    for d in [0, 1, 38, 39] {
        for _ in 0..20_000 {
            let r = model.corrupt(Reading::target(d));
            assert!((0.0..=39.0).contains(&r.distance), "{r:?}");
            assert_eq!(r.distance, r.distance.round());
            at_zero += u32::from(r.distance == 0.0);
            at_max += u32::from(r.distance == 39.0);
        }
    }
    assert!(
        at_zero > 1000 && at_max > 1000,
        "clamping bites at both ends"
    );
}

/// 7×7, robot at (3,3) facing north; a target 1 cell ahead, a wall to the right-ahead.
fn small_world() -> World {
    let text = "\
        .......\n\
        .......\n\
        ...o...\n\
        ...^...\n\
        .......\n\
        .......\n\
        .......\n";
    World::from_text(text, 7).unwrap()
}

#[test]
fn noise_changes_what_the_robot_is_told_not_the_world() {
    // Nothing is ever detected, yet moving ahead captures the target the robot cannot see.
    let mut w = small_world();
    w.set_sensor_noise(noise(0.0, 1.0, 0.0), 11).unwrap();
    assert_eq!(w.sensor_noise(), noise(0.0, 1.0, 0.0));
    assert!(w.observe().iter().all(|r| r.kind == Kind::Empty));
    assert_eq!(
        w.sense()[1],
        Reading::target(0),
        "sense() is still the truth"
    );
    assert_eq!(w.apply(Move::Ahead), Outcome::Capture);
    assert_eq!(w.targets_remaining(), 0);

    // Every class swapped: a wall reads as a target, and moving into it is still a collision.
    let mut w = World::from_text(".#.\n.^.\n...\n", 3).unwrap();
    w.set_sensor_noise(noise(0.0, 0.0, 1.0), 12).unwrap();
    assert_eq!(w.observe()[1].kind, Kind::Target);
    let before = w.robot();
    assert_eq!(w.apply(Move::Ahead), Outcome::Collision);
    assert_eq!(w.robot(), before);
    assert_eq!(w.robot().heading, Heading::N);
}

#[test]
fn a_world_without_noise_reads_and_serialises_as_before() {
    let plain = small_world();
    let mut off = small_world();
    off.set_sensor_noise(SensorNoise::NONE, 5).unwrap();
    assert_eq!(off, plain);
    assert_eq!(
        serde_json::to_string(&off).unwrap(),
        serde_json::to_string(&plain).unwrap()
    );
    assert_eq!(
        format!("{:?}", off.observe()),
        format!("{:?}", plain.sense())
    );
    // Turning noise off again removes the model entirely.
    let mut w = small_world();
    w.set_sensor_noise(noise(1.0, 0.1, 0.0), 5).unwrap();
    assert_ne!(w, plain);
    w.set_sensor_noise("off".parse().unwrap(), 5).unwrap();
    assert_eq!(w, plain);
    // Bad settings are refused with the model's own message.
    let e = w
        .set_sensor_noise(noise(0.0, 2.0, 0.0), 5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("miss must be a probability"), "{e}");
}

#[test]
fn the_noise_stream_is_the_world_seeds_own() {
    let observed = |seed: u64| {
        let mut w = small_world();
        w.set_sensor_noise(noise(2.0, 0.2, 0.1), seed).unwrap();
        (0..200).map(|_| w.observe()).collect::<Vec<_>>()
    };
    let a = observed(21);
    assert_eq!(format!("{a:?}"), format!("{:?}", observed(21)), "seeded");
    assert_ne!(format!("{a:?}"), format!("{:?}", observed(22)));
    // The stream is named apart from the world's own seed.
    assert_ne!(noise_stream_seed(21), 21);
    // A world carries its model (and its stream's position) through serde.
    let mut w = small_world();
    w.set_sensor_noise(noise(2.0, 0.2, 0.1), 21).unwrap();
    w.observe();
    let mut back: World = serde_json::from_str(&serde_json::to_string(&w).unwrap()).unwrap();
    assert_eq!(back, w);
    assert_eq!(
        format!("{:?}", back.observe()),
        format!("{:?}", w.observe())
    );
}
