//! `pccn-bench synth --dataset modelnet40`: `ModelNet40/<class>/{train,test}/<class>_NNNN.off`
//! for the 40 classes, meshes from [`MeshGenerator`]. As in the real release, a class's
//! training meshes are numbered from 0001 and its test meshes go on from there.

use std::path::Path;

use rayon::prelude::*;

use super::layout_output::{SynthSummary, create_dir, prepare_out};
use super::meshes::{MODELNET40_CLASSES, MeshGenerator};
use crate::error::{PccnError, Result};
use crate::io::write_atomically;

/// The folder of the release inside the output folder (the experiments' `root`).
pub const MODELNET40_RELEASE: &str = "ModelNet40";

/// A synthetic ModelNet40.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelNetSynth {
    /// Meshes per class in each split (train and test).
    pub meshes_per_split: usize,
    /// Target vertices per mesh; `None` draws each (see [`MeshGenerator`]).
    pub vertices: Option<usize>,
    /// Seed of every mesh.
    pub seed: u64,
}

impl ModelNetSynth {
    /// The generator: file `<class>_NNNN.off` is `generator().mesh(class, NNNN)`.
    pub fn generator(&self) -> MeshGenerator {
        MeshGenerator { seed: self.seed, vertices: self.vertices }
    }
}

/// Writes `spec`'s meshes under `out/ModelNet40/`, calling `progress` after each; the summary's
/// points are vertices.
///
/// # Errors
/// A non-empty `out`, no mesh per split, or a file that cannot be written (naming it).
pub fn write_synthetic_modelnet(out: &Path, spec: &ModelNetSynth, progress: &(dyn Fn() + Sync)) -> Result<SynthSummary> {
    if spec.meshes_per_split == 0 || spec.vertices == Some(0) {
        return Err(PccnError::Unsupported("ModelNet40 needs at least one mesh per class and split, of at least one vertex".into()));
    }
    prepare_out(out)?;
    let root = out.join(MODELNET40_RELEASE);
    let n = spec.meshes_per_split;
    let mut jobs = Vec::new();
    let mut summary = SynthSummary::default();
    for (class, name) in MODELNET40_CLASSES.iter().enumerate() {
        for (split, numbers) in [("train", 1..=n), ("test", n + 1..=2 * n)] {
            let dir = root.join(name).join(split);
            create_dir(&dir)?;
            jobs.extend(numbers.map(|number| (class, dir.join(format!("{name}_{number:04}.off")), number as u64)));
        }
        summary.folders.push((format!("{MODELNET40_RELEASE}/{name}"), 2 * n));
    }
    let generator = spec.generator();
    let written: Vec<(u64, usize)> = jobs
        .par_iter()
        .map(|(class, file, number)| {
            let (mesh, glued) = generator.mesh(*class, *number);
            let text = mesh.to_off(glued);
            write_atomically(file, text.as_bytes())?;
            progress();
            Ok((mesh.vertices.len() as u64, text.len()))
        })
        .collect::<Result<_>>()?;
    summary.clouds = written.len();
    for (vertices, bytes) in written {
        summary.points += vertices;
        summary.add_file(bytes);
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::load_modelnet;
    use crate::io::read_off;

    #[test]
    fn the_reader_finds_every_class_and_split() {
        let dir = std::env::temp_dir().join(format!("pccn-synth-modelnet-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let spec = ModelNetSynth { meshes_per_split: 2, vertices: None, seed: 9 };
        let summary = write_synthetic_modelnet(&dir, &spec, &|| {}).unwrap();
        assert_eq!((summary.clouds, summary.files, summary.folders.len()), (160, 160, 40));
        let root = dir.join(MODELNET40_RELEASE);
        for (split, first) in [("train", 0), ("test", 2)] {
            let loaded = load_modelnet(&root, split, 256, 1).unwrap();
            assert_eq!(loaded.class_names, MODELNET40_CLASSES.map(String::from).to_vec());
            assert_eq!(loaded.clouds.len(), 80);
            for (k, cloud) in loaded.clouds.iter().enumerate() {
                let class = k / 2;
                assert_eq!(cloud.class as usize, class);
                assert_eq!(cloud.name, format!("{}_{:04}", MODELNET40_CLASSES[class], first + k % 2 + 1));
                assert_eq!(cloud.positions.len(), 256 * 3);
            }
        }
        let file = root.join("airplane/test/airplane_0003.off");
        let (mesh, _) = spec.generator().mesh(0, 3);
        let read = read_off(&file).unwrap();
        assert_eq!((read.vertices.len(), read.faces), (mesh.vertices.len(), mesh.faces.len()));
        assert!(write_synthetic_modelnet(&dir, &spec, &|| {}).unwrap_err().to_string().contains("not empty"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
