//! Status reports and observations (`equ: uav knows battery`, `equ: uav knows data`,
//! MODEL.md §7), with the network-input scaling of §7.

/// Divisors of §7: x/X, y/Y, B_w/B_I, C/C_min, B_u/B_U^max, k/K (F as is).
#[derive(Debug, Clone, Copy)]
pub struct InputScale {
    pub area_m: [f64; 2],
    pub b_i_j: f64,
    pub c_min: f64,
    pub uav_battery_max_j: f64,
    pub subslots: usize,
}

/// Length of the tier-1 observation `o_u^S`: 3W + 3.
pub fn tier1_len(wns: usize) -> usize {
    3 * wns + 3
}

/// Length of the tier-1 observation of a configuration: 3W + 3 plus its `[observe]` extras.
pub fn tier1_len_of(cfg: &crate::config::Config) -> usize {
    tier1_len(cfg.scenario.wns) + cfg.observe.extra_len(cfg.scenario.wns)
}

/// The `[observe]` extras after `o_u^S`, in this order: t/T, then
/// ((x_w − x_u)/X, (y_w − y_u)/Y) for w = 1..W.
#[allow(clippy::too_many_arguments)]
pub fn fill_tier1_extras(
    out: &mut [f32],
    extras: &crate::config::ObserveConfig,
    slot: usize,
    slots: usize,
    uav_xy: [f64; 2],
    wn_xy: &[[f64; 2]],
    area_m: [f64; 2],
) {
    assert_eq!(out.len(), extras.extra_len(wn_xy.len()));
    let mut i = 0;
    if extras.slot_index {
        out[0] = (slot as f64 / slots as f64) as f32;
        i = 1;
    }
    if extras.wn_offsets {
        for (w, p) in wn_xy.iter().enumerate() {
            out[i + 2 * w] = ((p[0] - uav_xy[0]) / area_m[0]) as f32;
            out[i + 2 * w + 1] = ((p[1] - uav_xy[1]) / area_m[1]) as f32;
        }
    }
}

/// Length of the tier-2 observation `o_u^{D,t}[k]`: W + 3.
pub fn tier2_len(wns: usize) -> usize {
    wns + 3
}

/// Updates UAV u's view of every WN from the reports at the start of a slot (`horizontal_m`:
/// u's horizontal distance to each WN at q_u[t]): I-nodes
/// reach every UAV; an E-node reaches u only within `report_range_m` (horizontal);
/// otherwise u keeps its previous values. `full = true` (slot 1) delivers every report.
#[allow(clippy::too_many_arguments)]
pub fn receive_reports(
    horizontal_m: &[f64],
    is_inode: &[bool],
    battery_j: &[f64],
    data_acc: &[f64],
    report_range_m: f64,
    full: bool,
    seen_battery_j: &mut [f64],
    seen_data: &mut [f64],
) {
    for w in 0..horizontal_m.len() {
        let reaches = full || is_inode[w] || horizontal_m[w] <= report_range_m;
        if reaches {
            seen_battery_j[w] = battery_j[w];
            seen_data[w] = data_acc[w];
        }
    }
}

/// `o_u^S = (F_1..F_W, B_1^u..B_W^u, C_1^u..C_W^u, x_u, y_u, B_u)`, scaled.
pub fn fill_tier1(
    out: &mut [f32],
    scale: &InputScale,
    is_inode: &[bool],
    seen_battery_j: &[f64],
    seen_data: &[f64],
    uav_xy: [f64; 2],
    uav_battery_j: f64,
) {
    let w = is_inode.len();
    assert_eq!(out.len(), tier1_len(w));
    for i in 0..w {
        out[i] = if is_inode[i] { 1.0 } else { 0.0 };
        out[w + i] = (seen_battery_j[i] / scale.b_i_j) as f32;
        out[2 * w + i] = (seen_data[i] / scale.c_min) as f32;
    }
    out[3 * w] = (uav_xy[0] / scale.area_m[0]) as f32;
    out[3 * w + 1] = (uav_xy[1] / scale.area_m[1]) as f32;
    out[3 * w + 2] = (uav_battery_j / scale.uav_battery_max_j) as f32;
}

/// `o_u^{D,t}[k] = (x_u, y_u, C_1^u..C_W^u, k)`, scaled; `k` is 1-based.
pub fn fill_tier2(
    out: &mut [f32],
    scale: &InputScale,
    uav_xy: [f64; 2],
    seen_data: &[f64],
    k: usize,
) {
    let w = seen_data.len();
    assert_eq!(out.len(), tier2_len(w));
    out[0] = (uav_xy[0] / scale.area_m[0]) as f32;
    out[1] = (uav_xy[1] / scale.area_m[1]) as f32;
    for i in 0..w {
        out[2 + i] = (seen_data[i] / scale.c_min) as f32;
    }
    out[w + 2] = (k as f64 / scale.subslots as f64) as f32;
}
