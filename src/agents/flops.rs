//! Useful floating-point work of one update, counted as 2 FLOP per multiply-add of the
//! matmuls that are actually needed (forward passes; weight gradients of trained networks;
//! input gradients only where a later layer or the action needs them). Used to report
//! achieved GFLOP/s in the benchmarks.

/// Σ in·out over the layers of an MLP `input → hidden… → output`.
fn macs(input: usize, hidden: &[usize], output: usize) -> (usize, usize) {
    let mut dims = vec![input];
    dims.extend_from_slice(hidden);
    dims.push(output);
    let all: usize = dims.windows(2).map(|w| w[0] * w[1]).sum();
    let first = dims[0] * dims[1];
    (all, all - first)
}

/// One SAC update (MODEL.md §9): forward of the actor, V, target V and four Q passes;
/// backward of the actor, V, Q1 and Q2 (weights and inner inputs) and of the two frozen Q
/// nets in the actor loss (inner inputs plus the action columns of the first layer).
pub fn sac_update(obs: usize, state: usize, act: usize, hidden: &[usize], batch: usize) -> f64 {
    let (actor, actor_inner) = macs(obs, hidden, 2 * act);
    let (v, v_inner) = macs(state, hidden, 1);
    let (q, q_inner) = macs(state + act, hidden, 1);
    let h0 = hidden.first().copied().unwrap_or(1);
    let forward = actor + 2 * v + 4 * q;
    let backward =
        (actor + actor_inner) + (v + v_inner) + 2 * (q + q_inner) + 2 * (q_inner + act * h0);
    2.0 * batch as f64 * (forward + backward) as f64
}

/// What the fused backend's SAC update actually executes of [`sac_update`]: each Q net's
/// first-layer product over the state columns once for its `[s, a]` and `[s, a_θ]`
/// passes, and each frozen Q net's actor-loss backward on only the rows where it is the
/// minimum (counted here as half the batch each, the expectation when neither net is
/// systematically lower). The benchmarks report throughput on [`sac_update`], the same
/// count for both backends; this one says how much of it the fused backend skips.
pub fn sac_update_fused(
    obs: usize,
    state: usize,
    act: usize,
    hidden: &[usize],
    batch: usize,
) -> f64 {
    let (_, q_inner) = macs(state + act, hidden, 1);
    let h0 = hidden.first().copied().unwrap_or(1);
    let shared_state = 2 * state * h0;
    let half_frozen = q_inner + act * h0;
    sac_update(obs, state, act, hidden, batch)
        - 2.0 * batch as f64 * (shared_state + half_frozen) as f64
}

/// One DQN update: forward of the evaluate and target nets, backward of the evaluate net.
pub fn dqn_update(obs: usize, actions: usize, hidden: &[usize], batch: usize) -> f64 {
    let (q, q_inner) = macs(obs, hidden, actions);
    2.0 * batch as f64 * (2 * q + q + q_inner) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_scale_counts() {
        // DQN 13 → 256³ → 10, batch 128: Σ in·out = 3328 + 2·65536 + 2560 = 136 960;
        // inner = 133 632; 2·128·(3·136 960 + 133 632) = 256·544 512 = 139 395 072 (≈ 139 MFLOP).
        let dqn = dqn_update(13, 10, &[256, 256, 256], 128);
        assert!((dqn - 139_395_072.0).abs() < 1.0, "{dqn}");
        // SAC obs 33, state 132: ≈ 656 MFLOP by this count (≈ 673 for a count that also
        // includes the unused first-layer input gradients).
        let sac = sac_update(33, 132, 3, &[256, 256, 256], 128);
        assert!((640e6..680e6).contains(&sac), "{sac}");
        // fused skips 2·128·(2·132·256 + (2·65 536 + 256 + 3·256)) = 256·(67 584 + 132 096)
        // = 256·199 680 = 51 118 080 of it (≈ 7.8 %)
        let fused = sac_update_fused(33, 132, 3, &[256, 256, 256], 128);
        assert!((sac - fused - 51_118_080.0).abs() < 1.0, "{}", sac - fused);
    }
}
