//! ModelNet40 (and ModelNet10) as a classification dataset: `<root>/<class>/{train,test}/*.off`,
//! classes in alphabetical order of their folders, each mesh sampled to a fixed number of
//! surface points normalised to the unit sphere.

use std::path::{Path, PathBuf};

use crate::data::shape_splits::{ClassifiedShape, ShapeSet};
use crate::error::{PccnError, Result};
use crate::io::{normalize_to_unit_sphere, read_off, sorted_entries};

/// Loads `split` (`"train"` or `"test"`): every mesh sampled to `points` points, the sampling
/// seeded by `seed` and the mesh's position in the list, so the same call gives the same points.
///
/// # Errors
/// A root without class folders, or the first unreadable mesh (naming the file and line), or a
/// mesh without surface area.
pub fn load_modelnet(root: &Path, split: &str, points: usize, seed: u64) -> Result<ShapeSet> {
    load_modelnet_folders(&[root], split, points, seed)
}

/// The class folders of every root and the class names over all of them, sorted.
fn class_folders(roots: &[&Path]) -> Result<(Vec<Vec<PathBuf>>, Vec<String>)> {
    let mut folders: Vec<Vec<PathBuf>> = Vec::new();
    for root in roots {
        let classes: Vec<PathBuf> = sorted_entries(root)?.into_iter().filter(|p| p.is_dir()).collect();
        if classes.is_empty() {
            return Err(PccnError::format(root, "holds no class folder (<class>/{train,test}/*.off)"));
        }
        folders.push(classes);
    }
    let mut names: Vec<String> = folders.iter().flatten().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
    names.sort();
    names.dedup();
    Ok((folders, names))
}

/// The class names of ModelNet folders (as [`load_modelnet_folders`] numbers them), reading only
/// the folder listing.
pub fn modelnet_class_names(roots: &[&Path]) -> Result<Vec<String>> {
    Ok(class_folders(roots)?.1)
}

/// [`load_modelnet`] over several folders of the same layout (ModelNet10 beside ModelNet40):
/// classes of the same name are one class, class names are sorted over all folders, and the
/// shapes come folder by folder.
///
/// # Errors
/// As [`load_modelnet`], for any of the folders.
pub fn load_modelnet_folders(roots: &[&Path], split: &str, points: usize, seed: u64) -> Result<ShapeSet> {
    let (folders, class_names) = class_folders(roots)?;
    let name_of = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut clouds = Vec::new();
    for dir in folders.iter().flatten() {
        let class = class_names.binary_search(&name_of(dir)).expect("every folder name is listed");
        let dir = dir.join(split);
        if !dir.is_dir() {
            continue;
        }
        for file in sorted_entries(&dir)?.into_iter().filter(|p| p.extension().is_some_and(|x| x == "off")) {
            let mesh = read_off(&file)?;
            let index = clouds.len() as u64;
            let mut positions = mesh
                .sample_surface(points, seed ^ (index + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
                .ok_or_else(|| PccnError::format(&file, "the mesh has no surface area to sample"))?;
            normalize_to_unit_sphere(&mut positions);
            let name = file.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            clouds.push(ClassifiedShape { name, positions, class: class as u32 });
        }
    }
    Ok(ShapeSet { class_names, clouds })
}
