//! AVX2 + FMA versions of the edge kernel's loops, for output widths `o = 8 * N` (N = 1, 2, 4,
//! 8): a row of `o` values lives in `N` vector registers. Only the non-zero hidden activations
//! (half of them under ReLU) reach the `W1` loop, so no FLOP is spent on a zero. The ReLU passes
//! take a row's live slots two at a time (`forward_paired`, the backward's first pass): each `W1`
//! row is loaded once for both slots, over the units live in either, found by walking a bit mask
//! (`pair_activation_mask`); one slot at a time the kernel was bound by those loads (1.5x slower
//! on a Morton-ordered cloud, o = h = 32, K = 32), and a packed index list in place of the mask
//! (a permutation-table load per 8 units) made inference's forward kernel about 1.2x slower.
//! A single slot (the last of a row, or `h > 64`) still packs its live units into a list.
//! The forward pass takes the units live in most slots through their complement
//! (`flipped_units`): a unit live in both slots of a pair is then skipped like a dead one, its
//! linear part coming from per-point terms.
#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::edge_problem::{EdgeActivation, EdgeProblem, activate};
use super::flipped_units::FlippedUnits;
use crate::left_pack::LEFT_PACK;

#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load<const N: usize>(row: *const f32) -> [__m256; N] {
    // SAFETY (all helpers): callers pass pointers to at least 8 * N valid floats.
    let mut v = [_mm256_setzero_ps(); N];
    for (l, x) in v.iter_mut().enumerate() {
        *x = unsafe { _mm256_loadu_ps(row.add(8 * l)) };
    }
    v
}

#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn store<const N: usize>(row: *mut f32, v: &[__m256; N]) {
    for (l, x) in v.iter().enumerate() {
        unsafe { _mm256_storeu_ps(row.add(8 * l), *x) };
    }
}

/// `v += a * row`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_row<const N: usize>(v: &mut [__m256; N], a: __m256, row: *const f32) {
    for (l, x) in v.iter_mut().enumerate() {
        *x = _mm256_fmadd_ps(a, unsafe { _mm256_loadu_ps(row.add(8 * l)) }, *x);
    }
}

/// How many slots ahead the support rows are prefetched: the neighbours of a point are
/// scattered over memory, and the kernel is otherwise waiting on those loads.
const PREFETCH_AHEAD: usize = 3;

/// Asks for the cache lines of `len` floats at `row`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn prefetch(row: *const f32, len: usize) {
    let mut offset = 0;
    while offset < len {
        // A prefetch is a hint: it never faults, whatever the address.
        _mm_prefetch::<_MM_HINT_T0>(row.wrapping_add(offset) as *const i8);
        offset += 16;
    }
}

/// Prefetches the rows of the slot `ahead` flat slots after `(i, s)` in `rows` (each `width`
/// floats wide), if there is one.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn prefetch_slot(p: &EdgeProblem, flat: usize, rows: &[*const f32], widths: &[usize]) {
    let target = flat + PREFETCH_AHEAD;
    if target < p.indices.len() {
        let j = p.indices[target] as usize;
        for (row, &width) in rows.iter().zip(widths) {
            prefetch(row.wrapping_add(j * width), width);
        }
    }
}

/// Sum of the 8 lanes.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn hsum(v: __m256) -> f32 {
    let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 0b01));
    _mm_cvtss_f32(s)
}

/// Activations of one slot into `act` `[h]`; the indices of the non-zero ones into `live`
/// (which has room for `h + 8`), returning their count. With `deriv`, also the activation's
/// derivative.
///
/// # Safety
/// Only called from functions compiled with AVX2 (it is inlined into them).
#[inline(always)]
unsafe fn activations(p: &EdgeProblem, a_i: &[f32], b_j: &[f32], act: &mut [f32], deriv: Option<&mut [f32]>, live: &mut [u32]) -> usize {
    let h = p.h;
    let (a_i, b_j, act) = (&a_i[..h], &b_j[..h], &mut act[..h]);
    // SAFETY (the intrinsics below): the callers run with AVX2 enabled.
    let vectors = h / 8;
    let relu = p.activation == EdgeActivation::Relu;
    if relu {
        let zero = unsafe { _mm256_setzero_ps() };
        for v in 0..vectors {
            // SAFETY: lanes 8v..8v + 8 lie within the h-long slices.
            unsafe {
                let x = _mm256_sub_ps(_mm256_loadu_ps(a_i.as_ptr().add(8 * v)), _mm256_loadu_ps(b_j.as_ptr().add(8 * v)));
                _mm256_storeu_ps(act.as_mut_ptr().add(8 * v), _mm256_max_ps(x, zero));
            }
        }
        for t in 8 * vectors..h {
            act[t] = (a_i[t] - b_j[t]).max(0.0);
        }
        if let Some(deriv) = deriv {
            for t in 0..h {
                deriv[t] = if act[t] > 0.0 { 1.0 } else { 0.0 };
            }
        }
    } else {
        match deriv {
            None => {
                for t in 0..h {
                    act[t] = activate(p.activation, a_i[t] - b_j[t]);
                }
            }
            Some(deriv) => {
                for t in 0..h {
                    let y = activate(p.activation, a_i[t] - b_j[t]);
                    act[t] = y;
                    deriv[t] = 1.0 - y * y;
                }
            }
        }
    }
    // Left-pack the indices of the non-zero activations, 8 at a time.
    assert!(live.len() >= h + 8, "live buffer too short");
    let zero = unsafe { _mm256_setzero_ps() };
    let mut count = 0;
    for v in 0..vectors {
        // SAFETY: act has h >= 8v + 8 values; live has room for count + 8 <= h + 8 values.
        unsafe {
            let x = _mm256_loadu_ps(act.as_ptr().add(8 * v));
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NEQ_OQ>(x, zero)) as usize;
            let perm = _mm256_loadu_si256(LEFT_PACK[mask].as_ptr() as *const __m256i);
            let lanes = _mm256_add_epi32(_mm256_set1_epi32(8 * v as i32), perm);
            _mm256_storeu_si256(live.as_mut_ptr().add(count) as *mut __m256i, lanes);
            count += mask.count_ones() as usize;
        }
    }
    for t in 8 * vectors..h {
        live[count] = t as u32;
        count += (act[t] != 0.0) as usize;
    }
    count
}

/// `g = b1 + sum_{t live} act[t] W1[t, :]`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_row<const N: usize>(p: &EdgeProblem, act: &[f32], live: &[u32]) -> [__m256; N] {
    // Enough accumulator sets that about 8 FMA chains are in flight (two FMA units, four
    // cycles of latency), few enough that they stay in the 16 vector registers with the
    // broadcast and the loaded W1 row: 4 x N = 16 registers for N = 4 spilled on every unit.
    // SAFETY: as the callers'.
    unsafe {
        match N {
            1 | 2 => kernel_row_sets::<N, 4>(p, act, live),
            4 => kernel_row_sets::<N, 2>(p, act, live),
            _ => kernel_row_sets::<N, 1>(p, act, live),
        }
    }
}

/// [`kernel_row`] over `S` sets of accumulators, consecutive live units in different sets.
#[inline(always)]
unsafe fn kernel_row_sets<const N: usize, const S: usize>(p: &EdgeProblem, act: &[f32], live: &[u32]) -> [__m256; N] {
    let o = 8 * N;
    // SAFETY (the intrinsics): inlined into functions compiled with AVX2 and FMA.
    let mut g = [[unsafe { _mm256_setzero_ps() }; N]; S];
    g[0] = unsafe { load::<N>(p.b1.as_ptr()) };
    let (w1, act_ptr) = (p.w1.as_ptr(), act.as_ptr());
    let groups = live.len() / S;
    for q in 0..groups {
        for (u, acc) in g.iter_mut().enumerate() {
            // SAFETY: live indices are < h, the length of act and the row count of W1.
            unsafe {
                let t = *live.get_unchecked(S * q + u) as usize;
                fma_row(acc, _mm256_broadcast_ss(&*act_ptr.add(t)), w1.add(t * o));
            }
        }
    }
    for &t in &live[S * groups..] {
        let t = t as usize;
        unsafe { fma_row(&mut g[0], _mm256_set1_ps(act[t]), w1.add(t * o)) };
    }
    let mut out = g[0];
    for set in &g[1..] {
        for l in 0..N {
            out[l] = unsafe { _mm256_add_ps(out[l], set[l]) };
        }
    }
    out
}

/// Forward over rows `first..`; returns false (doing nothing) when `o != 8 * N`.
///
/// # Safety
/// The CPU must support AVX2 and FMA ([`available`]); `p` must have passed `check`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn forward<const N: usize>(p: &EdgeProblem, first: usize, out: &mut [f32]) -> bool {
    let o = 8 * N;
    if p.o != o {
        return false;
    }
    let (h, k) = (p.h, p.k);
    let mut act = vec![0.0f32; h];
    let mut live = vec![0u32; h + 8];
    for (r, out_row) in out.chunks_exact_mut(o).enumerate() {
        let i = first + r;
        let mut acc = [_mm256_setzero_ps(); N];
        let a_i = &p.query_terms[i * h..(i + 1) * h];
        for s in 0..k {
            prefetch_slot(p, i * k + s, &[p.support_terms.as_ptr(), p.projected.as_ptr()], &[h, o]);
            let w = p.weight(i, s);
            if w == 0.0 {
                continue;
            }
            let j = p.indices[i * k + s] as usize;
            unsafe { add_slot::<N>(p, a_i, j, w, &mut act, &mut live, &mut acc) };
        }
        unsafe { store(out_row.as_mut_ptr(), &acc) };
    }
    true
}

/// One slot's term of the forward sum, `acc += w * (act(A_i - B_j) W1 + b1) ⊙ P_j`, with
/// `act` `[h]` and `live` (room for `h + 8`) as scratch.
///
/// # Safety
/// AVX2 and FMA must be enabled in the caller; `j < n`.
#[inline(always)]
unsafe fn add_slot<const N: usize>(
    p: &EdgeProblem,
    a_i: &[f32],
    j: usize,
    w: f32,
    act: &mut [f32],
    live: &mut [u32],
    acc: &mut [__m256; N],
) {
    let (h, o) = (p.h, 8 * N);
    // SAFETY: as the caller's; the support row j is checked by the slice below.
    unsafe {
        let count = activations(p, a_i, &p.support_terms[j * h..(j + 1) * h], act, None, live);
        let g = kernel_row::<N>(p, act, &live[..count]);
        let p_j = load::<N>(p.projected[j * o..(j + 1) * o].as_ptr());
        let wv = _mm256_set1_ps(w);
        for l in 0..N {
            acc[l] = _mm256_fmadd_ps(_mm256_mul_ps(wv, g[l]), p_j[l], acc[l]);
        }
    }
}

/// Forward over rows `first..` for ReLU kernels, two live slots of a row at a time: each
/// loaded `W1` row is multiplied into both slots' kernel rows, and the hidden units dead in
/// both slots are skipped (a bit mask of the units live in either, walked bit by bit), with the
/// units of `flip` (chosen for `p`) evaluated through their complement. Returns
/// false (doing nothing) unless `o = 8 * N` with `N <= 4` (two kernel rows, a `W1` row and two
/// broadcasts fit the 16 vector registers), `h <= 64` (one mask word) and ReLU.
///
/// # Safety
/// As [`forward`].
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn forward_paired<const N: usize>(p: &EdgeProblem, flip: Option<&FlippedUnits>, first: usize, out: &mut [f32]) -> bool {
    let o = 8 * N;
    if p.o != o || N > 4 || p.h > 64 || p.activation != EdgeActivation::Relu {
        return false;
    }
    // SAFETY: as this function's.
    unsafe {
        if p.row_weights {
            forward_paired_rows::<N, true>(p, flip, first, out)
        } else {
            forward_paired_rows::<N, false>(p, flip, first, out)
        }
    }
    true
}

/// [`forward_paired`]'s loop. With `ROW_WEIGHTS` every slot of a row has the row's weight, so
/// the slots are summed unweighted and the sum scaled once (a row of weight 0 is all zeros).
///
/// # Safety
/// As [`forward`]; `p` passed [`forward_paired`]'s checks.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_paired_rows<const N: usize, const ROW_WEIGHTS: bool>(
    p: &EdgeProblem,
    flip: Option<&FlippedUnits>,
    first: usize,
    out: &mut [f32],
) {
    let o = 8 * N;
    let (h, k) = (p.h, p.k);
    let mut act = vec![0.0f32; h];
    let (mut act0, mut act1) = (vec![0.0f32; h], vec![0.0f32; h]);
    let mut live = vec![0u32; h + 8];
    // With flipped units: their sign bits, `Q` of this task's rows `[rows, o]`, and `R`.
    let no_signs = vec![0u32; h];
    let signs = flip.map_or(&no_signs[..], |f| &f.sign_bits[..]);
    let query_linear = flip.map(|f| f.query_linear(p, first, out.len() / o));
    let linear = flip.zip(query_linear.as_deref()).map(|(f, q)| (q, &f.support_linear[..]));
    let mut prefetched = vec![p.support_terms.as_ptr(), p.projected.as_ptr()];
    let mut widths = vec![h, o];
    if let Some(f) = flip {
        prefetched.push(f.support_linear.as_ptr());
        widths.push(o);
    }
    for (r, out_row) in out.chunks_exact_mut(o).enumerate() {
        let i = first + r;
        let mut acc = [_mm256_setzero_ps(); N];
        let row_weight = if ROW_WEIGHTS { p.weights[i] } else { 1.0 };
        if row_weight == 0.0 {
            unsafe { store(out_row.as_mut_ptr(), &acc) };
            continue;
        }
        let a_i = &p.query_terms[i * h..(i + 1) * h];
        // A live slot waiting for a partner: (support point, weight).
        let mut waiting: Option<(usize, f32)> = None;
        for s in 0..k {
            prefetch_slot(p, i * k + s, &prefetched, &widths);
            // With row weights the constant 1.0 folds the multiplies below away.
            let w = if ROW_WEIGHTS { 1.0 } else { p.weight(i, s) };
            if w == 0.0 {
                continue;
            }
            let j = p.indices[i * k + s] as usize;
            let Some((j0, w0)) = waiting.take() else {
                waiting = Some((j, w));
                continue;
            };
            let live_units = unsafe { pair_activation_mask(p, a_i, [j0, j], [&mut act0, &mut act1], None, signs) };
            let start = unsafe { kernel_row_starts::<N>(p, linear, r, [j0, j]) };
            let [g0, g1] = unsafe { kernel_rows_masked::<N>(p, start, [&act0, &act1], live_units) };
            let (p0, p1) = unsafe { (load::<N>(p.projected.as_ptr().add(j0 * o)), load::<N>(p.projected.as_ptr().add(j * o))) };
            let (wv0, wv1) = (_mm256_set1_ps(w0), _mm256_set1_ps(w));
            for l in 0..N {
                acc[l] = _mm256_fmadd_ps(_mm256_mul_ps(wv0, g0[l]), p0[l], acc[l]);
                acc[l] = _mm256_fmadd_ps(_mm256_mul_ps(wv1, g1[l]), p1[l], acc[l]);
            }
        }
        match waiting {
            // With flipped units the last slot goes through the pair code too, paired with itself.
            Some((j, w)) if linear.is_some() => unsafe {
                let live_units = pair_activation_mask(p, a_i, [j, j], [&mut act0, &mut act1], None, signs);
                let start = kernel_row_starts::<N>(p, linear, r, [j, j]);
                let [g0, _] = kernel_rows_masked::<N>(p, start, [&act0, &act1], live_units);
                let (p0, wv) = (load::<N>(p.projected.as_ptr().add(j * o)), _mm256_set1_ps(w));
                for l in 0..N {
                    acc[l] = _mm256_fmadd_ps(_mm256_mul_ps(wv, g0[l]), p0[l], acc[l]);
                }
            },
            Some((j, w)) => unsafe { add_slot::<N>(p, a_i, j, w, &mut act, &mut live, &mut acc) },
            None => {}
        }
        if ROW_WEIGHTS {
            let scale = _mm256_set1_ps(row_weight);
            acc.iter_mut().for_each(|x| *x = _mm256_mul_ps(*x, scale));
        }
        unsafe { store(out_row.as_mut_ptr(), &acc) };
    }
}

/// ReLU activations `relu((A_i - B_j) ^ signs)` of two slots of row `a_i` with support points
/// `j = [j0, j1]` into `acts` (each `[h]`, `h <= 64`; `signs` `[h]` holds the sign bits of the
/// flipped units, zeros for none), and with `derivs` their derivatives (1 where positive, else
/// 0); returns the bit mask of the units live in either (bit `t`: unit `t`).
///
/// # Safety
/// AVX2 must be enabled in the caller (it is inlined there).
#[inline(always)]
unsafe fn pair_activation_mask(
    p: &EdgeProblem,
    a_i: &[f32],
    j: [usize; 2],
    acts: [&mut [f32]; 2],
    mut derivs: Option<[&mut [f32]; 2]>,
    signs: &[u32],
) -> u64 {
    let h = p.h;
    assert!(h <= 64 && a_i.len() >= h && signs.len() >= h, "one mask word holds at most 64 units");
    let (b0, b1) = (&p.support_terms[j[0] * h..(j[0] + 1) * h], &p.support_terms[j[1] * h..(j[1] + 1) * h]);
    let [act0, act1] = acts;
    let (act0, act1) = (&mut act0[..h], &mut act1[..h]);
    if let Some([d0, d1]) = &derivs {
        assert!(d0.len() >= h && d1.len() >= h, "derivative buffers too short");
    }
    // SAFETY (the intrinsics): as the caller's; lanes 8v..8v + 8 lie within the h-long slices.
    let (zero, one) = unsafe { (_mm256_setzero_ps(), _mm256_set1_ps(1.0)) };
    let mut mask = 0u64;
    for v in 0..h / 8 {
        unsafe {
            let a = _mm256_loadu_ps(a_i.as_ptr().add(8 * v));
            let sign = _mm256_castsi256_ps(_mm256_loadu_si256(signs.as_ptr().add(8 * v) as *const __m256i));
            let x0 = _mm256_max_ps(_mm256_xor_ps(_mm256_sub_ps(a, _mm256_loadu_ps(b0.as_ptr().add(8 * v))), sign), zero);
            let x1 = _mm256_max_ps(_mm256_xor_ps(_mm256_sub_ps(a, _mm256_loadu_ps(b1.as_ptr().add(8 * v))), sign), zero);
            _mm256_storeu_ps(act0.as_mut_ptr().add(8 * v), x0);
            _mm256_storeu_ps(act1.as_mut_ptr().add(8 * v), x1);
            if let Some([d0, d1]) = &mut derivs {
                _mm256_storeu_ps(d0.as_mut_ptr().add(8 * v), _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(x0, zero), one));
                _mm256_storeu_ps(d1.as_mut_ptr().add(8 * v), _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(x1, zero), one));
            }
            // Both are >= 0 (or NaN): their bitwise or is non-zero where either is.
            let live = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_NEQ_UQ>(_mm256_or_ps(x0, x1), zero)) as u64;
            mask |= live << (8 * v);
        }
    }
    for t in 8 * (h / 8)..h {
        act0[t] = f32::from_bits((a_i[t] - b0[t]).to_bits() ^ signs[t]).max(0.0);
        act1[t] = f32::from_bits((a_i[t] - b1[t]).to_bits() ^ signs[t]).max(0.0);
        if let Some([d0, d1]) = &mut derivs {
            d0[t] = if act0[t] > 0.0 { 1.0 } else { 0.0 };
            d1[t] = if act1[t] > 0.0 { 1.0 } else { 0.0 };
        }
        mask |= ((act0[t] != 0.0 || act1[t] != 0.0) as u64) << t;
    }
    mask
}

/// Where the two kernel rows of a pair start: `b1`, or with flipped units `Q_r - R_j` for the
/// task's row `r` and each support point `j` (`linear` = (`Q` `[rows, o]`, `R` `[n, o]`)).
///
/// # Safety
/// AVX2 must be enabled in the caller (it is inlined there).
#[inline(always)]
unsafe fn kernel_row_starts<const N: usize>(
    p: &EdgeProblem,
    linear: Option<(&[f32], &[f32])>,
    r: usize,
    j: [usize; 2],
) -> [[__m256; N]; 2] {
    let o = 8 * N;
    match linear {
        None => {
            let bias = unsafe { load::<N>(p.b1.as_ptr()) };
            [bias, bias]
        }
        Some((q, support)) => {
            let q_r = &q[r * o..(r + 1) * o];
            let (r0, r1) = (&support[j[0] * o..(j[0] + 1) * o], &support[j[1] * o..(j[1] + 1) * o]);
            // SAFETY: each slice has o = 8 N floats.
            unsafe {
                let (q_r, r0, r1) = (load::<N>(q_r.as_ptr()), load::<N>(r0.as_ptr()), load::<N>(r1.as_ptr()));
                [std::array::from_fn(|l| _mm256_sub_ps(q_r[l], r0[l])), std::array::from_fn(|l| _mm256_sub_ps(q_r[l], r1[l]))]
            }
        }
    }
}

/// The kernel rows `start_e + act_e W1` of the two slots with activations `acts` (each `[h]`),
/// over the units whose bits are set in `live_units`: one load of each `W1` row for both.
///
/// # Safety
/// AVX2 and FMA must be enabled in the caller (it is inlined there); bits only below `h`.
#[inline(always)]
unsafe fn kernel_rows_masked<const N: usize>(
    p: &EdgeProblem,
    start: [[__m256; N]; 2],
    acts: [&[f32]; 2],
    live_units: u64,
) -> [[__m256; N]; 2] {
    let o = 8 * N;
    assert!(acts[0].len() >= p.h && acts[1].len() >= p.h && p.h <= 64, "activation buffers too short");
    debug_assert!(p.h == 64 || live_units >> p.h == 0);
    let mut g = start;
    let (w1, act0, act1) = (p.w1.as_ptr(), acts[0].as_ptr(), acts[1].as_ptr());
    let mut rest = live_units;
    while rest != 0 {
        let t = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        // SAFETY: t < h, the row count of W1 and the length of each slot's acts.
        unsafe {
            let (a0, a1) = (_mm256_broadcast_ss(&*act0.add(t)), _mm256_broadcast_ss(&*act1.add(t)));
            let row = w1.add(t * o);
            for l in 0..N {
                let w = _mm256_loadu_ps(row.add(8 * l));
                g[0][l] = _mm256_fmadd_ps(a0, w, g[0][l]);
                g[1][l] = _mm256_fmadd_ps(a1, w, g[1][l]);
            }
        }
    }
    g
}

/// Backward over rows `first..first + d_query.len() / h`, accumulating the scattered
/// gradients; returns false (doing nothing) when `o != 8 * N`.
///
/// # Safety
/// As [`forward`]; the accumulators must have the sizes of their tensors.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn backward<const N: usize>(
    p: &EdgeProblem,
    grad_out: &[f32],
    first: usize,
    d_query: &mut [f32],
    d_projected: &mut [f32],
    d_support: &mut [f32],
    d_w1: &mut [f32],
    d_b1: &mut [f32],
) -> bool {
    let o = 8 * N;
    let h = p.h;
    if p.o != o || h == 0 {
        return false;
    }
    assert_eq!(d_projected.len(), p.n * o);
    assert_eq!(d_support.len(), p.n * h);
    assert_eq!(d_w1.len(), h * o);
    assert_eq!(d_b1.len(), o);
    let mut grads = BackwardSums { d_query, d_projected, d_support, d_w1, d_b1 };
    // SAFETY: as this function's.
    unsafe {
        match h {
            8 => backward_rows::<N, 1, 2>(p, grad_out, first, &mut grads),
            16 => backward_rows::<N, 2, 2>(p, grad_out, first, &mut grads),
            32 => backward_rows::<N, 4, 2>(p, grad_out, first, &mut grads),
            64 => backward_rows::<N, 8, 1>(p, grad_out, first, &mut grads),
            _ => backward_rows::<N, 0, 1>(p, grad_out, first, &mut grads),
        }
    }
    true
}

/// The gradients one task accumulates (see [`backward`]).
struct BackwardSums<'a> {
    d_query: &'a mut [f32],
    d_projected: &'a mut [f32],
    d_support: &'a mut [f32],
    d_w1: &'a mut [f32],
    d_b1: &'a mut [f32],
}

/// [`backward`] for `o = 8 * N` and `h = 8 * M` (`M = 0`: any `h`). With `M > 0` the gradient
/// through the kernel's second layer, `W1 dg` for every slot of a row, is one small matrix
/// product per row, `E` slots against each loaded row of `W1^T`; with `M = 0` it is a dot
/// product per live unit and slot.
#[inline(always)]
unsafe fn backward_rows<const N: usize, const M: usize, const E: usize>(
    p: &EdgeProblem,
    grad_out: &[f32],
    first: usize,
    sums: &mut BackwardSums,
) {
    let o = 8 * N;
    let (h, k) = (p.h, p.k);
    let w1 = p.w1.as_ptr();
    // W1 transposed, [o, h]: row c holds every unit's weight to output c.
    let mut w1t = vec![0.0f32; o * h];
    for t in 0..h {
        for c in 0..o {
            w1t[c * h + t] = p.w1[t * o + c];
        }
    }
    // Per-row scratch: activations and their derivatives [k, h] (zero where the slot is
    // empty), the kernel output gradients [k, o].
    let mut acts = vec![0.0f32; k * h];
    let mut derivs = vec![0.0f32; k * h];
    let mut live = vec![0u32; h + 8];
    let no_signs = vec![0u32; h];
    let mut dgs = vec![0.0f32; k * o];
    // SAFETY (the intrinsics): this function is inlined into one compiled with AVX2 and FMA.
    let mut d_b1_acc = [unsafe { _mm256_setzero_ps() }; N];
    let BackwardSums { d_query, d_projected, d_support, d_w1, d_b1 } = sums;
    for (r, d_a_i) in d_query.chunks_exact_mut(h).enumerate() {
        let i = first + r;
        let go = unsafe { load::<N>(grad_out.as_ptr().add(i * o)) };
        let a_i = &p.query_terms[i * h..(i + 1) * h];
        // ReLU slots go two at a time through the kernel's second layer (as in
        // `forward_paired`); a live slot waits here for its partner.
        let paired = M > 0 && N <= 4 && p.activation == EdgeActivation::Relu;
        let mut waiting: Option<usize> = None;
        for s in 0..k {
            let ahead = [p.support_terms.as_ptr(), p.projected.as_ptr(), d_support.as_ptr(), d_projected.as_ptr()];
            unsafe { prefetch_slot(p, i * k + s, &ahead, &[h, o, h, o]) };
            let w = p.weight(i, s);
            if w == 0.0 {
                acts[s * h..(s + 1) * h].fill(0.0);
                derivs[s * h..(s + 1) * h].fill(0.0);
                dgs[s * o..(s + 1) * o].fill(0.0);
                continue;
            }
            let j = p.indices[i * k + s] as usize;
            if paired {
                let Some(s0) = waiting.take() else {
                    waiting = Some(s);
                    continue;
                };
                let j0 = p.indices[i * k + s0] as usize;
                let ((acts_lo, acts_hi), (derivs_lo, derivs_hi)) = (acts.split_at_mut(s * h), derivs.split_at_mut(s * h));
                let (act0, act1) = (&mut acts_lo[s0 * h..(s0 + 1) * h], &mut acts_hi[..h]);
                let slot_derivs = [&mut derivs_lo[s0 * h..(s0 + 1) * h], &mut derivs_hi[..h]];
                let live_units = unsafe { pair_activation_mask(p, a_i, [j0, j], [act0, act1], Some(slot_derivs), &no_signs) };
                let start = unsafe { kernel_row_starts::<N>(p, None, 0, [j0, j]) };
                let [g0, g1] =
                    unsafe { kernel_rows_masked::<N>(p, start, [&acts[s0 * h..(s0 + 1) * h], &acts[s * h..(s + 1) * h]], live_units) };
                let w0 = p.weight(i, s0);
                unsafe { slot_output_gradients::<N>(p, j0, w0, &g0, &go, d_projected, &mut dgs[s0 * o..(s0 + 1) * o], &mut d_b1_acc) };
                unsafe { slot_output_gradients::<N>(p, j, w, &g1, &go, d_projected, &mut dgs[s * o..(s + 1) * o], &mut d_b1_acc) };
                continue;
            }
            let (act, deriv) = (&mut acts[s * h..(s + 1) * h], &mut derivs[s * h..(s + 1) * h]);
            let b_j = &p.support_terms[j * h..(j + 1) * h];
            let count = unsafe { activations(p, a_i, b_j, act, Some(deriv), &mut live) };
            let live = &live[..count];
            let g = unsafe { kernel_row::<N>(p, act, live) };
            let dg_row = &mut dgs[s * o..(s + 1) * o];
            let dg = unsafe { slot_output_gradients::<N>(p, j, w, &g, &go, d_projected, dg_row, &mut d_b1_acc) };
            if M == 0 {
                // d pre-activation = (W1 dg)[t] * act'(t), needed only where act' != 0 (for
                // ReLU, exactly the live units; tanh's units are all live).
                let d_b_j = &mut d_support[j * h..(j + 1) * h];
                for &t in live {
                    let t = t as usize;
                    let row = unsafe { w1.add(t * o) };
                    let mut dot = unsafe { _mm256_mul_ps(_mm256_loadu_ps(row), dg[0]) };
                    for l in 1..N {
                        dot = unsafe { _mm256_fmadd_ps(_mm256_loadu_ps(row.add(8 * l)), dg[l], dot) };
                    }
                    let d = unsafe { hsum(dot) } * deriv[t];
                    d_a_i[t] += d;
                    d_b_j[t] -= d;
                }
            }
        }
        if let Some(s) = waiting {
            // The row's last live slot, without a partner (only when paired, so M > 0).
            let j = p.indices[i * k + s] as usize;
            let (act, deriv) = (&mut acts[s * h..(s + 1) * h], &mut derivs[s * h..(s + 1) * h]);
            let count = unsafe { activations(p, a_i, &p.support_terms[j * h..(j + 1) * h], act, Some(deriv), &mut live) };
            let g = unsafe { kernel_row::<N>(p, act, &live[..count]) };
            let dg_row = &mut dgs[s * o..(s + 1) * o];
            unsafe { slot_output_gradients::<N>(p, j, p.weight(i, s), &g, &go, d_projected, dg_row, &mut d_b1_acc) };
        }
        if M > 0 {
            unsafe { pre_activation_gradients::<M, E>(p, i, &w1t, &dgs, &derivs, d_a_i, d_support) };
        }
        // dW1 += acts^T dgs over this row, two W1 rows at a time (empty slots hold zeros).
        let mut t = 0;
        while t + 1 < h {
            let mut r0 = [unsafe { _mm256_setzero_ps() }; N];
            let mut r1 = [unsafe { _mm256_setzero_ps() }; N];
            for s in 0..k {
                unsafe {
                    let dg = load::<N>(dgs.as_ptr().add(s * o));
                    let (a0, a1) = (_mm256_set1_ps(acts[s * h + t]), _mm256_set1_ps(acts[s * h + t + 1]));
                    for l in 0..N {
                        r0[l] = _mm256_fmadd_ps(a0, dg[l], r0[l]);
                        r1[l] = _mm256_fmadd_ps(a1, dg[l], r1[l]);
                    }
                }
            }
            unsafe { add_row(d_w1.as_mut_ptr().add(t * o), &r0) };
            unsafe { add_row(d_w1.as_mut_ptr().add((t + 1) * o), &r1) };
            t += 2;
        }
        if t < h {
            let mut r0 = [unsafe { _mm256_setzero_ps() }; N];
            for s in 0..k {
                unsafe { fma_row(&mut r0, _mm256_set1_ps(acts[s * h + t]), dgs.as_ptr().add(s * o)) };
            }
            unsafe { add_row(d_w1.as_mut_ptr().add(t * o), &r0) };
        }
    }
    unsafe { add_row(d_b1.as_mut_ptr(), &d_b1_acc) };
}

/// One slot's share of the output gradient `go` through its kernel row `g` and weight `w`:
/// `dP_j += w go ⊙ g` (into `d_projected`), `dg = w go ⊙ P_j` (into `dg_row`, and summed into
/// `d_b1`). Returns `dg`.
///
/// # Safety
/// AVX2 and FMA must be enabled in the caller; `j < n`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn slot_output_gradients<const N: usize>(
    p: &EdgeProblem,
    j: usize,
    w: f32,
    g: &[__m256; N],
    go: &[__m256; N],
    d_projected: &mut [f32],
    dg_row: &mut [f32],
    d_b1: &mut [__m256; N],
) -> [__m256; N] {
    let o = 8 * N;
    assert!(d_projected.len() >= (j + 1) * o && dg_row.len() >= o, "gradient rows out of bounds");
    // SAFETY (the intrinsics and pointers): as the caller's; the rows were checked above.
    unsafe {
        let wv = _mm256_set1_ps(w);
        let d_p_j = d_projected.as_mut_ptr().add(j * o);
        let mut d_p = load::<N>(d_p_j);
        let p_j = load::<N>(p.projected.as_ptr().add(j * o));
        let mut dg = [_mm256_setzero_ps(); N];
        for l in 0..N {
            let wg = _mm256_mul_ps(wv, go[l]);
            d_p[l] = _mm256_fmadd_ps(wg, g[l], d_p[l]);
            dg[l] = _mm256_mul_ps(wg, p_j[l]);
            d_b1[l] = _mm256_add_ps(d_b1[l], dg[l]);
        }
        store(d_p_j, &d_p);
        store(dg_row.as_mut_ptr(), &dg);
        dg
    }
}

/// The gradients of output row `i`'s pre-activations, `(W1 dg_s) ⊙ act'_s` for every slot `s`,
/// into `d_a_i` (summed over the slots) and each slot's support row of `d_support`
/// (subtracted): `E` slots at a time, each loaded row of `W1^T` used by all `E`.
///
/// # Shapes
/// - w1t: `[o, h]`, dgs: `[k, o]`, derivs: `[k, h]` (zero in empty slots), d_a_i: `[h]`
///
/// # Safety
/// AVX2 and FMA must be enabled in the caller; `h = 8 * M`.
#[inline(always)]
unsafe fn pre_activation_gradients<const M: usize, const E: usize>(
    p: &EdgeProblem,
    i: usize,
    w1t: &[f32],
    dgs: &[f32],
    derivs: &[f32],
    d_a_i: &mut [f32],
    d_support: &mut [f32],
) {
    let (h, k, o) = (p.h, p.k, p.o);
    debug_assert_eq!(h, 8 * M);
    // SAFETY (the intrinsics): as the caller's; every pointer below stays inside its slice.
    let mut d_a = [unsafe { _mm256_setzero_ps() }; M];
    let mut s = 0;
    while s < k {
        let block = E.min(k - s);
        let mut acc = [[unsafe { _mm256_setzero_ps() }; M]; E];
        for c in 0..o {
            let row = unsafe { w1t.as_ptr().add(c * h) };
            let mut dg_c = [unsafe { _mm256_setzero_ps() }; E];
            for e in 0..block {
                dg_c[e] = unsafe { _mm256_broadcast_ss(&*dgs.as_ptr().add((s + e) * o + c)) };
            }
            for l in 0..M {
                let w = unsafe { _mm256_loadu_ps(row.add(8 * l)) };
                for e in 0..E {
                    acc[e][l] = unsafe { _mm256_fmadd_ps(dg_c[e], w, acc[e][l]) };
                }
            }
        }
        for e in 0..block {
            if p.weight(i, s + e) == 0.0 {
                continue;
            }
            let j = p.indices[i * k + s + e] as usize;
            let deriv = unsafe { derivs.as_ptr().add((s + e) * h) };
            let d_b_j = unsafe { d_support.as_mut_ptr().add(j * h) };
            for l in 0..M {
                unsafe {
                    let d = _mm256_mul_ps(acc[e][l], _mm256_loadu_ps(deriv.add(8 * l)));
                    d_a[l] = _mm256_add_ps(d_a[l], d);
                    _mm256_storeu_ps(d_b_j.add(8 * l), _mm256_sub_ps(_mm256_loadu_ps(d_b_j.add(8 * l)), d));
                }
            }
        }
        s += block;
    }
    for l in 0..M {
        unsafe {
            let row = d_a_i.as_mut_ptr().add(8 * l);
            _mm256_storeu_ps(row, _mm256_add_ps(_mm256_loadu_ps(row), d_a[l]));
        }
    }
}

/// `row += v`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_row<const N: usize>(row: *mut f32, v: &[__m256; N]) {
    let mut cur = unsafe { load::<N>(row) };
    for l in 0..N {
        cur[l] = _mm256_add_ps(cur[l], v[l]);
    }
    unsafe { store(row, &cur) };
}
