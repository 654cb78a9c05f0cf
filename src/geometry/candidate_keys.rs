//! One query's distances to a group's candidate points, kept as sortable keys when within a
//! bound: the inner loop of the chunked K-nearest-neighbour search (every query scans its
//! group's few hundred candidates). An AVX2 version takes 8 candidates per step and packs the
//! kept ones to the front with one permutation; the scalar one is the definition. Both compute
//! each squared distance as `squared_distance` does (axis by axis, no fused multiply-add), so
//! they keep the same keys.

/// `(squared distance bits << 32) | global index`: for non-negative distances the integer order
/// is the `(distance, index)` order, and one integer compares faster than a pair.
pub(crate) fn distance_key(distance: f32, global_index: u32) -> u64 {
    ((distance.to_bits() as u64) << 32) | global_index as u64
}

/// Writes the key of every candidate within `bound` of `q` to the front of `keys`, in candidate
/// order, and returns how many were kept.
///
/// `coords` holds the `c` candidates' x, y and z (a plane's points with z = 0), `candidates`
/// their `c` local indices (`base` makes them global); `keys` needs room for `c + 8` entries
/// (the vector version writes whole groups of 8 past the kept ones).
pub(crate) fn keep_within(coords: [&[f32]; 3], candidates: &[u32], base: u32, q: [f32; 3], bound: f32, keys: &mut [u64]) -> usize {
    let c = candidates.len();
    assert!(coords.iter().all(|axis| axis.len() == c) && keys.len() >= c + 8, "candidate buffers of mismatched sizes");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present; the sizes were checked above.
        return unsafe { keep_within_avx2(coords, candidates, base, q, bound, keys) };
    }
    keep_within_scalar(coords, candidates, base, q, bound, keys)
}

/// The definition: one candidate at a time, without a branch on the data.
fn keep_within_scalar(coords: [&[f32]; 3], candidates: &[u32], base: u32, q: [f32; 3], bound: f32, keys: &mut [u64]) -> usize {
    let mut kept = 0;
    for (i, &p) in candidates.iter().enumerate() {
        let mut distance = 0.0f32;
        for (axis, &qa) in q.iter().enumerate() {
            let delta = qa - coords[axis][i];
            distance += delta * delta;
        }
        keys[kept] = distance_key(distance, p + base);
        kept += (distance <= bound) as usize;
    }
    kept
}

/// Eight candidates per step: distances, one compare, the kept lanes' distances and indices
/// permuted to the front and interleaved into keys (the scalar loop finishes the last `c % 8`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn keep_within_avx2(coords: [&[f32]; 3], candidates: &[u32], base: u32, q: [f32; 3], bound: f32, keys: &mut [u64]) -> usize {
    use crate::left_pack::LEFT_PACK;
    use std::arch::x86_64::*;
    let c = candidates.len();
    let [xs, ys, zs] = coords;
    let (qx, qy, qz) = (_mm256_set1_ps(q[0]), _mm256_set1_ps(q[1]), _mm256_set1_ps(q[2]));
    let (limit, offset) = (_mm256_set1_ps(bound), _mm256_set1_epi32(base as i32));
    let out = keys.as_mut_ptr();
    let mut kept = 0usize;
    let mut i = 0;
    while i + 8 <= c {
        // SAFETY: i + 8 <= c for every load; stores land in keys[kept .. kept + 8] with
        // kept <= i, inside the c + 8 entries the caller provides.
        unsafe {
            let dx = _mm256_sub_ps(qx, _mm256_loadu_ps(xs.as_ptr().add(i)));
            let dy = _mm256_sub_ps(qy, _mm256_loadu_ps(ys.as_ptr().add(i)));
            let dz = _mm256_sub_ps(qz, _mm256_loadu_ps(zs.as_ptr().add(i)));
            let distance = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(distance, limit)) as usize;
            if mask != 0 {
                let pack = _mm256_loadu_si256(LEFT_PACK[mask].as_ptr() as *const __m256i);
                let index = _mm256_add_epi32(_mm256_loadu_si256(candidates.as_ptr().add(i) as *const __m256i), offset);
                // Packed lanes 0..8 reordered as 0 1 4 5 | 2 3 6 7, so that the in-lane
                // interleaves below give keys 0..4 and 4..8.
                let distance = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_permutevar8x32_epi32(_mm256_castps_si256(distance), pack));
                let index = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_permutevar8x32_epi32(index, pack));
                _mm256_storeu_si256(out.add(kept) as *mut __m256i, _mm256_unpacklo_epi32(index, distance));
                _mm256_storeu_si256(out.add(kept + 4) as *mut __m256i, _mm256_unpackhi_epi32(index, distance));
                kept += mask.count_ones() as usize;
            }
        }
        i += 8;
    }
    for j in i..c {
        let (dx, dy, dz) = (q[0] - xs[j], q[1] - ys[j], q[2] - zs[j]);
        let distance = 0.0 + dx * dx + dy * dy + dz * dz;
        keys[kept] = distance_key(distance, candidates[j] + base);
        kept += (distance <= bound) as usize;
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Random candidates around `q`, some exactly at the bound (duplicated coordinates).
    fn problem(c: usize, seed: u64) -> (Vec<f32>, Vec<u32>, [f32; 3]) {
        let mut rng = SplitMix64::new(seed);
        let mut coords = rng.uniform_vec(3 * c, -2.0, 2.0);
        for i in (0..c).step_by(7) {
            for axis in 0..3 {
                coords[axis * c + i] = coords[axis * c];
            }
        }
        let candidates = (0..c as u32).map(|i| i * 3 + 1).collect();
        (coords, candidates, [0.1, -0.2, 0.3])
    }

    #[test]
    fn vector_and_scalar_keep_the_same_keys_in_the_same_order() {
        for (c, seed) in [(0, 1), (5, 2), (8, 3), (29, 4), (300, 5), (1024, 6)] {
            let (coords, candidates, q) = problem(c, seed);
            let at_first = c.checked_sub(1).map(|_| {
                let d: f32 = (0..3).map(|a| (q[a] - coords[a * c]) * (q[a] - coords[a * c])).sum();
                d
            });
            for bound in [0.0, 0.5, 2.0, 100.0].into_iter().chain(at_first) {
                let mut scalar = vec![0u64; c + 8];
                let mut fast = vec![0u64; c + 8];
                let axes = [&coords[..c], &coords[c..2 * c], &coords[2 * c..]];
                let n_scalar = keep_within_scalar(axes, &candidates, 10, q, bound, &mut scalar);
                let n_fast = keep_within(axes, &candidates, 10, q, bound, &mut fast);
                assert_eq!(n_scalar, n_fast, "c = {c}, bound = {bound}");
                assert_eq!(scalar[..n_scalar], fast[..n_fast], "c = {c}, bound = {bound}");
                let expected = candidates
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| (0..3).map(|a| (q[a] - coords[a * c + i]) * (q[a] - coords[a * c + i])).sum::<f32>() <= bound)
                    .count();
                assert_eq!(n_scalar, expected, "c = {c}, bound = {bound}");
            }
        }
    }

    #[test]
    fn keys_order_by_distance_then_index() {
        assert!(distance_key(1.0, 7) < distance_key(1.0, 8));
        assert!(distance_key(1.0, u32::MAX) < distance_key(1.5, 0));
        assert!(distance_key(0.0, 3) < distance_key(f32::MIN_POSITIVE, 0));
    }
}
