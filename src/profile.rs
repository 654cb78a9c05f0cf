//! Instrumented timers over the hot path (`perf` is not usable on every machine): wall time and
//! calls per [`Phase`], summed over the whole process. Each timed call costs two clock reads
//! and two atomic adds, nothing when no phase is timed; `pccn-bench` resets the totals before a
//! measurement and reports them beside its own times.
//!
//! ```
//! use pccn::profile::{Phase, phase_totals, reset_phases, timed};
//!
//! reset_phases();
//! let sum = timed(Phase::FusedForwardKernel, || (0..1000u64).sum::<u64>());
//! assert_eq!(sum, 499_500);
//! let totals = phase_totals();
//! assert!(totals.iter().any(|t| t.phase == Phase::FusedForwardKernel && t.calls == 1));
//! ```

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A timed part of the hot path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The fused convolution's float inputs read to host memory (CPU backends).
    FusedInputsToHost,
    /// The fused convolution's neighbour table read to host memory and checked.
    FusedIndicesToHost,
    /// The fused forward kernel itself.
    FusedForwardKernel,
    /// The fused backward kernel itself.
    FusedBackwardKernel,
    /// The fused convolution's results written back into backend tensors.
    FusedUpload,
    /// The host product of many rows with a small matrix (`nn::fused::rows_matmul`).
    RowsMatmul,
}

impl Phase {
    /// Every phase, in the order reports list them.
    pub const ALL: [Phase; 6] = [
        Phase::FusedInputsToHost,
        Phase::FusedIndicesToHost,
        Phase::FusedForwardKernel,
        Phase::FusedBackwardKernel,
        Phase::FusedUpload,
        Phase::RowsMatmul,
    ];

    /// The phase's name in reports (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Phase::FusedInputsToHost => "fused_inputs_to_host",
            Phase::FusedIndicesToHost => "fused_indices_to_host",
            Phase::FusedForwardKernel => "fused_forward_kernel",
            Phase::FusedBackwardKernel => "fused_backward_kernel",
            Phase::FusedUpload => "fused_upload",
            Phase::RowsMatmul => "rows_matmul",
        }
    }

    fn slot(self) -> usize {
        self as usize
    }
}

static NANOS: [AtomicU64; Phase::ALL.len()] = [const { AtomicU64::new(0) }; Phase::ALL.len()];
static CALLS: [AtomicU64; Phase::ALL.len()] = [const { AtomicU64::new(0) }; Phase::ALL.len()];

/// Runs `work`, adding its wall time to `phase`'s total.
#[inline]
pub fn timed<T>(phase: Phase, work: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let result = work();
    let nanos = start.elapsed().as_nanos().min(u64::MAX as u128) as u64;
    NANOS[phase.slot()].fetch_add(nanos, Ordering::Relaxed);
    CALLS[phase.slot()].fetch_add(1, Ordering::Relaxed);
    result
}

/// One phase's totals since the last [`reset_phases`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseTotal {
    /// Which phase.
    pub phase: Phase,
    /// Summed wall time in milliseconds (calls on several threads at once each count).
    pub ms: f64,
    /// Timed calls.
    pub calls: u64,
}

/// The totals of every phase timed at least once since the last [`reset_phases`].
pub fn phase_totals() -> Vec<PhaseTotal> {
    Phase::ALL
        .iter()
        .map(|&phase| PhaseTotal {
            phase,
            ms: NANOS[phase.slot()].load(Ordering::Relaxed) as f64 / 1e6,
            calls: CALLS[phase.slot()].load(Ordering::Relaxed),
        })
        .filter(|total| total.calls > 0)
        .collect()
}

/// Sets every phase's totals back to zero.
pub fn reset_phases() {
    for slot in NANOS.iter().chain(CALLS.iter()) {
        slot.store(0, Ordering::Relaxed);
    }
}

/// The totals as a JSON object `{name: {"ms": .., "calls": ..}}` for `pccn-bench`'s lines.
pub fn phase_totals_json() -> serde_json::Value {
    phase_totals_json_per(1.0)
}

/// As [`phase_totals_json`], each total divided by `repetitions` (times and calls per
/// repetition of a measurement).
pub fn phase_totals_json_per(repetitions: f64) -> serde_json::Value {
    let round = |x: f64| (x * 100.0).round() / 100.0;
    let map = phase_totals()
        .into_iter()
        .map(|t| {
            (
                t.phase.name().to_string(),
                serde_json::json!({ "ms": round(t.ms / repetitions), "calls": round(t.calls as f64 / repetitions) }),
            )
        })
        .collect::<serde_json::Map<_, _>>();
    serde_json::Value::Object(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_order_of_all() {
        for (slot, phase) in Phase::ALL.iter().enumerate() {
            assert_eq!(phase.slot(), slot);
        }
        let names: std::collections::HashSet<_> = Phase::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(names.len(), Phase::ALL.len());
    }

    #[test]
    fn timed_work_is_counted() {
        // Other tests may time phases at the same time: only check what this one adds.
        let before = phase_totals().iter().find(|t| t.phase == Phase::FusedUpload).map_or(0, |t| t.calls);
        let value = timed(Phase::FusedUpload, || {
            std::thread::sleep(std::time::Duration::from_millis(2));
            7
        });
        assert_eq!(value, 7);
        let after = phase_totals().into_iter().find(|t| t.phase == Phase::FusedUpload).unwrap();
        assert!(after.calls > before && after.ms >= 2.0, "{after:?}");
        assert!(phase_totals_json()["fused_upload"]["calls"].as_f64().unwrap() >= 1.0);
    }
}
