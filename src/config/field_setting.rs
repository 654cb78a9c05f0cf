//! `--set training.learning_rate=0.002`: any field of an experiment by its path, the value in
//! RON syntax. The experiment is written out as RON, the field's value replaced in that text,
//! and the result parsed again, so a setting is checked exactly like the file itself.

use std::ops::Range;
use std::str::FromStr;

/// One `PATH=VALUE` setting from the command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldSetting {
    /// Field names from the experiment's top, `["training", "learning_rate"]`. Inside an enum
    /// value (`dataset: S3dis(...)`) the path goes straight on to the variant's fields.
    pub path: Vec<String>,
    /// The new value, RON (`0.002`, `"runs/a"`, `Knn(k: 16)`, `[1, 2]`).
    pub value: String,
}

impl FieldSetting {
    /// The path written with dots.
    pub fn dotted(&self) -> String {
        self.path.join(".")
    }
}

impl FromStr for FieldSetting {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (path, value) =
            text.split_once('=').ok_or_else(|| format!("`{text}`: expected PATH=VALUE, e.g. training.learning_rate=0.002"))?;
        let path: Vec<String> = path.trim().split('.').map(|key| key.trim().to_string()).collect();
        if path.iter().any(|key| key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')) {
            return Err(format!("`{text}`: the path must be field names joined by dots, e.g. training.learning_rate"));
        }
        if value.trim().is_empty() {
            return Err(format!("`{text}`: no value after `=`"));
        }
        Ok(FieldSetting { path, value: value.trim().to_string() })
    }
}

/// Replaces the value at `setting.path` in `text`, RON as pccn writes it (no comments).
///
/// # Errors
/// A path that names no field, with the fields there are at the point it failed.
pub(crate) fn set_field(text: &str, setting: &FieldSetting) -> Result<String, String> {
    let mut span = 0..text.len();
    for (depth, key) in setting.path.iter().enumerate() {
        let fields = fields_in(text, span.clone());
        span = match fields.iter().find(|(name, _)| name == key) {
            Some((_, value)) => value.clone(),
            None => {
                let parent = if depth == 0 { "the experiment".to_string() } else { setting.path[..depth].join(".") };
                let known: Vec<&str> = fields.iter().map(|(name, _)| name.as_str()).collect();
                return Err(if known.is_empty() {
                    format!("{parent} is a plain value, it has no field `{key}`")
                } else {
                    format!("{parent} has no field `{key}` (it has: {})", known.join(", "))
                });
            }
        };
    }
    Ok(format!("{}{}{}", &text[..span.start], setting.value, &text[span.end..]))
}

/// The fields of the value at `span`, looking through wrappers that hold one value
/// (`Some((a: 1))`, `Some(Knn(k: 5))`).
fn fields_in(text: &str, span: Range<usize>) -> Vec<(String, Range<usize>)> {
    let fields = fields_of(text, span.clone());
    if !fields.is_empty() {
        return fields;
    }
    let bytes = text.as_bytes();
    let Some(open) = (span.start..span.end).find(|&i| matches!(bytes[i], b'(' | b'[' | b'{' | b'"')) else { return fields };
    if bytes[open] != b'(' {
        return fields;
    }
    let start = (open + 1..span.end).find(|&i| !bytes[i].is_ascii_whitespace()).unwrap_or(span.end);
    let inner = start..value_end(bytes, start, span.end);
    if inner.is_empty() || inner == span { fields } else { fields_in(text, inner) }
}

/// The fields written directly inside the value at `span` (`(a: 1, b: X(c: 2))` gives `a`
/// and `b`, not `c`), each with the byte range of its value.
pub(crate) fn fields_of(text: &str, span: Range<usize>) -> Vec<(String, Range<usize>)> {
    let bytes = text.as_bytes();
    let mut fields = Vec::new();
    let mut depth = 0usize;
    let mut i = span.start;
    while i < span.end {
        match bytes[i] {
            b'"' => i = skip_string(bytes, i),
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => {
                if depth <= 1 {
                    break;
                }
                depth -= 1;
            }
            c if depth == 1 && (c.is_ascii_alphabetic() || c == b'_') && i > span.start && !is_ident(bytes[i - 1]) => {
                let start = i;
                while i < span.end && is_ident(bytes[i]) {
                    i += 1;
                }
                let mut colon = i;
                while colon < span.end && bytes[colon].is_ascii_whitespace() {
                    colon += 1;
                }
                if colon < span.end && bytes[colon] == b':' {
                    let value_start = (colon + 1..span.end).find(|&j| !bytes[j].is_ascii_whitespace()).unwrap_or(span.end);
                    let value_end = value_end(bytes, value_start, span.end);
                    fields.push((text[start..i].to_string(), value_start..value_end));
                    i = value_end;
                }
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    fields
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The index just past the closing quote of the string starting at `start`.
fn skip_string(bytes: &[u8], start: usize) -> usize {
    let mut i = start + 1;
    while i < bytes.len() && bytes[i] != b'"' {
        i += if bytes[i] == b'\\' { 2 } else { 1 };
    }
    i.min(bytes.len())
}

/// Where the value starting at `start` ends: before the `,` or closing bracket that ends it.
fn value_end(bytes: &[u8], start: usize, limit: usize) -> usize {
    let mut depth = 0usize;
    let mut i = start;
    while i < limit {
        match bytes[i] {
            b'"' => i = skip_string(bytes, i),
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' if depth == 0 => break,
            b')' | b']' | b'}' => depth -= 1,
            b',' if depth == 0 => break,
            _ => {}
        }
        i += 1;
    }
    // An unterminated string runs to the end of the text (damaged files): never past `limit`.
    let mut i = i.min(limit);
    // Trailing whitespace belongs to the separator, not the value.
    while i > start && bytes[i - 1].is_ascii_whitespace() {
        i -= 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setting(text: &str) -> FieldSetting {
        text.parse().unwrap()
    }

    const TEXT: &str = "(\n    name: \"a,(b\",\n    dataset: S3dis(\n        root: \"data\",\n        val_rooms: [\"x\", \"y\"],\n    ),\n    training: (\n        epochs: 2,\n        learning_rate: 0.1,\n    ),\n    neighbors: Knn(k: 8),\n    crop: Some((low: 1, high: 2)),\n    window: Some(Knn(k: 3)),\n)";

    #[test]
    fn replaces_nested_and_enum_fields() {
        let out = set_field(TEXT, &setting("training.learning_rate=0.002")).unwrap();
        assert!(out.contains("learning_rate: 0.002,") && out.contains("epochs: 2,"), "{out}");
        let out = set_field(TEXT, &setting("dataset.root=\"elsewhere\"")).unwrap();
        assert!(out.contains("root: \"elsewhere\","), "{out}");
        let out = set_field(TEXT, &setting("neighbors=Radius(radius: 0.2, max: 16)")).unwrap();
        assert!(out.contains("neighbors: Radius(radius: 0.2, max: 16),"), "{out}");
        let out = set_field(TEXT, &setting("neighbors.k=50")).unwrap();
        assert!(out.contains("neighbors: Knn(k: 50),"), "{out}");
        let out = set_field(TEXT, &setting("crop.high=3")).unwrap();
        assert!(out.contains("crop: Some((low: 1, high: 3)),"), "{out}");
        let out = set_field(TEXT, &setting("window.k=4")).unwrap();
        assert!(out.contains("window: Some(Knn(k: 4)),"), "{out}");
        let out = set_field(TEXT, &setting("dataset.val_rooms=[]")).unwrap();
        assert!(out.contains("val_rooms: [],"), "{out}");
    }

    #[test]
    fn a_string_holding_brackets_is_skipped_whole() {
        let out = set_field(TEXT, &setting("name=\"b\"")).unwrap();
        assert!(out.contains("name: \"b\",\n    dataset"), "{out}");
    }

    #[test]
    fn an_unknown_field_names_the_fields_there_are() {
        let error = set_field(TEXT, &setting("training.learning_rat=1")).unwrap_err();
        assert!(error.contains("training has no field `learning_rat`") && error.contains("epochs, learning_rate"), "{error}");
        let error = set_field(TEXT, &setting("training.epochs.x=1")).unwrap_err();
        assert!(error.contains("training.epochs is a plain value"), "{error}");
        // Fields of a nested value are not fields of its parent.
        let error = set_field(TEXT, &setting("k=1")).unwrap_err();
        assert!(error.contains("the experiment has no field `k`"), "{error}");
    }

    #[test]
    fn malformed_settings_are_refused() {
        assert!("training.learning_rate".parse::<FieldSetting>().is_err());
        assert!("training..x=1".parse::<FieldSetting>().is_err());
        assert!("training.x=".parse::<FieldSetting>().is_err());
        assert_eq!(setting(" a.b = 1 ").path, vec!["a", "b"]);
    }
}
