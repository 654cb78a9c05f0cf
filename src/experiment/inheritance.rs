//! `base: "driving.ron"`: an experiment file that starts from another and writes only the
//! fields that differ. The base is looked up like `--config` (a path, or a name in `configs/`),
//! may have a base of its own, and is merged field by field: a struct (or an enum value of the
//! same variant) is merged into the base's, anything else (a number, a list, another variant)
//! replaces it.
//!
//! The merge works on the text, so that errors keep pointing into the file: the base's fields
//! that the file does not set are written, on one line, just before the closing bracket of the
//! struct they belong to, and the `base` field is blanked. Every line of the file stays where
//! it was; the fields taken from the base sit on the line of that bracket.

use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::config::{ConfigError, Location, fields_of, find_config};

/// An experiment's text with its bases merged in.
pub(super) struct Resolved {
    /// The merged text: the file's own lines, the base's fields added.
    pub text: String,
    /// The bases, nearest first (empty for a file without `base`).
    pub bases: Vec<PathBuf>,
}

/// Merges the bases of the experiment at `path` (text `text`) into it.
///
/// # Errors
/// A `base` that is not a string, names no file, cannot be read, or leads back to a file
/// already on the way (a cycle); each names the file and line of the `base` field.
pub(super) fn resolve_bases(path: &Path, text: &str) -> Result<Resolved, ConfigError> {
    resolve(path, text, &mut vec![canonical(path)])
}

fn resolve(path: &Path, text: &str, chain: &mut Vec<PathBuf>) -> Result<Resolved, ConfigError> {
    let clean = blank_comments(text);
    let top = 0..clean.len();
    let Some((_, base_value)) = fields_of(&clean, top.clone()).into_iter().find(|(name, _)| name == "base") else {
        return Ok(Resolved { text: text.to_string(), bases: vec![] });
    };
    let at = Location { path: path.to_path_buf(), line_col: Some(crate::io::line_column(text.as_bytes(), base_value.start)) };
    let invalid = |message: String| ConfigError::Invalid { at: at.clone(), field: "base".into(), message };
    let name: String = ron::from_str(&clean[base_value.clone()]).map_err(|_| {
        invalid(format!("must be the experiment file to start from, as a string (\"driving.ron\"), got {}", &clean[base_value.clone()]))
    })?;
    let base_path = find_base(path, &name).map_err(|e| invalid(e.to_string()))?;
    let base_canonical = canonical(&base_path);
    if let Some(first) = chain.iter().position(|p| *p == base_canonical) {
        let loop_files: Vec<String> = chain[first..].iter().map(|p| p.display().to_string()).collect();
        return Err(invalid(format!(
            "{} leads back to itself: a cycle ({} -> {})",
            base_path.display(),
            loop_files.join(" -> "),
            base_path.display()
        )));
    }
    let base_text =
        std::fs::read_to_string(&base_path).map_err(|e| invalid(format!("{}: cannot read the base: {e}", base_path.display())))?;
    chain.push(base_canonical);
    let base = resolve(&base_path, &base_text, chain)?;
    chain.pop();
    // The `base` field itself (and its comma) becomes spaces: the experiment has no such field.
    let mut blank = base_value.clone();
    blank.start = clean[..base_value.start].rfind("base").unwrap_or(base_value.start);
    if clean[blank.end..].trim_start().starts_with(',') {
        blank.end = blank.end + clean[blank.end..].find(',').expect("a comma") + 1;
    }
    let spaces = " ".repeat(blank.len());
    let mut clean = clean;
    clean.replace_range(blank.clone(), &spaces);
    let mut merged = text.to_string();
    merged.replace_range(blank, &spaces);
    let base_clean = blank_comments(&base.text);
    let mut inserts = Vec::new();
    merge(&clean, top, &base_clean, 0..base_clean.len(), true, &mut inserts);
    inserts.sort_by_key(|(at, _)| std::cmp::Reverse(*at));
    for (at, insert) in inserts {
        merged.insert_str(at, &insert);
    }
    let mut bases = vec![base_path];
    bases.extend(base.bases);
    Ok(Resolved { text: merged, bases })
}

/// Records in `inserts` the base's fields that the struct at `own` (in `text`) lacks, each
/// `(byte offset in text, text to insert)`, descending into the structs both have.
fn merge(text: &str, own: Range<usize>, base: &str, base_span: Range<usize>, top: bool, inserts: &mut Vec<(usize, String)>) {
    let own_fields = fields_of(text, own.clone());
    let mut missing = Vec::new();
    for (name, base_value) in fields_of(base, base_span) {
        if top && name == "base" {
            continue;
        }
        match own_fields.iter().find(|(n, _)| *n == name) {
            Some((_, value)) if same_struct(&text[value.clone()], &base[base_value.clone()]) => {
                merge(text, value.clone(), base, base_value, false, inserts);
            }
            Some(_) => {}
            None => missing.push(format!("{name}: {}", one_line(&base[base_value]))),
        }
    }
    if missing.is_empty() {
        return;
    }
    let close = text[own.clone()].rfind(')').map_or(own.end, |i| own.start + i);
    let before = text[own.start..close].trim_end();
    let comma = if before.ends_with(',') || before.ends_with('(') { "" } else { ", " };
    inserts.push((close, format!("{comma}{}, ", missing.join(", "))));
}

/// Whether two values are structs of the same kind, to be merged field by field: `( ... )` and
/// `( ... )`, or `Name( ... )` and `Name( ... )`, both with named fields.
fn same_struct(own: &str, base: &str) -> bool {
    let head = |v: &str| v.find('(').map(|i| v[..i].trim().to_string());
    let named = |v: &str| !fields_of(v, 0..v.len()).is_empty();
    matches!((head(own), head(base)), (Some(a), Some(b)) if a == b && a != "Some") && named(own) && named(base)
}

/// `value` with its line breaks as spaces (comments are already blank).
fn one_line(value: &str) -> String {
    value.replace(['\n', '\r'], " ")
}

/// `text` with every `//` and `/* */` comment replaced by spaces (line breaks kept), strings
/// left alone: byte offsets and lines stay where they were.
fn blank_comments(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = bytes.to_vec();
    let mut i = 0;
    while i < bytes.len() {
        match (bytes[i], bytes.get(i + 1)) {
            (b'"', _) => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
            }
            (b'/', Some(b'/')) => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    out[i] = b' ';
                    i += 1;
                }
            }
            (b'/', Some(b'*')) => {
                while i < bytes.len() && !(bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/')) {
                    if bytes[i] != b'\n' {
                        out[i] = b' ';
                    }
                    i += 1;
                }
                out[i..(i + 2).min(bytes.len())].fill(b' ');
                i += 1;
            }
            _ => {}
        }
        i += 1;
    }
    // Comment bytes (any UTF-8 in them) became spaces, whole characters at a time.
    String::from_utf8(out).unwrap_or_else(|_| text.to_string())
}

/// The base `name` of the file at `path`: looked up like `--config` (a path, or a name in
/// `configs/`, from the working directory), else beside the file or in the folder above it,
/// never the file itself (so `configs/small/x.ron` finds `base: "x.ron"` in `configs/` from
/// anywhere).
fn find_base(path: &Path, name: &str) -> Result<PathBuf, ConfigError> {
    let like_config = find_config(Path::new(name));
    if like_config.is_ok() {
        return like_config;
    }
    let own = canonical(path);
    let beside = path.parent().into_iter().flat_map(|dir| [Some(dir), dir.parent()]).flatten();
    for dir in beside {
        for candidate in [dir.join(name), dir.join(format!("{name}.ron"))] {
            // A file named like its base (`small/s3dis.ron` on `s3dis.ron`) is not its own base.
            if candidate.is_file() && canonical(&candidate) != own {
                return Ok(candidate);
            }
        }
    }
    like_config
}

fn canonical(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}
