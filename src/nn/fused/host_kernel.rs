//! Which host (CPU) kernel runs the fused convolution, chosen for the whole process, and a
//! trace of the kernels that did run, so that a dump or a timing can say what produced it.
//!
//! [`HostKernel::Auto`] is the normal choice (the fastest kernel the CPU and the layer's shape
//! allow; `PCCN_NO_AVX512=1` and `PCCN_NO_FLIPPED_UNITS=1` still narrow it). Any other value
//! forces one forward kernel: [`force_host_kernel`] refuses a kernel the CPU lacks, and
//! [`HostKernel::check_fits`] says whether a layer's shape is one the kernel runs. A forced
//! kernel that cannot run a call falls back to the automatic order, and the trace shows it;
//! callers that force one compare the trace with what they asked for.
//!
//! The backward pass has two kernels (AVX2 and scalar) and the host row products two (AVX2 and
//! plain loops): [`HostKernel::Scalar`] forces the scalar ones too, every other choice leaves
//! them automatic.

use std::sync::atomic::{AtomicU8, AtomicU32, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};

/// A host implementation of the fused convolution's forward pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, clap::ValueEnum)]
pub enum HostKernel {
    /// The fastest kernel that the CPU and the layer allow (what training and inference run).
    #[default]
    Auto,
    /// AVX-512F, neighbour slots in register blocks of 8 or 10 (`o` = 16, 32 or 64).
    Avx512,
    /// AVX2 + FMA, two slots at a time, the hidden units live in most slots evaluated through
    /// `relu(z) = z + relu(-z)` (ReLU, `h <= 64`, `o` = 8, 16 or 32).
    Avx2PairedFlipped,
    /// AVX2 + FMA, two slots at a time, every unit evaluated directly (as above otherwise).
    Avx2Paired,
    /// AVX2 + FMA, one slot at a time (`o` = 8, 16, 32 or 64; ReLU or tanh).
    Avx2,
    /// Portable loops, any shape; also forces the scalar backward and row products.
    Scalar,
}

/// Every forced choice, in the order the automatic choice tries them.
pub const FORCED_HOST_KERNELS: [HostKernel; 5] =
    [HostKernel::Avx512, HostKernel::Avx2PairedFlipped, HostKernel::Avx2Paired, HostKernel::Avx2, HostKernel::Scalar];

impl HostKernel {
    /// The name `--kernel` takes and a dump records.
    pub fn name(self) -> &'static str {
        match self {
            HostKernel::Auto => "auto",
            HostKernel::Avx512 => "avx512",
            HostKernel::Avx2PairedFlipped => "avx2-paired-flipped",
            HostKernel::Avx2Paired => "avx2-paired",
            HostKernel::Avx2 => "avx2",
            HostKernel::Scalar => "scalar",
        }
    }

    /// The CPU features this kernel needs, or `None` when this CPU has them.
    pub fn missing_cpu_features(self) -> Option<&'static str> {
        match self {
            HostKernel::Auto | HostKernel::Scalar => None,
            HostKernel::Avx512 => (!avx512_cpu()).then_some("AVX-512F"),
            HostKernel::Avx2PairedFlipped | HostKernel::Avx2Paired | HostKernel::Avx2 => (!avx2_cpu()).then_some("AVX2 and FMA"),
        }
    }

    /// Whether this kernel runs a layer with `o` outputs, `h` hidden kernel units and the given
    /// activation (`tanh` or ReLU); the message says which shapes it runs.
    pub fn check_fits(self, o: usize, h: usize, tanh: bool) -> Result<(), String> {
        let fits = match self {
            HostKernel::Auto | HostKernel::Scalar => true,
            HostKernel::Avx512 => matches!(o, 16 | 32 | 64),
            HostKernel::Avx2PairedFlipped | HostKernel::Avx2Paired => !tanh && h <= 64 && matches!(o, 8 | 16 | 32),
            HostKernel::Avx2 => matches!(o, 8 | 16 | 32 | 64),
        };
        let runs = match self {
            HostKernel::Auto | HostKernel::Scalar => "any layer",
            HostKernel::Avx512 => "layers of 16, 32 or 64 outputs",
            HostKernel::Avx2PairedFlipped | HostKernel::Avx2Paired => {
                "ReLU kernel MLPs of at most 64 hidden units with 8, 16 or 32 outputs"
            }
            HostKernel::Avx2 => "layers of 8, 16, 32 or 64 outputs",
        };
        let activation = if tanh { "tanh" } else { "ReLU" };
        fits.then_some(())
            .ok_or_else(|| format!("the {} kernel runs {runs}, not one of {o} outputs with {h} hidden {activation} units", self.name()))
    }

    fn code(self) -> u8 {
        match self {
            HostKernel::Auto => 0,
            HostKernel::Avx512 => 1,
            HostKernel::Avx2PairedFlipped => 2,
            HostKernel::Avx2Paired => 3,
            HostKernel::Avx2 => 4,
            HostKernel::Scalar => 5,
        }
    }

    fn from_code(code: u8) -> Self {
        [HostKernel::Auto, HostKernel::Avx512, HostKernel::Avx2PairedFlipped, HostKernel::Avx2Paired, HostKernel::Avx2, HostKernel::Scalar]
            [code as usize]
    }

    fn bit(self) -> u32 {
        1 << self.code()
    }
}

impl std::fmt::Display for HostKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Whether this CPU can run the AVX-512 kernels (`edge_avx512.rs`).
pub(super) fn avx512_cpu() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Whether this CPU can run the AVX2 + FMA kernels (`edge_simd.rs`).
pub(super) fn avx2_cpu() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

static SELECTED: AtomicU8 = AtomicU8::new(0);
static FORCING: Mutex<()> = Mutex::new(());

/// The kernel chosen for this process ([`HostKernel::Auto`] unless a [`ForcedKernel`] is alive).
pub fn selected_host_kernel() -> HostKernel {
    HostKernel::from_code(SELECTED.load(Ordering::Relaxed))
}

/// While alive, every fused convolution of this process runs the chosen kernel (where it fits
/// the call; [`HostKernel::Auto`] may be chosen too, to hold the choice and the trace for a
/// measurement). Dropping it restores [`HostKernel::Auto`]. Two of them never live at once: the
/// second waits for the first.
pub struct ForcedKernel {
    _exclusive: MutexGuard<'static, ()>,
}

impl Drop for ForcedKernel {
    fn drop(&mut self) {
        SELECTED.store(HostKernel::Auto.code(), Ordering::Relaxed);
    }
}

/// Forces `kernel` for this process until the guard is dropped (waiting while another guard is
/// alive); clears the kernel trace.
///
/// # Errors
/// When the CPU lacks the kernel's instructions (the message names them).
pub fn force_host_kernel(kernel: HostKernel) -> Result<ForcedKernel, String> {
    if let Some(missing) = kernel.missing_cpu_features() {
        return Err(format!("the {} kernel needs {missing}, which this CPU does not have", kernel.name()));
    }
    let exclusive = FORCING.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    SELECTED.store(kernel.code(), Ordering::Relaxed);
    reset_kernel_trace();
    Ok(ForcedKernel { _exclusive: exclusive })
}

// ---- The trace: which kernels ran since the last reset.

static FORWARD_RAN: AtomicU32 = AtomicU32::new(0);
static BACKWARD_RAN: AtomicU32 = AtomicU32::new(0);
static ROWS_RAN: AtomicU32 = AtomicU32::new(0);
static MOST_FLIPPED: AtomicUsize = AtomicUsize::new(0);

/// The host kernels that ran since [`reset_kernel_trace`], each list in [`FORCED_HOST_KERNELS`]
/// order (empty where nothing ran on the host, e.g. on wgpu).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KernelTrace {
    /// Forward kernels of the fused convolution.
    pub forward: Vec<HostKernel>,
    /// Backward kernels ([`HostKernel::Avx2`] or [`HostKernel::Scalar`]).
    pub backward: Vec<HostKernel>,
    /// Kernels of the host row products `y W0`, `x W0`, `f W` on flex (AVX2 or scalar).
    pub row_products: Vec<HostKernel>,
    /// The most hidden units that one forward call evaluated through their complement.
    pub most_flipped_units: usize,
}

impl KernelTrace {
    /// Names, for a JSON record.
    pub fn to_json(&self) -> serde_json::Value {
        let names = |kernels: &[HostKernel]| kernels.iter().map(|k| k.name()).collect::<Vec<_>>();
        serde_json::json!({
            "forward": names(&self.forward),
            "backward": names(&self.backward),
            "row_products": names(&self.row_products),
            "most_flipped_units": self.most_flipped_units,
        })
    }

    /// `Ok` when only `wanted` ran forward (and, for [`HostKernel::Scalar`], only scalar code
    /// ran at all); otherwise a message saying what ran instead.
    pub fn check_forced(&self, wanted: HostKernel) -> Result<(), String> {
        if wanted == HostKernel::Auto {
            return Ok(());
        }
        let only = |ran: &[HostKernel]| ran.iter().all(|&k| k == wanted);
        let scalar_ok = wanted != HostKernel::Scalar || (only(&self.backward) && only(&self.row_products));
        if only(&self.forward) && !self.forward.is_empty() && scalar_ok {
            return Ok(());
        }
        Err(format!("asked for the {} kernel, but the host ran {}", wanted.name(), self.to_json()))
    }
}

/// Clears the trace.
pub fn reset_kernel_trace() {
    for ran in [&FORWARD_RAN, &BACKWARD_RAN, &ROWS_RAN] {
        ran.store(0, Ordering::Relaxed);
    }
    MOST_FLIPPED.store(0, Ordering::Relaxed);
}

/// The kernels that ran since the last reset.
pub fn kernel_trace() -> KernelTrace {
    let list = |ran: &AtomicU32| {
        let bits = ran.load(Ordering::Relaxed);
        FORCED_HOST_KERNELS.iter().copied().filter(|k| bits & k.bit() != 0).collect()
    };
    KernelTrace {
        forward: list(&FORWARD_RAN),
        backward: list(&BACKWARD_RAN),
        row_products: list(&ROWS_RAN),
        most_flipped_units: MOST_FLIPPED.load(Ordering::Relaxed),
    }
}

pub(super) fn note_forward(kernel: HostKernel) {
    FORWARD_RAN.fetch_or(kernel.bit(), Ordering::Relaxed);
}

pub(super) fn note_backward(kernel: HostKernel) {
    BACKWARD_RAN.fetch_or(kernel.bit(), Ordering::Relaxed);
}

pub(super) fn note_row_products(kernel: HostKernel) {
    ROWS_RAN.fetch_or(kernel.bit(), Ordering::Relaxed);
}

pub(super) fn note_flipped_units(units: usize) {
    MOST_FLIPPED.fetch_max(units, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_the_value_enum() {
        use clap::ValueEnum;
        for kernel in HostKernel::value_variants() {
            assert_eq!(HostKernel::from_str(kernel.name(), false), Ok(*kernel));
            assert_eq!(HostKernel::from_code(kernel.code()), *kernel);
        }
    }

    #[test]
    fn shapes_outside_a_kernel_are_named() {
        assert!(HostKernel::Avx512.check_fits(32, 32, false).is_ok());
        let err = HostKernel::Avx512.check_fits(8, 32, false).unwrap_err();
        assert!(err.contains("avx512") && err.contains("8 outputs"), "{err}");
        assert!(HostKernel::Avx2Paired.check_fits(32, 32, true).is_err());
        assert!(HostKernel::Avx2Paired.check_fits(32, 65, false).is_err());
        assert!(HostKernel::Avx2.check_fits(64, 100, true).is_ok());
        assert!(HostKernel::Scalar.check_fits(7, 3, true).is_ok());
    }

    #[test]
    fn a_trace_names_what_ran_instead() {
        let trace = KernelTrace {
            forward: vec![HostKernel::Avx2Paired],
            backward: vec![HostKernel::Avx2],
            row_products: vec![HostKernel::Avx2],
            most_flipped_units: 0,
        };
        assert!(trace.check_forced(HostKernel::Avx2Paired).is_ok());
        assert!(trace.check_forced(HostKernel::Auto).is_ok());
        let err = trace.check_forced(HostKernel::Avx2PairedFlipped).unwrap_err();
        assert!(err.contains("avx2-paired-flipped") && err.contains("\"avx2-paired\""), "{err}");
        assert!(trace.check_forced(HostKernel::Scalar).is_err());
    }
}
