//! Every experiment file of the paper's tables parses and validates, and every small variant
//! trains for one epoch and evaluates on the samples in ../shared/data.

mod common;

use std::path::{Path, PathBuf};

use common::{shared_data, temp_dir};
use pccn::config::{ConfigError, Task};
use pccn::data::Split;
use pccn::eval::{EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{TrainOptions, train};

const PAPER_CONFIGS: [&str; 9] =
    ["s3dis", "driving", "driving_fcn", "driving_fcn_pccn", "driving_pointnet", "flow", "lidar_flow_fcn", "lidar_flow", "modelnet40"];

fn config(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(path)
}

#[test]
fn the_folder_example_is_valid_and_only_misses_its_data() {
    match Experiment::load(&config("folder_example.ron"), &Overrides::default()) {
        Err(ConfigError::MissingData { field, .. }) => assert_eq!(field, "dataset.root"),
        other => panic!("configs/folder_example.ron: {other:?}"),
    }
}

#[test]
fn the_full_configs_are_valid_and_only_miss_their_data() {
    for name in PAPER_CONFIGS {
        let path = config(&format!("{name}.ron"));
        match Experiment::load(&path, &Overrides::default()) {
            // The full datasets are not on this machine: the one complaint left is the folder.
            Err(ConfigError::MissingData { field, .. }) => {
                let folder = if name.starts_with("lidar_flow") { "dataset.kitti_tracking" } else { "dataset.root" };
                assert_eq!(field, folder, "{name}")
            }
            Ok(_) => {}
            Err(other) => panic!("{}: {other}", path.display()),
        }
    }
}

/// Trains `text` (a small config with its paths fixed up) for one epoch into `dir/run` and
/// evaluates the test split.
fn one_epoch(name: &str, text: &str, dir: &Path) -> pccn::eval::CheckpointEvaluation {
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    let overrides = Overrides { epochs: Some(1), output: Some(dir.join(name)), ..Overrides::default() };
    let experiment = Experiment::load(&path, &overrides).unwrap_or_else(|e| panic!("{name}: {e}"));
    let summary = train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(summary.history.len(), 1);
    assert!(summary.history[0].train_loss.is_finite(), "{name}: loss {}", summary.history[0].train_loss);
    let evaluation = evaluate_checkpoint(&dir.join(name), &EvalOptions { split: Split::Test, ..EvalOptions::default() }).unwrap();
    match experiment.spec().model.task() {
        Task::Segmentation => assert!(evaluation.segmentation().unwrap().points > 0, "{name}"),
        Task::Classification => assert_eq!(evaluation.classification().unwrap().shapes, 16, "{name}"),
        Task::Flow => {
            let (network, zero) = evaluation.flow().unwrap();
            assert!(network.epe.is_finite() && zero.epe > 0.1, "{name}: {network:?} vs {zero:?}");
        }
    }
    evaluation
}

fn small(name: &str) -> String {
    std::fs::read_to_string(config(&format!("small/{name}.ron"))).unwrap()
}

/// Paths in the small configs are relative to the crate root; tests may run elsewhere.
fn rooted(text: &str) -> String {
    let root = env!("CARGO_MANIFEST_DIR");
    text.replace("\"../shared/", &format!("\"{root}/../shared/")).replace("\"checkpoints/cache", &format!("\"{root}/checkpoints/cache"))
}

#[test]
fn the_small_point_configs_train_and_evaluate() {
    if shared_data("").is_none() {
        return;
    }
    let dir = temp_dir("small-configs");
    for name in ["s3dis", "driving", "driving_pointnet", "modelnet40"] {
        one_epoch(name, &rooted(&small(name)), &dir);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_small_voxel_configs_train_and_evaluate_and_the_pccn_starts_from_the_fcn() {
    if shared_data("").is_none() {
        return;
    }
    let dir = temp_dir("small-voxel-configs");
    let evaluation = one_epoch("driving_fcn", &rooted(&small("driving_fcn")), &dir);
    // Test scans are scored whole: the points beyond the small configs' 64 m x 32 m box lie
    // outside the grid, and the report counts them.
    let report = evaluation.segmentation().unwrap();
    assert!(report.outside_grid.is_some_and(|n| n > 0 && n < report.points), "{:?} of {}", report.outside_grid, report.points);
    let fcn_run = dir.join("driving_fcn");
    let text = rooted(&small("driving_fcn_pccn")).replace("\"checkpoints/small_driving_fcn\"", &format!("\"{}\"", fcn_run.display()));
    assert!(text.contains(&fcn_run.display().to_string()), "the test rewrote init_from");

    // The fresh 3D-FCN + PCCN carries the trained 3D-FCN's weights.
    let path = dir.join("fcn_pccn_check.ron");
    std::fs::write(&path, &text).unwrap();
    let experiment = Experiment::load(&path, &Overrides::default()).unwrap();
    let device = pccn::DeviceChoice::FLEX.device();
    // As training starts: init_from read into the FCN part, nothing else read.
    let pccn::models::ModelSpec::FcnPccn(pccn::models::FcnPccnSpec { fcn, init_from: Some(init_from), .. }) = &experiment.spec().model
    else {
        unreachable!()
    };
    let features = pccn::models::trained_fcn_features(init_from, fcn, 7, &device).unwrap();
    let fresh = pccn::models::build_segmentation_model_with(&experiment.spec().model, 4, 7, Some(features), &device).unwrap();
    let fcn_spec = pccn::models::ModelSpec::VoxelFcn(pccn::models::VoxelFcnNetSpec { fcn: fcn.clone() });
    let trained = pccn::checkpoint::Checkpoint::open(&fcn_run)
        .unwrap()
        .load_model(pccn::models::build_segmentation_model(&fcn_spec, 4, 7, &device).unwrap())
        .unwrap();
    let (pccn::models::SegmentationNet::FcnPccn(fresh), pccn::models::SegmentationNet::Fcn(trained)) = (fresh, trained) else {
        unreachable!()
    };
    let weights = |t: burn::tensor::Tensor<5>| t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
    assert_eq!(weights(fresh.fcn.fc.weight.val()), weights(trained.features.fc.weight.val()));

    one_epoch("driving_fcn_pccn", &text, &dir);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_small_flow_config_trains_and_evaluates() {
    if shared_data("").is_none() {
        return;
    }
    let dir = temp_dir("small-flow-config");
    one_epoch("flow", &rooted(&small("flow")), &dir);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_small_lidar_flow_configs_train_and_evaluate_and_the_pccn_starts_from_the_fcn() {
    if shared_data("").is_none() {
        return;
    }
    let dir = temp_dir("small-lidar-flow-configs");
    let fcn = one_epoch("lidar_flow_fcn", &rooted(&small("lidar_flow_fcn")), &dir);
    let fcn_run = dir.join("lidar_flow_fcn");
    let text = rooted(&small("lidar_flow")).replace("\"checkpoints/small_lidar_flow_fcn\"", &format!("\"{}\"", fcn_run.display()));
    assert!(text.contains(&fcn_run.display().to_string()), "the test rewrote init_from");

    // Before any step, the 3D-FCN + PCCN's 3D-FCN part is the trained 3D-FCN.
    let path = dir.join("flow_net_check.ron");
    std::fs::write(&path, &text).unwrap();
    let experiment = Experiment::load(&path, &Overrides::default()).unwrap();
    let device = pccn::DeviceChoice::FLEX.device();
    let (fcn_spec, init_from) = experiment.spec().model.pretrained_flow_fcn().unwrap();
    let trained = pccn::models::trained_flow_fcn(init_from, fcn_spec, &device).unwrap();
    let classifier = |t: burn::tensor::Tensor<5>| t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
    let trained_weights = classifier(trained.classifier.weight.val());
    let fresh = pccn::models::build_flow_model_with(&experiment.spec().model, Some(trained), &device).unwrap();
    assert_eq!(classifier(fresh.fcn.classifier.weight.val()), trained_weights);

    // The test pair is KITTI tracking's (ego + objects): about 1 m of ego-motion per sweep.
    let flow = one_epoch("lidar_flow", &text, &dir);
    for evaluation in [&fcn, &flow] {
        let (_, zero) = evaluation.flow().unwrap();
        assert!((0.8..1.3).contains(&zero.epe), "zero flow {zero:?}");
        assert_eq!(evaluation.examples, 1);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_network_must_match_its_dataset() {
    let text = small("modelnet40").replace(
        "model: ShapeClassifier(widths: [16, 16, 16, 16, 16, 16, 64, 128], fc_hidden: 64, kernel_hidden: [16])",
        "model: DrivingPccn(layers: 2, hidden: 8, kernel_hidden: [8])",
    );
    let err = Experiment::from_source(Path::new("x.ron"), &text, &Overrides::default()).unwrap_err().to_string();
    assert!(err.contains("DrivingPccn is a segmentation network but the dataset is a classification dataset"), "{err}");
    let weighted = small("modelnet40").replace("        epochs: 20,", "        class_weights: InverseLogFrequency,\n        epochs: 20,");
    let err = Experiment::from_source(Path::new("w.ron"), &weighted, &Overrides::default()).unwrap_err().to_string();
    assert!(err.contains("training.class_weights") && err.contains("are for segmentation"), "{err}");
}
