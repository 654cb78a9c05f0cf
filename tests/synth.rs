//! `pccn-bench synth`: what it writes reads back through the real readers, as the generators
//! made it, and the shipped configs find their splits in it.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use pccn::config::FieldSetting;
use pccn::data::{
    ClassMap, IGNORE_LABEL, INDOOR_CLASSES, RoomGenerator, read_poses, read_s3dis_room, read_scan, read_velodyne_to_camera, velodyne_motion,
};
use pccn::data::{
    KittiSynth, MODELNET40_CLASSES, MODELNET40_RELEASE, S3DIS_RELEASE, S3disSynth, SCAN_THING_IDS, ScanGenerator, TRACKING_SEQUENCES,
    plan_rooms, write_synthetic_kitti,
};
use pccn::experiment::{Experiment, Overrides};
use pccn::experiment::{list_segmentation, load_flow, load_shapes};

fn synth(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pccn-bench")).arg("synth").args(args).output().expect("pccn-bench runs")
}

/// Every file under `dir` with its size.
fn files(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(files(&path));
        } else {
            let size = std::fs::metadata(&path).unwrap().len();
            out.push((path, size));
        }
    }
    out
}

/// The first index where `a` and `b` differ (or their lengths), for short failure messages.
fn first_difference<T: PartialEq + std::fmt::Debug>(a: &[T], b: &[T]) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("lengths {} and {}", a.len(), b.len()));
    }
    a.iter().zip(b).position(|(x, y)| x != y).map(|i| format!("element {i}: {:?} vs {:?}", a[i], b[i]))
}

#[test]
fn scans_read_back_as_generated_with_valid_labels_and_poses() {
    let dir = common::temp_dir("synth-kitti");
    let out = dir.join("kitti");
    let spec = KittiSynth { scans: 3, points_per_scan: 20_000, sequences: vec!["00".into(), "08".into()], seed: 7 };
    let summary = write_synthetic_kitti(&out, &spec, &|| {}).unwrap();
    assert_eq!(summary.clouds, 3);
    assert_eq!(summary.folders, vec![("sequences/00".to_string(), 2), ("sequences/08".to_string(), 1)]);
    assert_eq!(summary.files, 3 * 2 + 2 * 3, "scans, labels, and calib, poses, times per sequence");
    assert_eq!(summary.bytes, files(&out).iter().map(|f| f.1).sum::<u64>());

    let generator = ScanGenerator::new(7, 20_000);
    let map = ClassMap::semantic_kitti_19();
    let mut points = 0;
    for (sequence, frame) in [(0u32, 0u32), (0, 1), (8, 0)] {
        let seq = out.join(format!("sequences/{sequence:02}"));
        let scan = read_scan(&seq.join(format!("velodyne/{frame:06}.bin")), Some(&seq.join(format!("labels/{frame:06}.label")))).unwrap();
        let n = scan.len();
        points += n as u64;
        assert!((17_000..23_000).contains(&n), "sequence {sequence} frame {frame}: {n} points for a target of 20,000");
        let expected = generator.scan(sequence, frame);
        assert_eq!(first_difference(&scan.points, &expected.points), None, "the points as generated, bit for bit");
        let (semantic, instance) = (scan.semantic.unwrap(), scan.instance.unwrap());
        let raw: Vec<u32> = semantic.iter().zip(&instance).map(|(&s, &i)| s as u32 | (i as u32) << 16).collect();
        assert_eq!(first_difference(&raw, &expected.labels), None, "the labels as generated");
        assert!(map.apply(&semantic).iter().all(|&c| c != IGNORE_LABEL), "every raw id is one of SemanticKITTI's classes");
        for (&s, &i) in semantic.iter().zip(&instance) {
            assert_eq!(SCAN_THING_IDS.contains(&s), i > 0, "raw id {s} with instance {i}");
        }
        assert!(semantic.contains(&40) && semantic.contains(&50), "road and buildings in every scan");
    }
    assert_eq!(summary.points, points);
    assert_ne!(generator.scan(0, 0).points, generator.scan(0, 1).points, "frames of a sequence differ");

    // The poses say how far the sensor drove.
    let seq = out.join("sequences/00");
    let poses = read_poses(&seq.join("poses.txt")).unwrap();
    assert_eq!(poses.len(), 2);
    let motion = velodyne_motion(&poses, &read_velodyne_to_camera(&seq.join("calib.txt")).unwrap(), 0, 1);
    let moved = motion.apply([0.0; 3]);
    let driven = generator.sensor_x(0, 1) as f64;
    assert!((moved[0] + driven).abs() < 1e-5 && moved[1].abs() < 1e-9 && moved[2].abs() < 1e-9, "{moved:?} vs {driven}");
    assert_eq!(std::fs::read_to_string(seq.join("times.txt")).unwrap(), "0.000000e+00\n1.000000e-01\n");

    let err = write_synthetic_kitti(&out, &spec, &|| {}).unwrap_err().to_string();
    assert!(err.contains("not empty") && err.contains("kitti"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_binary_writes_rooms_that_read_back_as_generated() {
    let dir = common::temp_dir("synth-s3dis");
    let out = dir.join("s3dis");
    let out_arg = out.to_str().unwrap();
    let output = synth(&["--dataset", "s3dis", "--out", out_arg, "--clouds", "2", "--points", "20000", "--seed", "3", "--quiet"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let line: serde_json::Value = serde_json::from_slice(&output.stdout).expect("one JSON line");
    assert_eq!(line["clouds"], 2);
    assert_eq!(line["points"], 40_000);
    let on_disk = files(&out);
    assert_eq!(line["bytes"], on_disk.iter().map(|f| f.1).sum::<u64>());
    assert_eq!(line["files"], on_disk.len());

    let plans = plan_rooms(&S3disSynth { rooms: 2, points_per_room: Some(20_000), seed: 3 });
    assert!(plans[0].name.starts_with("Area_1/") && plans[1].name.starts_with("Area_5/"));
    for plan in &plans {
        let room_dir = out.join(S3DIS_RELEASE).join(&plan.name);
        let room = read_s3dis_room(&room_dir, false).unwrap();
        assert_eq!(room.labels.len(), 20_000);
        let generated = RoomGenerator { points_per_room: 20_000 }.room(3, plan.index);
        // Per class: the same number of points, the same centroid (to the written precision),
        // colours from 0-255 integers.
        for class in 0..INDOOR_CLASSES.len() as u32 {
            let read: Vec<usize> = (0..room.labels.len()).filter(|&i| room.labels[i] == class).collect();
            let made: Vec<usize> = (0..generated.labels.len()).filter(|&i| generated.labels[i] == class).collect();
            assert_eq!(read.len(), made.len(), "{}: {}", plan.name, INDOOR_CLASSES[class as usize].name);
            if read.is_empty() {
                continue;
            }
            for axis in 0..3 {
                let mean = |v: &[f32], idx: &[usize]| idx.iter().map(|&i| v[i * 3 + axis] as f64).sum::<f64>() / idx.len() as f64;
                let offset = if axis < 2 { plan.offset[axis] as f64 } else { 0.0 };
                let (a, b) = (mean(&room.positions, &read), mean(&generated.positions, &made) + offset);
                assert!((a - b).abs() < 6e-4, "{} class {class} axis {axis}: {a} vs {b}", plan.name);
            }
        }
        assert!(room.colours.iter().all(|&c| ((c * 255.0).round() - c * 255.0).abs() < 1e-3 && (0.0..=1.0).contains(&c)));

        // The whole-room file holds every point in the same line format.
        let room_name = plan.name.rsplit('/').next().unwrap();
        let text = std::fs::read_to_string(room_dir.join(format!("{room_name}.txt"))).unwrap();
        assert_eq!(text.lines().count(), 20_000);
        for line in text.lines().take(100) {
            let fields: Vec<&str> = line.split(' ').collect();
            assert_eq!(fields.len(), 6, "{line}");
            assert!(fields[..3].iter().all(|f| f.split_once('.').is_some_and(|(_, d)| d.len() == 3)), "{line}");
            assert!(fields[3..].iter().all(|f| f.parse::<u8>().is_ok()), "{line}");
        }
    }

    let again = synth(&["--dataset", "s3dis", "--out", out.to_str().unwrap(), "--clouds", "1", "--quiet"]);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success() && stderr.contains("not empty"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_shipped_configs_find_their_splits_in_synthetic_data() {
    let dir = common::temp_dir("synth-configs");
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));

    // SemanticKITTI: 11 scans give every sequence of the default splits one.
    let kitti = dir.join("kitti");
    let kitti_arg = kitti.to_str().unwrap();
    let output = synth(&["--dataset", "semantic-kitti", "--out", kitti_arg, "--clouds", "11", "--points", "4000", "--quiet"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let overrides = Overrides { data_root: Some(kitti.clone()), ..Overrides::default() };
    let path = manifest.join("configs/driving.ron");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("crop: Some(PaperCrop),", &format!("crop: Some(PaperCrop), cache: \"{}\",", dir.join("kitti-cache").display()));
    let experiment = Experiment::from_source(&path, &text, &overrides).unwrap();
    let splits = list_segmentation(&experiment).unwrap();
    // Train 00-07 and 09; validate on every 10th scan of 10 (its frame 0); test on 08.
    assert_eq!((splits.train.len(), splits.val.len(), splits.test.len()), (9, 1, 1));
    assert!(splits.test[0].points > 2_000, "the paper's crop keeps most of a scan");

    // S3DIS: two rooms, one in Area_5 (test), one in Area_1 (training).
    let s3dis = dir.join("s3dis");
    let output = synth(&["--dataset", "s3dis", "--out", s3dis.to_str().unwrap(), "--clouds", "2", "--points", "5000", "--quiet"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let path = manifest.join("configs/s3dis.ron");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("test_area: 5,", &format!("test_area: 5, cache: \"{}\",", dir.join("cache").display()));
    let overrides = Overrides { data_root: Some(s3dis.join(S3DIS_RELEASE)), ..Overrides::default() };
    let experiment = Experiment::from_source(&path, &text, &overrides).unwrap();
    let splits = list_segmentation(&experiment).unwrap();
    assert_eq!((splits.train.len(), splits.test.len()), (1, 1));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_lidar_flow_and_modelnet40_configs_find_their_data_in_synthetic_layouts() {
    let dir = common::temp_dir("synth-tracking-modelnet");
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));

    // KITTI tracking: two frames of every sequence 0000-0020 (the default), one pair each.
    let tracking = dir.join("tracking");
    let output =
        synth(&["--dataset", "kitti-tracking", "--out", tracking.to_str().unwrap(), "--clouds", "2", "--points", "4000", "--quiet"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let line: serde_json::Value = serde_json::from_slice(&output.stdout).expect("one JSON line");
    assert_eq!(line["clouds"], 2 * TRACKING_SEQUENCES.len());
    assert_eq!(line["files"], 5 * TRACKING_SEQUENCES.len(), "two sweeps, calib, oxts and label_02 per sequence");
    let on_disk = files(&tracking);
    assert_eq!(line["bytes"], on_disk.iter().map(|f| f.1).sum::<u64>());
    for sub in ["velodyne/0020/000001.bin", "oxts/0000.txt", "label_02/0017.txt", "calib/0009.txt"] {
        assert!(tracking.join("training").join(sub).is_file(), "{sub}");
    }
    let root = tracking.join("training").display().to_string();
    let setting: FieldSetting = format!("dataset.kitti_tracking=\"{root}\"").parse().unwrap();
    let overrides = Overrides { set: vec![setting], ..Overrides::default() };
    let experiment = Experiment::load(&manifest.join("configs/lidar_flow_fcn.ron"), &overrides).unwrap();
    let splits = load_flow(&experiment).unwrap();
    assert_eq!((splits.train.len(), splits.test.len()), (17, 4), "pairs of 0000-0016 and of 0017-0020");
    let pair = splits.test[0].read().unwrap();
    assert!(pair.len() > 1_000, "the paper's crop keeps most of a sweep: {} points", pair.len());
    let mean_x = pair.flow.chunks_exact(3).map(|f| f[0] as f64).sum::<f64>() / pair.len() as f64;
    assert!((-1.3..-0.7).contains(&mean_x), "the scene comes towards the car at about 1 m per sweep: {mean_x}");

    // A sequence name that is not four digits is refused.
    let bad = synth(&[
        "--dataset",
        "kitti-tracking",
        "--out",
        dir.join("bad").to_str().unwrap(),
        "--clouds",
        "1",
        "--sequences",
        "17",
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && stderr.contains("four digits"), "{stderr}");

    // ModelNet40: one mesh per class in each split.
    let modelnet = dir.join("modelnet");
    let output = synth(&["--dataset", "modelnet40", "--out", modelnet.to_str().unwrap(), "--clouds", "1", "--quiet"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let line: serde_json::Value = serde_json::from_slice(&output.stdout).expect("one JSON line");
    assert_eq!((line["clouds"].as_u64(), line["files"].as_u64()), (Some(80), Some(80)));
    let overrides = Overrides { data_root: Some(modelnet.join(MODELNET40_RELEASE)), ..Overrides::default() };
    let experiment = Experiment::load(&manifest.join("configs/modelnet40.ron"), &overrides).unwrap();
    let shapes = load_shapes(&experiment).unwrap();
    assert_eq!((shapes.train.len(), shapes.test.len()), (40, 40));
    assert_eq!(shapes.class_names, MODELNET40_CLASSES.map(String::from).to_vec());
    std::fs::remove_dir_all(&dir).ok();
}
