//! Hidden ReLU units evaluated through their complement, `relu(z) = z + relu(-z)`.
//!
//! The paired AVX2 forward kernel (`edge_simd::forward_paired`) skips the hidden units that are
//! zero in both slots of a pair. A unit whose hyperplane `z = (y_i - x_j) W0[:, t] + b0[t] = 0`
//! passes far from a neighbourhood is either zero in all its slots (skipped) or live in all of
//! them (evaluated in every pair), and with ReLU's positive biases the second kind is common.
//!
//! A flipped unit `t` is evaluated as `relu(-z)`, zero wherever `z` is live, and its linear part
//! `z W1[t, :]` is added back through two per-point terms computed once per call, since
//! `z = A_i[t] - B_j[t]`:
//!
//! ```text
//! g = b1 + act W1 = (Q_i - R_j) + act' W1      Q = b1 + A[:, F] W1[F, :]   [m, o]
//!                                              R =      B[:, F] W1[F, :]   [n, o]
//! act'[t] = relu(-z[t]) for t in F, relu(z[t]) otherwise
//! ```
//!
//! The units flipped are those live in more than half of a sample of the call's slots. The
//! identity is exact; only the rounding differs (`Q_i - R_j` cancels as `A_i - B_j` already
//! does). The cost is the table `R` (`[n, o]`, as large as `P`) and one more support row read
//! per slot. The AVX-512 kernel does not use it: it measured no quicker there (BENCHMARKS.md);
//! by our reading the multiply-adds it saves were hidden behind the gathers of support rows,
//! to which the extra row adds.
//! `PCCN_NO_FLIPPED_UNITS=1` turns it off, to compare.

use super::edge_problem::{EdgeActivation, EdgeProblem};
use super::rows_matmul::rows_times;

/// About how many slots are sampled to choose the units to flip (whole rows, evenly spaced:
/// a row's neighbours lie close together in memory).
const SAMPLED_SLOTS: usize = 4096;

/// The flipped units of one call and the support points' linear term.
pub(super) struct FlippedUnits {
    /// Per unit, the bits xor-ed into `z` before the ReLU: the sign bit for a flipped unit,
    /// 0 otherwise, `[h]`.
    pub sign_bits: Vec<u32>,
    /// `W1` with the rows of the units not flipped zeroed, `[h, o]`.
    w1_flipped: Vec<f32>,
    /// `R = B[:, F] W1[F, :]`, `[n, o]`.
    pub support_linear: Vec<f32>,
}

impl FlippedUnits {
    /// The units live in more than half of the sampled slots, or `None` when there are none, the
    /// activation is not ReLU or `h > 64`. With `forced` (the kernel was asked for by name), a
    /// call where no unit is live in most slots flips every unit live in any sampled slot, so
    /// that the kernel's flipped path runs (the identity holds for any set of units).
    pub fn choose(p: &EdgeProblem, forced: bool) -> Option<Self> {
        if p.activation != EdgeActivation::Relu || p.h == 0 || p.h > 64 || p.m == 0 || p.k == 0 {
            return None;
        }
        let (h, k) = (p.h, p.k);
        let rows = (SAMPLED_SLOTS / k).clamp(1, p.m);
        let (mut live, mut sampled) = (vec![0usize; h], 0usize);
        for i in (0..rows).map(|r| r * p.m / rows) {
            let a_i = &p.query_terms[i * h..(i + 1) * h];
            for s in 0..k {
                if p.weight(i, s) == 0.0 {
                    continue;
                }
                let j = p.indices[i * k + s] as usize;
                for ((count, a), b) in live.iter_mut().zip(a_i).zip(&p.support_terms[j * h..(j + 1) * h]) {
                    *count += (a - b > 0.0) as usize;
                }
                sampled += 1;
            }
        }
        let units_over =
            |least: usize| live.iter().enumerate().filter(|&(_, &count)| count > least).fold(0u64, |mask, (t, _)| mask | 1 << t);
        let mut mask = units_over(sampled / 2);
        if mask == 0 && forced {
            mask = units_over(0);
        }
        if mask == 0 {
            return None;
        }
        let sign_bits = (0..h).map(|t| if mask >> t & 1 == 1 { 0x8000_0000 } else { 0 }).collect();
        let mut w1_flipped = p.w1.to_vec();
        for (t, row) in w1_flipped.chunks_exact_mut(p.o.max(1)).enumerate() {
            if mask >> t & 1 == 0 {
                row.fill(0.0);
            }
        }
        let support_linear = rows_times(p.support_terms, &w1_flipped, p.n, h, p.o);
        Some(FlippedUnits { sign_bits, w1_flipped, support_linear })
    }

    /// How many units are flipped.
    pub fn count(&self) -> usize {
        self.sign_bits.iter().filter(|bits| **bits != 0).count()
    }

    /// Bit `t` set: unit `t` is flipped.
    #[cfg(test)]
    pub fn mask(&self) -> u64 {
        self.sign_bits.iter().enumerate().filter(|(_, bits)| **bits != 0).fold(0, |mask, (t, _)| mask | 1 << t)
    }

    /// `Q = b1 + A[:, F] W1[F, :]` for the output rows `first..first + rows`, `[rows, o]`.
    pub fn query_linear(&self, p: &EdgeProblem, first: usize, rows: usize) -> Vec<f32> {
        let mut q = rows_times(&p.query_terms[first * p.h..(first + rows) * p.h], &self.w1_flipped, rows, p.h, p.o);
        for row in q.chunks_exact_mut(p.o.max(1)) {
            for (x, b) in row.iter_mut().zip(p.b1) {
                *x += b;
            }
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flips_the_units_live_in_most_slots_and_keeps_the_kernel_rows() {
        // Units 0 and 2 live in every slot, unit 1 dead in every slot, unit 3 mixed (live in
        // one slot of four).
        let (m, n, k, h, o) = (4, 4, 4, 4, 2);
        let query_terms: Vec<f32> = (0..m).flat_map(|_| [5.0, -5.0, 3.0, 0.0]).collect();
        let support_terms: Vec<f32> = (0..n).flat_map(|j| [0.5 * j as f32, 0.0, 1.0, if j == 0 { -1.0 } else { 1.0 }]).collect();
        let projected = vec![1.0; n * o];
        let w1: Vec<f32> = (0..h * o).map(|x| x as f32 - 3.0).collect();
        let b1 = [0.25, -0.5];
        let indices: Vec<u32> = (0..m * k).map(|x| (x % n) as u32).collect();
        let weights = vec![1.0; m];
        let p = EdgeProblem {
            query_terms: &query_terms,
            support_terms: &support_terms,
            projected: &projected,
            w1: &w1,
            b1: &b1,
            indices: &indices,
            weights: &weights,
            row_weights: true,
            activation: EdgeActivation::Relu,
            m,
            n,
            k,
            h,
            o,
        };
        let flip = FlippedUnits::choose(&p, false).expect("units 0 and 2 are live everywhere");
        assert_eq!(flip.mask(), 0b101);
        assert_eq!(flip.sign_bits, [0x8000_0000, 0, 0x8000_0000, 0]);
        let q = flip.query_linear(&p, 1, 2);
        // For every slot: (Q_i - R_j) + act' W1 = b1 + relu(A_i - B_j) W1.
        for r in 0..2 {
            let i = 1 + r;
            for j in 0..n {
                let r_j = &flip.support_linear[j * o..(j + 1) * o];
                for c in 0..o {
                    let mut flipped = q[r * o + c] - r_j[c];
                    let mut direct = b1[c];
                    for t in 0..h {
                        let z = query_terms[i * h + t] - support_terms[j * h + t];
                        let sign = if flip.mask() >> t & 1 == 1 { -1.0 } else { 1.0 };
                        flipped += (sign * z).max(0.0) * w1[t * o + c];
                        direct += z.max(0.0) * w1[t * o + c];
                    }
                    assert!((flipped - direct).abs() < 1e-5, "row {i}, support {j}, column {c}: {flipped} vs {direct}");
                }
            }
        }
    }

    #[test]
    fn nothing_is_flipped_for_tanh_or_units_mostly_dead() {
        let (m, n, k, h, o) = (3, 3, 2, 2, 1);
        let query_terms = vec![-1.0; m * h];
        let support_terms = vec![0.0; n * h];
        let (projected, w1, b1) = (vec![1.0; n * o], vec![1.0; h * o], [0.0]);
        let indices = vec![0u32; m * k];
        let weights = vec![1.0; m * k];
        let mut p = EdgeProblem {
            query_terms: &query_terms,
            support_terms: &support_terms,
            projected: &projected,
            w1: &w1,
            b1: &b1,
            indices: &indices,
            weights: &weights,
            row_weights: false,
            activation: EdgeActivation::Relu,
            m,
            n,
            k,
            h,
            o,
        };
        assert!(FlippedUnits::choose(&p, false).is_none());
        let live = vec![1.0; m * h];
        p.query_terms = &live;
        assert!(FlippedUnits::choose(&p, false).is_some());
        p.activation = EdgeActivation::Tanh;
        assert!(FlippedUnits::choose(&p, false).is_none());
    }
}
