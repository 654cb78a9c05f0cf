//! Sorting a query's few dozen kept candidate keys (`candidate_keys::distance_key`): up to 64 of
//! them go through an AVX2 bitonic network (four keys per register, every compare-exchange
//! branch-free), longer lists through the standard library's sort. The chunked search sorts one
//! such list per query, so this is one of its inner loops.

/// Keys per network: 16 registers of four.
const NETWORK: usize = 64;

/// Sorts `keys` ascending. Every key must be below `2^63` (distance keys are: the bits of a
/// non-negative `f32` sit below `0x7fc0_0001 << 32`), as the network compares them as signed.
pub(crate) fn sort_keys(keys: &mut [u64]) {
    debug_assert!(keys.iter().all(|&key| key < 1 << 63), "keys at or above 2^63");
    #[cfg(target_arch = "x86_64")]
    if keys.len() > 1 && keys.len() <= NETWORK && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present and the length is within the network's.
        unsafe { bitonic_sort_avx2(keys) };
        return;
    }
    keys.sort_unstable();
}

/// The bitonic network in its all-ascending form: for each block size `s` = 2, 4, ..., N, one
/// "flip" layer compares each element of a block's first half with its mirror in the second
/// half, then half-cleaners compare elements `s/4`, `s/8`, ..., 1 apart. Distances of four or
/// more compare whole registers; 1 and 2 compare lanes within a register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bitonic_sort_avx2(keys: &mut [u64]) {
    use std::arch::x86_64::*;
    let n = keys.len();
    let width = n.next_power_of_two().max(8);
    let registers = width / 4;
    // Padding at i64::MAX sorts after every key.
    let mut buffer = [i64::MAX as u64; NETWORK];
    buffer[..n].copy_from_slice(keys);
    let mut v = [_mm256_setzero_si256(); NETWORK / 4];
    for (r, register) in v.iter_mut().enumerate().take(registers) {
        // SAFETY: 4 r + 4 <= width <= NETWORK.
        *register = unsafe { _mm256_loadu_si256(buffer.as_ptr().add(4 * r) as *const __m256i) };
    }
    let mut size = 2;
    while size <= width {
        match size {
            2 => v[..registers].iter_mut().for_each(|x| *x = exchange_neighbours(*x)),
            4 => v[..registers].iter_mut().for_each(|x| *x = exchange_mirrored(*x)),
            _ => {
                let span = size / 4;
                for block in (0..registers).step_by(span) {
                    for t in 0..span / 2 {
                        let (a, b) = (block + t, block + span - 1 - t);
                        let (low, high) = min_max(v[a], reverse(v[b]));
                        (v[a], v[b]) = (low, reverse(high));
                    }
                }
            }
        }
        let mut distance = size / 4;
        while distance >= 1 {
            match distance {
                1 => v[..registers].iter_mut().for_each(|x| *x = exchange_neighbours(*x)),
                2 => v[..registers].iter_mut().for_each(|x| *x = exchange_halves(*x)),
                _ => {
                    let apart = distance / 4;
                    for a in (0..registers).filter(|a| a & apart == 0) {
                        (v[a], v[a + apart]) = min_max(v[a], v[a + apart]);
                    }
                }
            }
            distance /= 2;
        }
        size *= 2;
    }
    for (r, register) in v.iter().enumerate().take(registers) {
        // SAFETY: as for the loads.
        unsafe { _mm256_storeu_si256(buffer.as_mut_ptr().add(4 * r) as *mut __m256i, *register) };
    }
    keys.copy_from_slice(&buffer[..n]);
}

/// Lane-wise `(min, max)` of two registers of signed 64-bit keys.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn min_max(a: std::arch::x86_64::__m256i, b: std::arch::x86_64::__m256i) -> (std::arch::x86_64::__m256i, std::arch::x86_64::__m256i) {
    use std::arch::x86_64::*;
    let a_greater = _mm256_cmpgt_epi64(a, b);
    (_mm256_blendv_epi8(a, b, a_greater), _mm256_blendv_epi8(b, a, a_greater))
}

/// Lanes in reverse order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reverse(x: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    std::arch::x86_64::_mm256_permute4x64_epi64::<0b00_01_10_11>(x)
}

/// Compare-exchange of lanes (0, 1) and (2, 3).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn exchange_neighbours(x: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let (low, high) = min_max(x, _mm256_permute4x64_epi64::<0b10_11_00_01>(x));
    _mm256_blend_epi32::<0b1100_1100>(low, high)
}

/// Compare-exchange of lanes (0, 3) and (1, 2).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn exchange_mirrored(x: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let (low, high) = min_max(x, reverse(x));
    _mm256_blend_epi32::<0b1111_0000>(low, high)
}

/// Compare-exchange of lanes (0, 2) and (1, 3).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn exchange_halves(x: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let (low, high) = min_max(x, _mm256_permute4x64_epi64::<0b01_00_11_10>(x));
    _mm256_blend_epi32::<0b1111_0000>(low, high)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::candidate_keys::distance_key;
    use crate::rng::SplitMix64;

    #[test]
    fn every_length_sorts_like_the_standard_sort() {
        let mut rng = SplitMix64::new(17);
        for n in (0..=130).chain([200, 1000]) {
            for round in 0..4 {
                // Few distinct distances in some rounds (ties broken by the index half).
                let distinct = [3, 50, 1 << 20, u32::MAX as u64][round];
                let mut keys: Vec<u64> =
                    (0..n).map(|_| distance_key((rng.next_u64() % distinct) as f32 * 0.01, rng.next_u64() as u32)).collect();
                keys.push(distance_key(f32::INFINITY, u32::MAX));
                keys.push(distance_key(0.0, 0));
                let mut expected = keys.clone();
                expected.sort_unstable();
                sort_keys(&mut keys);
                assert_eq!(keys, expected, "n = {n}, round {round}");
            }
        }
    }
}
