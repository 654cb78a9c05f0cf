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
