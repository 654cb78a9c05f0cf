//! The user's own data end to end: a folder of PLY files (binary from one tool, ASCII with
//! CloudCompare's `scalar_` names from another) trains from a RON file, evaluates, and
//! `pccn-predict` labels files of other formats with the checkpoint; files that lack what the
//! network needs are refused with an error naming them.

mod common;

use std::path::{Path, PathBuf};

use pccn::data::{INDOOR_CLASSES, RoomGenerator, SegmentationCloud, Split};
use pccn::eval::{EvalOptions, evaluate_checkpoint};
use pccn::experiment::{Experiment, Overrides};
use pccn::io::{ReadOptions, read_point_file};
use pccn::predict::{PredictOptions, predict_files};
use pccn::train::{TrainOptions, train};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pccn-test-own-data-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// x y z and colours of a generated room, as they would come out of a scanner's software.
fn room(index: u64) -> SegmentationCloud {
    RoomGenerator { points_per_room: 1024 }.room(11, index)
}

fn colour_bytes(cloud: &SegmentationCloud, i: usize) -> [u8; 3] {
    let f = &cloud.features[i * cloud.feature_dim + 3..i * cloud.feature_dim + 6];
    [0, 1, 2].map(|k| (f[k] * 255.0).round() as u8)
}

/// Binary little-endian PLY with `x y z red green blue label`, colour before position as some
/// tools order it.
fn write_binary_ply(path: &Path, cloud: &SegmentationCloud) {
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\ncomment a scanner's export\nelement vertex {}\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float x\nproperty float y\nproperty float z\n\
         property ushort label\nend_header\n",
        cloud.len()
    )
    .into_bytes();
    for i in 0..cloud.len() {
        bytes.extend(colour_bytes(cloud, i));
        for a in 0..3 {
            bytes.extend(cloud.positions[i * 3 + a].to_le_bytes());
        }
        bytes.extend((cloud.labels[i] as u16).to_le_bytes());
    }
    std::fs::write(path, bytes).unwrap();
}

/// ASCII PLY as CloudCompare writes scalar fields: `scalar_label`, CRLF line ends.
fn write_cloudcompare_ply(path: &Path, cloud: &SegmentationCloud) {
    let mut text = format!(
        "ply\r\nformat ascii 1.0\r\nelement vertex {}\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n\
         property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\nproperty float scalar_label\r\nend_header\r\n",
        cloud.len()
    );
    for i in 0..cloud.len() {
        let p = &cloud.positions[i * 3..i * 3 + 3];
        let c = colour_bytes(cloud, i);
        text += &format!("{} {} {} {} {} {} {}\r\n", p[0], p[1], p[2], c[0], c[1], c[2], cloud.labels[i]);
    }
    std::fs::write(path, text).unwrap();
}

fn folder_config(root: &Path, run: &Path) -> String {
    let classes: Vec<String> = INDOOR_CLASSES.iter().map(|c| format!("{:?}", c.name)).collect();
    format!(
        r#"Experiment(
    name: "own_rooms",
    dataset: Folder(
        root: {root:?},
        features: [Xyz, Rgb],
        classes: [{classes}],
        cache: {cache:?},
    ),
    model: IndoorPccn(layers: 2, hidden: 16, last: 16, kernel_hidden: [8], residual: true),
    training: (epochs: 1, batch_size: 2, learning_rate: 0.01, seed: 3),
    neighbors: Knn(k: 8),
    output: {run:?},
)"#,
        classes = classes.join(", "),
        cache = run.join("cache"),
    )
}

#[test]
fn a_folder_of_ply_files_trains_evaluates_and_predicts() {
    let dir = scratch("folder");
    let root = dir.join("clouds");
    for split in ["train", "val", "test"] {
        std::fs::create_dir_all(root.join(split)).unwrap();
    }
    for i in 0..4 {
        write_binary_ply(&root.join(format!("train/room_{i}.ply")), &room(i));
    }
    write_cloudcompare_ply(&root.join("val/room_v.ply"), &room(10));
    let test_room = room(20);
    write_cloudcompare_ply(&root.join("test/room_t.ply"), &test_room);
    let config = dir.join("own.ron");
    std::fs::write(&config, folder_config(&root, &dir.join("run"))).unwrap();

    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    let summary = train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();
    assert_eq!(summary.history.len(), 1);
    assert!(summary.history[0].train_loss.is_finite());

    let evaluation =
        evaluate_checkpoint(&dir.join("run"), &EvalOptions { split: Split::Test, keep_predictions: true, ..EvalOptions::default() })
            .unwrap();
    let report = evaluation.segmentation().unwrap();
    assert_eq!(report.points, test_room.len() as u64);
    assert_eq!(report.classes.len(), 13);
    let evaluated = &evaluation.segmentation_predictions().unwrap()[0].1;

    // The same test file through pccn-predict: the same classes as the evaluation gave.
    let out = dir.join("predicted");
    let options = PredictOptions {
        checkpoint: dir.join("run"),
        inputs: vec![root.join("test")],
        output: out.clone(),
        overrides: Overrides::default(),
        read: ReadOptions::default(),
        top: 5,
        quiet: true,
        keep_batch_norm: false,
        html: true,
    };
    let predicted = predict_files(&options).unwrap();
    assert_eq!(predicted.features, "xyz + rgb");
    assert_eq!(predicted.files.len(), 1);
    assert_eq!(predicted.files[0].classes.values().sum::<u64>(), test_room.len() as u64);
    let written = read_point_file(&out.join("room_t.pred.ply"), &ReadOptions::default()).unwrap();
    assert_eq!(written.len(), test_room.len());
    assert_eq!(&written.labels("class").unwrap(), evaluated);
    assert_eq!(written.positions().unwrap(), test_room.positions);
    // --html: the page beside it, naming the classes it counts (tests/viewer.rs opens pages).
    let page = std::fs::read_to_string(out.join("room_t.html")).unwrap();
    assert!(predicted.files[0].outputs.iter().any(|o| o.ends_with("room_t.html")));
    assert!(page.contains("<canvas") && page.contains("\"classes\""), "a viewer page");
    // Class colours: the distinct palette a folder dataset is drawn in.
    let colours = written.colours().unwrap();
    for (i, &class) in evaluated.iter().enumerate().step_by(97) {
        let expected = pccn::viz::class_palette(class).map(|c| c as f32 / 255.0);
        assert_eq!(&colours[i * 3..i * 3 + 3], &expected, "point {i}");
    }

    // Other formats of the same points: XYZ text with a header, and .npy with named columns.
    let mut text = "x,y,z,r,g,b\n".to_string();
    for i in 0..test_room.len() {
        let p = &test_room.positions[i * 3..i * 3 + 3];
        let c = colour_bytes(&test_room, i);
        text += &format!("{},{},{},{},{},{}\n", p[0], p[1], p[2], c[0], c[1], c[2]);
    }
    std::fs::write(dir.join("room_t.csv"), text).unwrap();
    let options = PredictOptions { inputs: vec![dir.join("room_t.csv")], ..options };
    predict_files(&options).unwrap();
    let from_text = read_point_file(&out.join("room_t.pred.ply"), &ReadOptions::default()).unwrap();
    assert_eq!(&from_text.labels("class").unwrap(), evaluated);

    // LAS with colour (laspy's sample): labelled, and a LAS copy with the classification set.
    if let Some(las) = common::shared_data("las/simple.las") {
        let options = PredictOptions { inputs: vec![las], ..options.clone() };
        let report = predict_files(&options).unwrap();
        // The PLY, the LAS copy and the --html page.
        assert_eq!(report.files[0].outputs.len(), 3, "{:?}", report.files[0].outputs);
        let ply = read_point_file(&out.join("simple.pred.ply"), &ReadOptions::default()).unwrap();
        let las = read_point_file(&out.join("simple.pred.las"), &ReadOptions::default()).unwrap();
        assert_eq!(las.len(), 1065);
        assert_eq!(las.labels("classification").unwrap(), ply.labels("class").unwrap());
    }

    // A file without colour is refused, naming the file and what the network needs.
    std::fs::write(dir.join("grey.xyz"), "0 0 0\n1 0 0\n0 1 0\n0 0 1\n").unwrap();
    let error = predict_files(&PredictOptions { inputs: vec![dir.join("grey.xyz")], ..options }).unwrap_err().to_string();
    assert!(error.contains("grey.xyz") && error.contains("trained on xyz + rgb") && error.contains("no red/green/blue"), "{error}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn folder_files_with_bad_labels_or_fields_name_the_file() {
    let dir = scratch("bad");
    let root = dir.join("clouds");
    std::fs::create_dir_all(root.join("train")).unwrap();
    std::fs::create_dir_all(root.join("test")).unwrap();
    let mut cloud = room(1);
    write_binary_ply(&root.join("test/ok.ply"), &cloud);
    cloud.labels[7] = 40;
    write_binary_ply(&root.join("train/bad_label.ply"), &cloud);
    let config = dir.join("own.ron");
    std::fs::write(&config, folder_config(&root, &dir.join("run"))).unwrap();
    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    let error = train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap_err().to_string();
    assert!(error.contains("bad_label.ply") && error.contains("point 7: label 40 is not a class"), "{error}");

    std::fs::remove_file(root.join("train/bad_label.ply")).unwrap();

    // A NaN coordinate is an error naming the file and the point, before any loss sees it.
    let mut cloud = room(1);
    cloud.positions[5 * 3 + 1] = f32::NAN;
    write_binary_ply(&root.join("train/nan.ply"), &cloud);
    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    let error = train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap_err().to_string();
    assert!(error.contains("nan.ply") && error.contains("point 5 has y = NaN"), "{error}");
    std::fs::remove_file(root.join("train/nan.ply")).unwrap();

    write_binary_ply(&root.join("train/good.ply"), &room(2));

    // The label field named as CloudCompare wrote it is found under the name the reader gives it.
    let text = folder_config(&root, &dir.join("run")).replace("features: [Xyz, Rgb],", "features: [Xyz, Rgb], label: \"scalar_label\",");
    let experiment = Experiment::from_source(&config, &text, &Overrides::default()).unwrap();
    assert_eq!(pccn::experiment::list_segmentation(&experiment).unwrap().test.len(), 1);

    // A label field by another name.
    let text = folder_config(&root, &dir.join("run")).replace("features: [Xyz, Rgb],", "features: [Xyz, Rgb], label: \"semantic\",");
    let experiment = Experiment::from_source(&config, &text, &Overrides::default()).unwrap();
    let error = pccn::experiment::list_segmentation(&experiment).map(|_| ()).unwrap_err().to_string();
    assert!(error.contains("has no label field `semantic`") && error.contains("x, y, z"), "{error}");

    // Only a train/ folder: empty validation and test splits.
    std::fs::remove_dir_all(root.join("test")).unwrap();
    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    let dataset = pccn::experiment::list_segmentation(&experiment).unwrap();
    assert_eq!((dataset.train.len(), dataset.val.len(), dataset.test.len()), (1, 0, 0));

    // Checks before any file is read: too few classes, an ignore label that is a class.
    let text = folder_config(&root, &dir.join("run")).replace("features: [Xyz, Rgb],", "features: [Xyz, Rgb], ignore_label: 2,");
    let error = Experiment::from_source(&config, &text, &Overrides::default()).unwrap_err();
    assert_eq!(error.field(), Some("dataset.ignore_label"), "{error}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `n` points on a unit circle (`ring`) or filling a unit square (`tile`), shifted and scaled so
/// that only their shape tells them apart after normalisation.
fn shape_points(kind: &str, n: usize, variant: usize) -> Vec<[f32; 3]> {
    let (shift, scale) = (variant as f32 * 3.0, 1.0 + variant as f32 * 0.5);
    (0..n)
        .map(|i| {
            let t = i as f32 / n as f32;
            let p = match kind {
                "ring" => [(t * std::f32::consts::TAU).cos(), (t * std::f32::consts::TAU).sin(), 0.0],
                _ => [(i % 16) as f32 / 16.0, (i / 16) as f32 / 16.0, 0.0],
            };
            [p[0] * scale + shift, p[1] * scale, p[2] * scale]
        })
        .collect()
}

#[test]
fn a_folder_of_shapes_trains_a_classifier_and_predict_ranks_the_classes() {
    let dir = scratch("shapes");
    let root = dir.join("shapes");
    for split in ["train", "test"] {
        for kind in ["ring", "tile"] {
            std::fs::create_dir_all(root.join(split).join(kind)).unwrap();
            for variant in 0..3 {
                let text: String = shape_points(kind, 256, variant).iter().map(|p| format!("{} {} {}\n", p[0], p[1], p[2])).collect();
                std::fs::write(root.join(split).join(kind).join(format!("{kind}_{variant}.xyz")), text).unwrap();
            }
        }
    }
    let text = format!(
        r#"Experiment(
    name: "own_shapes",
    dataset: ShapeFolder(root: {root:?}, points: 128),
    model: ShapeClassifier(widths: [8, 8, 16], fc_hidden: 16, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 2, learning_rate: 0.01, seed: 3),
    neighbors: Knn(k: 8),
    output: {run:?},
)"#,
        run = dir.join("run")
    );
    let config = dir.join("shapes.ron");
    std::fs::write(&config, text).unwrap();
    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    let description = pccn::experiment::describe_dataset(&experiment).unwrap();
    assert!(description.contains("2 classes") && description.contains("train: 6 files"), "{description}");
    train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();
    let evaluation = evaluate_checkpoint(&dir.join("run"), &EvalOptions { split: Split::Test, ..EvalOptions::default() }).unwrap();
    assert_eq!(evaluation.examples, 6);
    let options = PredictOptions {
        checkpoint: dir.join("run"),
        inputs: vec![root.join("test/ring/ring_1.xyz")],
        output: dir.join("predicted"),
        overrides: Overrides::default(),
        read: ReadOptions::default(),
        top: 5,
        quiet: true,
        keep_batch_norm: false,
        html: false,
    };
    let report = predict_files(&options).unwrap();
    let top = &report.files[0].top;
    // Both classes, by name (saved with the checkpoint), best first, scores summing to one.
    let mut names: Vec<&str> = top.iter().map(|s| s.class.as_str()).collect();
    assert!(top[0].score >= top[1].score);
    assert!((top.iter().map(|s| s.score).sum::<f32>() - 1.0).abs() < 1e-4);
    names.sort();
    assert_eq!(names, vec!["ring", "tile"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_flow_checkpoint_gives_the_flow_of_every_point_of_the_first_of_two_clouds() {
    let Some(pairs) = common::shared_data("flyingthings3d_hpl/train") else { return };
    let dir = scratch("flow");
    let config = dir.join("flow.ron");
    let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/small/flow.ron"))
        .unwrap()
        .replace("../shared/data/flyingthings3d_hpl/train", &pairs.display().to_string())
        .replace("points_per_frame: 6144", "points_per_frame: 512");
    std::fs::write(&config, text).unwrap();
    let overrides = Overrides { epochs: Some(1), output: Some(dir.join("run")), ..Overrides::default() };
    train(&Experiment::load(&config, &overrides).unwrap(), &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();

    let pair = pairs.join("0002792");
    let options = PredictOptions {
        checkpoint: dir.join("run"),
        inputs: vec![pair.join("pc1.npy"), pair.join("pc2.npy")],
        output: dir.join("predicted"),
        overrides: Overrides::default(),
        read: ReadOptions::default(),
        top: 5,
        quiet: true,
        keep_batch_norm: false,
        html: false,
    };
    let report = predict_files(&options).unwrap();
    assert_eq!(report.files.len(), 1);
    let first = read_point_file(&pair.join("pc1.npy"), &ReadOptions::default()).unwrap();
    let flow = read_point_file(&dir.join("predicted/pc1.flow.ply"), &ReadOptions::default()).unwrap();
    assert_eq!(flow.len(), first.len(), "every point of the first frame");
    assert_eq!(flow.positions().unwrap(), first.positions().unwrap());
    assert!(flow.column("fx").unwrap().iter().all(|v| v.is_finite()));
    assert!(dir.join("predicted/pc1.flow.png").is_file() && dir.join("predicted/pc1.overlay.png").is_file());

    let error = predict_files(&PredictOptions { inputs: vec![pair.join("pc1.npy")], ..options }).unwrap_err().to_string();
    assert!(error.contains("needs two clouds"), "{error}");
    std::fs::remove_dir_all(&dir).unwrap();
}
