//! Worker threads. The U per-UAV agent updates of a slot are independent, so they run in
//! parallel on a rayon pool while each matmul inside runs on one thread: at batch 128 and
//! 256-wide layers a single matmul gains little from a second thread, two agents do.

use std::sync::OnceLock;

static THREADS: OnceLock<usize> = OnceLock::new();

/// A `--threads` above this many per available core is refused: beyond a few per core the
/// extra threads only add scheduling (1024 on 2 cores take seconds to start a tiny run).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The cores this process may run on (1 where unknown).
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The largest `--threads` accepted: [`MAX_THREADS_PER_CORE`] × [`available_cores`].
pub fn max_threads() -> usize {
    MAX_THREADS_PER_CORE.saturating_mul(available_cores())
}

/// Checks a `--threads` value: at least 1 and at most [`max_threads`].
pub fn check_threads(threads: Option<usize>) -> Result<(), String> {
    match threads {
        Some(0) => Err("--threads must be at least 1".to_string()),
        Some(t) if t > max_threads() => Err(format!(
            "--threads {t}: at most {} ({MAX_THREADS_PER_CORE} × the {} available cores)",
            max_threads(),
            available_cores()
        )),
        _ => Ok(()),
    }
}

/// Builds the global pool with `threads` workers (default: every core), makes candle's
/// matmuls single-threaded and tunes `gemm` for these sizes
/// ([`crate::agents::fused::tune_gemm`]). Call once, before any training; later calls
/// return the count chosen first.
pub fn init(threads: Option<usize>) -> usize {
    *THREADS.get_or_init(|| {
        let n = threads.unwrap_or_else(available_cores).max(1);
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
