//! Scene flow: the HPLFlowNet pairs in ../shared/data, and the static flow of a SemanticKITTI
//! sequence from its poses and calibration, checked the way the paper checks its ground truth:
//! warping frame 0 by the flow should land it on frame 1. Run with `-- --nocapture` to see the
//! median nearest-neighbour distances before and after.

mod common;

use pccn::data::{read_flow_pair, read_poses, read_velodyne_to_camera, static_flow, velodyne_motion};
use pccn::geometry::{CloudBatch, NeighborWindow, search_neighbors};
use pccn::io::{read_velodyne_bin, write_npy_f32};

/// The `q` quantile of the distances from each point of `from` to its nearest point of `to`.
fn quantile_nearest_distance(from: &[f32], to: &[f32], q: f32) -> f32 {
    let support = CloudBatch::single(to.to_vec(), 3);
    let queries = CloudBatch::single(from.to_vec(), 3);
    let found = search_neighbors(&support, &queries, NeighborWindow::Knn { k: 1 }).unwrap();
    let mut distances: Vec<f32> = (0..found.queries)
        .map(|i| {
            let j = found.indices[i] as usize;
            (0..3).map(|a| (from[i * 3 + a] - to[j * 3 + a]).powi(2)).sum::<f32>().sqrt()
        })
        .collect();
    distances.sort_by(f32::total_cmp);
    distances[((distances.len() - 1) as f32 * q) as usize]
}

#[test]
fn reads_the_flyingthings3d_pairs() {
    let Some(root) = common::shared_data("flyingthings3d_hpl/train") else { return };
    for (id, points) in [("0002792", 127_639), ("0003756", 80_784), ("0004164", 37_704), ("0008941", 96_251)] {
        let pair = read_flow_pair(&root.join(id)).unwrap();
        assert_eq!(pair.len(), points, "{id}");
        assert!(pair.source.chunks_exact(3).all(|p| p[2] > 0.0 && p[2] < 35.0), "{id}: depth after the flip");
        let mean: f32 = pair.flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()).sum::<f32>() / points as f32;
        // The samples' README: mean flow 0.49-1.76 m.
        assert!((0.45..1.8).contains(&mean), "{id}: mean flow {mean}");
        for i in [0, points / 2, points - 1] {
            for a in 0..3 {
                assert_eq!(pair.flow[i * 3 + a], pair.target[i * 3 + a] - pair.source[i * 3 + a]);
            }
        }
    }
}

#[test]
fn mismatched_or_misshapen_frames_are_errors_naming_the_file() {
    let dir = common::temp_dir("flow");
    write_npy_f32(&dir.join("pc1.npy"), &[2, 3], &[0.0; 6]).unwrap();
    write_npy_f32(&dir.join("pc2.npy"), &[3, 3], &[0.0; 9]).unwrap();
    let err = read_flow_pair(&dir).unwrap_err().to_string();
    assert!(err.contains("pc2.npy") && err.contains("3 points") && err.contains("2"), "{err}");
    write_npy_f32(&dir.join("pc2.npy"), &[3, 2], &[0.0; 6]).unwrap();
    let err = read_flow_pair(&dir).unwrap_err().to_string();
    assert!(err.contains("pc2.npy") && err.contains("[N, 3]"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn static_flow_from_poses_lands_frame_0_on_frame_1() {
    let Some(seq) = common::shared_data("semantic_kitti/sequences/00") else { return };
    let poses = read_poses(&seq.join("poses.txt")).unwrap();
    assert_eq!(poses.len(), 3);
    let tr = read_velodyne_to_camera(&seq.join("calib.txt")).unwrap();
    let motion = velodyne_motion(&poses, &tr, 0, 1);
    let xyz = |frame: &str| -> Vec<f32> {
        read_velodyne_bin(&seq.join(format!("velodyne/{frame}.bin"))).unwrap().chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
    };
    let (frame0, frame1) = (xyz("000000"), xyz("000001"));
    let flow = static_flow(&frame0, 3, &motion);
    let warped: Vec<f32> = frame0.iter().zip(&flow).map(|(x, f)| x + f).collect();
    // The same flow with the motion inverted: a wrong ground truth must look worse.
    let wrong_flow = static_flow(&frame0, 3, &motion.inverse());
    let wrong: Vec<f32> = frame0.iter().zip(&wrong_flow).map(|(x, f)| x + f).collect();
    let stats = |cloud: &[f32]| (quantile_nearest_distance(cloud, &frame1, 0.5), quantile_nearest_distance(cloud, &frame1, 0.9));
    let (before, after, inverted) = (stats(&frame0), stats(&warped), stats(&wrong));
    eprintln!(
        "SemanticKITTI 00, frame 0 -> 1, nearest-neighbour distance to frame 1 (median / 90th percentile): \
         unwarped {:.4} / {:.4} m, warped by the pose flow {:.4} / {:.4} m, warped the wrong way {:.4} / {:.4} m",
        before.0, before.1, after.0, after.1, inverted.0, inverted.1
    );
    // Dense nearby ground dominates the median (ring spacing, whatever the motion); the tail is
    // where the ego-motion shows.
    assert!(after.0 < before.0 && after.1 < 0.6 * before.1, "{before:?} -> {after:?}");
    assert!(inverted.0 > before.0 && inverted.1 > before.1, "{inverted:?}");
    // The car moves about 0.86 m forward between the frames.
    let forward = (0..3).map(|a| motion.translation[a].powi(2)).sum::<f64>().sqrt();
    assert!((0.7..1.0).contains(&forward), "ego motion {forward} m");
}

#[test]
fn tracking_flow_moves_static_points_with_the_ego_motion_and_objects_with_their_own() {
    use pccn::data::{ego_motion, read_oxts_poses, read_tracking_calib, read_tracklets, tracking_flow};
    let Some(root) = common::shared_data("kitti_tracking/training") else { return };
    let calib = read_tracking_calib(&root.join("calib/0001.txt")).unwrap();
    let poses = read_oxts_poses(&root.join("oxts/0001.txt")).unwrap();
    assert_eq!(poses.len(), 447);
    let tracklets = read_tracklets(&root.join("label_02/0001.txt")).unwrap();
    assert!(tracklets.iter().all(|t| t.kind != "DontCare"));
    let ego = ego_motion(&calib, &poses, 0, 1);
    let forward = (0..3).map(|a| ego.translation[a].powi(2)).sum::<f64>().sqrt();
    // oxts reports about 10.7 m/s forward; frames are 0.1 s apart.
    assert!((0.9..1.2).contains(&forward), "ego motion {forward} m");

    let xyz = |frame: &str| -> Vec<f32> {
        read_velodyne_bin(&root.join(format!("velodyne/0001/{frame}.bin")))
            .unwrap()
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect()
    };
    let (frame0, frame1) = (xyz("000000"), xyz("000001"));
    assert_eq!((frame0.len() / 3, frame1.len() / 3), (122_320, 120_867));
    let (flow, owner) = tracking_flow(&frame0, 3, &calib, &poses, &tracklets, 0, 1, 0.1);
    let ego_flow = static_flow(&frame0, 3, &ego);
    let on_objects: Vec<usize> = (0..owner.len()).filter(|&i| owner[i] >= 0).collect();
    assert!(on_objects.len() > 500, "only {} points fell in tracked boxes", on_objects.len());

    let warp = |f: &[f32]| -> Vec<f32> { frame0.iter().zip(f).map(|(x, d)| x + d).collect() };
    let (full, ego_only) = (warp(&flow), warp(&ego_flow));
    let pick = |cloud: &[f32]| -> Vec<f32> { on_objects.iter().flat_map(|&i| cloud[i * 3..i * 3 + 3].to_vec()).collect() };
    let stats = |cloud: &[f32]| (quantile_nearest_distance(cloud, &frame1, 0.5), quantile_nearest_distance(cloud, &frame1, 0.9));
    let (before, after, ego_after) = (stats(&frame0), stats(&full), stats(&ego_only));
    let (objects_before, objects_ego, objects_full) = (stats(&pick(&frame0)), stats(&pick(&ego_only)), stats(&pick(&full)));
    eprintln!(
        "KITTI tracking 0001, frame 0 -> 1, nearest-neighbour distance to frame 1 (median / 90th percentile): \
         all points unwarped {:.4} / {:.4} m, ego-motion only {:.4} / {:.4} m, ego + objects {:.4} / {:.4} m; \
         the {} points in tracked boxes: unwarped {:.4} / {:.4} m, ego-motion only {:.4} / {:.4} m, with their object motion {:.4} / {:.4} m",
        before.0,
        before.1,
        ego_after.0,
        ego_after.1,
        after.0,
        after.1,
        on_objects.len(),
        objects_before.0,
        objects_before.1,
        objects_ego.0,
        objects_ego.1,
        objects_full.0,
        objects_full.1
    );
    assert!(after.1 < 0.6 * before.1, "{before:?} -> {after:?}");
    assert!(objects_full.0 < objects_ego.0 && objects_full.1 < objects_ego.1, "objects: ego {objects_ego:?}, full {objects_full:?}");
}

#[test]
fn broken_tracking_files_name_the_file_and_line() {
    use pccn::data::{read_oxts_poses, read_tracking_calib, read_tracklets};
    let dir = common::temp_dir("tracking");
    let calib = dir.join("calib.txt");
    std::fs::write(&calib, "R_rect 1 0 0 0 1 0 0 0 1\nTr_velo_cam 1 0 0 0 0 1 0 0 0 0 1 0\n").unwrap();
    let err = read_tracking_calib(&calib).unwrap_err().to_string();
    assert!(err.contains("calib.txt") && err.contains("Tr_imu_velo"), "{err}");
    std::fs::write(&calib, "R_rect 1 0 0 0 1 0 0 0 1\nTr_velo_cam 1 0 0 0 0 1 0 0 0 0 1\nTr_imu_velo 1 0 0 0 0 1 0 0 0 0 1 0\n").unwrap();
    let err = read_tracking_calib(&calib).unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("12 numbers"), "{err}");

    let oxts = dir.join("oxts.txt");
    std::fs::write(&oxts, "49.0 8.4 114.4 0.07 0.001 -0.27\n49.0 8.4 11x 0.07 0.001 -0.27\n").unwrap();
    let err = read_oxts_poses(&oxts).unwrap_err().to_string();
    assert!(err.contains("oxts.txt") && err.contains("line 2") && err.contains("11x"), "{err}");

    let labels = dir.join("labels.txt");
    std::fs::write(&labels, "0 1 Car 0 0 -1.9 776 167 1241 374 1.5 1.8\n").unwrap();
    let err = read_tracklets(&labels).unwrap_err().to_string();
    assert!(err.contains("labels.txt") && err.contains("line 1") && err.contains("17 fields"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn loads_every_pair_of_a_folder() {
    let Some(root) = common::shared_data("flyingthings3d_hpl/train") else { return };
    let pairs = pccn::data::load_flow_pairs(&root).unwrap();
    assert_eq!(pairs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), vec!["0002792", "0003756", "0004164", "0008941"]);
    let empty = common::temp_dir("no-pairs");
    let err = pccn::data::load_flow_pairs(&empty).unwrap_err().to_string();
    assert!(err.contains("no pair folder"), "{err}");
}

#[test]
fn the_lidar_flow_dataset_pairs_consecutive_sweeps_inside_the_crop() {
    use pccn::data::{FlowData, LidarFlowDataset, SweepRange, SweepSource};
    let (Some(tracking), Some(kitti)) = (common::shared_data("kitti_tracking/training"), common::shared_data("semantic_kitti")) else {
        return;
    };
    let range = |source, sequence: &str, last| SweepRange { source, sequence: sequence.to_string(), first: None, last };
    let crop = pccn::config::CropBox::Box { x: (-32.0, 32.0), y: (-16.0, 16.0), z: (-3.2, 3.2) };
    let mut dataset = LidarFlowDataset {
        kitti_tracking: Some(tracking),
        semantic_kitti: Some(kitti),
        train: vec![range(SweepSource::SemanticKitti, "00", None)],
        test: vec![range(SweepSource::KittiTracking, "0001", None)],
        crop: Some(crop),
        points_per_frame: 4096,
        test_points_per_frame: Some(4096),
        box_margin: 0.1,
    };
    let splits = dataset.list(pccn::geometry::NeighborWindow::Knn { k: 8 }, 1).unwrap();
    let names = |entries: &[pccn::data::FlowEntry]| entries.iter().map(|e| e.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&splits.train), ["seq00_000000", "seq00_000001"]);
    assert_eq!(names(&splits.test), ["tracking0001_000000"]);
    let pair = splits.test[0].read().unwrap();
    assert!(pair.source.chunks_exact(3).chain(pair.target.chunks_exact(3)).all(|p| crop.contains(p)));
    assert!(pair.len() < 122_320 && pair.target.len() / 3 < 120_867 && pair.len() != pair.target.len() / 3);
    let mean = pair.flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()).sum::<f32>() / pair.len() as f32;
    assert!((0.8..1.3).contains(&mean), "mean flow {mean} m");
    // The same sample every time it is asked for.
    let sample = splits.sample(pccn::data::Split::Test, 0).unwrap();
    assert_eq!(sample, splits.sample(pccn::data::Split::Test, 0).unwrap());
    assert_eq!((sample.len(), sample.target.len() / 3), (4096, 4096));
    // The grid is built from the whole sweeps, whatever is drawn.
    assert_eq!(sample.full_frames, [pair.source.clone(), pair.target.clone()]);
    // By default the test split scores the flow of every point of the first sweep.
    dataset.test_points_per_frame = None;
    let every = dataset.list(pccn::geometry::NeighborWindow::Knn { k: 8 }, 1).unwrap().sample(pccn::data::Split::Test, 0).unwrap();
    assert_eq!((every.len(), every.target.len()), (pair.len(), pair.target.len()));
    let training = splits.sample(pccn::data::Split::Train, 0).unwrap();
    assert_eq!(training.len(), 4096, "training draws points_per_frame");

    // A range without two consecutive sweeps is an error naming the sequence.
    dataset.train = vec![SweepRange { first: Some(2), last: Some(3), ..range(SweepSource::SemanticKitti, "00", None) }];
    let error = dataset.list(pccn::geometry::NeighborWindow::Knn { k: 8 }, 1).unwrap_err().to_string();
    assert!(error.contains("holds no two consecutive sweeps"), "{error}");
}
