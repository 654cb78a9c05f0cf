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
            ("ceiling", 50_000), ("floor", 50_000), ("wall", 50_000), ("door", 25_597), ("chair", 4_818),
            ("table", 7_113), ("sofa", 8_668), ("board", 47_806), ("clutter", 2_415),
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
