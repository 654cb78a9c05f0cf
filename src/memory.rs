//! The process's own memory: its peak, for reports and the tests that check memory does not
//! grow with the dataset, and how the allocator keeps freed memory.

/// Peak resident set size of this process in bytes (Linux `VmHWM`), `None` where the kernel
/// does not report it.
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kilobytes: u64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kilobytes * 1024)
}

/// Asks glibc's allocator to keep freed memory for reuse instead of handing it back to the
/// kernel: no block gets its own mapping (glibc maps blocks of 32 MiB and more on their own and
/// unmaps them when freed), the heap is never trimmed, and there is one arena per core
/// rather than glibc's eight.
///
/// Every tensor op allocates its output; handed back, each new output's pages fault in again on
/// first touch, which on the 2-core VM of BENCHMARKS.md cost about as much as the layer's
/// products themselves (a 16,384 x 32 layer's forward pass took 22-36 ms with glibc's defaults,
/// 12-24 ms with these settings). A cloud of 2 M points makes every `[n, 32]` output 256 MB,
/// beyond the largest mmap threshold glibc accepts (32 MiB): mapped afresh for each product, the
/// 8-layer network's forward pass took twice as long (BENCHMARKS.md, "Large clouds (issue 33)"),
/// so mappings are turned off altogether (`M_MMAP_MAX` = 0) and large blocks come
/// from the heap and return to it.
/// Freed blocks stay in the arena of the thread that freed them,
/// so with many arenas the kept memory adds up: the training step peaked at 163-164 MB with
/// glibc's arena count, 148-157 MB with one per core (145-150 MB with no kept memory), and one
/// arena for every thread (140 MB) made the peak of `tests/dataset_scale.rs` grow with the
/// number of scans (55 -> 64 MB); that test peaked at 89-91 MB with glibc's count and at
/// 64-67 MB with one per core, for 40 and for 400 scans alike.
/// The binaries call this first; a no-op off glibc, or when `PCCN_MALLOC_DEFAULTS` is set (to
/// compare); `PCCN_MALLOC_MMAP` set keeps the rest but lets glibc map large blocks as before.
pub fn retain_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("PCCN_MALLOC_DEFAULTS").is_none() {
        /// The largest mmap threshold glibc accepts on 64-bit targets (its DEFAULT_MMAP_THRESHOLD_MAX).
        const MMAP_THRESHOLD: libc::c_int = 32 << 20;
        // -1: never trim the heap (every freed page stays for reuse; the peak is the same).
        const TRIM_THRESHOLD: libc::c_int = -1;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let arenas = libc::c_int::try_from(cores).unwrap_or(libc::c_int::MAX);
        let map_large_blocks = std::env::var_os("PCCN_MALLOC_MMAP").is_some();
        // SAFETY: mallopt only changes allocator parameters; called before other threads start.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
            libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD);
            libc::mallopt(libc::M_ARENA_MAX, arenas);
            if !map_large_blocks {
                libc::mallopt(libc::M_MMAP_MAX, 0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_peak_covers_a_large_allocation() {
        let Some(before) = super::peak_resident_bytes() else { return };
        let block = vec![1u8; 64 << 20];
        std::hint::black_box(&block);
        let after = super::peak_resident_bytes().unwrap();
        assert!(after >= before && after >= 64 << 20, "{before} -> {after}");
    }
}
