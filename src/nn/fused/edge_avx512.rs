//! The forward pass with AVX-512, for output widths `o = 16 * N` (N = 1, 2, 4), with the
//! neighbour slots taken `E` at a time (`E * N` = 16, or 20 for blocks of 10 slots that tile
//! rows of k a multiple of 10): each row of `W1` is loaded once per block and multiplied into the kernel
//! rows of all `E` slots, so a block runs `E * N` independent FMA chains (at most 20
//! accumulators, with the `W1` row and a broadcast within the 32 vector registers) with one
//! load of `W1` per `E` of them. One slot at a time (the previous
//! version) loaded a `W1` row for every FMA and was bound by loads, not by the FMAs.
//!
//! With ReLU, a block skips the hidden units that are zero in all of its slots (slots of one
//! output row have small, similar offsets `y_i - x_j`, so they share most of their dead
//! units: about 40% of the units on the lidar benchmark); the others are evaluated for every
//! slot of the block. A block may span output rows; slots with weight 0 (padding) are skipped
//! before blocking.
#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::edge_problem::{EdgeActivation, EdgeProblem, activate};

/// How many flat slots ahead the support rows (`B_j`, `P_j`) are prefetched: neighbours are
/// scattered over memory, and a block otherwise waits on them.
const PREFETCH_AHEAD: usize = 16;

/// One live slot of a block: output row (relative to the task's first), support point, weight.
#[derive(Clone, Copy, Default)]
struct Slot {
    row: usize,
    j: usize,
    w: f32,
}

/// Asks for the cache lines of `len` floats at `row` (a hint: never faults).
#[inline(always)]
fn prefetch(row: *const f32, len: usize) {
    let mut offset = 0;
    while offset < len {
        // SAFETY: a prefetch never faults, whatever the address.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(row.wrapping_add(offset) as *const i8) };
        offset += 16;
    }
}

/// `act = act(A_i - B_j)` `[h]`, 16 lanes at a time for ReLU. `H` is `h` when the caller
/// knows it at compile time, 0 otherwise.
///
/// # Safety
/// AVX-512F must be enabled in the caller; the three pointers have `h` floats each.
#[inline(always)]
unsafe fn activations<const H: usize>(activation: EdgeActivation, h: usize, a_i: *const f32, b_j: *const f32, act: *mut f32) {
    let h = if H > 0 { H } else { h };
    let mut t = 0;
    if activation == EdgeActivation::Relu {
        while t + 16 <= h {
            // SAFETY: lanes t..t + 16 lie within the h floats.
            unsafe {
                let x = _mm512_sub_ps(_mm512_loadu_ps(a_i.add(t)), _mm512_loadu_ps(b_j.add(t)));
                _mm512_storeu_ps(act.add(t), _mm512_max_ps(x, _mm512_setzero_ps()));
            }
            t += 16;
        }
    }
    for u in t..h {
        // SAFETY: u < h.
        unsafe { *act.add(u) = activate(activation, *a_i.add(u) - *b_j.add(u)) };
    }
}

/// Forward over output rows `first..first + out.len() / o`; returns false (doing nothing) when
/// `o != 16 * N`, `E * N > 20` or `H` is neither 0 (any `h`) nor `h`.
///
/// # Shapes
/// - out: `[rows, o]`, overwritten
///
/// # Safety
/// The CPU must support AVX-512F ([`available`]); `p` must have passed `check`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn forward_blocked<const N: usize, const E: usize, const H: usize>(
    p: &EdgeProblem,
    first: usize,
    out: &mut [f32],
) -> bool {
    let o = 16 * N;
    if p.o != o || E * N > 20 || (H != 0 && H != p.h) {
        return false;
    }
    let h = if H > 0 { H } else { p.h };
    let k = p.k;
    let rows = out.len() / o;
    assert!((first + rows) * k <= p.indices.len(), "rows beyond the neighbour table");
    out.fill(0.0);
    // Activations of the block's slots, `[E, h]` (zeros in the unused slots of a last block).
    let mut act = vec![0.0f32; E * h];
    let block = Block::<N, E> {
        w1: p.w1.as_ptr(),
        projected: p.projected.as_ptr(),
        // SAFETY: b1 has o = 16 N floats.
        bias: std::array::from_fn(|l| unsafe { _mm512_loadu_ps(p.b1.as_ptr().add(16 * l)) }),
        h,
        sparse: p.activation == EdgeActivation::Relu && h % 16 == 0 && h <= 64,
        out: out.as_mut_ptr(),
    };
    let (support, projected, query) = (p.support_terms.as_ptr(), p.projected.as_ptr(), p.query_terms.as_ptr());
    let end_flat = (first + rows) * k;
    let mut slots = [Slot::default(); E];
    let mut count = 0;
    for r in 0..rows {
        let i = first + r;
        // SAFETY: i < m, so the row of A has h floats.
        let a_i = unsafe { query.add(i * h) };
        // One weight for the whole row, or one per slot (0: padding, skipped).
        let row_weight = if p.row_weights { p.weights[i] } else { 1.0 };
        if row_weight == 0.0 {
            continue;
        }
        let slot_weights = if p.row_weights { None } else { Some(&p.weights[i * k..(i + 1) * k]) };
        for s in 0..k {
            let flat = i * k + s;
            // SAFETY: the index is clamped to the task's slots, all < m k.
            let ahead = unsafe { *p.indices.get_unchecked((flat + PREFETCH_AHEAD).min(end_flat - 1)) } as usize;
            prefetch(support.wrapping_add(ahead * h), h);
            prefetch(projected.wrapping_add(ahead * o), o);
            let w = match slot_weights {
                Some(weights) if weights[s] == 0.0 => continue,
                Some(weights) => weights[s],
                None => row_weight,
            };
            // SAFETY: flat < m k.
            let j = unsafe { *p.indices.get_unchecked(flat) } as usize;
            assert!(j < p.n, "neighbour index {j} is outside the {} support points", p.n);
            // SAFETY: j < n, so its row of B has h floats; act has E rows and count < E.
            unsafe {
                activations::<H>(p.activation, h, a_i, support.add(j * h), act.as_mut_ptr().add(count * h));
                *slots.get_unchecked_mut(count) = Slot { row: r, j, w };
            }
            count += 1;
            if count == E {
                // SAFETY: every slot holds a checked row and support index.
                unsafe { block.run::<H>(&act, &slots, E) };
                count = 0;
            }
        }
    }
    if count > 0 {
        act[count * h..].fill(0.0);
        // SAFETY: as above, for the first `count` slots.
        unsafe { block.run::<H>(&act, &slots, count) };
    }
    true
}

/// What every block of one task shares.
struct Block<const N: usize, const E: usize> {
    w1: *const f32,
    projected: *const f32,
    bias: [__m512; N],
    h: usize,
    /// Skip the units that are zero in every slot of a block (ReLU, `h` a multiple of 16 and
    /// at most 64).
    sparse: bool,
    out: *mut f32,
}

impl<const N: usize, const E: usize> Block<N, E> {
    /// `out_row += w (b1 + act_e W1) ⊙ P_j` for the first `count` slots of the block.
    ///
    /// # Safety
    /// AVX-512F; `act` is `[E, h]`; the first `count` slots name rows of `out` and of `P`.
    #[inline(always)]
    unsafe fn run<const H: usize>(&self, act: &[f32], slots: &[Slot; E], count: usize) {
        let (h, o) = (if H > 0 { H } else { self.h }, 16 * N);
        debug_assert!(act.len() >= E * h);
        // g_e = b1 + act_e W1 for all E slots, one load of each W1 row.
        let mut g = [self.bias; E];
        let a = act.as_ptr();
        // One hidden unit t into all E kernel rows (a macro, not a closure: a closure would
        // not inherit the target features, and g must stay in registers).
        macro_rules! unit {
            ($t:expr) => {{
                let t: usize = $t;
                // SAFETY: W1 has h rows of o floats; act has E rows of h floats.
                unsafe {
                    let mut row = [_mm512_setzero_ps(); N];
                    for (l, x) in row.iter_mut().enumerate() {
                        *x = _mm512_loadu_ps(self.w1.add(t * o + 16 * l));
                    }
                    for (e, ge) in g.iter_mut().enumerate() {
                        let ae = _mm512_set1_ps(*a.add(e * h + t));
                        for l in 0..N {
                            ge[l] = _mm512_fmadd_ps(ae, row[l], ge[l]);
                        }
                    }
                }
            }};
        }
        if self.sparse {
            // Only the units live in some slot of the block: the slots of one output row
            // share most of their dead units (their offsets y_i - x_j are small), and a unit
            // dead in all E slots contributes nothing.
            let mut live = 0u64;
            for c in 0..h / 16 {
                // SAFETY: act has E rows of h floats, h a multiple of 16. ReLU's zeros are +0.0,
                // so a unit is live in some slot exactly when the OR of its bits is not zero.
                unsafe {
                    let mut any = _mm512_loadu_si512(a.add(16 * c) as *const __m512i);
                    for e in 1..E {
                        any = _mm512_or_si512(any, _mm512_loadu_si512(a.add(e * h + 16 * c) as *const __m512i));
                    }
                    live |= (_mm512_test_epi32_mask(any, any) as u64) << (16 * c);
                }
            }
            if live.count_ones() as usize == h {
                // All live: the plain loop (no bit scan, a predictable exit).
                for t in 0..h {
                    unit!(t);
                }
            } else {
                while live != 0 {
                    unit!(live.trailing_zeros() as usize);
                    live &= live - 1;
                }
            }
        } else {
            for t in 0..h {
                unit!(t);
            }
        }
        // Slots come in row order: when the block lies in one row (most blocks, for k >> E),
        // sum its E terms in registers and update the row once.
        if count == E && slots[0].row == slots[E - 1].row {
            // SAFETY: the caller's contract.
            unsafe {
                let mut sum = [[_mm512_setzero_ps(); N]; 2];
                for (e, ge) in g.iter().enumerate() {
                    let wv = _mm512_set1_ps(slots[e].w);
                    let p_j = self.projected.add(slots[e].j * o);
                    for l in 0..N {
                        let gp = _mm512_mul_ps(ge[l], _mm512_loadu_ps(p_j.add(16 * l)));
                        sum[e % 2][l] = _mm512_fmadd_ps(wv, gp, sum[e % 2][l]);
                    }
                }
                let out_row = self.out.add(slots[0].row * o);
                for l in 0..N {
                    let cur = _mm512_loadu_ps(out_row.add(16 * l));
                    _mm512_storeu_ps(out_row.add(16 * l), _mm512_add_ps(cur, _mm512_add_ps(sum[0][l], sum[1][l])));
                }
            }
            return;
        }
        // A constant-length loop, so that g stays in registers.
        for (e, ge) in g.iter().enumerate() {
            if e < count {
                let slot = slots[e];
                // SAFETY: the caller's contract.
                unsafe {
                    let wv = _mm512_set1_ps(slot.w);
                    let p_j = self.projected.add(slot.j * o);
                    let out_row = self.out.add(slot.row * o);
                    for l in 0..N {
                        let gp = _mm512_mul_ps(ge[l], _mm512_loadu_ps(p_j.add(16 * l)));
                        let cur = _mm512_loadu_ps(out_row.add(16 * l));
                        _mm512_storeu_ps(out_row.add(16 * l), _mm512_fmadd_ps(wv, gp, cur));
                    }
                }
            }
        }
    }
}
