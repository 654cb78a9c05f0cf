//! One fused convolution's inputs as borrowed host slices, its gradients, and the kernel MLP's
//! hidden non-linearity: what every host kernel (scalar, AVX2, AVX-512) reads.

/// The kernel MLP's hidden non-linearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeActivation {
    /// `max(0, x)`.
    Relu,
    /// `tanh(x)`.
    Tanh,
}

/// Borrowed inputs of one fused convolution, all row-major f32 (indices already checked).
#[derive(Clone, Copy)]
pub struct EdgeProblem<'a> {
    /// `A = y W0 + b0`, `[m, h]`.
    pub query_terms: &'a [f32],
    /// `B = x W0`, `[n, h]`.
    pub support_terms: &'a [f32],
    /// `P = f W`, `[n, o]`.
    pub projected: &'a [f32],
    /// The kernel's second layer, `[h, o]`.
    pub w1: &'a [f32],
    /// Its bias, `[o]`.
    pub b1: &'a [f32],
    /// Support indices `< n`, `[m, k]`.
    pub indices: &'a [u32],
    /// Per-slot weights `[m, k]`, or per-row weights `[m, 1]` when `row_weights` is set.
    /// A zero weight skips the slot (padding).
    pub weights: &'a [f32],
    /// Whether `weights` holds one weight per row rather than per slot.
    pub row_weights: bool,
    /// Hidden non-linearity.
    pub activation: EdgeActivation,
    /// Output points.
    pub m: usize,
    /// Support points.
    pub n: usize,
    /// Slots per output point.
    pub k: usize,
    /// Hidden width.
    pub h: usize,
    /// Output features.
    pub o: usize,
}

/// Gradients of one fused convolution with respect to its five float inputs.
pub struct EdgeGradients {
    /// `[m, h]`.
    pub query_terms: Vec<f32>,
    /// `[n, h]`.
    pub support_terms: Vec<f32>,
    /// `[n, o]`.
    pub projected: Vec<f32>,
    /// `[h, o]`.
    pub w1: Vec<f32>,
    /// `[o]`.
    pub b1: Vec<f32>,
}

impl EdgeProblem<'_> {
    /// Checks that every slice has the length its shape implies.
    pub fn check(&self) {
        let (m, n, k, h, o) = (self.m, self.n, self.k, self.h, self.o);
        assert_eq!(self.query_terms.len(), m * h, "query terms must be [m = {m}, h = {h}]");
        assert_eq!(self.support_terms.len(), n * h, "support terms must be [n = {n}, h = {h}]");
        assert_eq!(self.projected.len(), n * o, "projected features must be [n = {n}, o = {o}]");
        assert_eq!(self.w1.len(), h * o, "the kernel's second weight must be [h = {h}, o = {o}]");
        assert_eq!(self.b1.len(), o, "the kernel's second bias must be [o = {o}]");
        assert_eq!(self.indices.len(), m * k, "indices must be [m = {m}, k = {k}]");
        let per_row = if self.row_weights { 1 } else { k };
        assert_eq!(self.weights.len(), m * per_row, "weights must be [m = {m}, {per_row}]");
    }

    #[inline(always)]
    pub(super) fn weight(&self, i: usize, s: usize) -> f32 {
        if self.row_weights { self.weights[i] } else { self.weights[i * self.k + s] }
    }
}

/// The hidden non-linearity applied to one value.
#[inline(always)]
pub(super) fn activate(act: EdgeActivation, x: f32) -> f32 {
    match act {
        EdgeActivation::Relu => x.max(0.0),
        EdgeActivation::Tanh => x.tanh(),
    }
}
