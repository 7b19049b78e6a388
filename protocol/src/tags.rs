//! Demo tags: [`SystemTag`], the ones the daemon writes and acts on, each with one spelling
//! (parsed and formatted here only), [`check_tags`], the rules for the ones people give, and
//! [`Tags`], a set of them that passed (what `save` and `PATCH /api/demos/{id}` carry). Each tag
//! follows the rule of every name a person gives ([`crate::label`]).
//!
//! A demo's tags are free strings (`PATCH /api/demos/{id}` sets them); those that parse as a
//! [`SystemTag`] mean something to the system: [`SystemTag::Excluded`] keeps a demo out of
//! training, [`SystemTag::Queue`] and [`SystemTag::Rerecord`] say where its initial state came
//! from, [`SystemTag::Session`] with [`SystemTag::Original`] or [`SystemTag::Extra`] which
//! session it was recorded for and as what, the others how the demo came to be.

/// Most tags a demo may carry.
pub const MAX_TAGS: usize = 32;
/// Longest tag, in characters (the rule of every label: [`crate::label::MAX_LABEL_CHARS`]).
pub const MAX_TAG_CHARS: usize = crate::label::MAX_LABEL_CHARS;

/// A tag the system writes or reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SystemTag {
    /// `excluded`: the demonstrator kept it out of training (jobs refuse it, the page does not
    /// select it).
    Excluded,
    /// `incomplete`: the episode was cut off (recovered after a crash).
    Incomplete,
    /// `recovered`: found half-written at start and stored as far as it went.
    Recovered,
    /// `simulated`: recorded by a simulated demonstrator (`dexrec collect`, the fixture).
    Simulated,
    /// `uploaded`: came in through `POST /api/demos`.
    Uploaded,
    /// `imported`: came in through `dexrec import`.
    Imported,
    /// `dapg`: came in as a hand_dapg pickle.
    Dapg,
    /// `lerobot`: imported from a LeRobot dataset.
    Lerobot,
    /// `minari`: imported from a Minari dataset.
    Minari,
    /// `replay-reproduced`: its recorded actions, replayed, reproduce its observations.
    ReplayReproduced,
    /// `replay-diverged`: they do not (the reconstructed states are the simulator's).
    ReplayDiverged,
    /// `queue:N`: recorded at corrective-queue entry N.
    Queue(i64),
    /// `rerecord:D`: records saved demo D's initial state again.
    Rerecord(i64),
    /// `session:S`: recorded for session S (at a state it armed).
    Session(i64),
    /// `original`: one of its session's originals.
    Original,
    /// `extra`: one of its session's extras.
    Extra,
}

impl SystemTag {
    /// The tags without an argument, with their spellings.
    const NAMED: [(SystemTag, &'static str); 13] = [
        (SystemTag::Excluded, "excluded"),
        (SystemTag::Incomplete, "incomplete"),
        (SystemTag::Recovered, "recovered"),
        (SystemTag::Simulated, "simulated"),
        (SystemTag::Uploaded, "uploaded"),
        (SystemTag::Imported, "imported"),
        (SystemTag::Dapg, "dapg"),
        (SystemTag::Lerobot, "lerobot"),
        (SystemTag::Minari, "minari"),
        (SystemTag::ReplayReproduced, "replay-reproduced"),
        (SystemTag::ReplayDiverged, "replay-diverged"),
        (SystemTag::Original, "original"),
        (SystemTag::Extra, "extra"),
    ];

    /// The system tag `tag` spells, if it is one (`None` for a person's own tag).
    pub fn parse(tag: &str) -> Option<SystemTag> {
        if let Some((t, _)) = Self::NAMED.iter().find(|(_, name)| *name == tag) {
            return Some(*t);
        }
        let (kind, n) = tag.split_once(':')?;
        // Only the canonical spelling of the number: `queue:07` is someone's own tag.
        let n: i64 = n.parse().ok().filter(|v: &i64| v.to_string() == n)?;
        match kind {
            "queue" => Some(SystemTag::Queue(n)),
            "rerecord" => Some(SystemTag::Rerecord(n)),
            "session" => Some(SystemTag::Session(n)),
            _ => None,
        }
    }

    /// Whether `tags` holds this one.
    pub fn is_in<S: AsRef<str>>(self, tags: &[S]) -> bool {
        tags.iter().any(|t| SystemTag::parse(t.as_ref()) == Some(self))
    }
}

impl std::fmt::Display for SystemTag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SystemTag::Queue(n) => write!(f, "queue:{n}"),
            SystemTag::Rerecord(d) => write!(f, "rerecord:{d}"),
            SystemTag::Session(s) => write!(f, "session:{s}"),
            named => {
                let name = Self::NAMED.iter().find(|(t, _)| t == named).map_or("", |(_, n)| n);
                f.write_str(name)
            }
        }
    }
}

impl From<SystemTag> for String {
    fn from(t: SystemTag) -> String {
        t.to_string()
    }
}

/// What is wrong with a set of tags someone gave.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TagError {
    /// More than [`MAX_TAGS`].
    #[error("tags: {given} given, at most {MAX_TAGS}")]
    TooMany {
        /// How many were given.
        given: usize,
    },
    /// Empty (after trimming) or longer than [`MAX_TAG_CHARS`].
    #[error("tags[{index}]: give 1 to {MAX_TAG_CHARS} characters")]
    Length {
        /// Which tag.
        index: usize,
    },
    /// A control character (NUL, newline, ...), a bidirectional override or markup (`<`, `>`).
    #[error("tags[{index}]: {}", crate::label::CHARACTERS_RULE)]
    Control {
        /// Which tag.
        index: usize,
    },
    /// The same tag twice.
    #[error("tags[{index}]: `{tag}` is listed twice")]
    Repeated {
        /// Which tag.
        index: usize,
        /// The tag.
        tag: String,
    },
}

/// Checks a set of tags a person gave (trimmed, 1 to [`MAX_TAG_CHARS`] characters, none of the
/// characters [`crate::label`] refuses, at most [`MAX_TAGS`], no repeats); returns them
/// trimmed, or what is wrong with which one.
pub fn check_tags(tags: &[String]) -> Result<Vec<String>, TagError> {
    if tags.len() > MAX_TAGS {
        return Err(TagError::TooMany { given: tags.len() });
    }
    let mut out: Vec<String> = Vec::with_capacity(tags.len());
    for (index, t) in tags.iter().enumerate() {
        let t = match crate::label::check_label(t) {
            Ok(t) => t,
            Err(crate::label::LabelError::Length) => return Err(TagError::Length { index }),
            Err(crate::label::LabelError::Character) => return Err(TagError::Control { index }),
        };
        if out.iter().any(|o| o == t) {
            return Err(TagError::Repeated { index, tag: t.to_string() });
        }
        out.push(t.to_string());
    }
    Ok(out)
}

/// Tags a person gave that passed [`check_tags`] (trimmed): the only way a command or a REST
/// body carries tags, so every tag the daemon is handed follows the rules.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "Vec<String>", into = "Vec<String>")]
pub struct Tags(Vec<String>);

impl Tags {
    /// Checks `tags` ([`check_tags`]).
    pub fn new(tags: &[String]) -> Result<Tags, TagError> {
        check_tags(tags).map(Tags)
    }

    /// No tags.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The tags, trimmed.
    pub fn as_slice(&self) -> &[String] {
        &self.0
    }

    /// The tags, trimmed.
    pub fn into_vec(self) -> Vec<String> {
        self.0
    }
}

impl TryFrom<Vec<String>> for Tags {
    type Error = TagError;

    fn try_from(tags: Vec<String>) -> Result<Tags, TagError> {
        Tags::new(&tags)
    }
}

impl From<Tags> for Vec<String> {
    fn from(t: Tags) -> Vec<String> {
        t.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_system_tag_has_one_spelling_that_parses_back() {
        let all = [
            SystemTag::Excluded,
            SystemTag::Incomplete,
            SystemTag::Recovered,
            SystemTag::Simulated,
            SystemTag::Uploaded,
            SystemTag::Imported,
            SystemTag::Dapg,
            SystemTag::Lerobot,
            SystemTag::Minari,
            SystemTag::ReplayReproduced,
            SystemTag::ReplayDiverged,
            SystemTag::Queue(3),
            SystemTag::Rerecord(12),
            SystemTag::Session(4),
            SystemTag::Original,
            SystemTag::Extra,
        ];
        for t in all {
            assert_eq!(SystemTag::parse(&t.to_string()), Some(t), "{t}");
        }
        assert_eq!(SystemTag::Queue(3).to_string(), "queue:3");
        assert_eq!(SystemTag::Rerecord(12).to_string(), "rerecord:12");
        assert_eq!(SystemTag::Excluded.to_string(), "excluded");
        assert_eq!(SystemTag::Session(4).to_string(), "session:4");
        assert_eq!(
            (SystemTag::Original.to_string(), SystemTag::Extra.to_string()),
            ("original".into(), "extra".into())
        );
        for own in ["good", "queue:", "queue:x", "queue:07", "rerecord:1:2", "Excluded", "other:3"] {
            assert_eq!(SystemTag::parse(own), None, "{own} is a person's tag");
        }
        assert!(SystemTag::Excluded.is_in(&["a", "excluded"]) && !SystemTag::Excluded.is_in(&["excluded!"]));
    }

    #[test]
    fn tags_people_give_are_trimmed_and_checked() {
        let ok = check_tags(&[" good ".into(), "queue:3".into()]).unwrap();
        assert_eq!(ok, ["good", "queue:3"]);
        assert_eq!(check_tags(&vec!["t".into(); 33]), Err(TagError::TooMany { given: 33 }));
        assert_eq!(check_tags(&["a".into(), " ".into()]), Err(TagError::Length { index: 1 }));
        assert_eq!(check_tags(&["x".repeat(65)]), Err(TagError::Length { index: 0 }));
        assert_eq!(check_tags(&["a\0b".into()]), Err(TagError::Control { index: 0 }));
        assert_eq!(check_tags(&["a".into(), "a ".into()]), Err(TagError::Repeated { index: 1, tag: "a".into() }));
        assert_eq!(TagError::Repeated { index: 1, tag: "a".into() }.to_string(), "tags[1]: `a` is listed twice");
    }

    #[test]
    fn tags_in_a_message_are_checked_as_they_are_parsed() {
        let t: Tags = serde_json::from_str(r#"[" a ", "b"]"#).unwrap();
        assert_eq!(t.as_slice(), ["a", "b"]);
        assert_eq!(serde_json::to_string(&t).unwrap(), r#"["a","b"]"#);
        for (bad, why) in [
            (serde_json::json!(vec!["t"; 10_000]), "tags: 10000 given, at most 32"),
            (serde_json::json!(["x".repeat(1 << 20)]), "tags[0]: give 1 to 64 characters"),
            (serde_json::json!(["ok", ""]), "tags[1]: give 1 to 64 characters"),
            (serde_json::json!(["   "]), "tags[0]: give 1 to 64 characters"),
            (serde_json::json!(["a\u{0}b"]), "tags[0]: control characters"),
            (serde_json::json!(["<script>"]), "tags[0]: control characters"),
            (serde_json::json!(["abc\u{202e}"]), "tags[0]: control characters"),
        ] {
            let e = serde_json::from_value::<Tags>(bad).unwrap_err().to_string();
            assert!(e.starts_with(why), "{e}");
        }
    }
}
