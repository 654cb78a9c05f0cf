//! The fused separable continuous convolution on the host: for every output point, walk its
//! neighbours, evaluate the kernel MLP in registers, multiply and accumulate. Nothing of size
//! `[m, k, hidden]` or `[m, k, o]` is ever stored; the backward pass recomputes the kernel.
//!
//! The kernel's first layer is linear in `y_i - x_j`, so it splits into a per-output-point term
//! `A_i = y_i W0 + b0` and a per-support-point term `B_j = x_j W0`, both computed once by the
//! caller. Per neighbour slot `(i, s)` with support point `j = idx[i, s]` and weight `w_is`:
//!
//! ```text
//! a   = act(A_i - B_j)                 [h]
//! g   = a W1 + b1                      [o]
//! h_i = sum_s w_is * g ⊙ P_j           [o]   (P = f W, the separable form's projection)
//! ```
//!
//! Rows of the output are independent, so the forward pass runs rayon over blocks of output
//! points. The backward pass scatters into support rows, so each rayon task owns its own
//! accumulators, summed at the end.
//!
//! The loops run in explicit SIMD for output widths of 8, 16, 32 or 64: the forward pass with
//! AVX-512 where the CPU has it (`edge_avx512`, slots in register blocks; `PCCN_NO_AVX512=1`
//! turns it off), AVX2 + FMA otherwise and for the backward pass (`edge_simd`; its ReLU forward
//! evaluates the units live in most slots through their complement, `flipped_units`); portable
//! scalar loops for any other width or CPU.

use rayon::prelude::*;

use super::edge_problem::{EdgeActivation, EdgeGradients, EdgeProblem, activate};
use super::flipped_units::FlippedUnits;
use super::host_kernel::{HostKernel, avx2_cpu, avx512_cpu, note_backward, note_flipped_units, note_forward, selected_host_kernel};

/// Output points per rayon task in the forward pass.
const ROWS_PER_TASK: usize = 64;

/// The forward pass: `[m, o]`.
pub fn edge_forward(p: &EdgeProblem) -> Vec<f32> {
    p.check();
    let mut out = vec![0.0f32; p.m * p.o];
    if p.o == 0 {
        return out;
    }
    let flip =
        if flipped_units_wanted(p) { FlippedUnits::choose(p, selected_host_kernel() == HostKernel::Avx2PairedFlipped) } else { None };
    note_flipped_units(flip.as_ref().map_or(0, FlippedUnits::count));
    out.par_chunks_mut(ROWS_PER_TASK * p.o).enumerate().for_each(|(chunk, rows)| {
        let first = chunk * ROWS_PER_TASK;
        dispatch_forward(p, flip.as_ref(), first, rows);
    });
    out
}

/// The backward pass for the output gradient `grad_out` `[m, o]`.
pub fn edge_backward(p: &EdgeProblem, grad_out: &[f32]) -> EdgeGradients {
    p.check();
    assert_eq!(grad_out.len(), p.m * p.o, "the output gradient must be [m = {}, o = {}]", p.m, p.o);
    let (m, n, h, o) = (p.m, p.n, p.h, p.o);
    let mut d_query = vec![0.0f32; m * h];
    let tasks = rayon::current_num_threads().clamp(1, m.max(1));
    let rows_per_task = m.div_ceil(tasks).max(1);
    let partials: Vec<Partial> = d_query
        .par_chunks_mut((rows_per_task * h).max(1))
        .enumerate()
        .map(|(task, d_query_rows)| {
            let mut partial = Partial::zeros(n, h, o);
            let first = task * rows_per_task;
            dispatch_backward(p, grad_out, first, d_query_rows, &mut partial);
            partial
        })
        .collect();
    let total = reduce_partials(partials, n, h, o);
    EdgeGradients { query_terms: d_query, support_terms: total.d_support, projected: total.d_projected, w1: total.d_w1, b1: total.d_b1 }
}

/// One task's share of the scattered gradients.
pub(super) struct Partial {
    d_support: Vec<f32>,
    d_projected: Vec<f32>,
    d_w1: Vec<f32>,
    d_b1: Vec<f32>,
}

impl Partial {
    fn zeros(n: usize, h: usize, o: usize) -> Self {
        Partial { d_support: vec![0.0; n * h], d_projected: vec![0.0; n * o], d_w1: vec![0.0; h * o], d_b1: vec![0.0; o] }
    }
}

fn reduce_partials(mut partials: Vec<Partial>, n: usize, h: usize, o: usize) -> Partial {
    let Some(mut total) = partials.pop() else { return Partial::zeros(n, h, o) };
    for part in partials {
        add_into(&mut total.d_support, &part.d_support);
        add_into(&mut total.d_projected, &part.d_projected);
        add_into(&mut total.d_w1, &part.d_w1);
        add_into(&mut total.d_b1, &part.d_b1);
    }
    total
}

fn add_into(total: &mut [f32], part: &[f32]) {
    total.par_chunks_mut(1 << 14).zip(part.par_chunks(1 << 14)).for_each(|(t, p)| {
        for (a, b) in t.iter_mut().zip(p) {
            *a += *b;
        }
    });
}

// ---- Dispatch: explicit AVX2/FMA code for output widths of 8, 16, 32 or 64 (a row of `o`
// values held in vector registers), portable scalar loops otherwise.

/// `PCCN_NO_AVX512=1` (read once) keeps the forward pass on the AVX2 code, to compare the two.
fn avx512_disabled() -> bool {
    static DISABLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DISABLED.get_or_init(|| std::env::var_os("PCCN_NO_AVX512").is_some())
}

/// `PCCN_NO_FLIPPED_UNITS=1` (read once) evaluates every hidden unit directly in the paired
/// AVX2 kernel ([`FlippedUnits`]), to compare.
fn flipped_units_disabled() -> bool {
    static DISABLED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DISABLED.get_or_init(|| std::env::var_os("PCCN_NO_FLIPPED_UNITS").is_some())
}

/// Whether the forward pass may run the paired AVX2 kernel with flipped units ([`FlippedUnits`]):
/// chosen, or automatic on a CPU without AVX-512 (or with it turned off), on a layer it runs (ReLU, `h <= 64`,
/// `o` = 8, 16 or 32).
fn flipped_units_wanted(p: &EdgeProblem) -> bool {
    let fits = HostKernel::Avx2PairedFlipped.check_fits(p.o, p.h, p.activation == EdgeActivation::Tanh).is_ok() && avx2_cpu();
    match selected_host_kernel() {
        HostKernel::Avx2PairedFlipped => fits,
        HostKernel::Auto => fits && !flipped_units_disabled() && (!avx512_cpu() || avx512_disabled()),
        _ => false,
    }
}

/// The forward pass over output rows `first..`, with `flip` (chosen for `p`) honoured by the
/// paired AVX2 kernel (no other kernel is given one). Tries, in order, the kernels that the
/// selected [`HostKernel`] allows: AVX-512, paired AVX2 (with `flip`, or without), AVX2 one slot
/// at a time, scalar; records the one that ran in the kernel trace.
fn dispatch_forward(p: &EdgeProblem, flip: Option<&FlippedUnits>, first: usize, out: &mut [f32]) {
    let selected = selected_host_kernel();
    let allows = |kernel: HostKernel| selected == kernel || selected == HostKernel::Auto;
    #[cfg(target_arch = "x86_64")]
    if avx512_cpu() && allows(HostKernel::Avx512) && !(selected == HostKernel::Auto && avx512_disabled()) {
        // SAFETY: the CPU has AVX-512F.
        let done = unsafe {
            use super::edge_avx512::forward_blocked;
            match (p.o, p.h) {
                // Blocks of 10 slots when they can tile a row (k a multiple of 10, as the paper's
                // and the inference benchmark's k = 50): with no padded slot no block spans two
                // rows (padded slots are skipped, so blocks then may; correct either way); 8 otherwise.
                (32, 32) if p.k.is_multiple_of(10) => forward_blocked::<2, 10, 32>(p, first, out),
                (32, 32) => forward_blocked::<2, 8, 32>(p, first, out),
                (16, _) => forward_blocked::<1, 16, 0>(p, first, out),
                (32, _) if p.k.is_multiple_of(10) => forward_blocked::<2, 10, 0>(p, first, out),
                (32, _) => forward_blocked::<2, 8, 0>(p, first, out),
                (64, _) => forward_blocked::<4, 4, 0>(p, first, out),
                _ => false,
            }
        };
        if done {
            note_forward(HostKernel::Avx512);
            return;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if avx2_cpu() {
        use super::edge_simd::{forward, forward_paired};
        let paired = match flip {
            Some(_) => HostKernel::Avx2PairedFlipped,
            None => HostKernel::Avx2Paired,
        };
        // The automatic order and a forced paired kernel take the pairs; a forced flipped kernel
        // whose call chose no unit to flip runs (and is traced) as the plain paired one.
        let pairs = selected == HostKernel::Auto || matches!(selected, HostKernel::Avx2PairedFlipped | HostKernel::Avx2Paired);
        // SAFETY: `avx2_cpu` checked that the CPU has AVX2 and FMA.
        let done = pairs
            && unsafe {
                match p.o {
                    8 => forward_paired::<1>(p, flip, first, out),
                    16 => forward_paired::<2>(p, flip, first, out),
                    32 => forward_paired::<4>(p, flip, first, out),
                    _ => false,
                }
            };
        if done {
            note_forward(paired);
            return;
        }
        // SAFETY: as above.
        let done = allows(HostKernel::Avx2)
            && unsafe {
                match p.o {
                    8 => forward::<1>(p, first, out),
                    16 => forward::<2>(p, first, out),
                    32 => forward::<4>(p, first, out),
                    64 => forward::<8>(p, first, out),
                    _ => false,
                }
            };
        if done {
            note_forward(HostKernel::Avx2);
            return;
        }
    }
    note_forward(HostKernel::Scalar);
    forward_rows::<0>(p, first, out)
}

fn dispatch_backward(p: &EdgeProblem, grad_out: &[f32], first: usize, d_query: &mut [f32], partial: &mut Partial) {
    #[cfg(target_arch = "x86_64")]
    if avx2_cpu() && selected_host_kernel() != HostKernel::Scalar {
        // SAFETY: as above.
        let done = unsafe {
            let (dp, ds, dw, db) = (&mut partial.d_projected, &mut partial.d_support, &mut partial.d_w1, &mut partial.d_b1);
            match p.o {
                8 => super::edge_simd::backward::<1>(p, grad_out, first, d_query, dp, ds, dw, db),
                16 => super::edge_simd::backward::<2>(p, grad_out, first, d_query, dp, ds, dw, db),
                32 => super::edge_simd::backward::<4>(p, grad_out, first, d_query, dp, ds, dw, db),
                64 => super::edge_simd::backward::<8>(p, grad_out, first, d_query, dp, ds, dw, db),
                _ => false,
            }
        };
        if done {
            note_backward(HostKernel::Avx2);
            return;
        }
    }
    note_backward(HostKernel::Scalar);
    backward_rows::<0>(p, grad_out, first, d_query, partial)
}

/// Widest output row kept on the stack (the specialised widths).
const STACK_O: usize = 64;

/// `y += a * x` over one row.
#[inline(always)]
fn axpy(a: f32, x: &[f32], y: &mut [f32]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        *yv += a * *xv;
    }
}

/// The forward pass over output rows `first..first + out.len() / o`. `O` is the output width
/// when it is one of the specialised ones, 0 otherwise.
#[inline(always)]
fn forward_rows<const O: usize>(p: &EdgeProblem, first: usize, out: &mut [f32]) {
    let o = if O > 0 { O } else { p.o };
    let (h, k) = (p.h, p.k);
    let mut act = vec![0.0f32; h];
    let mut heap_g = if O > 0 { Vec::new() } else { vec![0.0f32; o] };
    let mut stack_g = [0.0f32; STACK_O];
    let mut heap_acc = if O > 0 { Vec::new() } else { vec![0.0f32; o] };
    let mut stack_acc = [0.0f32; STACK_O];
    let b1 = &p.b1[..o];
    for (r, out_row) in out.chunks_exact_mut(o).enumerate() {
        let i = first + r;
        let acc: &mut [f32] = if O > 0 { &mut stack_acc[..o] } else { &mut heap_acc[..] };
        acc.fill(0.0);
        let a_i = &p.query_terms[i * h..(i + 1) * h];
        for s in 0..k {
            let w = p.weight(i, s);
            if w == 0.0 {
                continue;
            }
            let j = p.indices[i * k + s] as usize;
            let b_j = &p.support_terms[j * h..(j + 1) * h];
            for t in 0..h {
                act[t] = activate(p.activation, a_i[t] - b_j[t]);
            }
            let g: &mut [f32] = if O > 0 { &mut stack_g[..o] } else { &mut heap_g[..] };
            g.copy_from_slice(b1);
            for t in 0..h {
                let a = act[t];
                if a != 0.0 {
                    axpy(a, &p.w1[t * o..(t + 1) * o], g);
                }
            }
            let p_j = &p.projected[j * o..(j + 1) * o];
            for c in 0..o {
                acc[c] += w * g[c] * p_j[c];
            }
        }
        out_row.copy_from_slice(acc);
    }
}

/// The backward pass over output rows `first..first + d_query.len() / h`, accumulating the
/// scattered gradients into `partial`.
#[inline(always)]
fn backward_rows<const O: usize>(p: &EdgeProblem, grad_out: &[f32], first: usize, d_query: &mut [f32], partial: &mut Partial) {
    let o = if O > 0 { O } else { p.o };
    let (h, k) = (p.h, p.k);
    if h == 0 {
        return;
    }
    // W1 transposed, [o, h], so that `W1 dg` is a sum of contiguous rows.
    let mut w1t = vec![0.0f32; o * h];
    for t in 0..h {
        for c in 0..o {
            w1t[c * h + t] = p.w1[t * o + c];
        }
    }
    let b1 = &p.b1[..o];
    // Per-row scratch: activations and their derivatives [k, h], kernel-output gradients [k, o].
    let mut acts = vec![0.0f32; k * h];
    let mut derivs = vec![0.0f32; k * h];
    let mut dgs = vec![0.0f32; k * o];
    let mut live = vec![false; k];
    let mut heap_g = if O > 0 { Vec::new() } else { vec![0.0f32; o] };
    let mut stack_g = [0.0f32; STACK_O];
    let mut heap_row = if O > 0 { Vec::new() } else { vec![0.0f32; o] };
    let mut stack_row = [0.0f32; STACK_O];
    let mut d_act = vec![0.0f32; h];
    for (r, d_a_i) in d_query.chunks_exact_mut(h).enumerate() {
        let i = first + r;
        let go = &grad_out[i * o..(i + 1) * o];
        let a_i = &p.query_terms[i * h..(i + 1) * h];
        for s in 0..k {
            let w = p.weight(i, s);
            live[s] = w != 0.0;
            if !live[s] {
                continue;
            }
            let j = p.indices[i * k + s] as usize;
            let b_j = &p.support_terms[j * h..(j + 1) * h];
            let act = &mut acts[s * h..(s + 1) * h];
            let deriv = &mut derivs[s * h..(s + 1) * h];
            for t in 0..h {
                let x = a_i[t] - b_j[t];
                match p.activation {
                    EdgeActivation::Relu => {
                        act[t] = x.max(0.0);
                        deriv[t] = if x > 0.0 { 1.0 } else { 0.0 };
                    }
                    EdgeActivation::Tanh => {
                        let y = x.tanh();
                        act[t] = y;
                        deriv[t] = 1.0 - y * y;
                    }
                }
            }
            // Recompute the kernel output g [o].
            let g: &mut [f32] = if O > 0 { &mut stack_g[..o] } else { &mut heap_g[..] };
            g.copy_from_slice(b1);
            for t in 0..h {
                let a = act[t];
                if a != 0.0 {
                    axpy(a, &p.w1[t * o..(t + 1) * o], g);
                }
            }
            // dP_j += w go ⊙ g;  dg = w go ⊙ P_j.
            let p_j = &p.projected[j * o..(j + 1) * o];
            let d_p_j = &mut partial.d_projected[j * o..(j + 1) * o];
            let dg = &mut dgs[s * o..(s + 1) * o];
            for c in 0..o {
                let wg = w * go[c];
                d_p_j[c] += wg * g[c];
                dg[c] = wg * p_j[c];
            }
            for c in 0..o {
                partial.d_b1[c] += dg[c];
            }
            // d pre-activation = (W1 dg) ⊙ act'.
            d_act.fill(0.0);
            for c in 0..o {
                axpy(dg[c], &w1t[c * h..(c + 1) * h], &mut d_act);
            }
            let d_b_j = &mut partial.d_support[j * h..(j + 1) * h];
            for t in 0..h {
                let d = d_act[t] * deriv[t];
                d_a_i[t] += d;
                d_b_j[t] -= d;
            }
        }
        // dW1 += acts^T dgs over this row's live slots, one W1 row at a time.
        for t in 0..h {
            let row: &mut [f32] = if O > 0 { &mut stack_row[..o] } else { &mut heap_row[..] };
            row.fill(0.0);
            let mut any = false;
            for s in 0..k {
                let a = acts[s * h + t];
                if live[s] && a != 0.0 {
                    axpy(a, &dgs[s * o..(s + 1) * o], row);
                    any = true;
                }
            }
            if any {
                for (d, v) in partial.d_w1[t * o..(t + 1) * o].iter_mut().zip(row.iter()) {
                    *d += *v;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct, unfused evaluation of the same sum.
    fn naive(p: &EdgeProblem) -> Vec<f32> {
        let mut out = vec![0.0; p.m * p.o];
        for i in 0..p.m {
            for s in 0..p.k {
                let j = p.indices[i * p.k + s] as usize;
                let w = p.weight(i, s);
                let act: Vec<f32> =
                    (0..p.h).map(|t| activate(p.activation, p.query_terms[i * p.h + t] - p.support_terms[j * p.h + t])).collect();
                for c in 0..p.o {
                    let g: f32 = p.b1[c] + (0..p.h).map(|t| act[t] * p.w1[t * p.o + c]).sum::<f32>();
                    out[i * p.o + c] += w * g * p.projected[j * p.o + c];
                }
            }
        }
        out
    }

    fn values(len: usize, seed: u32) -> Vec<f32> {
        (0..len).map(|x| (((x as u32).wrapping_mul(2654435761).wrapping_add(seed) >> 8) % 1000) as f32 / 500.0 - 1.0).collect()
    }

    #[test]
    fn forward_matches_the_naive_sum_for_specialised_and_other_widths() {
        let cases = [
            (32, 9, EdgeActivation::Relu),
            (7, 9, EdgeActivation::Tanh),
            (16, 9, EdgeActivation::Tanh),
            (32, 32, EdgeActivation::Relu),
            (64, 16, EdgeActivation::Relu),
            (16, 48, EdgeActivation::Relu),
            (8, 16, EdgeActivation::Relu),
            (16, 12, EdgeActivation::Relu),
            // A full mask word of hidden units (bit 63 set), and more than one word (slot by slot).
            (32, 64, EdgeActivation::Relu),
            (8, 72, EdgeActivation::Relu),
        ];
        // Per-slot weights (some slots padded), and one weight per row (one row of weight 0).
        for (&(o, h, act), row_weights) in cases.iter().flat_map(|case| [(case, false), (case, true)]) {
            let (m, n, k) = (70, 50, 5);
            let (qa, sb, pp, w1, b1) = (values(m * h, 1), values(n * h, 2), values(n * o, 3), values(h * o, 4), values(o, 5));
            let indices: Vec<u32> = (0..m * k).map(|x| (x * 7 % n) as u32).collect();
            let weights: Vec<f32> = match row_weights {
                false => (0..m * k).map(|x| if x % 4 == 3 { 0.0 } else { 0.25 }).collect(),
                true => (0..m).map(|i| if i == 3 { 0.0 } else { 0.2 + (i % 3) as f32 }).collect(),
            };
            let p = EdgeProblem {
                query_terms: &qa,
                support_terms: &sb,
                projected: &pp,
                w1: &w1,
                b1: &b1,
                indices: &indices,
                weights: &weights,
                row_weights,
                activation: act,
                m,
                n,
                k,
                h,
                o,
            };
            let (fast, slow) = (edge_forward(&p), naive(&p));
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "{a} vs {b} (o = {o}, h = {h}, row weights {row_weights})");
            }
        }
    }

    #[test]
    fn forward_matches_when_slots_share_dead_or_live_units_and_rows_span_blocks() {
        // Every third hidden unit is dead for every slot (a very negative A column), every third
        // live for every slot (a very positive one: flipped, on CPUs with AVX2 but not AVX-512), the others
        // mixed; k = 21 gives blocks inside one row and blocks across rows, k = 20 and 50 the
        // AVX-512 blocks of 10 slots (o = 32). Per-slot weights pad some slots (so blocks of 10
        // span rows too); one weight per row (one row of weight 0) gives blocks of 10 that tile
        // every row, as in a KNN table.
        let shapes = [(32, 32), (16, 48), (64, 16), (32, 48)];
        let cases = shapes.iter().flat_map(|shape| [21, 20, 50].into_iter().flat_map(move |k| [(shape, k, false), (shape, k, true)]));
        for (&(o, h), k, row_weights) in cases {
            let (m, n) = (40, 60);
            let mut qa = values(m * h, 11);
            for (x, v) in qa.iter_mut().enumerate() {
                match x % h % 3 {
                    0 => *v -= 5.0,
                    1 => *v += 5.0,
                    _ => {}
                }
            }
            let (sb, pp, w1, b1) = (values(n * h, 12), values(n * o, 13), values(h * o, 14), values(o, 15));
            let indices: Vec<u32> = (0..m * k).map(|x| (x * 13 % n) as u32).collect();
            let weights: Vec<f32> = match row_weights {
                false => (0..m * k).map(|x| if x % 17 == 5 { 0.0 } else { 0.5 + (x % 3) as f32 }).collect(),
                true => (0..m).map(|i| if i == 7 { 0.0 } else { 0.02 * (1 + i % 3) as f32 }).collect(),
            };
            let p = EdgeProblem {
                query_terms: &qa,
                support_terms: &sb,
                projected: &pp,
                w1: &w1,
                b1: &b1,
                indices: &indices,
                weights: &weights,
                row_weights,
                activation: EdgeActivation::Relu,
                m,
                n,
                k,
                h,
                o,
            };
            // The units live everywhere are flipped, the dead ones not (the mixed ones as the
            // sample finds them).
            let units = |rest: usize| (0..h).filter(|t| t % 3 == rest).fold(0u64, |mask, t| mask | 1 << t);
            let flip = FlippedUnits::choose(&p, false).expect("units live in every slot");
            assert_eq!((flip.mask() & units(1), flip.mask() & units(0)), (units(1), 0));
            let slow = naive(&p);
            let mut results = vec![("dispatched", edge_forward(&p))];
            // The paired AVX2 kernel with and without the flipped units, whatever this CPU's
            // dispatch picks.
            #[cfg(target_arch = "x86_64")]
            if avx2_cpu() && o <= 32 {
                for (what, flip) in [("paired", None), ("paired, flipped units", Some(&flip))] {
                    let mut out = vec![0.0; m * o];
                    // SAFETY: the CPU has AVX2 and FMA; p passed its checks in edge_forward.
                    let done = unsafe {
                        match o {
                            16 => crate::nn::fused::edge_simd::forward_paired::<2>(&p, flip, 0, &mut out),
                            _ => crate::nn::fused::edge_simd::forward_paired::<4>(&p, flip, 0, &mut out),
                        }
                    };
                    assert!(done);
                    results.push((what, out));
                }
            }
            for (what, fast) in results {
                for (a, b) in fast.iter().zip(&slow) {
                    assert!(
                        (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                        "{what}: {a} vs {b} (o = {o}, h = {h}, k = {k}, row weights {row_weights})"
                    );
                }
            }
        }
    }

    #[test]
    fn simd_backward_matches_the_scalar_backward() {
        // Hidden widths with a specialised pre-activation product (8, 16, 32, 64) and one
        // without (9); odd k leaves a block of one slot; some slots padded.
        let cases = [
            (32, 32, EdgeActivation::Relu),
            (32, 32, EdgeActivation::Tanh),
            (32, 16, EdgeActivation::Relu),
            (16, 8, EdgeActivation::Relu),
            (8, 16, EdgeActivation::Tanh),
            (64, 64, EdgeActivation::Relu),
            (32, 64, EdgeActivation::Relu),
            (32, 9, EdgeActivation::Relu),
        ];
        for &(o, h, act) in &cases {
            let (m, n, k) = (45, 30, 7);
            let (qa, sb, pp, w1, b1) = (values(m * h, 21), values(n * h, 22), values(n * o, 23), values(h * o, 24), values(o, 25));
            let indices: Vec<u32> = (0..m * k).map(|x| (x * 11 % n) as u32).collect();
            let weights: Vec<f32> = (0..m * k).map(|x| if x % 5 == 2 { 0.0 } else { 0.25 + (x % 4) as f32 }).collect();
            let grad = values(m * o, 26);
            let p = EdgeProblem {
                query_terms: &qa,
                support_terms: &sb,
                projected: &pp,
                w1: &w1,
                b1: &b1,
                indices: &indices,
                weights: &weights,
                row_weights: false,
                activation: act,
                m,
                n,
                k,
                h,
                o,
            };
            let fast = edge_backward(&p, &grad);
            let mut d_query = vec![0.0; m * h];
            let mut slow = Partial::zeros(n, h, o);
            backward_rows::<0>(&p, &grad, 0, &mut d_query, &mut slow);
            let pairs = [
                ("query terms", &fast.query_terms, &d_query),
                ("support terms", &fast.support_terms, &slow.d_support),
                ("projected", &fast.projected, &slow.d_projected),
                ("w1", &fast.w1, &slow.d_w1),
                ("b1", &fast.b1, &slow.d_b1),
            ];
            for (what, fast, slow) in pairs {
                assert_eq!(fast.len(), slow.len());
                for (a, b) in fast.iter().zip(slow.iter()) {
                    assert!((a - b).abs() <= 1e-3 * (1.0 + b.abs()), "{what}: {a} vs {b} (o = {o}, h = {h}, {act:?})");
                }
            }
        }
    }
}

#[cfg(test)]
mod timing {
    use super::*;

    /// This thread's CPU time in nanoseconds (Linux; NaN elsewhere).
    fn thread_cpu_ns() -> f64 {
        let stat = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap_or_default();
        stat.split_whitespace().next().and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN)
    }

    /// `cargo test --lib edge_kernel_timing -- --ignored --nocapture`: nanoseconds per edge of
    /// the forward (best of 5; on one thread, in CPU time, and on the pool, in wall time) and
    /// backward kernels, with support rows in cache (small `n`), local (each point's neighbours
    /// within 256 rows of it, as in Morton order) or random.
    #[test]
    #[ignore]
    fn edge_kernel_timing() {
        for &(n, local) in &[(1000usize, false), (124_668, true), (124_668, false)] {
            let (m, k, h, o) = (100_000, 50, 32, 32);
            let val = |len: usize, seed: u64| -> Vec<f32> {
                let mut rng = crate::rng::SplitMix64::new(seed);
                rng.uniform_vec(len, -1.0, 1.0)
            };
            let (qa, sb, pp, w1, b1) = (val(m * h, 1), val(n * h, 2), val(n * o, 3), val(h * o, 4), val(o, 5));
            let mut rng = crate::rng::SplitMix64::new(9);
            let indices: Vec<u32> =
                (0..m * k).map(|e| if local { ((e / k * n / m + rng.below(256)) % n) as u32 } else { rng.below(n) as u32 }).collect();
            let weights = vec![1.0f32; m];
            let p = EdgeProblem {
                query_terms: &qa,
                support_terms: &sb,
                projected: &pp,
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
            let mut one = vec![0.0f32; m * o];
            let mut cpu = f64::INFINITY;
            for _ in 0..5 {
                let start = thread_cpu_ns();
                dispatch_forward(&p, None, 0, &mut one);
                cpu = cpu.min((thread_cpu_ns() - start) / (m * k) as f64);
            }
            let mut fwd = f64::INFINITY;
            let mut out = vec![];
            for _ in 0..5 {
                let t = std::time::Instant::now();
                out = edge_forward(&p);
                fwd = fwd.min(t.elapsed().as_secs_f64() * 1e9 / (m * k) as f64);
            }
            let t = std::time::Instant::now();
            let g = edge_backward(&p, &out);
            let bwd = t.elapsed().as_secs_f64() * 1e9 / (m * k) as f64;
            let threads = rayon::current_num_threads();
            eprintln!(
                "n = {n}, local {local}: forward {cpu:.1} CPU ns/edge on one thread, {fwd:.1} ns/edge on {threads} threads; \
                 backward {bwd:.1} ns/edge {}",
                g.b1[0]
            );
        }
    }
}
