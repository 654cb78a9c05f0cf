//! The `.off` reader and surface sampler on the real ModelNet samples in ../shared/data
//! (skipped with a notice when absent).

mod common;

use pccn::io::{normalize_to_unit_sphere, read_off};

#[test]
fn reads_the_real_meshes_and_samples_2048_points() {
    let Some(root) = common::shared_data("modelnet") else { return };
    // (file, vertices, faces) as their headers say
    let expected = [
        ("ModelNet40/monitor/test/monitor_0466.off", 255, 138),
        ("ModelNet40/desk/train/desk_0001.off", 12_036, 8_748),
        ("ModelNet10/sofa/test/sofa_0681.off", 384, 232),
        ("ModelNet10/bathtub/train/bathtub_0002.off", 700, 664),
    ];
    for (file, vertices, faces) in expected {
        let mesh = read_off(&root.join(file)).unwrap();
        assert_eq!((mesh.vertices.len(), mesh.faces), (vertices, faces), "{file}");
        assert!(mesh.triangles.len() >= faces);
        let mut points = mesh.sample_surface(2048, 7).unwrap();
        assert_eq!(points.len(), 2048 * 3);
        assert_eq!(points, mesh.sample_surface(2048, 7).unwrap(), "{file}: same seed, same points");
        normalize_to_unit_sphere(&mut points);
        let radius = points.chunks_exact(3).map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).fold(0.0, f32::max);
        assert!((radius - 1.0).abs() < 1e-4, "{file}: radius {radius}");
    }
}

#[test]
fn a_broken_file_names_itself_and_the_line() {
    let dir = common::temp_dir("off");
    let path = dir.join("chair_0001.off");
    std::fs::write(&path, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n").unwrap();
    let err = read_off(&path).unwrap_err().to_string();
    assert!(err.contains("chair_0001.off") && err.contains("line 6") && err.contains("out of range"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn loads_the_splits_with_classes_from_the_folders() {
    use pccn::data::load_modelnet;
    let Some(root) = common::shared_data("modelnet/ModelNet10") else { return };
    let train = load_modelnet(&root, "train", 2048, 1).unwrap();
    assert_eq!(train.class_names, vec!["bathtub", "sofa", "table"]);
    // bathtub 5, sofa 1, table 1 training meshes
    let per_class: Vec<usize> = (0..3).map(|c| train.clouds.iter().filter(|s| s.class == c).count()).collect();
    assert_eq!(per_class, vec![5, 1, 1]);
    assert!(train.clouds.iter().all(|s| s.positions.len() == 2048 * 3));
    assert_eq!(train, load_modelnet(&root, "train", 2048, 1).unwrap(), "seeded");
    let test = load_modelnet(&root, "test", 2048, 1).unwrap();
    assert_eq!(test.clouds.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), vec!["sofa_0681", "table_0393"]);
}
