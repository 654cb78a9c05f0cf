//! S3DIS rooms (`Stanford3dDataset_v1.2_Aligned_Version`): `Area_N/<room>/Annotations/
//! <class>_<i>.txt`, one object per file, lines `x y z r g b`. The 13 classes of the paper;
//! `stairs` counts as clutter.
//!
//! The original release has a corrupted line in one annotation file (a stray non-numeric byte
//! inside a number). Such a line is an error naming the file and line, or, with
//! `skip_bad_lines`, is skipped and counted.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::classes::{INDOOR_CLASSES, class_index};
use crate::error::{PccnError, Result};
use crate::io::sorted_entries;

/// One room: every annotated point with its colour and class.
#[derive(Clone, Debug, PartialEq)]
pub struct S3disRoom {
    /// `Area_N/<room>`.
    pub name: String,
    /// `[n, 3]` metres.
    pub positions: Vec<f32>,
    /// `[n, 3]` colours in [0, 1].
    pub colours: Vec<f32>,
    /// Class per point, in [`INDOOR_CLASSES`] order.
    pub labels: Vec<u32>,
    /// Lines skipped as unreadable (only with `skip_bad_lines`), as `(file, line)`.
    pub skipped: Vec<(PathBuf, usize)>,
}

/// The class of an annotation file name (`chair_3.txt` is a chair; `stairs` is clutter).
pub fn s3dis_class(file_name: &str) -> Option<usize> {
    let stem = file_name.strip_suffix(".txt")?;
    let class = stem.rsplit_once('_').map_or(stem, |(c, _)| c);
    let class = if class == "stairs" { "clutter" } else { class };
    INDOOR_CLASSES.iter().any(|c| c.name == class).then(|| class_index(class))
}

/// One annotation file read: positions `[n, 3]`, colours `[n, 3]`, its class, and the lines skipped
/// (file, line).
type AnnotationPart = (Vec<f32>, Vec<f32>, u32, Vec<(PathBuf, usize)>);

/// Reads every annotation file of a room folder (the one holding `Annotations/`).
///
/// # Errors
/// A missing `Annotations` folder, an annotation file of an unknown class, or (unless
/// `skip_bad_lines`) a line that is not six numbers, naming the file and line.
pub fn read_s3dis_room(room: &Path, skip_bad_lines: bool) -> Result<S3disRoom> {
    let annotations = room.join("Annotations");
    let files: Vec<PathBuf> = sorted_entries(&annotations)?.into_iter().filter(|p| p.extension().is_some_and(|x| x == "txt")).collect();
    if files.is_empty() {
        return Err(PccnError::format(&annotations, "holds no <class>_<i>.txt annotation file"));
    }
    let parts: Vec<AnnotationPart> = files
        .par_iter()
        .map(|file| {
            let name = file.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            let class =
                s3dis_class(name).ok_or_else(|| PccnError::format(file, format!("`{name}` does not name one of the 13 S3DIS classes")))?;
            let (positions, colours, skipped) = read_annotation(file, skip_bad_lines)?;
            Ok((positions, colours, class as u32, skipped))
        })
        .collect::<Result<_>>()?;
    let mut out = S3disRoom { name: room_name(room), positions: vec![], colours: vec![], labels: vec![], skipped: vec![] };
    for (positions, colours, class, skipped) in parts {
        out.labels.extend(std::iter::repeat_n(class, positions.len() / 3));
        out.positions.extend(positions);
        out.colours.extend(colours);
        out.skipped.extend(skipped);
    }
    Ok(out)
}

/// `Area_N/<room>` of a room folder.
pub(crate) fn room_name(room: &Path) -> String {
    let parts: Vec<String> = room.components().rev().take(2).map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

type Annotation = (Vec<f32>, Vec<f32>, Vec<(PathBuf, usize)>);

/// Reads one annotation file: positions `[n, 3]` and colours `[n, 3]` in [0, 1]. Errors name
/// the file and line.
pub fn read_s3dis_annotation(file: &Path) -> Result<(Vec<f32>, Vec<f32>)> {
    read_annotation(file, false).map(|(positions, colours, _)| (positions, colours))
}

fn read_annotation(file: &Path, skip_bad_lines: bool) -> Result<Annotation> {
    let bytes = std::fs::read(file).map_err(|e| PccnError::io(file, e))?;
    let text = String::from_utf8_lossy(&bytes);
    let (mut positions, mut colours, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match parse_line(line) {
            Some(v) => {
                positions.extend_from_slice(&v[..3]);
                colours.extend(v[3..].iter().map(|c| c / 255.0));
            }
            None if skip_bad_lines => skipped.push((file.to_path_buf(), i + 1)),
            None => {
                return Err(PccnError::format(file, format!("line {}: expected six numbers `x y z r g b`, found {:?}", i + 1, line)));
            }
        }
    }
    Ok((positions, colours, skipped))
}

fn parse_line(line: &str) -> Option<[f32; 6]> {
    let mut values = [0.0f32; 6];
    let mut tokens = line.split_ascii_whitespace();
    for v in values.iter_mut() {
        *v = tokens.next()?.parse().ok().filter(|x: &f32| x.is_finite())?;
    }
    tokens.next().is_none().then_some(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_names_from_file_names() {
        assert_eq!(s3dis_class("chair_12.txt"), Some(class_index("chair")));
        assert_eq!(s3dis_class("stairs_1.txt"), Some(class_index("clutter")));
        assert_eq!(s3dis_class("bookcase_2.txt"), Some(class_index("bookcase")));
        assert_eq!(s3dis_class("piano_1.txt"), None);
        assert_eq!(parse_line("1 2 3 4 5 6"), Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        assert_eq!(parse_line("1 2 3 4 5"), None);
        assert_eq!(parse_line("1 2 3.0\u{1f}1 4 5 6"), None);
    }
}
