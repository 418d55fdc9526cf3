//! Sub-slot association and data collection (`constraint: scheduling`, `equ: sinr`,
//! `equ: unit instantaneous rate`, MODEL.md §5).

use rand::Rng;

/// Per-UAV preference orders over WNs (0-based indices) for one sub-slot. A row may be
/// shorter than W (a trace asks for a single WN) or empty (silent).
#[derive(Debug, Clone)]
pub struct PreferenceOrders {
    wns: usize,
    orders: Vec<usize>,
    lens: Vec<usize>,
}

impl PreferenceOrders {
    pub fn new(uavs: usize, wns: usize) -> Self {
        Self {
            wns,
            orders: vec![0; uavs * wns],
            lens: vec![0; uavs],
        }
    }

    pub fn uavs(&self) -> usize {
        self.lens.len()
    }

    /// u's order (first = most preferred).
    pub fn order(&self, u: usize) -> &[usize] {
        &self.orders[u * self.wns..u * self.wns + self.lens[u]]
    }

    /// Sets u's order explicitly (at most W entries, each < W).
    pub fn set(&mut self, u: usize, order: &[usize]) {
        assert!(order.len() <= self.wns, "preference order longer than W");
        debug_assert!(order.iter().all(|&w| w < self.wns));
        self.orders[u * self.wns..u * self.wns + order.len()].copy_from_slice(order);
        self.lens[u] = order.len();
    }

    /// u stays silent.
    pub fn clear(&mut self, u: usize) {
        self.lens[u] = 0;
    }

    /// u's order by descending score (ties: lower index first), e.g. DQN Q-values.
    pub fn set_by_scores<S: PartialOrd + Copy>(&mut self, u: usize, scores: &[S]) {
        assert_eq!(scores.len(), self.wns);
        let row = &mut self.orders[u * self.wns..(u + 1) * self.wns];
        for (i, r) in row.iter_mut().enumerate() {
            *r = i;
        }
        // Insertion sort: stable, allocation-free, W is small.
        for i in 1..row.len() {
            let mut j = i;
            while j > 0 && scores[row[j - 1]] < scores[row[j]] {
                row.swap(j - 1, j);
                j -= 1;
            }
        }
        self.lens[u] = self.wns;
    }

    /// u's order is a uniformly random permutation (Fisher–Yates).
    pub fn set_random<R: Rng + ?Sized>(&mut self, u: usize, rng: &mut R) {
        let row = &mut self.orders[u * self.wns..(u + 1) * self.wns];
        for (i, r) in row.iter_mut().enumerate() {
            *r = i;
        }
        for i in (1..row.len()).rev() {
            let j = rng.random_range(0..=i);
            row.swap(i, j);
        }
        self.lens[u] = self.wns;
    }
}

/// Association in UAV index order: each UAV takes the first WN in its order that is an
/// I-node and not yet taken by a lower-index UAV; grounded UAVs are silent.
/// `assoc[u] = Some(w)` or `None`; `taken` is scratch of length W.
pub fn associate(
    prefs: &PreferenceOrders,
    is_inode: &[bool],
    grounded: &[bool],
    taken: &mut [bool],
    assoc: &mut [Option<usize>],
) {
    taken.fill(false);
    for u in 0..assoc.len() {
        assoc[u] = None;
        if grounded[u] {
            continue;
        }
        if let Some(&w) = prefs.order(u).iter().find(|&&w| is_inode[w] && !taken[w]) {
            taken[w] = true;
            assoc[u] = Some(w);
        }
    }
}

/// `Γ_{u,w} = P_W·G_w^u / (Σ_{j transmitting, j≠w} P_W·G_j^u + σ²)`; `gain_u[j]` = G_j^u.
pub fn sinr(u_gain: &[f64], w: usize, assoc: &[Option<usize>], tx_w: f64, noise_w: f64) -> f64 {
    let interference: f64 = assoc
        .iter()
        .filter_map(|&a| a)
        .filter(|&j| j != w)
        .map(|j| tx_w * u_gain[j])
        .sum();
    tx_w * u_gain[w] / (interference + noise_w)
}

/// `M = log2(1 + Γ)·ρ` (bits/Hz).
pub fn data_bits_per_hz(sinr: f64, subslot_s: f64) -> f64 {
    (1.0 + sinr).log2() * subslot_s
}
