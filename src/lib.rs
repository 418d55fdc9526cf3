//! mahdrl: simulator and two-tier DRL trainer for multi-UAV wireless powered
//! communication networks (MAHDRL, IEEE TMC 2024). `MODEL.md` is the contract.

pub mod agents;
pub mod cli;
pub mod config;
pub mod env;
pub mod output;
pub mod schemes;
