//! The heap of a process that plans in real time: memory a re-plan frees is
//! kept for the next one instead of being handed back to the kernel.
//!
//! A re-plan allocates and frees a few megabytes (its QPs' matrices, the
//! sparse factor of the body plan). By glibc's defaults the top of the heap
//! goes back to the kernel once 128 kB of it is free, and blocks above an
//! adaptive threshold come from fresh mappings, so each re-plan faulted its
//! memory in again, page by page: 33 thousand page faults over 200 re-plans
//! of the trot, about a third of its time (docs/ALGORITHMS.md 10.6). This is
//! the usual set-up of a real-time process on Linux.

/// Keeps freed memory in the heap (it is trimmed only above 512 MiB free)
/// and serves every block under 32 MiB from it. A no-op where the C library
/// is not glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets two of the allocator's tunables; it may be
    // called at any time, and both values are within their ranges.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}
