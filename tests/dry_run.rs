//! `pccn-train --dry-run` on every real sample dataset: what it would load, and the first
//! problem found (a non-zero exit naming the file).

mod common;

use std::path::Path;
use std::process::Command;

use pccn::experiment::describe_dataset;
use pccn::experiment::{Experiment, Overrides};

const SEGMENTATION: &str = "IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8])";
const CLASSIFIER: &str = "ShapeClassifier(widths: [8], fc_hidden: 8, kernel_hidden: [8])";
const FLOW: &str =
    "FlowNet(fcn: (grid: (min: (-1.0, -1.0, 0.0), max: (1.0, 1.0, 2.0), voxel: 0.5)), layers: 1, hidden: 8, kernel_hidden: [8])";

fn experiment(dataset: &str) -> Experiment {
    let model = if dataset.starts_with("ModelNet40") {
        CLASSIFIER
    } else if dataset.starts_with("SceneFlow") {
        FLOW
    } else {
        SEGMENTATION
    };
    let text = format!(
        r#"Experiment(
    name: "dry",
    dataset: {dataset},
    model: {model},
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001),
    neighbors: Knn(k: 8),
)"#
    );
    Experiment::from_source(Path::new("dry.ron"), &text, &Overrides::default()).unwrap()
}

#[test]
fn describes_every_sample_dataset() {
    let Some(root) = common::shared_data("") else { return };
    let root = root.display();
    let cache = common::temp_dir("dry-cache");
    let kitti = describe_dataset(&experiment(&format!(
        r#"SemanticKitti(root: "{root}/semantic_kitti", class_map: Paper7, train: [(sequence: "00", last: 1)], val: [],
            test: [(sequence: "00", first: 2)], cache: "{}")"#,
        cache.display()
    )))
    .unwrap();
    assert!(kitti.contains("Train: 2 clouds, 249273 points") && kitti.contains("Test: 1 clouds, 124478 points"), "{kitti}");
    assert!(kitti.contains("Val: 0 clouds, 0 points"), "{kitti}");
    assert!(kitti.contains("animal         0"), "{kitti}");
    let s3dis =
        describe_dataset(&experiment(&format!(r#"S3dis(root: "{root}/s3dis", test_area: 5, cache: "{}")"#, cache.display()))).unwrap();
    assert!(s3dis.contains("Train: 1 clouds, 69370 points") && s3dis.contains("Test: 1 clouds, 246417 points"), "{s3dis}");
    // The second time, the index answers.
    assert!(cache.join("index.json").is_file());
    assert_eq!(
        describe_dataset(&experiment(&format!(r#"S3dis(root: "{root}/s3dis", test_area: 5, cache: "{}")"#, cache.display()))).unwrap(),
        s3dis
    );
    let modelnet = describe_dataset(&experiment(&format!(r#"ModelNet40(root: "{root}/modelnet/ModelNet40")"#))).unwrap();
    assert!(modelnet.contains("desk           train     1  test     1"), "{modelnet}");
    let flow = describe_dataset(&experiment(&format!(r#"SceneFlow(root: "{root}/flyingthings3d_hpl/train")"#))).unwrap();
    assert!(flow.contains("4 pairs, 342378 points"), "{flow}");
}

#[test]
fn the_first_problem_fails_the_dry_run_naming_the_file() {
    let dir = common::temp_dir("dry");
    let seq = dir.join("sequences/00");
    std::fs::create_dir_all(seq.join("velodyne")).unwrap();
    std::fs::create_dir_all(seq.join("labels")).unwrap();
    std::fs::write(seq.join("velodyne/000000.bin"), vec![0u8; 32]).unwrap();
    std::fs::write(seq.join("labels/000000.label"), vec![0u8; 4]).unwrap();
    let config = dir.join("driving.ron");
    std::fs::write(
        &config,
        format!(
            r#"Experiment(
    name: "driving",
    dataset: SemanticKitti(root: "{}", train: [(sequence: "00")], val: [], test: [(sequence: "00")], cache: "{}"),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001),
    neighbors: Knn(k: 8),
)"#,
            dir.display(),
            dir.join("cache").display()
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pccn-train")).args(["--config", config.to_str().unwrap(), "--dry-run"]).output().unwrap();
    assert!(!out.status.success());
    let message = String::from_utf8_lossy(&out.stderr);
    assert!(message.contains("000000.label") && message.contains("1 labels") && message.contains("2 points"), "{message}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_split_naming_a_missing_sequence_says_so() {
    let dir = common::temp_dir("dry-missing");
    std::fs::create_dir_all(dir.join("sequences/00/velodyne")).unwrap();
    let text = format!(
        r#"Experiment(
    name: "driving",
    dataset: SemanticKitti(root: "{}", cache: "{}"),
    model: {SEGMENTATION},
    training: (epochs: 1, batch_size: 1, learning_rate: 0.001),
    neighbors: Knn(k: 8),
)"#,
        dir.display(),
        dir.join("cache").display()
    );
    let experiment = Experiment::from_source(Path::new("dry.ron"), &text, &Overrides::default()).unwrap();
    let message = describe_dataset(&experiment).unwrap_err().to_string();
    assert!(message.contains("sequences/00") && message.contains("holds no scan"), "{message}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_network_size_is_shown_without_the_data() {
    let root = env!("CARGO_MANIFEST_DIR");
    for (config, line) in [
        // The paper's Table 2: PCCN 9.34 MB, 3D-FCN 74.66 MB (RESULTS.md, "Model sizes").
        ("configs/driving.ron", "network: DrivingPccn, 2262679 parameters (9.05 MB as f32)"),
        ("configs/driving_fcn.ron", "network: VoxelFcn, 18410879 parameters (73.64 MB as f32)"),
        ("configs/driving_pointnet.ron", "network: PointNet, 2742023 parameters (10.97 MB as f32)"),
    ] {
        let out =
            Command::new(env!("CARGO_BIN_EXE_pccn-train")).current_dir(root).args(["--config", config, "--dry-run"]).output().unwrap();
        let printed = String::from_utf8_lossy(&out.stdout);
        assert_eq!(printed.lines().next(), Some(line), "{config}: {printed}");
        // The full dataset is not on this machine: the dry run still fails, naming the folder.
        if !out.status.success() {
            assert!(String::from_utf8_lossy(&out.stderr).contains("dataset.root"), "{config}");
        }
    }
}
