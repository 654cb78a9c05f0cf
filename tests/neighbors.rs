//! The k-d tree search equals brute force: random clouds, batches, radius windows, duplicates,
//! small clouds, and a real SemanticKITTI lidar frame.

mod common;

use pccn::geometry::{CloudBatch, NeighborError, NeighborWindow, PointRole, brute_force_neighbors, search_neighbors};
use pccn::io::read_velodyne_bin;
use pccn::rng::SplitMix64;

fn random_batch(rng: &mut SplitMix64, sizes: &[usize], dim: usize, extent: f32) -> CloudBatch {
    let clouds: Vec<Vec<f32>> = sizes.iter().map(|&n| rng.uniform_vec(n * dim, 0.0, extent)).collect();
    let refs: Vec<&[f32]> = clouds.iter().map(|c| c.as_slice()).collect();
    CloudBatch::from_clouds(&refs, dim)
}

fn assert_matches_brute_force(support: &CloudBatch, queries: &CloudBatch, window: NeighborWindow) {
    let tree = search_neighbors(support, queries, window).unwrap();
    let brute = brute_force_neighbors(support, queries, window).unwrap();
    for i in 0..tree.queries {
        assert_eq!(tree.row(i), brute.row(i), "query {i}, window {window:?}");
    }
}

#[test]
fn knn_equals_brute_force_on_random_batches_in_2_to_6_dimensions() {
    let mut rng = SplitMix64::new(1);
    for dim in [2, 3, 4, 6] {
        let support = random_batch(&mut rng, &[700, 300, 5], dim, 10.0);
        let queries = random_batch(&mut rng, &[200, 100, 50], dim, 10.0);
        for k in [1, 8, 16] {
            assert_matches_brute_force(&support, &queries, NeighborWindow::Knn { k });
        }
        // Output points equal to the input points.
        assert_matches_brute_force(&support, &support, NeighborWindow::Knn { k: 10 });
    }
}

#[test]
fn radius_with_cap_equals_brute_force() {
    let mut rng = SplitMix64::new(2);
    let support = random_batch(&mut rng, &[800, 400], 3, 5.0);
    let queries = random_batch(&mut rng, &[300, 300], 3, 6.0);
    for (radius, cap) in [(0.3, 4), (0.6, 16), (1.2, 64)] {
        let window = NeighborWindow::Radius { radius, max_neighbors: cap };
        assert_matches_brute_force(&support, &queries, window);
        let found = search_neighbors(&support, &queries, window).unwrap();
        // Some rows are cut by the radius, and their missing slots are masked.
        assert!((0..found.queries).any(|i| found.valid_count(i) < cap), "radius {radius}");
    }
}

#[test]
fn neighbours_never_cross_clouds() {
    let mut rng = SplitMix64::new(3);
    // Two clouds in the same region of space: a search that mixed them would find the other's points.
    let support = random_batch(&mut rng, &[300, 300], 3, 1.0);
    let found = search_neighbors(&support, &support, NeighborWindow::Knn { k: 12 }).unwrap();
    for i in 0..found.queries {
        let cloud = usize::from(i >= 300);
        assert!(found.row(i).0.iter().all(|&j| (j as usize >= 300) == (cloud == 1)), "query {i}");
        assert_eq!(found.row(i).0[0] as usize, i, "a point is its own nearest neighbour");
    }
}

#[test]
fn duplicates_and_grids_break_ties_by_index() {
    // A 10 x 10 grid stored twice: every point has a twin at distance 0 and four equidistant
    // neighbours, so the k-th slot is always tied.
    let mut coords = Vec::new();
    for _copy in 0..2 {
        for y in 0..10 {
            for x in 0..10 {
                coords.extend([x as f32, y as f32]);
            }
        }
    }
    let cloud = CloudBatch::single(coords, 2);
    for k in [1, 2, 3, 5, 7] {
        assert_matches_brute_force(&cloud, &cloud, NeighborWindow::Knn { k });
    }
    let found = search_neighbors(&cloud, &cloud, NeighborWindow::Knn { k: 2 }).unwrap();
    assert_eq!(found.row(105).0, &[5, 105], "the twin with the lower index comes first");
    let radius = NeighborWindow::Radius { radius: 1.0, max_neighbors: 6 };
    assert_matches_brute_force(&cloud, &cloud, radius);
}

#[test]
fn a_cloud_of_one_spot_and_far_queries_are_searched_exactly() {
    // Every support point at one spot (no extent to guess a radius from), the queries far from
    // it and from each other, and a dense cluster beside a lone far point: the seed balls must
    // grow a long way, and every tie goes to the lower index.
    let spot = CloudBatch::single([5.0f32, 5.0, 5.0].repeat(100), 3);
    let far = CloudBatch::single(vec![0.0, 0.0, 0.0, 1.0e4, 0.0, 0.0, 5.0, 5.0, 5.0], 3);
    assert_matches_brute_force(&spot, &far, NeighborWindow::Knn { k: 10 });
    let found = search_neighbors(&spot, &far, NeighborWindow::Knn { k: 10 }).unwrap();
    assert_eq!(found.row(1).0, (0..10).collect::<Vec<u32>>(), "ties by index");
    let mut rng = SplitMix64::new(9);
    let mut coords = rng.uniform_vec(3 * 2000, 0.0, 0.01);
    coords.extend([3.0e3, -2.0e3, 1.0e3]);
    let clustered = CloudBatch::single(coords.clone(), 3);
    assert_matches_brute_force(&clustered, &clustered, NeighborWindow::Knn { k: 16 });
    // So far that squared distances overflow to infinity: the balls grow to an infinite radius.
    coords.extend([1.0e30, 0.0, -1.0e30]);
    let overflowing = CloudBatch::single(coords, 3);
    assert_matches_brute_force(&overflowing, &overflowing, NeighborWindow::Knn { k: 16 });
}

#[test]
fn fewer_support_points_than_k_are_masked() {
    let support = CloudBatch::from_clouds(&[&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0], &[5.0, 5.0, 5.0]], 3);
    let queries = CloudBatch::from_clouds(&[&[0.1, 0.0, 0.0], &[5.0, 5.0, 4.0]], 3);
    let found = search_neighbors(&support, &queries, NeighborWindow::Knn { k: 4 }).unwrap();
    assert_eq!(found.row(0), (&[0, 1, 0, 0][..], &[true, true, false, false][..]));
    assert_eq!(found.row(1), (&[2, 2, 2, 2][..], &[true, false, false, false][..]));
    // A radius that reaches nothing: no valid slot, padding points at the cloud's first point.
    let far = CloudBatch::from_clouds(&[&[50.0, 0.0, 0.0], &[0.0, 0.0, 0.0]], 3);
    let found = search_neighbors(&support, &far, NeighborWindow::Radius { radius: 1.0, max_neighbors: 3 }).unwrap();
    assert_eq!(found.row(0), (&[0, 0, 0][..], &[false, false, false][..]));
    assert_eq!(found.row(1), (&[2, 2, 2][..], &[false, false, false][..]));
}

#[test]
fn bad_input_gets_a_clear_error() {
    let good = CloudBatch::single(vec![0.0, 0.0, 0.0], 3);
    let knn = NeighborWindow::Knn { k: 1 };
    let empty = CloudBatch::from_clouds(&[&[]], 3);
    assert_eq!(search_neighbors(&empty, &good, knn), Err(NeighborError::EmptyCloud { role: PointRole::Support, cloud: 0 }));
    let nan = CloudBatch::single(vec![0.0, 0.0, 0.0, 1.0, f32::INFINITY, 0.0], 3);
    let err = search_neighbors(&good, &nan, knn).unwrap_err().to_string();
    assert!(err.contains("query point 1") && err.contains("axis 1") && err.contains("inf"), "{err}");
    assert!(matches!(search_neighbors(&good, &good, NeighborWindow::Knn { k: 0 }), Err(NeighborError::InvalidWindow(_))));
    let two = CloudBatch::from_clouds(&[&[0.0, 0.0, 0.0], &[1.0, 1.0, 1.0]], 3);
    assert_eq!(search_neighbors(&two, &good, knn), Err(NeighborError::CloudCountMismatch { support: 2, query: 1 }));
    let flat = CloudBatch::single(vec![0.0, 0.0], 2);
    assert_eq!(search_neighbors(&good, &flat, knn), Err(NeighborError::DimensionMismatch { support: 3, query: 2 }));
    let ragged = CloudBatch { coords: vec![0.0; 7], dim: 3, offsets: vec![0, 2] };
    assert!(matches!(search_neighbors(&ragged, &good, knn), Err(NeighborError::BadLayout { .. })));
}

#[test]
fn high_dimensional_bilateral_space_uses_brute_force_correctly() {
    let mut rng = SplitMix64::new(4);
    let support = random_batch(&mut rng, &[150], 10, 1.0);
    assert_matches_brute_force(&support, &support, NeighborWindow::Knn { k: 5 });
}

#[test]
fn knn_equals_brute_force_on_a_real_lidar_frame() {
    let Some(dir) = common::shared_data("semantic_kitti/sequences/00/velodyne") else { return };
    let scan = read_velodyne_bin(&dir.join("000000.bin")).unwrap();
    let xyz: Vec<f32> = scan.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    let support = CloudBatch::single(xyz, 3);
    assert_eq!(support.len(), 124_668);
    // Every 311th point as a query: ~400 queries spread over the whole frame.
    let picked: Vec<usize> = (0..support.len()).step_by(311).collect();
    let query_coords: Vec<f32> = picked.iter().flat_map(|&p| support.point(p).to_vec()).collect();
    let queries = CloudBatch::single(query_coords, 3);
    assert_matches_brute_force(&support, &queries, NeighborWindow::Knn { k: 50 });
    assert_matches_brute_force(&support, &queries, NeighborWindow::Radius { radius: 0.5, max_neighbors: 32 });
    // The full-frame search agrees with the subset on the picked rows.
    let all = search_neighbors(&support, &support, NeighborWindow::Knn { k: 50 }).unwrap();
    let sub = search_neighbors(&support, &queries, NeighborWindow::Knn { k: 50 }).unwrap();
    for (row, &p) in picked.iter().enumerate() {
        assert_eq!(all.row(p), sub.row(row));
    }
}
