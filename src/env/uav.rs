//! UAV motion and energy (MODEL.md §6, `equ: UAV battery update`).

/// Tier-1 action of one UAV for one slot: heading φ (rad, counter-clockwise from +x),
/// speed V (m/s, in `[0, V_max]`) and the binary WET decision Z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tier1Action {
    pub heading: f64,
    pub speed: f64,
    pub wet: bool,
}

impl Tier1Action {
    /// Maps a squashed policy output `a ∈ (−1, 1)³` (MODEL.md §9):
    /// `φ = π(a0 + 1)`, `V = V_max(a1 + 1)/2`, `Z = [a2 > 0]`.
    pub fn from_squashed(a: [f32; 3], v_max: f64) -> Self {
        Self {
            heading: std::f64::consts::PI * (a[0] as f64 + 1.0),
            speed: (v_max * (a[1] as f64 + 1.0) / 2.0).clamp(0.0, v_max),
            wet: a[2] > 0.0,
        }
    }
}

/// `q[t+1] = clip_area(q[t] + V·θ·(cos φ, sin φ))`.
pub fn next_position(q: [f64; 2], action: &Tier1Action, slot_s: f64, area_m: [f64; 2]) -> [f64; 2] {
    let step = action.speed * slot_s;
    [
        (q[0] + step * action.heading.cos()).clamp(0.0, area_m[0]),
        (q[1] + step * action.heading.sin()).clamp(0.0, area_m[1]),
    ]
}

/// Horizontal distance between two points.
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// Whether some pair of UAVs is closer than `d_min` (constraint e).
pub fn any_pair_closer(positions: &[[f64; 2]], d_min: f64) -> bool {
    (0..positions.len())
        .any(|i| (i + 1..positions.len()).any(|j| distance(positions[i], positions[j]) < d_min))
}

/// Whether UAV `u` has another UAV closer than `d_min`.
pub fn too_close(positions: &[[f64; 2]], u: usize, d_min: f64) -> bool {
    positions
        .iter()
        .enumerate()
        .any(|(j, &p)| j != u && distance(positions[u], p) < d_min)
}
