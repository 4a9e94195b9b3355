//! The arm units standoff speaks to, by protocol: each one's name (as
//! `bridge run --unit`, a scene's `unit = …` and `sim-arm --protocol`
//! spell it), its default status and command channels and its status
//! rate. One table for the bridge and the simulated unit, so that the two
//! sides cannot drift apart (issue 32); `docs/real-arms.md` describes each.

/// An arm unit's protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum UnitKind {
    /// standoff's servo protocol (`servo_status_t` / `servo_command_t`): an RRC unit.
    Standoff,
    /// Drake's iiwa driver in position mode (`lcmt_iiwa_status` / `lcmt_iiwa_command`).
    DrakeIiwa,
    /// Drake's Franka driver with `--control_mode=position` (`lcmt_panda_status` / `lcmt_panda_command`).
    DrakePanda,
}

/// Every unit, in the order help texts list them.
pub const ALL: [UnitKind; 3] = [UnitKind::Standoff, UnitKind::DrakeIiwa, UnitKind::DrakePanda];

/// Every unit's name, in [`ALL`]'s order.
pub const NAMES: [&str; 3] = ["standoff", "drake-iiwa", "drake-panda"];

impl UnitKind {
    /// Its name, as `--unit` and `--protocol` take it.
    pub fn name(self) -> &'static str {
        match self {
            UnitKind::Standoff => NAMES[0],
            UnitKind::DrakeIiwa => NAMES[1],
            UnitKind::DrakePanda => NAMES[2],
        }
    }

    /// The unit of `name`; the error lists the known ones.
    pub fn parse(name: &str) -> Result<Self, UnknownUnit> {
        ALL.into_iter().find(|u| u.name() == name).ok_or_else(|| UnknownUnit(name.to_owned()))
    }

    /// Its default (status, command) channels.
    pub fn channels(self) -> (&'static str, &'static str) {
        match self {
            UnitKind::Standoff => ("STANDOFF_STATUS", "STANDOFF_COMMAND"),
            UnitKind::DrakeIiwa => ("IIWA_STATUS", "IIWA_COMMAND"),
            UnitKind::DrakePanda => ("PANDA_STATUS", "PANDA_COMMAND"),
        }
    }

    /// The rate it publishes its status at (Hz): RRC's servo-level
    /// interface 400, Drake's iiwa driver 200, libfranka's loop 1 000.
    pub fn status_rate_hz(self) -> f64 {
        match self {
            UnitKind::Standoff => 400.0,
            UnitKind::DrakeIiwa => 200.0,
            UnitKind::DrakePanda => 1000.0,
        }
    }
}

impl std::fmt::Display for UnitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A unit name that is none of [`NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown unit `{name}`: known are {known}", name = .0, known = NAMES.join(", "))]
pub struct UnknownUnit(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_to_its_unit_and_an_unknown_one_lists_the_known() {
        for u in ALL {
            assert_eq!(UnitKind::parse(u.name()), Ok(u));
            assert_eq!(u.to_string(), u.name());
        }
        let e = UnitKind::parse("drake-ur5").unwrap_err().to_string(); // ok: unit test
        assert_eq!(e, "unknown unit `drake-ur5`: known are standoff, drake-iiwa, drake-panda");
    }
}
