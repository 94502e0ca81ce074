//! The reasons of a `Beacon` (the codes are the constants of `Beacon.msg`), their names, and
//! which of them halt the stack.

use kohonav_msgs::Beacon;

/// Why the robot raised a beacon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reason {
    MissionComplete,
    Stuck,
    SensorTimeout,
    OperatorHalt,
    Fault,
}

impl Reason {
    /// Every reason, in code order.
    pub const ALL: [Reason; 5] = [
        Reason::MissionComplete,
        Reason::Stuck,
        Reason::SensorTimeout,
        Reason::OperatorHalt,
        Reason::Fault,
    ];

    /// The `reason` field of the message.
    pub const fn code(self) -> u8 {
        match self {
            Reason::MissionComplete => Beacon::MISSION_COMPLETE,
            Reason::Stuck => Beacon::STUCK,
            Reason::SensorTimeout => Beacon::SENSOR_TIMEOUT,
            Reason::OperatorHalt => Beacon::OPERATOR_HALT,
            Reason::Fault => Beacon::FAULT,
        }
    }

    pub fn from_code(code: u8) -> Option<Reason> {
        Reason::ALL.into_iter().find(|r| r.code() == code)
    }

    /// The constant's name in `Beacon.msg`, e.g. `MISSION_COMPLETE` (bag reports, logs).
    pub const fn name(self) -> &'static str {
        self.names().0
    }

    /// The lower-case name, e.g. `mission_complete` (summaries, stop reasons, the injector's
    /// command line).
    pub const fn key(self) -> &'static str {
        self.names().1
    }

    const fn names(self) -> (&'static str, &'static str) {
        match self {
            Reason::MissionComplete => ("MISSION_COMPLETE", "mission_complete"),
            Reason::Stuck => ("STUCK", "stuck"),
            Reason::SensorTimeout => ("SENSOR_TIMEOUT", "sensor_timeout"),
            Reason::OperatorHalt => ("OPERATOR_HALT", "operator_halt"),
            Reason::Fault => ("FAULT", "fault"),
        }
    }

    /// The reason named `name`, in either spelling ([`Reason::name`] or [`Reason::key`]).
    pub fn from_name(name: &str) -> Option<Reason> {
        Reason::ALL
            .into_iter()
            .find(|r| r.name() == name || r.key() == name)
    }

    /// After this beacon the robot does not go on: the simulator stops, and so does a
    /// recorder told to stop on a halt. SENSOR_TIMEOUT only reports; the robot goes on once
    /// readings arrive again.
    pub const fn halts(self) -> bool {
        !matches!(self, Reason::SensorTimeout)
    }
}

/// Whether the beacon with reason code `code` halts the stack (an unknown code does not).
pub fn halts(code: u8) -> bool {
    Reason::from_code(code).is_some_and(Reason::halts)
}

/// The `Beacon.msg` name of `code`, if it is a known reason.
pub fn name(code: u8) -> Option<&'static str> {
    Reason::from_code(code).map(Reason::name)
}

/// The lower-case name of `code`, if it is a known reason.
pub fn key(code: u8) -> Option<&'static str> {
    Reason::from_code(code).map(Reason::key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_names_and_halts() {
        for (i, r) in Reason::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(r.code()), i);
            assert_eq!(Reason::from_code(r.code()), Some(r));
            assert_eq!(Reason::from_name(r.name()), Some(r));
            assert_eq!(Reason::from_name(r.key()), Some(r));
            assert_eq!(r.key(), r.name().to_ascii_lowercase());
        }
        assert_eq!(name(Beacon::STUCK), Some("STUCK"));
        assert_eq!(key(Beacon::OPERATOR_HALT), Some("operator_halt"));
        assert_eq!(name(5), None);
        assert_eq!(Reason::from_name("Stuck"), None);
        let halting: Vec<u8> = (0..=u8::MAX).filter(|&c| halts(c)).collect();
        assert_eq!(
            halting,
            [
                Beacon::MISSION_COMPLETE,
                Beacon::STUCK,
                Beacon::OPERATOR_HALT,
                Beacon::FAULT
            ]
        );
    }
}
