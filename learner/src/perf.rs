//! Process-level performance settings.
//!
//! libtorch's CPU allocator calls `malloc` for every tensor and never caches. With glibc's
//! defaults every buffer above the mmap threshold (≤ 32 MiB) is a fresh `mmap`, so each
//! mini-batch's activations (24 576 × 512 floats = 50 MB per layer) are page-faulted and zeroed
//! by the kernel again, and freed with `munmap`. On the 2-core benchmark machine this costs about
//! a quarter of the PPO update. [`tune_malloc`] keeps freed memory in the heap instead, so later
//! tensors reuse already-mapped pages.
//!
//! The cost is that the process does not hand freed memory back to the OS, which is what a
//! long-running learner wants anyway (its working set is the same every iteration).

/// Disables glibc's mmap path for large allocations and raises the trim threshold.
/// Process-global; a no-op on other platforms. Returns whether the settings were applied.
pub fn tune_malloc() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // From glibc's <malloc.h>.
        const M_TRIM_THRESHOLD: std::os::raw::c_int = -1;
        const M_MMAP_MAX: std::os::raw::c_int = -4;
        extern "C" {
            fn mallopt(
                param: std::os::raw::c_int,
                value: std::os::raw::c_int,
            ) -> std::os::raw::c_int;
        }
        // SAFETY: mallopt only changes allocator tunables; it is thread-safe in glibc.
        unsafe { mallopt(M_MMAP_MAX, 0) == 1 && mallopt(M_TRIM_THRESHOLD, i32::MAX) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}
