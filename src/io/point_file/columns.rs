//! Canonical column names and the scaling of colour and intensity, shared by the readers.
//!
//! Names are lower-cased and CloudCompare's `scalar_` prefix is dropped; `r g b`,
//! `diffuse_red ..` become `red green blue`; `reflectance` and `remission` become `intensity`.

use std::path::Path;

use super::{PointFormat, PointTable};
use crate::error::{PccnError, Result};

/// The range a column's values come in, which decides how colour and intensity are scaled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Range {
    /// An 8- or 16-bit integer type with this maximum: colour and intensity are divided by it.
    Max(f32),
    /// Floats, 32-bit integers, text: colour is judged by its values, intensity kept as given.
    Free,
}

/// A column as a reader found it: the file's name, the values, their range.
#[derive(Clone, Debug)]
pub(super) struct RawColumn {
    /// The name in the file.
    pub name: String,
    /// One value per point.
    pub values: Vec<f32>,
    /// How colour and intensity values are scaled.
    pub range: Range,
    /// Subtracted from every value before it became f32: the whole part of the first value of
    /// an x, y or z column far from zero (georeferenced coordinates), else 0.
    pub shift: f64,
}

/// Coordinates up to this far from zero are kept as they are: f32 still resolves 4 mm there.
const NEAR: f64 = 65536.0;

impl RawColumn {
    /// An empty column.
    pub(super) fn new(name: String, range: Range) -> Self {
        RawColumn { name, values: Vec::new(), range, shift: 0.0 }
    }

    /// Appends a value read as f64; x, y and z far from zero are kept relative to the whole
    /// part of their column's first value, so that f32 loses nothing that matters.
    pub(super) fn push(&mut self, value: f64) {
        if self.values.is_empty() {
            self.shift = coordinate_shift(&self.name, value);
        }
        self.values.push((value - self.shift) as f32);
    }
}

/// What a column named `name` whose first value is `first` is kept relative to: the whole part
/// of `first` for an x, y or z far from zero, else 0 (see [`RawColumn::push`]).
pub(super) fn coordinate_shift(name: &str, first: f64) -> f64 {
    if matches!(name.trim().to_lowercase().as_str(), "x" | "y" | "z") && first.abs() > NEAR && first.is_finite() {
        first.round()
    } else {
        0.0
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    Colour,
    Intensity,
    Other,
}

/// The canonical name for a column named `name` in a file, and its role.
fn canonical(name: &str) -> (String, Role) {
    let lower = name.trim().to_lowercase();
    let stripped = match lower.strip_prefix("scalar_") {
        Some(rest) if !rest.is_empty() => rest.to_string(),
        _ => lower,
    };
    let base = stripped.strip_prefix("diffuse_").unwrap_or(&stripped);
    match base {
        "red" | "r" => ("red".into(), Role::Colour),
        "green" | "g" => ("green".into(), Role::Colour),
        "blue" | "b" => ("blue".into(), Role::Colour),
        "intensity" | "reflectance" | "remission" => ("intensity".into(), Role::Intensity),
        _ => (stripped, Role::Other),
    }
}

/// Renames and scales `raw` into a table. A column whose canonical name is already taken keeps
/// its lower-cased file name.
pub(super) fn into_table(path: &Path, format: PointFormat, origin: [f64; 3], raw: Vec<RawColumn>) -> Result<PointTable> {
    into_table_with(path, format, origin, raw, None)
}

/// Which columns of `raw` are colours that come in no fixed range (floats, text), whose values
/// decide their scaling. A second column of the same canonical name is not a colour (as
/// `into_table` names it).
fn free_colours(raw: &[RawColumn]) -> Vec<bool> {
    let mut taken: Vec<String> = Vec::new();
    raw.iter()
        .map(|column| {
            let (name, role) = canonical(&column.name);
            let colour = role == Role::Colour && !taken.contains(&name);
            taken.push(name);
            colour && column.range == Range::Free
        })
        .collect()
}

/// True when some column of `raw` is a free-range colour: only then does a first pass need the
/// colours' largest value ([`free_colour_max`]).
pub(super) fn has_free_colour(raw: &[RawColumn]) -> bool {
    free_colours(raw).contains(&true)
}

/// The largest value of the colour columns of `raw` that come in no fixed range (floats, text):
/// what decides their scaling ([`colour_divisor`]).
pub(super) fn free_colour_max(raw: &[RawColumn]) -> f32 {
    raw.iter().zip(free_colours(raw)).filter(|(_, free)| *free).flat_map(|(c, _)| c.values.iter().copied()).fold(0.0, f32::max)
}

/// [`into_table`], with the divisor of free-range colour columns given (`Some`: a chunk of a
/// file scaled as the whole file is) or judged from these values (`None`).
pub(super) fn into_table_with(
    path: &Path,
    format: PointFormat,
    origin: [f64; 3],
    raw: Vec<RawColumn>,
    free_colour_divisor: Option<f32>,
) -> Result<PointTable> {
    // Positions read relative to a shifted origin (see RawColumn::push) carry it to the table.
    let mut origin = origin;
    for column in &raw {
        if let Some(axis) = ["x", "y", "z"].iter().position(|a| column.name.trim().eq_ignore_ascii_case(a)) {
            origin[axis] += column.shift;
        }
    }
    let mut named: Vec<(String, Role, RawColumn)> = Vec::with_capacity(raw.len());
    for column in raw {
        let (mut name, mut role) = canonical(&column.name);
        if named.iter().any(|(n, _, _)| *n == name) {
            name = column.name.trim().to_lowercase();
            role = Role::Other;
            if named.iter().any(|(n, _, _)| *n == name) {
                return Err(PccnError::format(path, format!("two columns are named `{}`", column.name)));
            }
        }
        named.push((name, role, column));
    }
    let free_colour_divisor = free_colour_divisor.unwrap_or_else(|| {
        let max = named
            .iter()
            .filter(|(_, role, c)| *role == Role::Colour && c.range == Range::Free)
            .flat_map(|(_, _, c)| c.values.iter().copied())
            .fold(0.0f32, f32::max);
        colour_divisor(max)
    });
    let columns = named
        .into_iter()
        .map(|(name, role, column)| {
            let divisor = match (role, column.range) {
                (Role::Colour | Role::Intensity, Range::Max(max)) => max,
                (Role::Colour, Range::Free) => free_colour_divisor,
                _ => 1.0,
            };
            let mut values = column.values;
            if divisor != 1.0 {
                values.iter_mut().for_each(|v| *v /= divisor);
            }
            (name, values)
        })
        .collect();
    PointTable::from_columns(path.to_path_buf(), format, origin, columns)
}

/// What colour values whose largest is `max` are divided by to fall in 0..=1: kept when they
/// already do, 255 for 8-bit values, 65535 beyond.
pub(super) fn colour_divisor(max: f32) -> f32 {
    if max <= 1.0 {
        1.0
    } else if max <= 255.0 {
        255.0
    } else {
        65535.0
    }
}

/// The default names for `count` columns of a file without names, or an error asking for them.
pub(super) fn default_names(path: &Path, count: usize) -> Result<Vec<String>> {
    let names: &[&str] = match count {
        3 => &["x", "y", "z"],
        4 => &["x", "y", "z", "intensity"],
        6 => &["x", "y", "z", "red", "green", "blue"],
        _ => {
            let message = format!(
                "{count} columns and no names for them: name them with --columns \
                 (3, 4 and 6 columns default to x y z, x y z intensity, x y z red green blue)"
            );
            return Err(PccnError::format(path, message));
        }
    };
    Ok(names.iter().map(|n| n.to_string()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(name: &str, values: Vec<f32>, range: Range) -> RawColumn {
        RawColumn { name: name.into(), values, range, shift: 0.0 }
    }

    #[test]
    fn names_are_canonical() {
        for (file, want) in [
            ("X", "x"),
            ("r", "red"),
            ("Diffuse_Green", "green"),
            ("b", "blue"),
            ("scalar_Intensity", "intensity"),
            ("reflectance", "intensity"),
            ("remission", "intensity"),
            ("scalar_label", "label"),
            ("Classification", "classification"),
            ("scalar_", "scalar_"),
        ] {
            assert_eq!(canonical(file).0, want, "{file}");
        }
    }

    #[test]
    fn colours_and_intensity_are_scaled() {
        let t = into_table(
            Path::new("c.ply"),
            PointFormat::Ply,
            [0.0; 3],
            vec![
                raw("red", vec![255.0, 0.0], Range::Max(255.0)),
                raw("g", vec![65535.0, 0.0], Range::Max(65535.0)),
                raw("b", vec![0.5, 1.0], Range::Free),
                raw("intensity", vec![300.0, 2.0], Range::Free),
                raw("scalar_intensity", vec![1.0, 2.0], Range::Free),
            ],
        )
        .unwrap();
        assert_eq!(t.names(), ["red", "green", "blue", "intensity", "scalar_intensity"]);
        assert_eq!(t.colours().unwrap(), [1.0, 1.0, 0.5, 0.0, 0.0, 1.0]);
        assert_eq!(t.column("intensity").unwrap(), [300.0, 2.0]);

        let t = into_table(
            Path::new("c.txt"),
            PointFormat::Text,
            [0.0; 3],
            vec![raw("r", vec![255.0], Range::Free), raw("g", vec![0.5], Range::Free), raw("b", vec![51.0], Range::Free)],
        )
        .unwrap();
        assert_eq!(t.colours().unwrap(), [1.0, 0.5 / 255.0, 0.2], "one decision for all three channels");
    }

    #[test]
    fn a_name_taken_twice_is_an_error() {
        let err = into_table(
            Path::new("d.ply"),
            PointFormat::Ply,
            [0.0; 3],
            vec![raw("x", vec![1.0], Range::Free), raw("X", vec![1.0], Range::Free)],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("d.ply") && err.contains("`X`"), "{err}");
    }
}
