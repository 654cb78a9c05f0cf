//! `ModelNet40(...)`: CAD meshes in 40 classes, `<class>/{train,test}/*.off`, each sampled to
//! surface points (ModelNet10 folders can be merged in).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod mesh_folders;

pub use mesh_folders::{load_modelnet, load_modelnet_folders, modelnet_class_names};

use crate::config::{ConfigCheck, ConfigError};
use crate::data::shape_splits::ShapeSet;
use crate::data::task_data::{DatasetConfig, ShapeData, TaskData};
use crate::error::Result;
use crate::io::read_off;
use crate::io::sorted_entries;

/// `ModelNet40(root: "...", points: 2048)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelNet40Dataset {
    /// The folder holding one subfolder per class.
    pub root: PathBuf,
    /// More folders of the same layout, their classes merged in by name (ModelNet10 beside
    /// ModelNet40).
    #[serde(default)]
    pub also: Vec<PathBuf>,
    /// Surface points sampled per mesh.
    #[serde(default = "default_points")]
    pub points: usize,
    /// Independent samplings of every training mesh (more than 1 multiplies a small training
    /// set; each is augmented separately).
    #[serde(default = "one")]
    pub train_samples: usize,
    /// Independent samplings of every test mesh, each classified on its own.
    #[serde(default = "one")]
    pub test_samples: usize,
}

fn default_points() -> usize {
    2048
}

fn one() -> usize {
    1
}

impl ModelNet40Dataset {
    fn folders(&self) -> Vec<&Path> {
        std::iter::once(self.root.as_path()).chain(self.also.iter().map(|p| p.as_path())).collect()
    }
}

impl DatasetConfig for ModelNet40Dataset {
    fn data(&self) -> TaskData<'_> {
        TaskData::Classification(self)
    }

    fn check(&self, check: &ConfigCheck) -> std::result::Result<(), ConfigError> {
        check.require(self.points >= 16, &["dataset", "points"], || format!("must be at least 16, got {}", self.points))?;
        for (name, count) in [("train_samples", self.train_samples), ("test_samples", self.test_samples)] {
            check.require(count >= 1, &["dataset", name], || format!("must be at least 1, got {count}"))?;
        }
        check.data_folder(
            &self.root,
            |r| std::fs::read_dir(r).map(|mut d| d.any(|e| e.is_ok_and(|e| e.path().join("train").is_dir()))).unwrap_or(false),
            "one folder per class, each with train/ and test/ holding <class>_NNNN.off",
            "the Princeton ModelNet site, ModelNet40.zip",
        )
    }

    fn set_root(&mut self, root: PathBuf) -> std::result::Result<(), String> {
        self.root = root;
        Ok(())
    }
}

impl ShapeData for ModelNet40Dataset {
    fn class_count(&self) -> usize {
        40
    }

    fn class_names(&self) -> Result<Vec<String>> {
        modelnet_class_names(&self.folders())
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
        load_modelnet_folders(&self.folders(), split, self.points, seed)
    }

    fn describe(&self) -> Result<String> {
        let mut out = String::new();
        for class in sorted_entries(&self.root)?.into_iter().filter(|p| p.is_dir()) {
            let mut counts = Vec::new();
            for split in ["train", "test"] {
                let dir = class.join(split);
                let mut meshes = 0;
                if dir.is_dir() {
                    for file in sorted_entries(&dir)?.into_iter().filter(|p| p.extension().is_some_and(|e| e == "off")) {
                        read_off(&file)?;
                        meshes += 1;
                    }
                }
                counts.push(meshes);
            }
            let name = class.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            out += &format!("  {name:<14} train {:>5}  test {:>5}\n", counts[0], counts[1]);
        }
        Ok(out)
    }
}
