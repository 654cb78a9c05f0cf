//! The S3DIS room reader on the real samples in ../shared/data (skipped with a notice when
//! absent), and the corrupted-line handling on a fixture made here.

mod common;

use pccn::data::{INDOOR_CLASSES, read_s3dis_room};

fn histogram(labels: &[u32]) -> Vec<(&'static str, usize)> {
    INDOOR_CLASSES
        .iter()
        .enumerate()
        .map(|(i, c)| (c.name, labels.iter().filter(|&&l| l as usize == i).count()))
        .filter(|(_, n)| *n > 0)
        .collect()
}

#[test]
fn reads_the_real_rooms_with_their_counts_and_classes() {
    let Some(root) = common::shared_data("s3dis") else { return };
    let room = read_s3dis_room(&root.join("Area_5/conferenceRoom_1"), false).unwrap();
    assert_eq!(room.name, "Area_5/conferenceRoom_1");
    assert_eq!(room.labels.len(), 246_417);
    assert_eq!(room.positions.len(), 3 * 246_417);
    assert_eq!(
        histogram(&room.labels),
        vec![
            ("ceiling", 50_000),
            ("floor", 50_000),
            ("wall", 50_000),
            ("door", 25_597),
            ("chair", 4_818),
            ("table", 7_113),
            ("sofa", 8_668),
            ("board", 47_806),
            ("clutter", 2_415),
        ]
    );
    assert!(room.colours.iter().all(|c| (0.0..=1.0).contains(c)));
    let hallway = read_s3dis_room(&root.join("Area_1/hallway_1"), false).unwrap();
    assert_eq!(histogram(&hallway.labels), vec![("ceiling", 50_000), ("chair", 19_370)]);
}

#[test]
fn a_corrupted_line_is_an_error_or_skipped_and_counted() {
    let dir = common::temp_dir("s3dis");
    let annotations = dir.join("Area_5/hallway_6/Annotations");
    std::fs::create_dir_all(&annotations).unwrap();
    std::fs::write(annotations.join("ceiling_1.txt"), "1 2 3 4 5 6\n1 2 3.5\u{1f}1 4 5 6\n7 8 9 10 11 12\n").unwrap();
    std::fs::write(annotations.join("stairs_1.txt"), "0 0 0 0 0 0\n").unwrap();
    let room_dir = dir.join("Area_5/hallway_6");
    let err = read_s3dis_room(&room_dir, false).unwrap_err().to_string();
    assert!(err.contains("ceiling_1.txt") && err.contains("line 2"), "{err}");
    let room = read_s3dis_room(&room_dir, true).unwrap();
    assert_eq!(room.labels.len(), 3);
    assert_eq!(room.skipped.len(), 1);
    assert_eq!(room.skipped[0].1, 2);
    // stairs are clutter
    assert_eq!(histogram(&room.labels), vec![("ceiling", 2), ("clutter", 1)]);

    std::fs::write(annotations.join("piano_1.txt"), "0 0 0 0 0 0\n").unwrap();
    let err = read_s3dis_room(&room_dir, true).unwrap_err().to_string();
    assert!(err.contains("piano_1.txt"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_binary_cache_is_used_and_invalidated_when_the_source_changes() {
    use pccn::data::{CacheOutcome, read_s3dis_room_cached};
    let dir = common::temp_dir("s3dis-cache");
    let room_dir = dir.join("Area_2/office_1");
    std::fs::create_dir_all(room_dir.join("Annotations")).unwrap();
    std::fs::write(room_dir.join("Annotations/table_1.txt"), "1 2 3 255 0 0\n4 5 6 0 255 0\n").unwrap();
    let cache = dir.join("cache");
    let (first, outcome) = read_s3dis_room_cached(&room_dir, &cache, false).unwrap();
    assert_eq!(outcome, CacheOutcome::Parsed);
    assert!(cache.join("Area_2/office_1.bin").is_file());
    let (second, outcome) = read_s3dis_room_cached(&room_dir, &cache, false).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(first, second);

    // A new annotation file changes the fingerprint.
    std::fs::write(room_dir.join("Annotations/chair_1.txt"), "7 8 9 0 0 255\n").unwrap();
    let (third, outcome) = read_s3dis_room_cached(&room_dir, &cache, false).unwrap();
    assert_eq!(outcome, CacheOutcome::Parsed);
    assert_eq!(third.labels.len(), 3);

    // A damaged cache file is an error naming it.
    let file = cache.join("Area_2/office_1.bin");
    let mut bytes = std::fs::read(&file).unwrap();
    bytes.truncate(bytes.len() - 4);
    std::fs::write(&file, bytes).unwrap();
    let err = read_s3dis_room_cached(&room_dir, &cache, false).unwrap_err().to_string();
    assert!(err.contains("office_1.bin") && err.contains("truncated"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_real_room_round_trips_through_the_cache() {
    use pccn::data::{CacheOutcome, read_s3dis_room_cached};
    let Some(root) = common::shared_data("s3dis") else { return };
    let cache = common::temp_dir("s3dis-real-cache");
    let room = root.join("Area_1/hallway_1");
    let (parsed, first) = read_s3dis_room_cached(&room, &cache, false).unwrap();
    let (cached, second) = read_s3dis_room_cached(&room, &cache, false).unwrap();
    assert_eq!((first, second), (CacheOutcome::Parsed, CacheOutcome::Hit));
    assert_eq!(parsed, cached);
    assert_eq!(cached.labels.len(), 69_370);
    std::fs::remove_dir_all(&cache).ok();
}

#[test]
fn trains_on_the_sample_rooms_and_scores_every_original_point() {
    use pccn::eval::{EvalOptions, evaluate_checkpoint};
    use pccn::experiment::{Experiment, Overrides};
    use pccn::train::{TrainOptions, train};
    let Some(root) = common::shared_data("s3dis") else { return };
    let dir = common::temp_dir("s3dis-train");
    let config = dir.join("s3dis.ron");
    std::fs::write(
        &config,
        format!(
            r#"Experiment(
    name: "s3dis-sample",
    dataset: S3dis(root: "{}", test_area: 5, cache: "{}"),
    sampling: (train: Nearest(points: 1024), eval: Blocks(points: 4096)),
    model: IndoorPccn(layers: 2, hidden: 8, last: 8, kernel_hidden: [8]),
    training: (epochs: 1, batch_size: 1, learning_rate: 0.01),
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
    train(&experiment, &TrainOptions { quiet: true, ..TrainOptions::default() }).unwrap();
    assert!(dir.join("cache/Area_1/hallway_1.bin").is_file(), "rooms are cached");
    assert!(dir.join("cache/index.json").is_file(), "the dataset index is cached");
    let options = EvalOptions { keep_predictions: true, ..EvalOptions::default() };
    let evaluation = evaluate_checkpoint(&dir.join("run"), &options).unwrap();
    let clouds = evaluation.segmentation_predictions().unwrap();
    assert_eq!(clouds.len(), 1);
    assert_eq!(clouds[0].1.len(), 246_417, "blocks cover every point");
    let report = evaluation.segmentation().unwrap();
    assert_eq!(report.points, 246_417, "every original point of Area_5/conferenceRoom_1 is scored");
    assert!(report.miou_all_classes.unwrap() <= report.miou.unwrap(), "absent classes count 0");
    std::fs::remove_dir_all(&dir).ok();
}
