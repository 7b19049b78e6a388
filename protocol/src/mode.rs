//! How an episode's initial state was chosen: [`ResetMode`], what a `reset` command asks for, and
//! [`DemoMode`], what a stored demo records (a reset mode, or how it came in without one).

use serde::{Deserialize, Serialize};
use sim::InitSpace;

/// How a reset chooses the episode's initial state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResetMode {
    /// Sampled from DAPG's original space.
    Original,
    /// Sampled from the paper's restrictive space.
    Restrictive,
    /// Sampled from the paper's full space.
    Full,
    /// Given by the caller.
    Explicit,
    /// The next entry of the corrective queue.
    Corrective,
    /// The running session's next state (an original, a queue entry or a random extra).
    Session,
}

/// A mode name that is not one of the known ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mode `{given}`; modes are {expected}")]
pub struct ModeError {
    /// What was given.
    pub given: String,
    /// The names that would have been understood, comma-separated.
    pub expected: &'static str,
}

impl ResetMode {
    /// Every mode, in the order the page lists them.
    pub const ALL: [ResetMode; 6] = [
        ResetMode::Original,
        ResetMode::Restrictive,
        ResetMode::Full,
        ResetMode::Explicit,
        ResetMode::Corrective,
        ResetMode::Session,
    ];

    /// The name on the wire and in episode files.
    pub fn as_str(self) -> &'static str {
        match self {
            ResetMode::Original => "original",
            ResetMode::Restrictive => "restrictive",
            ResetMode::Full => "full",
            ResetMode::Explicit => "explicit",
            ResetMode::Corrective => "corrective",
            ResetMode::Session => "session",
        }
    }

    /// The space a sampled mode draws from.
    pub fn space(self) -> Option<InitSpace> {
        match self {
            ResetMode::Original => Some(InitSpace::Original),
            ResetMode::Restrictive => Some(InitSpace::Restrictive),
            ResetMode::Full => Some(InitSpace::Full),
            ResetMode::Explicit | ResetMode::Corrective | ResetMode::Session => None,
        }
    }

    /// The sampled mode of a space.
    pub fn of_space(space: InitSpace) -> Self {
        match space {
            InitSpace::Original => ResetMode::Original,
            InitSpace::Restrictive => ResetMode::Restrictive,
            InitSpace::Full => ResetMode::Full,
        }
    }
}

impl std::str::FromStr for ResetMode {
    type Err = ModeError;

    fn from_str(s: &str) -> Result<Self, ModeError> {
        ResetMode::ALL.into_iter().find(|m| m.as_str() == s).ok_or_else(|| ModeError {
            given: s.to_string(),
            expected: "original, restrictive, full, explicit, corrective, session",
        })
    }
}

impl std::fmt::Display for ResetMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How a stored demo's initial state was chosen: the reset mode it was recorded in, or how it
/// reached the store without one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DemoMode {
    /// Recorded after a reset in DAPG's original space.
    Original,
    /// Recorded after a reset in the paper's restrictive space.
    Restrictive,
    /// Recorded after a reset in the paper's full space.
    Full,
    /// Recorded from a state the caller gave (or a saved demo's, recorded again).
    Explicit,
    /// Recorded at a corrective-queue entry.
    Corrective,
    /// Recorded at a state a session armed (its tags say which session, and original or extra).
    Session,
    /// Uploaded as a DAPG pickle (`POST /api/demos`).
    Uploaded,
    /// Imported from a dataset (`dexrec import`).
    Imported,
}

impl DemoMode {
    /// Every mode.
    pub const ALL: [DemoMode; 8] = [
        DemoMode::Original,
        DemoMode::Restrictive,
        DemoMode::Full,
        DemoMode::Explicit,
        DemoMode::Corrective,
        DemoMode::Session,
        DemoMode::Uploaded,
        DemoMode::Imported,
    ];

    /// The name in the index and on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            DemoMode::Original => "original",
            DemoMode::Restrictive => "restrictive",
            DemoMode::Full => "full",
            DemoMode::Explicit => "explicit",
            DemoMode::Corrective => "corrective",
            DemoMode::Session => "session",
            DemoMode::Uploaded => "uploaded",
            DemoMode::Imported => "imported",
        }
    }
}

impl From<ResetMode> for DemoMode {
    fn from(m: ResetMode) -> Self {
        match m {
            ResetMode::Original => DemoMode::Original,
            ResetMode::Restrictive => DemoMode::Restrictive,
            ResetMode::Full => DemoMode::Full,
            ResetMode::Explicit => DemoMode::Explicit,
            ResetMode::Corrective => DemoMode::Corrective,
            ResetMode::Session => DemoMode::Session,
        }
    }
}

impl std::str::FromStr for DemoMode {
    type Err = ModeError;

    fn from_str(s: &str) -> Result<Self, ModeError> {
        DemoMode::ALL.into_iter().find(|m| m.as_str() == s).ok_or_else(|| ModeError {
            given: s.to_string(),
            expected: "original, restrictive, full, explicit, corrective, session, uploaded, imported",
        })
    }
}

impl std::fmt::Display for DemoMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `Option<ResetMode>` on the wire as the page reads it: the mode's name, `free` before any reset.
pub mod free_or_reset {
    use serde::{Deserialize, Deserializer, Serializer};

    use super::ResetMode;

    /// The name shown before any reset.
    pub const FREE: &str = "free";

    /// Writes the mode's name, or `free`.
    pub fn serialize<S: Serializer>(mode: &Option<ResetMode>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(mode.map_or(FREE, ResetMode::as_str))
    }

    /// Reads a mode's name, or `free`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<ResetMode>, D::Error> {
        let name = String::deserialize(d)?;
        if name == FREE {
            return Ok(None);
        }
        name.parse().map(Some).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unknown_ones_say_what_is_known() {
        for m in ResetMode::ALL {
            assert_eq!(m.as_str().parse::<ResetMode>().unwrap(), m);
            assert_eq!(serde_json::to_value(m).unwrap(), m.as_str());
            assert_eq!(DemoMode::from(m).as_str(), m.as_str());
        }
        for m in DemoMode::ALL {
            assert_eq!(m.as_str().parse::<DemoMode>().unwrap(), m);
            assert_eq!(serde_json::to_value(m).unwrap(), m.as_str());
        }
        let e = "jump".parse::<ResetMode>().unwrap_err().to_string();
        assert_eq!(e, "unknown mode `jump`; modes are original, restrictive, full, explicit, corrective, session");
        assert!("uploaded".parse::<ResetMode>().is_err() && "uploaded".parse::<DemoMode>().is_ok());
        for space in [InitSpace::Original, InitSpace::Restrictive, InitSpace::Full] {
            assert_eq!(ResetMode::of_space(space).space(), Some(space));
        }
    }
}
