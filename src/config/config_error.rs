//! Errors in experiment files: each names the file, the line and column where known, and the
//! field.

use std::fmt;
use std::path::PathBuf;

/// Where in an experiment file a problem is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The experiment file.
    pub path: PathBuf,
    /// 1-based line and column, when the problem can be pinned to one.
    pub line_col: Option<(usize, usize)>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line_col {
            Some((line, col)) => write!(f, "{}:{line}:{col}", self.path.display()),
            None => write!(f, "{}", self.path.display()),
        }
    }
}

/// A problem with an experiment file or with what it points at.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// No experiment file by the name given on the command line, at any of the places tried.
    #[error(
        "{name}: no experiment file by that name (tried {tried}){known}",
        name = name.display(),
        tried = tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
        known = if known.is_empty() { String::new() } else { format!("; configs/ holds {}", known.join(", ")) }
    )]
    NotFound {
        /// The name as given.
        name: PathBuf,
        /// The paths tried, in order.
        tried: Vec<PathBuf>,
        /// The names `configs/` holds.
        known: Vec<String>,
    },
    /// The file could not be read (the reason in the message, not in `source()`).
    #[error("{path}: {error}", path = path.display())]
    Read {
        /// The experiment file.
        path: PathBuf,
        /// Why it could not be read.
        error: std::io::Error,
    },
    /// Not valid RON, or not the shape of an experiment (a typo in a field name, a wrong type).
    #[error("{at}: {message}")]
    Parse {
        /// The file, with the line and column when known.
        at: Location,
        /// What the parser expected there.
        message: String,
    },
    /// A value that parses but cannot be used (k = 0, a negative learning rate, ...).
    #[error("{at}: {field}: {message}")]
    Invalid {
        /// The file, with the line and column of the field when known.
        at: Location,
        /// The field's dotted path (`training.learning_rate`).
        field: String,
        /// What is wrong with its value.
        message: String,
    },
    /// A dataset folder that is missing or does not hold what it should.
    #[error("{at}: {field}: {message}\n  expected: {}\n  get it from: {}", hint.expected, hint.source_hint)]
    MissingData {
        /// The file, with the line and column of the field when known.
        at: Location,
        /// The field that names the data (`dataset.root`).
        field: String,
        /// What is missing.
        message: String,
        /// What the folder should hold and where to get it.
        hint: Box<DataHint>,
    },
}

/// What a dataset folder should hold and where it comes from (boxed in
/// [`ConfigError::MissingData`], which every config check returns, to keep the error small).
#[derive(Debug)]
pub struct DataHint {
    /// The layout expected.
    pub expected: String,
    /// Where to get the data.
    pub source_hint: String,
}

impl ConfigError {
    /// The field path (`training.learning_rate`) this error is about, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            ConfigError::Invalid { field, .. } | ConfigError::MissingData { field, .. } => Some(field),
            ConfigError::NotFound { .. } | ConfigError::Read { .. } | ConfigError::Parse { .. } => None,
        }
    }
}

/// The line and column of `path`'s last key in `source` (`["training", "learning_rate"]`
/// finds `learning_rate:` after `training:`); `None` when a key is not written in the file.
pub(crate) fn locate(source: &str, path: &[&str]) -> Option<(usize, usize)> {
    let mut from = 0;
    let mut found = None;
    for key in path {
        let offset = find_key(&source[from..], key)?;
        found = Some(from + offset);
        from += offset + key.len();
    }
    let at = found?;
    let line = source[..at].matches('\n').count() + 1;
    let col = at - source[..at].rfind('\n').map_or(0, |p| p + 1) + 1;
    Some((line, col))
}

/// Offset of `key` written as a field (`key:` with only spaces between), outside comments.
fn find_key(text: &str, key: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    // Whether a `//` precedes the occurrence on its line, carried from one occurrence to the
    // next: one pass, however many times a long line repeats the key.
    let (mut line_start, mut in_comment, mut scanned) = (0, false, 0);
    for (at, _) in text.match_indices(key) {
        for i in scanned..at {
            if bytes[i] == b'\n' {
                (line_start, in_comment) = (i + 1, false);
            } else if i > line_start && bytes[i] == b'/' && bytes[i - 1] == b'/' {
                in_comment = true;
            }
        }
        scanned = at;
        let before_ok = at == 0 || !bytes[at - 1].is_ascii_alphanumeric() && bytes[at - 1] != b'_';
        let after = text[at + key.len()..].trim_start_matches([' ', '\t']);
        if before_ok && after.starts_with(':') && !in_comment {
            return Some(at);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::locate;

    #[test]
    fn finds_nested_keys_and_skips_comments() {
        let text =
            "(\n  // learning_rate: 3\n  model: (learning_rate: 1),\n  training: (\n    epochs: 2,\n    learning_rate: 0.1,\n  ),\n)";
        assert_eq!(locate(text, &["training", "learning_rate"]), Some((6, 5)));
        assert_eq!(locate(text, &["model", "learning_rate"]), Some((3, 11)));
        assert_eq!(locate(text, &["training", "seed"]), None);
        assert_eq!(locate("a // b\n//c\nb: 1", &["b"]), Some((3, 1)));
    }

    #[test]
    fn a_long_line_repeating_the_key_is_read_once() {
        // 200,000 `name` on one line: looking back to each one's line start took 4.5 s.
        let text = format!("// {}\n name: 1", "name ".repeat(200_000));
        assert_eq!(locate(&text, &["name"]), Some((2, 2)));
    }
}
