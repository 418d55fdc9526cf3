//! Wireless-node rules: double-threshold type, HoE and battery updates (MODEL.md §4, §8).

/// Node type at the start of slot t (`equ: wireless node flag update`): `B ≥ B_I → I-node`,
/// `B ≤ B_E → E-node`, otherwise keep `F[t−1]`. Returns `true` for an I-node.
pub fn next_type(battery_j: f64, prev_is_inode: bool, b_e_j: f64, b_i_j: f64) -> bool {
    if battery_j >= b_i_j {
        true
    } else if battery_j <= b_e_j {
        false
    } else {
        prev_is_inode
    }
}

/// Hungry level of energy `H_w[t]` (`equ: wireless node HoE update`): 0 for an I-node; for an
/// E-node `H[t−1] + 1` if `E_har[t−1] < E_exp`, else `max(H[t−1] − 1, 1)`.
pub fn next_hoe(prev_hoe: u32, is_inode: bool, prev_harvested_j: f64, expected_j: f64) -> u32 {
    if is_inode {
        0
    } else if prev_harvested_j < expected_j {
        prev_hoe + 1
    } else {
        prev_hoe.saturating_sub(1).max(1)
    }
}

/// E-node battery (`equ: E-node battery update`): `min(B_max, B + E_har)`.
pub fn enode_battery(battery_j: f64, harvested_j: f64, battery_max_j: f64) -> f64 {
    (battery_j + harvested_j).min(battery_max_j)
}

/// I-node battery (`equ: I-node battery update`): `max(B − n·P_W·τ_tx, 0)`.
pub fn inode_battery(battery_j: f64, transmissions: u32, tx_energy_j: f64) -> f64 {
    (battery_j - transmissions as f64 * tx_energy_j).max(0.0)
}
