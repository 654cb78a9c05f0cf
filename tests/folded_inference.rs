//! `pccn-eval` and `pccn-predict` fold every batch norm into the layer before it: each
//! segmentation network, trained briefly (so that its norms hold real statistics), predicts the
//! same classes and scores the same folded as with its norms kept.

mod common;

use std::path::Path;

use common::temp_dir;
use pccn::data::Split;
use pccn::eval::{CheckpointEvaluation, EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::train::{TrainOptions, train};

const GRID: &str = "grid: (min: (-0.5, -0.5, -0.5), max: (8.5, 8.5, 3.5), voxel: 0.5), \
    backbone: (stem_channels: 4, stem_stride: 1, blocks: [1, 1], widths: [4, 8], strides: [1, 2], bottleneck: false), hidden: 8";

fn trained(dir: &Path, name: &str, model: &str) -> std::path::PathBuf {
    let text = format!(
        r#"Experiment(
    name: "{name}",
    dataset: SyntheticRooms(train_rooms: 4, val_rooms: 1, test_rooms: 2, points_per_room: 600, seed: 3),
    model: {model},
    training: (epochs: 12, batch_size: 2, learning_rate: 0.02, seed: 5),
    neighbors: Knn(k: 8),
    device: flex,
    output: "{}",
)"#,
        dir.join(name).display()
    );
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    let experiment = Experiment::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap_or_else(|e| panic!("{name}: {e}"));
    dir.join(name)
}

fn evaluated(run: &Path, keep_batch_norm: bool) -> CheckpointEvaluation {
    let options = EvalOptions { split: Split::Test, keep_predictions: true, keep_batch_norm, ..EvalOptions::default() };
    evaluate_checkpoint(run, &options).unwrap()
}

#[test]
fn every_segmentation_network_predicts_the_same_folded() {
    let _training = common::training_lock();
    let dir = temp_dir("folded");
    let models = [
        ("indoor", "IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8])".to_string()),
        ("driving", "DrivingPccn(layers: 2, hidden: 8, kernel_hidden: [8])".to_string()),
        ("pointnet", "PointNet(local: [8, 8], global: [8, 16], head: [16, 8])".to_string()),
        ("fcn", format!("VoxelFcn(fcn: ({GRID}))")),
        ("fcn_pccn", format!("FcnPccn(fcn: ({GRID}), layers: 2, hidden: 8, kernel_hidden: [8])")),
    ];
    for (name, model) in &models {
        let run = trained(&dir, name, model);
        let (kept, folded) = (evaluated(&run, true), evaluated(&run, false));
        assert_eq!(kept.parameters, folded.parameters, "{name}: the trained network's size is reported either way");
        assert_eq!(kept.segmentation_predictions(), folded.segmentation_predictions(), "{name}");
        // Not a network that predicts one class everywhere, which any folding would keep.
        let classes: std::collections::BTreeSet<u32> =
            kept.segmentation_predictions().unwrap().iter().flat_map(|(_, p)| p.iter().copied()).collect();
        assert!(classes.len() >= 2, "{name}: predicts only {classes:?}");
        let (a, b) = (kept.segmentation().unwrap(), folded.segmentation().unwrap());
        assert_eq!(a.points, b.points, "{name}");
        let close = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => (x - y).abs() < 1e-9,
            (x, y) => x.is_none() && y.is_none(),
        };
        assert!(close(a.miou, b.miou) && close(a.point_acc, b.point_acc), "{name}: {a:?} vs {b:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
