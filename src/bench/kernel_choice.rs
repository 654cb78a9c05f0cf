//! `--kernel NAME` on the measurements that run the fused convolution: force one host kernel for
//! the run, check afterwards that only it ran, and say in the JSON line what did.

use serde_json::Value;

use crate::device::DeviceChoice;
use crate::error::{PccnError, Result};
use crate::nn::{HostKernel, force_host_kernel, kernel_trace, reset_kernel_trace};

/// Runs `body` with `kernel` chosen (waiting while another run holds the choice) and adds `"kernel"` (what
/// was asked for) and `"kernels_ran"` (the trace) to the object it returns. `layers` lists each
/// fused layer's `(outputs, hidden units, tanh)`, checked against the kernel first.
///
/// # Errors
/// A kernel on a device without host kernels (wgpu, cuda), one the CPU lacks, one that does not
/// run one of `layers`, or a run in which another kernel ran (a fall-back is never silent).
pub(crate) fn run_with_kernel(
    kernel: HostKernel,
    device: DeviceChoice,
    layers: &[(usize, usize, bool)],
    body: impl FnOnce() -> Result<Value>,
) -> Result<Value> {
    if kernel != HostKernel::Auto {
        if !device.backend.is_host() {
            return Err(PccnError::Unsupported(format!(
                "--kernel {kernel} names a host kernel; on {device} the fused convolution runs the CubeCL kernels (leave --kernel auto)"
            )));
        }
        for &(o, h, tanh) in layers {
            kernel.check_fits(o, h, tanh).map_err(PccnError::Unsupported)?;
        }
    }
    // Held for the whole run, `auto` too: the choice and the trace are the process's, so two
    // measurements in one process (tests) take turns.
    let forced = force_host_kernel(kernel).map_err(PccnError::Unsupported)?;
    reset_kernel_trace();
    let mut line = body()?;
    let trace = kernel_trace();
    drop(forced);
    trace.check_forced(kernel).map_err(PccnError::Unsupported)?;
    if let Value::Object(fields) = &mut line {
        fields.insert("kernel".into(), Value::from(kernel.name()));
        fields.insert("kernels_ran".into(), trace.to_json());
    }
    Ok(line)
}
