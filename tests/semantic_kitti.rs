//! The SemanticKITTI reader on the real sample frames in ../shared/data (skipped with a notice
//! when absent), and its error paths on small files made here.

mod common;

use pccn::data::{ClassMap, IGNORE_LABEL, read_scan};

#[test]
fn reads_the_real_frames_with_their_counts_and_histograms() {
    let Some(seq) = common::shared_data("semantic_kitti/sequences/00") else { return };
    // (frame, points, raw-id histogram of road 40, car 10, unlabeled 0)
    let expected = [(0, 124_668, 34_228, 4_234, 2_184), (1, 124_605, 33_233, 4_387, 2_170), (2, 124_478, 32_230, 4_725, 2_094)];
    for (frame, points, road, car, unlabeled) in expected {
        let name = format!("{frame:06}");
        let scan = read_scan(&seq.join(format!("velodyne/{name}.bin")), Some(&seq.join(format!("labels/{name}.label")))).unwrap();
        assert_eq!(scan.len(), points);
        let semantic = scan.semantic.as_ref().unwrap();
        let count = |id: u16| semantic.iter().filter(|&&s| s == id).count();
        assert_eq!((count(40), count(10), count(0)), (road, car, unlabeled), "frame {frame}");
        assert!(scan.points.iter().all(|v| v.is_finite()));

        let classes = ClassMap::semantic_kitti_19().apply(semantic);
        let ignored = classes.iter().filter(|&&c| c == IGNORE_LABEL).count();
        // unlabeled, outliers, other-structure and other-object are ignored
        assert_eq!(ignored, count(0) + count(1) + count(52) + count(99), "frame {frame}");
        let paper = ClassMap::paper_7().apply(semantic);
        let road_class = paper.iter().filter(|&&c| c == 6).count();
        assert_eq!(road_class, count(40) + count(44) + count(60));
    }
}

#[test]
fn broken_files_name_both_files_and_counts() {
    let dir = common::temp_dir("kitti");
    let bin = dir.join("000000.bin");
    std::fs::write(&bin, vec![0u8; 16 * 3]).unwrap();
    let label = dir.join("000000.label");
    std::fs::write(&label, vec![0u8; 4 * 2]).unwrap();
    let err = read_scan(&bin, Some(&label)).unwrap_err().to_string();
    assert!(err.contains("000000.label") && err.contains("000000.bin") && err.contains("2 labels") && err.contains("3 points"), "{err}");

    std::fs::write(&bin, vec![0u8; 16 * 3 + 5]).unwrap();
    let err = read_scan(&bin, None).unwrap_err().to_string();
    assert!(err.contains("000000.bin") && err.contains("53 bytes"), "{err}");

    std::fs::write(&bin, vec![0u8; 16]).unwrap();
    std::fs::write(&label, vec![0u8; 6]).unwrap();
    let err = read_scan(&bin, Some(&label)).unwrap_err().to_string();
    assert!(err.contains("000000.label") && err.contains("6 bytes"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn trains_on_two_frames_and_scores_every_labelled_point_of_the_third() {
    use pccn::data::Split;
    use pccn::eval::{EvalOptions, evaluate_checkpoint};
    use pccn::experiment::{Experiment, Overrides};
    use pccn::train::{TrainOptions, train};
    let Some(root) = common::shared_data("semantic_kitti") else { return };
    let dir = common::temp_dir("kitti-train");
    let config = dir.join("driving.ron");
    std::fs::write(
        &config,
        format!(
            r#"Experiment(
    name: "driving-sample",
    dataset: SemanticKitti(
        root: "{}",
        class_map: Paper7,
        train: [(sequence: "00", first: 0, last: 1)],
        val: [(sequence: "00", first: 2, last: 2)],
        test: [(sequence: "00", first: 2, last: 2)],
        test_frames_per_sequence: Some(1),
        crop: Some(PaperCrop),
        cache: "{}",
    ),
    sampling: (train: Random(points: 2048)),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 2, learning_rate: 0.01, class_weights: InverseLogFrequency),
    neighbors: Knn(k: 8),
    output: "{}",
)"#,
            root.display(),
            dir.join("cache").display(),
            dir.join("run").display()
        ),
    )
    .unwrap();
    let experiment = Experiment::load(&config, &Overrides::default()).unwrap();
    assert_eq!(experiment.classes(), 7);
    let summary = train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();
    assert!(summary.history[0].train_loss.is_finite());
    assert!(summary.history[0].points_per_second > 0.0);
    let options = EvalOptions { keep_predictions: true, split: Split::Test, ..EvalOptions::default() };
    let evaluation = evaluate_checkpoint(&dir.join("run"), &options).unwrap();
    let clouds = evaluation.segmentation_predictions().unwrap();
    assert_eq!(clouds.len(), 1);
    // Every point went through the network, not a sample of 2,048, and not only those inside
    // the crop that shaped the training examples.
    assert_eq!(clouds[0].1.len(), 124_478);
    // frame 2: 124,478 points, of which 2,094 unlabeled and 9 outliers are ignored
    let report = evaluation.segmentation().unwrap();
    assert_eq!(report.points, 124_478 - 2_094 - 9);
    assert_eq!(report.outside_grid, None, "a point network has no grid");
    // The paper's protocol (one scan of the one-scan test range) is reported beside it.
    let protocol = report.protocol.as_ref().expect("the paper's protocol");
    assert_eq!((protocol.clouds, protocol.report.points), (1, report.points));
    assert!(evaluation.table().contains("the paper's protocol"), "{}", evaluation.table());
    assert_eq!(evaluation.segmentation().unwrap().classes[4].name, "animal");
    assert_eq!(evaluation.segmentation().unwrap().classes[4].labelled, 0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_crop_keeps_only_the_points_inside_the_box() {
    use pccn::config::CropBox;
    use pccn::experiment::list_segmentation;
    use pccn::experiment::{Experiment, Overrides};
    let Some(root) = common::shared_data("semantic_kitti") else { return };
    let cache = common::temp_dir("kitti-crop-cache");
    let text = |crop: &str| {
        format!(
            r#"Experiment(
    name: "crop",
    dataset: SemanticKitti(root: "{}", train: [(sequence: "00", first: 0, last: 0)], val: [(sequence: "00", first: 0, last: 0)],
        test: [(sequence: "00", first: 0, last: 0)], crop: {crop}, cache: "{}"),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.01),
    neighbors: Knn(k: 8),
)"#,
            root.display(),
            cache.display()
        )
    };
    let scan = read_scan(&root.join("sequences/00/velodyne/000000.bin"), None).unwrap();
    for (crop_text, crop) in [
        ("Box(x: (0.0, 20.0), y: (-5.0, 5.0), z: (-3.0, 3.0))", CropBox::Box { x: (0.0, 20.0), y: (-5.0, 5.0), z: (-3.0, 3.0) }),
        ("PaperCrop", CropBox::PaperCrop),
    ] {
        let experiment = Experiment::from_source(std::path::Path::new("crop.ron"), &text(crop_text), &Overrides::default()).unwrap();
        let dataset = list_segmentation(&experiment).unwrap();
        let cloud = dataset.train[0].read().unwrap();
        let inside = scan.points.chunks_exact(4).filter(|p| crop.contains(&p[..3])).count();
        assert_eq!(cloud.labels.len(), inside, "{crop_text}");
        assert_eq!(dataset.train[0].points, inside as u64, "the index counts the crop");
        assert!(cloud.positions.chunks_exact(3).all(|p| crop.contains(p)));
    }
    // A box that keeps nothing is an error naming the scan.
    let empty = Experiment::from_source(
        std::path::Path::new("crop.ron"),
        &text("Box(x: (500.0, 501.0), y: (0.0, 1.0), z: (0.0, 1.0))"),
        &Overrides::default(),
    )
    .unwrap();
    let message = list_segmentation(&empty).unwrap_err().to_string();
    assert!(message.contains("000000.bin") && message.contains("inside the crop"), "{message}");
    std::fs::remove_dir_all(&cache).ok();
}

#[test]
fn the_paper_protocol_scores_evenly_spaced_frames_of_each_snippet() {
    use pccn::experiment::list_segmentation;
    use pccn::experiment::{Experiment, Overrides};
    let Some(root) = common::shared_data("semantic_kitti") else { return };
    let cache = common::temp_dir("kitti-test-frames-cache");
    let text = |frames: &str| {
        format!(
            r#"Experiment(
    name: "frames",
    dataset: SemanticKitti(root: "{}", train: [(sequence: "00", first: 0, last: 0)], val: [],
        test: [(sequence: "00"), (sequence: "00", first: 1, last: 2)], test_frames_per_sequence: {frames}, cache: "{}"),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.01),
    neighbors: Knn(k: 8),
)"#,
            root.display(),
            cache.display()
        )
    };
    // (training scans, test scans, the scans of the paper's protocol).
    let names = |frames: &str| -> (Vec<String>, Vec<String>, Vec<String>) {
        let experiment = Experiment::from_source(std::path::Path::new("frames.ron"), &text(frames), &Overrides::default()).unwrap();
        let dataset = list_segmentation(&experiment).unwrap();
        let names = |entries: &[pccn::data::CloudEntry]| entries.iter().map(|e| e.name.clone()).collect();
        let protocol = dataset.test_protocol.iter().flat_map(|p| p.clouds.iter().map(|&i| dataset.test[i].name.clone())).collect();
        (names(&dataset.train), names(&dataset.test), protocol)
    };
    let every = names("None");
    assert_eq!(every.1, ["seq00_000000", "seq00_000001", "seq00_000002", "seq00_000001", "seq00_000002"]);
    assert!(every.2.is_empty(), "no protocol without test_frames_per_sequence");
    // Two of each snippet: of the 3 scans of 00 the 1st and 2nd (0 * 3 / 2, 1 * 3 / 2), of 1..=2 both.
    let sampled = names("Some(2)");
    assert_eq!(sampled.1, every.1, "the test split keeps every scan");
    assert_eq!(sampled.2, ["seq00_000000", "seq00_000001", "seq00_000001", "seq00_000002"]);
    assert_eq!(sampled.0, every.0, "training is untouched");
    assert_eq!(names("Some(1)").2, ["seq00_000000", "seq00_000001"]);
    let zero = Experiment::from_source(std::path::Path::new("frames.ron"), &text("Some(0)"), &Overrides::default()).unwrap_err();
    assert!(zero.to_string().contains("test_frames_per_sequence"), "{zero}");
    std::fs::remove_dir_all(&cache).ok();
}
