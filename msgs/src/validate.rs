//! The contract stated in the `.msg` comments, checked.

use crate::{Beacon, Move, Outcome, SensorReading};

/// A message that breaks its contract.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    #[error("{message}.{field} = {value} is none of the message's constants")]
    UnknownConstant {
        message: &'static str,
        field: &'static str,
        value: u8,
    },
    #[error(r#"SensorReading.header.frame_id is {0:?}; it must be "left", "ahead" or "right""#)]
    UnknownSensorFrame(String),
    #[error("SensorReading.max_range is {0}; it must be finite and > 0")]
    BadMaxRange(f32),
    #[error("SensorReading.distance is {0} with kind EMPTY; it must be NaN")]
    DistanceWhenEmpty(f32),
    #[error(
        "SensorReading.distance is {distance} with kind {kind}; it must be finite, >= 0 and <= max_range ({max_range})"
    )]
    BadDistance {
        kind: u8,
        distance: f32,
        max_range: f32,
    },
    #[error("Outcome.targets_remaining is {0}; it must be >= 0, or -1 when unknown")]
    BadTargetsRemaining(i32),
}

fn constant(
    message: &'static str,
    field: &'static str,
    value: u8,
    last: u8,
) -> Result<(), ValidationError> {
    if value <= last {
        Ok(())
    } else {
        Err(ValidationError::UnknownConstant {
            message,
            field,
            value,
        })
    }
}

impl SensorReading {
    /// `kind` is a constant; `frame_id` is `left`, `ahead` or `right`;
    /// `max_range` is finite and positive; `distance` is NaN if and only if
    /// `kind` is EMPTY, and otherwise finite, >= 0 and <= `max_range`.
    pub fn validate(&self) -> Result<(), ValidationError> {
        constant("SensorReading", "kind", self.kind, Self::TARGET)?;
        if !Self::FRAME_IDS.contains(&self.header.frame_id.as_str()) {
            return Err(ValidationError::UnknownSensorFrame(
                self.header.frame_id.clone(),
            ));
        }
        if !(self.max_range.is_finite() && self.max_range > 0.0) {
            return Err(ValidationError::BadMaxRange(self.max_range));
        }
        if self.kind == Self::EMPTY {
            if !self.distance.is_nan() {
                return Err(ValidationError::DistanceWhenEmpty(self.distance));
            }
        } else if !(self.distance.is_finite()
            && self.distance >= 0.0
            && self.distance <= self.max_range)
        {
            return Err(ValidationError::BadDistance {
                kind: self.kind,
                distance: self.distance,
                max_range: self.max_range,
            });
        }
        Ok(())
    }
}

impl Move {
    /// `move` is LEFT, AHEAD or RIGHT.
    pub fn validate(&self) -> Result<(), ValidationError> {
        constant("Move", "move", self.r#move, Self::RIGHT)
    }
}

impl Outcome {
    /// `result` is a constant; `targets_remaining` is >= -1.
    pub fn validate(&self) -> Result<(), ValidationError> {
        constant("Outcome", "result", self.result, Self::COLLISION)?;
        if self.targets_remaining < Self::TARGETS_UNKNOWN {
            return Err(ValidationError::BadTargetsRemaining(self.targets_remaining));
        }
        Ok(())
    }
}

impl Beacon {
    /// `reason` is a constant.
    pub fn validate(&self) -> Result<(), ValidationError> {
        constant("Beacon", "reason", self.reason, Self::FAULT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin_interfaces::Time;

    fn reading(frame: &str, kind: u8, distance: f32) -> SensorReading {
        SensorReading::seen(Time::new(1, 2), frame, 3, kind, distance, 40.0)
    }

    #[test]
    fn sensor_reading() {
        assert_eq!(reading("left", SensorReading::WALL, 0.0).validate(), Ok(()));
        assert_eq!(
            reading("right", SensorReading::TARGET, 40.0).validate(),
            Ok(())
        );
        assert_eq!(
            SensorReading::empty(Time::default(), "ahead", 0, 40.0).validate(),
            Ok(())
        );
        assert_eq!(
            reading("ahead", 3, 1.0).validate(),
            Err(ValidationError::UnknownConstant {
                message: "SensorReading",
                field: "kind",
                value: 3
            })
        );
        assert_eq!(
            reading("front", SensorReading::WALL, 1.0).validate(),
            Err(ValidationError::UnknownSensorFrame("front".into()))
        );
        assert_eq!(
            reading("left", SensorReading::EMPTY, 1.0).validate(),
            Err(ValidationError::DistanceWhenEmpty(1.0))
        );
        for bad in [f32::NAN, -1.0, 40.5, f32::INFINITY] {
            assert!(matches!(
                reading("left", SensorReading::TARGET, bad).validate(),
                Err(ValidationError::BadDistance { .. })
            ));
        }
        let mut r = reading("left", SensorReading::WALL, 1.0);
        r.max_range = 0.0;
        assert_eq!(r.validate(), Err(ValidationError::BadMaxRange(0.0)));
        let msg = reading("left", 7, 1.0).validate().unwrap_err().to_string();
        assert_eq!(
            msg,
            "SensorReading.kind = 7 is none of the message's constants"
        );
    }

    #[test]
    fn others() {
        let m = |mv| Move {
            r#move: mv,
            ..Move::default()
        };
        assert_eq!(m(Move::RIGHT).validate(), Ok(()));
        assert!(m(3).validate().is_err());
        let o = |result, targets_remaining| Outcome {
            result,
            targets_remaining,
            ..Outcome::default()
        };
        assert_eq!(o(Outcome::CAPTURE, -1).validate(), Ok(()));
        assert_eq!(o(Outcome::COLLISION, 39).validate(), Ok(()));
        assert!(o(3, 0).validate().is_err());
        assert_eq!(
            o(Outcome::NOTHING, -2).validate(),
            Err(ValidationError::BadTargetsRemaining(-2))
        );
        let b = |reason| Beacon {
            reason,
            ..Beacon::default()
        };
        assert_eq!(b(Beacon::FAULT).validate(), Ok(()));
        assert!(b(5).validate().is_err());
    }
}
