//! Worker threads. The U per-UAV agent updates of a slot are independent, so they run in
//! parallel on a rayon pool while each matmul inside runs on one thread: at batch 128 and
//! 256-wide layers a single matmul gains little from a second thread, two agents do.

use std::sync::OnceLock;

static THREADS: OnceLock<usize> = OnceLock::new();

/// Builds the global pool with `threads` workers (default: every core) and makes candle's
/// matmuls single-threaded. Call once, before any training; later calls return the count
/// chosen first.
pub fn init(threads: Option<usize>) -> usize {
    *THREADS.get_or_init(|| {
        let n = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1);
        // An already-built global pool (e.g. in a test binary) keeps its size.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
        keep_freed_pages();
        // candle reads RAYON_NUM_THREADS at every matmul to choose its parallelism.
        // SAFETY-free in edition 2021; done once before any worker touches candle.
        std::env::set_var("RAYON_NUM_THREADS", "1");
        n
    })
}

/// mimalloc's `purge_delay` option (index 15 of `mi_option_t` in both its v2 and v3
/// headers): −1 never returns freed pages to the OS. gemm allocates its packing buffers on
/// every larger product; with purging, each of those pages is faulted in and cleared again
/// (≈ 7 % of a training slot).
fn keep_freed_pages() {
    const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;
    // SAFETY: sets a plain integer option; mimalloc reads it when it next considers purging.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) };
}
