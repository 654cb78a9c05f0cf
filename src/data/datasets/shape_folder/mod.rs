//! A shape-classification dataset of the user's own files: a folder per class, split into
//! `train/` and `test/` either above the class folders (`ROOT/train/<class>/*`) or below them
//! (`ROOT/<class>/train/*`, ModelNet's layout). Files are point files of any readable format
//! or `.off` meshes. Its RON payload, its checks and its loading.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{ConfigCheck, ConfigError};
use crate::data::shape_splits::{ClassifiedShape, ShapeSet};
use crate::data::splits::sample_indices;
use crate::data::task_data::{DatasetConfig, ShapeData, TaskData};
use crate::error::{PccnError, Result};
use crate::io::{PointFormat, ReadOptions, normalize_to_unit_sphere, read_off, read_point_file, sorted_entries};

/// `ShapeFolder(root: "...", points: 1024)` in an experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeFolderDataset {
    /// The folder holding `train/<class>/` and `test/<class>/` (or `<class>/train/` and
    /// `<class>/test/`).
    pub root: PathBuf,
    /// Points per shape: sampled from a point file's points (all of them when it has fewer),
    /// or from a mesh's surface.
    #[serde(default = "default_points")]
    pub points: usize,
    /// The files' format; default: each file's own, from its extension (`.off`: a mesh).
    #[serde(default)]
    pub format: Option<PointFormat>,
    /// Column names of `.npy` arrays and of text files without a header line.
    #[serde(default)]
    pub columns: Option<Vec<String>>,
    /// Independent samplings of every training shape.
    #[serde(default = "one")]
    pub train_samples: usize,
    /// Independent samplings of every test shape, each classified on its own.
    #[serde(default = "one")]
    pub test_samples: usize,
}

fn default_points() -> usize {
    1024
}

fn one() -> usize {
    1
}

impl ShapeFolderDataset {
    /// What is wrong with the values, as `(field, message)`; nothing is read.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if self.points < 16 {
            problems.push(("points", format!("must be at least 16, got {}", self.points)));
        }
        for (field, count) in [("train_samples", self.train_samples), ("test_samples", self.test_samples)] {
            if count == 0 {
                problems.push((field, "must be at least 1".to_string()));
            }
        }
        problems
    }

    /// Whether `root` looks like a shape folder (for the missing-data check).
    pub fn looks_right(root: &Path) -> bool {
        root.join("train").is_dir() || sorted_entries(root).is_ok_and(|e| e.iter().any(|p| p.join("train").is_dir()))
    }

    /// The class folders of `split`, by class name (sorted).
    fn class_folders(&self, split: &str) -> Result<Vec<(String, PathBuf)>> {
        let name_of = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let split_first = self.root.join(split);
        let folders: Vec<(String, PathBuf)> = if self.root.join("train").is_dir() {
            if !split_first.is_dir() {
                return Err(PccnError::format(&split_first, format!("missing: the {split} shapes, one folder per class")));
            }
            sorted_entries(&split_first)?.into_iter().filter(|p| p.is_dir()).map(|p| (name_of(&p), p)).collect()
        } else {
            sorted_entries(&self.root)?.into_iter().filter(|p| p.join(split).is_dir()).map(|p| (name_of(&p), p.join(split))).collect()
        };
        if folders.is_empty() {
            return Err(PccnError::format(
                &self.root,
                format!("holds no class folder for {split} (train/<class>/ and test/<class>/, or <class>/train/ and <class>/test/)"),
            ));
        }
        Ok(folders)
    }

    /// The class names: the class folders of both splits, sorted.
    pub fn class_names(&self) -> Result<Vec<String>> {
        let mut names: Vec<String> = ["train", "test"]
            .iter()
            .map(|s| self.class_folders(s))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .flatten()
            .map(|(n, _)| n)
            .collect();
        names.sort();
        names.dedup();
        Ok(names)
    }

    /// Every shape of `split` sampled to [`Self::points`] points and normalised to the unit
    /// sphere, the sampling seeded by `seed` and the shape's position in the list.
    ///
    /// # Errors
    /// A missing split or class folder, an unreadable file (naming it), a mesh without area.
    pub fn load(&self, split: &str, seed: u64) -> Result<ShapeSet> {
        let class_names = self.class_names()?;
        let read = ReadOptions { format: self.format, columns: self.columns.clone() };
        let mut clouds = Vec::new();
        for (name, dir) in self.class_folders(split)? {
            let class = class_names.binary_search(&name).expect("listed above") as u32;
            for file in sorted_entries(&dir)?.into_iter().filter(|p| p.is_file()) {
                let is_mesh = self.format.is_none() && file.extension().is_some_and(|e| e.eq_ignore_ascii_case("off"));
                if !is_mesh && self.format.is_none() && PointFormat::from_path(&file).is_none() {
                    continue;
                }
                let shape_seed = seed ^ (clouds.len() as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
                let mut positions = if is_mesh {
                    read_off(&file)?
                        .sample_surface(self.points, shape_seed)
                        .ok_or_else(|| PccnError::format(&file, "the mesh has no surface area to sample"))?
                } else {
                    let all = read_point_file(&file, &read)?.positions()?;
                    let n = all.len() / 3;
                    if n == 0 {
                        return Err(PccnError::format(&file, "holds no point"));
                    }
                    if let Some(found) = crate::data::finite_values::first_non_finite_xyz(&all) {
                        return Err(PccnError::format(&file, format!("{found}; {}", crate::data::finite_values::FINITE_ONLY)));
                    }
                    let mut rows = sample_indices(n, self.points.min(n), shape_seed);
                    rows.sort_unstable();
                    rows.iter().flat_map(|&i| all[i * 3..i * 3 + 3].iter().copied()).collect()
                };
                normalize_to_unit_sphere(&mut positions);
                let stem = file.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                clouds.push(ClassifiedShape { name: format!("{name}_{stem}"), positions, class });
            }
        }
        Ok(ShapeSet { class_names, clouds })
    }
}

impl DatasetConfig for ShapeFolderDataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Classification(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        check.dataset_problems(self.problems())?;
        check.data_folder(
            &self.root,
            ShapeFolderDataset::looks_right,
            "train/<class>/ and test/<class>/ (or <class>/train/ and <class>/test/) of point files or .off meshes",
            "your own files: one shape per file, one folder per class",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl ShapeData for ShapeFolderDataset {
    fn class_count(&self) -> usize {
        // The class folders name them; counted when the shapes are loaded.
        0
    }

    fn class_names(&self) -> Result<Vec<String>> {
        ShapeFolderDataset::class_names(self)
    }

    fn points(&self) -> usize {
        self.points
    }

    fn samplings(&self) -> (usize, usize) {
        (self.train_samples, self.test_samples)
    }

    fn root(&self) -> &Path {
        &self.root
    }

    fn load_split(&self, split: &str, seed: u64) -> Result<ShapeSet> {
        self.load(split, seed)
    }

    /// Shapes per class in each split, for `--dry-run`.
    fn describe(&self) -> Result<String> {
        let mut out = format!("{} classes\n", self.class_names()?.len());
        for split in ["train", "test"] {
            let folders = self.class_folders(split)?;
            let counts: Vec<(String, usize)> = folders
                .into_iter()
                .map(|(name, dir)| Ok((name, sorted_entries(&dir)?.iter().filter(|p| p.is_file()).count())))
                .collect::<Result<_>>()?;
            out += &format!("{split}: {} files\n", counts.iter().map(|c| c.1).sum::<usize>());
            for (name, count) in counts {
                out += &format!("  {name:<14} {count}\n");
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_xyz(path: &Path, points: &[[f32; 3]]) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let text: String = points.iter().map(|p| format!("{} {} {}\n", p[0], p[1], p[2])).collect();
        std::fs::write(path, text).unwrap();
    }

    fn spec(root: PathBuf) -> ShapeFolderDataset {
        ShapeFolderDataset { root, points: 16, format: None, columns: None, train_samples: 1, test_samples: 1 }
    }

    #[test]
    fn both_layouts_give_the_same_classes_and_shapes() {
        let dir = std::env::temp_dir().join(format!("pccn-shape-folder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let line: Vec<[f32; 3]> = (0..40).map(|i| [i as f32, 0.0, 0.0]).collect();
        let plane: Vec<[f32; 3]> = (0..40).map(|i| [(i % 7) as f32, (i / 7) as f32, 0.0]).collect();
        for (layout, path) in [("a", "train/line/l1.xyz"), ("a", "test/line/l2.xyz"), ("b", "line/train/l1.xyz"), ("b", "line/test/l2.xyz")]
        {
            write_xyz(&dir.join(layout).join(path), &line);
        }
        for (layout, path) in
            [("a", "train/plane/p1.xyz"), ("a", "test/plane/p2.xyz"), ("b", "plane/train/p1.xyz"), ("b", "plane/test/p2.xyz")]
        {
            write_xyz(&dir.join(layout).join(path), &plane);
        }
        std::fs::write(dir.join("a/train/plane/README.md"), "not a shape").unwrap();
        let a = spec(dir.join("a"));
        let b = spec(dir.join("b"));
        assert!(ShapeFolderDataset::looks_right(&a.root) && ShapeFolderDataset::looks_right(&b.root));
        let (train_a, train_b) = (a.load("train", 5).unwrap(), b.load("train", 5).unwrap());
        assert_eq!(train_a, train_b);
        assert_eq!(train_a.class_names, vec!["line", "plane"]);
        assert_eq!(train_a.clouds.iter().map(|c| (c.name.as_str(), c.class)).collect::<Vec<_>>(), vec![("line_l1", 0), ("plane_p1", 1)]);
        // Sampled to 16 points, centred, the farthest at distance 1.
        let shape = &train_a.clouds[0].positions;
        assert_eq!(shape.len(), 16 * 3);
        let farthest = shape.chunks_exact(3).map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).fold(0.0f32, f32::max);
        assert!((farthest - 1.0).abs() < 1e-5, "{farthest}");
        // A damaged file names itself.
        std::fs::write(dir.join("a/test/line/bad.xyz"), "1 2 3\n4 5\n").unwrap();
        let error = a.load("test", 5).unwrap_err().to_string();
        assert!(error.contains("bad.xyz"), "{error}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
