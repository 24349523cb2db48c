//! Keeping freed tensor memory in the process.
//!
//! libtorch's CPU allocator takes every buffer from malloc, and glibc serves buffers above its
//! mmap threshold (128 KiB to 32 MiB, adaptive) with fresh `mmap`s that are returned to the kernel
//! on free. A rollout allocates and frees buffers of a few MiB per layer and step, so each step
//! pays page faults and zeroing of new pages: on this project's 2-core machine the 40 x 20
//! benchmark rollout spent as much time in the kernel (28 s) as in user code (30 s). Raising the
//! threshold and the trim threshold keeps freed blocks on malloc's heap for reuse: the same
//! rollout then spent 0.7 s in the kernel and ran 2x faster, at the price of a resident set that
//! stays at its peak (1.8 instead of 0.7 GB there). `cargo bench -p robopack_model --bench
//! dynamics -- --scene ours --quick` and the same with `--system-malloc` measure it.

/// Makes glibc malloc keep freed memory up to 1 GiB per block (no mmap per large buffer, no trim).
/// Call once at start-up, before the first tensor. Returns whether the settings were taken; on
/// other C libraries it does nothing and returns false.
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes allocator parameters; any value is valid to pass.
        unsafe {
            let mmap = libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
            let trim = libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
            let pad = libc::mallopt(libc::M_TOP_PAD, 64 << 20);
            mmap == 1 && trim == 1 && pad == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}
