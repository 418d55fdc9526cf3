//! mahdrl: simulator and two-tier DRL trainer for multi-UAV wireless powered
//! communication networks (MAHDRL, IEEE TMC 2024). `MODEL.md` is the contract.

pub mod agents;
pub mod cli;
pub mod config;
pub mod env;
pub mod memory;
pub mod output;
pub mod parallel;
pub mod plot;
pub mod schemes;
pub mod stats;
pub mod sweep;
pub mod train;

/// Every binary, test and benchmark linking the crate allocates through mimalloc: candle
/// allocates a fresh buffer per tensor op, and with glibc those 128 KiB buffers are mmap'd
/// and unmapped on every op.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
