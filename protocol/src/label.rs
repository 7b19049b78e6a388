//! The rule of every name a person gives — each tag, the operator of `start` and of
//! `serve --operator` — ([`check_label`]: trimmed, 1 to [`MAX_LABEL_CHARS`] characters, no
//! control characters, bidirectional overrides or markup), and [`Operator`], a name that passed.
//!
//! The names end up in the index, in episode files, on the page and in exported datasets, so
//! nothing that could change how they are shown (a NUL, a newline, a right-to-left override, a
//! `<script>`) gets in.

/// Longest label, in characters.
pub const MAX_LABEL_CHARS: usize = 64;

/// What [`LabelError::Character`] says.
pub const CHARACTERS_RULE: &str =
    "control characters are not allowed (nor `<`, `>` or bidirectional overrides): give plain text";

/// What is wrong with a label.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LabelError {
    /// Empty after trimming, or longer than [`MAX_LABEL_CHARS`].
    #[error("give 1 to {MAX_LABEL_CHARS} characters")]
    Length,
    /// A character the rule refuses.
    #[error("{CHARACTERS_RULE}")]
    Character,
}

/// Whether `c` may stand in a label: not a control character (`char::is_control`: NUL, tab,
/// newline, DEL, ...), not a bidirectional embedding, override or isolate (U+202A–U+202E,
/// U+2066–U+2069), not `<` or `>`.
fn allowed(c: char) -> bool {
    !(c.is_control() || matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' | '<' | '>'))
}

/// Checks a label; returns it trimmed.
pub fn check_label(label: &str) -> Result<&str, LabelError> {
    let t = label.trim();
    // Counting stops past the limit: a 1 MiB label costs no more than a 65-character one.
    if t.is_empty() || t.chars().nth(MAX_LABEL_CHARS).is_some() {
        return Err(LabelError::Length);
    }
    if !t.chars().all(allowed) {
        return Err(LabelError::Character);
    }
    Ok(t)
}

/// Who demonstrates: a name that passed [`check_label`] (trimmed).
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Operator(String);

/// An operator name that is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("operator: {0}")]
pub struct OperatorError(pub LabelError);

impl Operator {
    /// Checks a name.
    pub fn new(name: &str) -> Result<Operator, OperatorError> {
        check_label(name).map(|n| Operator(n.to_string())).map_err(OperatorError)
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The name.
    pub fn into_string(self) -> String {
        self.0
    }
}

impl std::str::FromStr for Operator {
    type Err = OperatorError;

    fn from_str(s: &str) -> Result<Operator, OperatorError> {
        Operator::new(s)
    }
}

impl TryFrom<String> for Operator {
    type Error = OperatorError;

    fn try_from(s: String) -> Result<Operator, OperatorError> {
        Operator::new(&s)
    }
}

impl From<Operator> for String {
    fn from(o: Operator) -> String {
        o.0
    }
}

impl std::fmt::Display for Operator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_trimmed_plain_text_of_bounded_length() {
        assert_eq!(check_label("  ana maría "), Ok("ana maría"));
        assert_eq!(check_label(&"é".repeat(64)).map(|s| s.chars().count()), Ok(64));
        assert_eq!(check_label(&"é".repeat(65)), Err(LabelError::Length));
        assert_eq!(check_label(&"x".repeat(1 << 20)), Err(LabelError::Length));
        assert_eq!(check_label(" \t "), Err(LabelError::Length));
        for bad in ["a\0b", "a\nb", "<script>alert(1)</script>", "x\u{202e}y", "x\u{2066}", "a\u{7f}"] {
            assert_eq!(check_label(bad), Err(LabelError::Character), "{bad:?}");
        }
    }

    #[test]
    fn an_operator_is_checked_where_it_is_parsed() {
        let o: Operator = serde_json::from_str(r#"" ana ""#).unwrap();
        assert_eq!(o.as_str(), "ana");
        assert_eq!(serde_json::to_string(&o).unwrap(), r#""ana""#);
        let e = serde_json::from_str::<Operator>(r#""a\u0000<script>""#).unwrap_err().to_string();
        assert!(e.starts_with("operator: control characters are not allowed"), "{e}");
        let long = serde_json::to_string(&"o".repeat(1 << 20)).unwrap();
        let e = serde_json::from_str::<Operator>(&long).unwrap_err().to_string();
        assert!(e.starts_with("operator: give 1 to 64 characters"), "{e}");
        assert!("".parse::<Operator>().is_err() && "lab pc".parse::<Operator>().is_ok());
    }
}
