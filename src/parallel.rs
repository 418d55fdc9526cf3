//! Worker threads. The U per-UAV agent updates of a slot are independent, so they run in
//! parallel on a rayon pool while each matmul inside runs on one thread: at batch 128 and
//! 256-wide layers a single matmul gains little from a second thread, two agents do.

use std::sync::OnceLock;

static THREADS: OnceLock<usize> = OnceLock::new();

/// Builds the global pool with `threads` workers (default: every core), makes candle's
/// matmuls single-threaded and tunes `gemm` for these sizes
/// ([`crate::agents::fused::tune_gemm`]). Call once, before any training; later calls
/// return the count chosen first.
pub fn init(threads: Option<usize>) -> usize {
    *THREADS.get_or_init(|| {
        let n = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1);
        // An already-built global pool (e.g. in a test binary) keeps its size.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
        // candle reads RAYON_NUM_THREADS at every matmul to choose its parallelism; set once,
        // before any worker runs a matmul.
        std::env::set_var("RAYON_NUM_THREADS", "1");
        crate::agents::fused::tune_gemm();
        n
    })
}
