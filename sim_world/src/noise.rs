//! Unreliable sensors (the paper's §9: the technique "should suit unreliable sensor data"): a
//! seeded model of what can go wrong between the world's truth and a reading.
//!
//! Per reading, in [`Readings`] order, the model draws exactly four numbers from its own stream,
//! whatever the settings and whatever the reading, so the stream's position depends only on how
//! many readings were taken (the simulator and `kohonav experiment` stay in step, and two noise
//! settings see the same random numbers on the same world):
//! 1. **missed detection**: with probability `miss` a wall or target reads `EMPTY`;
//! 2. **wrong class**: otherwise, with probability `swap` a wall reads as a target and a target
//!    as a wall (an `EMPTY` reading stays empty: the model invents no objects);
//! 3. **distance noise**: the distance of a reading still seen becomes `d + σ·z` (z standard
//!    normal, Box–Muller on two uniforms), rounded to the nearest whole cell (halves away from
//!    zero) and clamped to `[0, sensor_range − 1]`, the farthest distance at which a real
//!    object is reported. The result is always a reading a noise-free sensor could give.
//!
//! The noise changes only what the robot is told; collisions and captures are decided by the
//! true world (`World::apply`).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::rng::{KohonavRng, rng_from_seed, unit_f64};
use crate::{Error, Kind, Reading, Readings, Result};

/// The settings of the noise model. `Default` is no noise. Written and read as
/// `sigma=1,miss=0.1,swap=0.02` (any subset of the keys, in any order; missing keys are 0), and
/// serialised in that form, so a summary shows exactly the flag that was given.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct SensorNoise {
    /// Standard deviation of the distance error, in cells (≥ 0).
    pub sigma: f32,
    /// Probability that a wall or target is not detected (`0..=1`).
    pub miss: f32,
    /// Probability that a detected object is reported as the other class (`0..=1`).
    pub swap: f32,
}

impl SensorNoise {
    /// No noise: readings are the truth and no random number is drawn.
    pub const NONE: SensorNoise = SensorNoise {
        sigma: 0.0,
        miss: 0.0,
        swap: 0.0,
    };

    /// Whether every setting is zero.
    pub fn is_off(&self) -> bool {
        self.sigma == 0.0 && self.miss == 0.0 && self.swap == 0.0
    }

    /// Checks each setting.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidSensorNoise(m));
        if !(self.sigma.is_finite() && self.sigma >= 0.0) {
            return bad(format!(
                "sigma must be a finite number of cells >= 0, got {}",
                self.sigma
            ));
        }
        for (key, p) in [("miss", self.miss), ("swap", self.swap)] {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{key} must be a probability in 0..=1, got {p}"));
            }
        }
        Ok(())
    }
}

/// `sigma=S,miss=P,swap=Q`, every key, in that order; `f32`'s shortest form, so it parses back
/// to the same values.
impl fmt::Display for SensorNoise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "sigma={},miss={},swap={}",
            self.sigma, self.miss, self.swap
        )
    }
}

impl FromStr for SensorNoise {
    type Err = Error;

    /// `key=value` pairs separated by commas (`sigma`, `miss`, `swap`; any subset, any order,
    /// each at most once), or `off` for no noise; the result is validated.
    fn from_str(s: &str) -> Result<SensorNoise> {
        let bad = |m: String| Error::InvalidSensorNoise(m);
        let s = s.trim();
        if s == "off" {
            return Ok(SensorNoise::NONE);
        }
        if s.is_empty() {
            return Err(bad(
                "empty; give e.g. sigma=1,miss=0.1,swap=0.02 (or off)".into()
            ));
        }
        let mut noise = SensorNoise::NONE;
        let mut seen = [false; 3];
        for part in s.split(',') {
            let (key, value) = part.split_once('=').ok_or_else(|| {
                bad(format!(
                    "{part:?} is not key=value (keys: sigma, miss, swap)"
                ))
            })?;
            let (key, value) = (key.trim(), value.trim());
            let (slot, field) = match key {
                "sigma" => (0, &mut noise.sigma),
                "miss" => (1, &mut noise.miss),
                "swap" => (2, &mut noise.swap),
                _ => {
                    return Err(bad(format!(
                        "unknown key {key:?} (keys: sigma, miss, swap)"
                    )));
                }
            };
            if std::mem::replace(&mut seen[slot], true) {
                return Err(bad(format!("{key} given twice")));
            }
            *field = value
                .parse()
                .map_err(|_| bad(format!("{key}={value:?} is not a number")))?;
        }
        noise.validate()?;
        Ok(noise)
    }
}

impl TryFrom<String> for SensorNoise {
    type Error = Error;
    fn try_from(s: String) -> Result<SensorNoise> {
        s.parse()
    }
}

impl From<SensorNoise> for String {
    fn from(n: SensorNoise) -> String {
        n.to_string()
    }
}

/// The noise stream of a world: its own stream, apart from the world's and the policy's, so
/// that a noise-free world draws exactly what it always drew.
pub fn noise_stream_seed(world_seed: u64) -> u64 {
    // "sensnois" in ASCII.
    world_seed ^ 0x7365_6e73_6e6f_6973
}

/// The noise model with its random stream, as a world carries it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NoisySensors {
    noise: SensorNoise,
    /// The largest distance reported: `sensor_range − 1`.
    max_distance: u32,
    rng: KohonavRng,
}

impl PartialEq for NoisySensors {
    fn eq(&self, other: &Self) -> bool {
        let bits = |n: &SensorNoise| [n.sigma.to_bits(), n.miss.to_bits(), n.swap.to_bits()];
        bits(&self.noise) == bits(&other.noise)
            && self.max_distance == other.max_distance
            && self.rng == other.rng
    }
}

// Settings are compared bit for bit, so equality is reflexive (validate() refuses NaN anyway).
impl Eq for NoisySensors {}

impl NoisySensors {
    /// The model for a world drawn from `world_seed` whose sensors look `sensor_range` cells.
    pub fn new(noise: SensorNoise, world_seed: u64, sensor_range: u32) -> Result<NoisySensors> {
        noise.validate()?;
        if sensor_range == 0 {
            return Err(Error::InvalidConfig(
                "sensor_range must be at least 1".into(),
            ));
        }
        Ok(NoisySensors {
            noise,
            max_distance: sensor_range - 1,
            rng: rng_from_seed(noise_stream_seed(world_seed)),
        })
    }

    pub fn noise(&self) -> SensorNoise {
        self.noise
    }

    /// What a sensor reports when the truth is `truth` (four draws, see the module docs).
    pub fn corrupt(&mut self, truth: Reading) -> Reading {
        let u_miss = unit_f64(&mut self.rng);
        let u_swap = unit_f64(&mut self.rng);
        // 1 − u is in (0, 1], so its logarithm is finite.
        let u1 = 1.0 - unit_f64(&mut self.rng);
        let u2 = unit_f64(&mut self.rng);
        let kind = match truth.kind {
            Kind::Empty => return truth,
            _ if u_miss < f64::from(self.noise.miss) => return Reading::EMPTY,
            Kind::Wall if u_swap < f64::from(self.noise.swap) => Kind::Target,
            Kind::Target if u_swap < f64::from(self.noise.swap) => Kind::Wall,
            kind => kind,
        };
        // libm, not the platform's: the same bits on every machine.
        let z = libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(std::f64::consts::TAU * u2);
        let noisy = f64::from(truth.distance) + f64::from(self.noise.sigma) * z;
        let distance = noisy.round().clamp(0.0, f64::from(self.max_distance));
        Reading {
            kind,
            distance: distance as f32,
        }
    }

    /// The three readings of one step, left, ahead, right.
    pub fn corrupt_all(&mut self, truth: Readings) -> Readings {
        truth.map(|r| self.corrupt(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_any_subset_in_any_order_and_prints_back() {
        let n: SensorNoise = "swap=0.02, sigma=1,miss=0.1".parse().unwrap();
        assert_eq!(
            n,
            SensorNoise {
                sigma: 1.0,
                miss: 0.1,
                swap: 0.02
            }
        );
        assert_eq!(n.to_string(), "sigma=1,miss=0.1,swap=0.02");
        assert_eq!(n.to_string().parse::<SensorNoise>().unwrap(), n);
        let m: SensorNoise = "miss=0.3".parse().unwrap();
        assert_eq!((m.sigma, m.miss, m.swap), (0.0, 0.3, 0.0));
        assert_eq!("off".parse::<SensorNoise>().unwrap(), SensorNoise::NONE);
        assert!(SensorNoise::NONE.is_off() && !m.is_off());
        let json = serde_json::to_string(&n).unwrap();
        assert_eq!(json, "\"sigma=1,miss=0.1,swap=0.02\"");
        assert_eq!(serde_json::from_str::<SensorNoise>(&json).unwrap(), n);
    }

    #[test]
    fn bad_settings_get_clear_errors() {
        for (text, needle) in [
            ("", "empty"),
            ("sigma", "not key=value"),
            ("noise=1", "unknown key \"noise\""),
            ("sigma=1,sigma=2", "sigma given twice"),
            ("miss=abc", "miss=\"abc\" is not a number"),
            ("miss=1.5", "miss must be a probability in 0..=1, got 1.5"),
            ("swap=-0.1", "swap must be a probability"),
            ("sigma=-1", "sigma must be a finite number of cells >= 0"),
            ("sigma=inf", "sigma must be a finite"),
            ("miss=NaN", "miss must be a probability"),
        ] {
            let e = text.parse::<SensorNoise>().unwrap_err().to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
            assert!(e.starts_with("invalid sensor noise"), "{e}");
        }
        assert!(serde_json::from_str::<SensorNoise>("\"miss=2\"").is_err());
    }

    #[test]
    fn each_reading_takes_four_draws_whatever_happens() {
        let noise = SensorNoise {
            sigma: 2.0,
            miss: 0.5,
            swap: 0.5,
        };
        let mut a = NoisySensors::new(noise, 9, 40).unwrap();
        let mut b = NoisySensors::new(SensorNoise::NONE, 9, 40).unwrap();
        for r in [Reading::EMPTY, Reading::wall(3), Reading::target(20)] {
            a.corrupt(r);
            b.corrupt(r);
        }
        assert_eq!(a.rng, b.rng, "the stream moved by the same amount");
    }

    #[test]
    fn off_settings_give_the_truth() {
        let mut m = NoisySensors::new(SensorNoise::NONE, 3, 40).unwrap();
        for d in 0..40 {
            assert_eq!(m.corrupt(Reading::wall(d)), Reading::wall(d));
            assert_eq!(m.corrupt(Reading::target(d)), Reading::target(d));
        }
        assert!(m.corrupt(Reading::EMPTY).distance.is_nan());
    }
}
