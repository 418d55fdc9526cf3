//! The multi-UAV WPCN environment (MODEL.md §1–8, order of operations §11).
//!
//! Per slot a driver calls [`Env::begin_slot`] with the tier-1 actions, then
//! [`Env::subslot`] K times with the preference orders, then [`Env::end_slot`]. The
//! environment knows nothing of neural networks; observations are `f32` slices a learner
//! can feed to its networks, everything else is SI `f64`.

pub mod channel;
pub mod harvester;
pub mod node;
pub mod observe;
pub mod propulsion;
pub mod reward;
pub mod schedule;
pub mod uav;

use crate::config::{CminForm, Config, PotentialForm, PotentialOwed, TxEnergy, WdcForm, WetRatio};
use channel::Channel;
use harvester::Harvester;
use observe::InputScale;
use propulsion::Propulsion;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reward::{ConstraintWeights, RewardParts};
pub use schedule::PreferenceOrders;
pub use uav::Tier1Action;

/// Constants derived once from the configuration.
#[derive(Debug, Clone)]
pub struct Params {
    pub uavs: usize,
    pub wns: usize,
    pub slots: usize,
    pub subslots: usize,
    pub slot_s: f64,
    /// ρ = θ / K.
    pub subslot_s: f64,
    pub area_m: [f64; 2],
    pub channel: Channel,
    pub harvester: Harvester,
    pub propulsion: Propulsion,
    pub uav_wet_w: f64,
    pub wn_tx_w: f64,
    pub uav_rx_w: f64,
    /// Energy an I-node spends per transmitted sub-slot, `P_W·τ_tx`.
    pub tx_energy_j: f64,
    pub wn_battery_max_j: f64,
    pub b_e_j: f64,
    pub b_i_j: f64,
    pub wn_battery0_range_j: [f64; 2],
    pub report_range_m: f64,
    pub harvest_within_report_range: bool,
    pub c_min: f64,
    /// `E_exp = (B_I − B_E) / T`.
    pub expected_harvest_j: f64,
    pub uav_battery_max_j: f64,
    pub uav_battery_min_j: f64,
    pub v_max: f64,
    /// Tier 1's speed mapping (`sac.speed_map`).
    pub speed_map: crate::config::SpeedMap,
    pub safe_distance_m: f64,
    pub xi: [f64; 4],
    /// ξ_B, ξ_C, ξ_R, κ + κ_L: the weights of b_BAT, b_CMIN, b_RES (`reward.*_penalty`) and
    /// b_POT (`reward.potential_weight` plus `reward.potential_lasting_weight`).
    pub constraints: ConstraintWeights,
    /// γ_Φ of b_POT = γ_Φ·Φ(s[t+1]) − Φ(s[t]): the tier-1 learner's discount (`sac.gamma`),
    /// or 1 where `reward.potential_form = "difference"`; with a lasting weight κ_L
    /// (`reward.potential_lasting_weight`) b_POT's weight is κ + κ_L and
    /// γ_Φ = (κ·γ + κ_L)/(κ + κ_L), so that (κ + κ_L)·b_POT = κ·(γΦ' − Φ) + κ_L·(Φ' − Φ).
    pub potential_gamma: f64,
    /// Each WN's weight in Φ (`reward.potential_owed`).
    pub potential_owed: PotentialOwed,
    /// `θ·min_V P_pro(V)`: the least propulsion energy of a slot, b_RES's reserve per slot.
    pub reserve_per_slot_j: f64,
    pub hoe: bool,
    pub wet_ratio: WetRatio,
    pub wdc_form: WdcForm,
    pub cmin_form: CminForm,
    pub uav_start: Option<Vec<[f64; 2]>>,
    pub wn_battery0_j: Option<Vec<f64>>,
    /// Extras appended to the tier-1 observation.
    pub observe: crate::config::ObserveConfig,
}

impl Params {
    pub fn from_config(c: &Config) -> Self {
        let s = &c.scenario;
        let propulsion = Propulsion::from_config(&c.uav);
        let tau_tx = match c.power.tx_energy {
            TxEnergy::Slot => s.slot_s,
            TxEnergy::Subslot => s.slot_s / s.subslots as f64,
        };
        let form_gamma = match c.reward.potential_form {
            PotentialForm::Invariant => c.sac.gamma,
            PotentialForm::Difference => 1.0,
        };
        let (kappa, lasting) = (c.reward.potential_weight, c.reward.potential_lasting_weight);
        // κ_L = 0 keeps κ and γ as they are, to the bit.
        let (potential_weight, potential_gamma) = if lasting == 0.0 {
            (kappa, form_gamma)
        } else {
            (
                kappa + lasting,
                (kappa * form_gamma + lasting) / (kappa + lasting),
            )
        };
        Self {
            uavs: s.uavs,
            wns: s.wns,
            slots: s.slots,
            subslots: s.subslots,
            slot_s: s.slot_s,
            subslot_s: s.slot_s / s.subslots as f64,
            area_m: s.area_m,
            channel: Channel::from_config(&c.channel),
            harvester: Harvester::from_config(&c.harvester),
            propulsion,
            uav_wet_w: c.power.uav_wet_w,
            wn_tx_w: c.power.wn_tx_w,
            uav_rx_w: c.power.uav_rx_w,
            tx_energy_j: c.power.wn_tx_w * tau_tx,
            wn_battery_max_j: c.wn.battery_max_j,
            b_e_j: c.wn.b_e_j,
            b_i_j: c.wn.b_i_j,
            wn_battery0_range_j: c.wn.battery0_range_j,
            report_range_m: c.wn.report_range_m,
            harvest_within_report_range: c.wn.harvest_within_report_range,
            c_min: c.wn.c_min,
            expected_harvest_j: (c.wn.b_i_j - c.wn.b_e_j) / s.slots as f64,
            uav_battery_max_j: c.uav.battery_max_j,
            uav_battery_min_j: c.uav.battery_min_j,
            v_max: c.uav.v_max,
            speed_map: c.sac.speed_map,
            safe_distance_m: c.uav.safe_distance_m,
            xi: c.reward.xi,
            constraints: ConstraintWeights {
                battery: c.reward.battery_penalty,
                cmin: c.reward.cmin_penalty,
                reserve: c.reward.reserve_penalty,
                potential: potential_weight,
            },
            potential_gamma,
            potential_owed: c.reward.potential_owed,
            reserve_per_slot_j: s.slot_s
                * propulsion.power_w(propulsion.min_power_speed(c.uav.v_max)),
            hoe: c.reward.hoe,
            wet_ratio: c.reward.wet_ratio,
            wdc_form: c.reward.wdc_form,
            cmin_form: c.reward.cmin_form,
            uav_start: s.uav_start.clone(),
            wn_battery0_j: s.wn_battery0_j.clone(),
            observe: c.observe,
        }
    }

    pub fn input_scale(&self) -> InputScale {
        InputScale {
            area_m: self.area_m,
            b_i_j: self.b_i_j,
            c_min: self.c_min,
            uav_battery_max_j: self.uav_battery_max_j,
            subslots: self.subslots,
        }
    }
}

/// WN positions of a scenario: explicit, or uniform in the area from `scenario.seed`.
pub fn wn_positions(c: &Config) -> Vec<[f64; 2]> {
    if let Some(p) = &c.scenario.wn_positions {
        return p.clone();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(c.scenario.seed);
    let [x, y] = c.scenario.area_m;
    (0..c.scenario.wns)
        .map(|_| [rng.random::<f64>() * x, rng.random::<f64>() * y])
        .collect()
}

/// One UAV's association outcome in one sub-slot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SubslotEntry {
    /// The WN (0-based) u collected from, `None` when silent.
    pub wn: Option<usize>,
    /// Γ_{u,w} (0 when silent).
    pub sinr: f64,
    /// M_{u,w}[k], bits/Hz (0 when silent).
    pub data: f64,
    /// Tier-2 reward of u in this sub-slot.
    pub dqn_reward: f64,
}

/// What happened in the slot that [`Env::end_slot`] just closed (values of slot t).
#[derive(Debug, Clone, Default)]
pub struct SlotRecord {
    pub slot: usize,
    pub wn_is_inode: Vec<bool>,
    pub wn_battery_j: Vec<f64>,
    pub wn_harvested_j: Vec<f64>,
    pub wn_data: Vec<f64>,
    pub wn_hoe: Vec<u32>,
    pub uav_xy: Vec<[f64; 2]>,
    pub uav_speed: Vec<f64>,
    pub uav_wet: Vec<bool>,
    pub uav_battery_j: Vec<f64>,
    pub uav_energy_j: Vec<f64>,
    pub parts: Vec<RewardParts>,
    pub reward: Vec<f64>,
    /// `schedule[(k−1)·U + u]`.
    pub schedule: Vec<SubslotEntry>,
    /// Σ_t' ≤ t Σ_w C_w[t'].
    pub c_total_cum: f64,
    pub safety_violation: bool,
}

/// Episode-level results (MODEL.md §14 `episodes.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeSummary {
    pub c_total: f64,
    pub wn_min_data: f64,
    pub wn_cmin_met: usize,
    pub uav_min_end_battery_j: f64,
    pub uav_battery_ok: bool,
    pub safety_violations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Tier1,
    Subslot(usize),
    End,
}

/// The environment state of one episode plus the fixed scenario.
#[derive(Debug, Clone)]
pub struct Env {
    pub p: Params,
    wn_xy: Vec<[f64; 2]>,
    slot: usize,
    phase: Phase,
    // UAVs
    uav_xy: Vec<[f64; 2]>,
    uav_battery_j: Vec<f64>,
    grounded: Vec<bool>,
    actions: Vec<Tier1Action>,
    served: Vec<u32>,
    // WNs
    wn_battery_j: Vec<f64>,
    is_inode: Vec<bool>,
    hoe: Vec<u32>,
    harvested_j: Vec<f64>,
    data_acc: Vec<f64>,
    data_slot: Vec<f64>,
    tx_count: Vec<u32>,
    // U×W, row u
    horizontal_m: Vec<f64>,
    gain: Vec<f64>,
    share_j: Vec<f64>,
    seen_battery_j: Vec<f64>,
    seen_data: Vec<f64>,
    seen_battery_prev_j: Vec<f64>,
    // scratch
    taken: Vec<bool>,
    assoc: Vec<Option<usize>>,
    next_xy: Vec<[f64; 2]>,
    delta_scratch: Vec<f64>,
    /// Φ(s[t]) of b_POT at the current slot (0 while b_POT's weight κ + κ_L is 0).
    potential: f64,
    record: SlotRecord,
    c_total: f64,
    safety_violations: usize,
}

impl Env {
    /// Builds the environment for a validated configuration. Call [`Env::reset`] before use.
    pub fn new(c: &Config) -> Self {
        let p = Params::from_config(c);
        let (u, w, k) = (p.uavs, p.wns, p.subslots);
        let record = SlotRecord {
            slot: 0,
            wn_is_inode: vec![false; w],
            wn_battery_j: vec![0.0; w],
            wn_harvested_j: vec![0.0; w],
            wn_data: vec![0.0; w],
            wn_hoe: vec![0; w],
            uav_xy: vec![[0.0; 2]; u],
            uav_speed: vec![0.0; u],
            uav_wet: vec![false; u],
            uav_battery_j: vec![0.0; u],
            uav_energy_j: vec![0.0; u],
            parts: vec![RewardParts::default(); u],
            reward: vec![0.0; u],
            schedule: vec![SubslotEntry::default(); u * k],
            c_total_cum: 0.0,
            safety_violation: false,
        };
        Self {
            wn_xy: wn_positions(c),
            p,
            slot: 0,
            phase: Phase::End,
            uav_xy: vec![[0.0; 2]; u],
            uav_battery_j: vec![0.0; u],
            grounded: vec![false; u],
            actions: vec![Tier1Action::default(); u],
            served: vec![0; u],
            wn_battery_j: vec![0.0; w],
            is_inode: vec![false; w],
            hoe: vec![0; w],
            harvested_j: vec![0.0; w],
            data_acc: vec![0.0; w],
            data_slot: vec![0.0; w],
            tx_count: vec![0; w],
            horizontal_m: vec![0.0; u * w],
            gain: vec![0.0; u * w],
            share_j: vec![0.0; u * w],
            seen_battery_j: vec![0.0; u * w],
            seen_data: vec![0.0; u * w],
            seen_battery_prev_j: vec![0.0; u * w],
            taken: vec![false; w],
            assoc: vec![None; u],
            next_xy: vec![[0.0; 2]; u],
            delta_scratch: vec![0.0; w],
            potential: 0.0,
            record,
            c_total: 0.0,
            safety_violations: 0,
        }
    }

    /// Starts an episode (MODEL.md §1): UAV starts uniform in the area (or explicit), WN
    /// batteries uniform in `wn.battery0_range_j` (or explicit), UAVs full; then slot 1's
    /// type, HoE and (complete) reports.
    pub fn reset(&mut self, seed: u64) {
        // Stream 7: independent of the WN layout (stream 0 of `scenario.seed`) and of the
        // policies' streams for the same seed.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(7);
        let [x, y] = self.p.area_m;
        for u in 0..self.p.uavs {
            self.uav_xy[u] = match &self.p.uav_start {
                Some(s) => s[u],
                None => [rng.random::<f64>() * x, rng.random::<f64>() * y],
            };
            self.uav_battery_j[u] = self.p.uav_battery_max_j;
        }
        let [lo, hi] = self.p.wn_battery0_range_j;
        for w in 0..self.p.wns {
            self.wn_battery_j[w] = match &self.p.wn_battery0_j {
                Some(b) => b[w],
                None => lo + (hi - lo) * rng.random::<f64>(),
            };
        }
        self.is_inode.fill(false); // F[0] = 0
        self.hoe.fill(0); // H[0] = 0
        self.harvested_j.fill(0.0); // E_har[0] = 0
        self.data_acc.fill(0.0);
        self.c_total = 0.0;
        self.safety_violations = 0;
        self.slot = 1;
        self.potential = self.coverage_potential();
        self.start_slot(true);
    }

    /// Φ(s) of b_POT at the current positions and data, or 0 when its weight is 0.
    fn coverage_potential(&self) -> f64 {
        if self.p.constraints.potential == 0.0 {
            return 0.0;
        }
        reward::coverage_potential(
            &self.uav_xy,
            &self.wn_xy,
            &self.data_acc,
            self.p.c_min,
            self.p.area_m,
            self.p.potential_owed,
        )
    }

    /// Steps 1–3 of §11 for the current slot, plus the channel gains at q[t].
    fn start_slot(&mut self, full_reports: bool) {
        let p = &self.p;
        for w in 0..p.wns {
            self.is_inode[w] =
                node::next_type(self.wn_battery_j[w], self.is_inode[w], p.b_e_j, p.b_i_j);
            self.hoe[w] = node::next_hoe(
                self.hoe[w],
                self.is_inode[w],
                self.harvested_j[w],
                p.expected_harvest_j,
            );
        }
        let wns = p.wns;
        for u in 0..p.uavs {
            self.grounded[u] = self.uav_battery_j[u] <= 0.0;
            let row = u * wns..(u + 1) * wns;
            for w in 0..wns {
                let r = uav::distance(self.uav_xy[u], self.wn_xy[w]);
                self.horizontal_m[u * wns + w] = r;
                self.gain[u * wns + w] = p.channel.gain(r);
            }
            observe::receive_reports(
                &self.horizontal_m[row.clone()],
                &self.is_inode,
                &self.wn_battery_j,
                &self.data_acc,
                p.report_range_m,
                full_reports,
                &mut self.seen_battery_j[row.clone()],
                &mut self.seen_data[row],
            );
        }
        self.phase = if self.slot <= p.slots {
            Phase::Tier1
        } else {
            Phase::End
        };
    }

    /// Steps 4–5 of §11: applies the tier-1 actions (grounded UAVs: V = 0, Z = 0; speed
    /// clamped to `[0, V_max]`) and computes the WET harvest `E_har_w[t]` and shares `e_{u,w}`.
    pub fn begin_slot(&mut self, actions: &[Tier1Action]) {
        assert_eq!(self.phase, Phase::Tier1, "begin_slot called out of order");
        assert_eq!(actions.len(), self.p.uavs);
        let p = &self.p;
        for (u, a) in actions.iter().enumerate() {
            self.actions[u] = if self.grounded[u] {
                Tier1Action {
                    heading: a.heading,
                    speed: 0.0,
                    wet: false,
                }
            } else {
                Tier1Action {
                    heading: a.heading,
                    speed: a.speed.clamp(0.0, p.v_max),
                    wet: a.wet,
                }
            };
        }
        let wns = p.wns;
        for w in 0..wns {
            let mut rf_w = 0.0;
            for u in 0..p.uavs {
                let i = u * wns + w;
                let in_range =
                    !p.harvest_within_report_range || self.horizontal_m[i] <= p.report_range_m;
                let contributes = !self.is_inode[w] && self.actions[u].wet && in_range;
                let rf = if contributes {
                    p.uav_wet_w * self.gain[i]
                } else {
                    0.0
                };
                self.share_j[i] = p.harvester.dc_power_w(rf) * p.slot_s;
                rf_w += rf;
            }
            self.harvested_j[w] = p.harvester.dc_power_w(rf_w) * p.slot_s;
        }
        self.data_slot.fill(0.0);
        self.tx_count.fill(0);
        self.served.fill(0);
        self.phase = Phase::Subslot(1);
    }

    /// Step 6 of §11 for the next sub-slot k: association over the preference orders,
    /// SINR, data and the tier-2 reward. Returns k (1-based).
    pub fn subslot(&mut self, prefs: &PreferenceOrders) -> usize {
        let Phase::Subslot(k) = self.phase else {
            panic!("subslot called out of order");
        };
        assert_eq!(prefs.uavs(), self.p.uavs);
        schedule::associate(
            prefs,
            &self.is_inode,
            &self.grounded,
            &mut self.taken,
            &mut self.assoc,
        );
        let p = &self.p;
        let wns = p.wns;
        for u in 0..p.uavs {
            let (mut sinr, mut data) = (0.0, 0.0);
            if let Some(w) = self.assoc[u] {
                sinr = schedule::sinr(
                    &self.gain[u * wns..(u + 1) * wns],
                    w,
                    &self.assoc,
                    p.wn_tx_w,
                    p.channel.noise_w,
                );
                data = schedule::data_bits_per_hz(sinr, p.subslot_s);
                self.data_slot[w] += data;
                self.tx_count[w] += 1;
                self.served[u] += 1;
            }
            let dqn_reward = reward::tier2(
                data,
                &self.is_inode,
                &self.seen_data[u * wns..(u + 1) * wns],
                self.slot,
                p.slots,
                p.c_min,
            );
            self.record.schedule[(k - 1) * p.uavs + u] = SubslotEntry {
                wn: self.assoc[u],
                sinr,
                data,
                dqn_reward,
            };
        }
        self.phase = if k < p.subslots {
            Phase::Subslot(k + 1)
        } else {
            Phase::End
        };
        k
    }

    /// Steps 7–10 of §11: batteries, UAV energy and motion, accumulated data, the next
    /// slot's types/HoE/reports, and the tier-1 rewards of slot t. The returned record
    /// holds slot t's values; the environment is then at slot t+1.
    pub fn end_slot(&mut self) -> &SlotRecord {
        assert!(
            self.phase == Phase::End && self.slot <= self.p.slots,
            "end_slot called before all sub-slots were played"
        );
        let p = &self.p;
        let t = self.slot;
        let rec = &mut self.record;
        rec.slot = t;
        rec.wn_is_inode.copy_from_slice(&self.is_inode);
        rec.wn_battery_j.copy_from_slice(&self.wn_battery_j);
        rec.wn_harvested_j.copy_from_slice(&self.harvested_j);
        rec.wn_data.copy_from_slice(&self.data_slot);
        rec.wn_hoe.copy_from_slice(&self.hoe);
        rec.uav_xy.copy_from_slice(&self.uav_xy);
        rec.uav_battery_j.copy_from_slice(&self.uav_battery_j);

        // 7. batteries B_w[t+1]
        for w in 0..p.wns {
            self.wn_battery_j[w] = if self.is_inode[w] {
                node::inode_battery(self.wn_battery_j[w], self.tx_count[w], p.tx_energy_j)
            } else {
                node::enode_battery(
                    self.wn_battery_j[w],
                    self.harvested_j[w],
                    p.wn_battery_max_j,
                )
            };
        }
        // 7. E_u[t], B_u[t+1], q[t+1]
        for u in 0..p.uavs {
            let a = self.actions[u];
            let (next, speed, energy) = if self.grounded[u] {
                (self.uav_xy[u], 0.0, 0.0)
            } else {
                let next = uav::next_position(self.uav_xy[u], &a, p.slot_s, p.area_m);
                let speed = uav::distance(next, self.uav_xy[u]) / p.slot_s;
                let wet = if a.wet { p.uav_wet_w * p.slot_s } else { 0.0 };
                let rx = self.served[u] as f64 * p.uav_rx_w * p.subslot_s;
                (
                    next,
                    speed,
                    p.propulsion.power_w(speed) * p.slot_s + wet + rx,
                )
            };
            self.next_xy[u] = next;
            rec.uav_speed[u] = speed;
            rec.uav_wet[u] = a.wet;
            rec.uav_energy_j[u] = energy;
            self.uav_battery_j[u] = (self.uav_battery_j[u] - energy).max(0.0);
        }
        // 8. accumulated data
        let mut slot_data = 0.0;
        for w in 0..p.wns {
            self.data_acc[w] += self.data_slot[w];
            slot_data += self.data_slot[w];
        }
        self.c_total += slot_data;
        rec.c_total_cum = self.c_total;
        rec.safety_violation = uav::any_pair_closer(&self.next_xy, p.safe_distance_m);
        if rec.safety_violation {
            self.safety_violations += 1;
        }
        // 9. observation of slot t+1
        self.uav_xy.copy_from_slice(&self.next_xy);
        self.seen_battery_prev_j
            .copy_from_slice(&self.seen_battery_j);
        self.slot = t + 1;
        self.start_slot(false);
        let potential_after = self.coverage_potential();
        let b_pot = reward::b_pot(self.potential, potential_after, self.p.potential_gamma);
        self.potential = potential_after;

        // 10. tier-1 rewards of slot t
        let p = &self.p;
        let rec = &mut self.record;
        let wns = p.wns;
        let delta = &mut self.delta_scratch;
        let b_cmin = match p.cmin_form {
            CminForm::Shortfall => reward::b_cmin(&self.data_acc, t, p.slots, p.c_min),
            CminForm::Credit => reward::b_cmin_credit(&self.data_acc, t, p.slots, p.c_min),
        };
        for u in 0..p.uavs {
            let row = u * wns..(u + 1) * wns;
            for (w, d) in delta.iter_mut().enumerate() {
                *d = self.seen_battery_j[u * wns + w] - self.seen_battery_prev_j[u * wns + w];
            }
            let b_wet = reward::b_wet(
                |w| !rec.wn_is_inode[w],
                |w| if p.hoe { rec.wn_hoe[w] as f64 } else { 1.0 },
                delta,
                &self.share_j[row],
                &rec.wn_harvested_j,
                p.wet_ratio,
            );
            let parts = RewardParts {
                b_wet,
                b_wdc: match p.wdc_form {
                    WdcForm::Cumulative => {
                        reward::b_wdc(&rec.wn_is_inode, &self.data_acc, t, p.slots, p.c_min)
                    }
                    WdcForm::Slot => reward::b_wdc_slot(&rec.wn_data),
                    WdcForm::Log => reward::b_wdc_log(&self.data_acc, &rec.wn_data, p.c_min),
                },
                b_es: self.uav_battery_j[u] - p.uav_battery_min_j,
                b_sd: if uav::too_close(&self.uav_xy, u, p.safe_distance_m) {
                    -1.0
                } else {
                    0.0
                },
                b_bat: reward::b_bat(self.uav_battery_j[u], p.uav_battery_min_j),
                b_cmin,
                b_res: reward::b_res(
                    self.uav_battery_j[u],
                    p.uav_battery_min_j,
                    p.uav_battery_max_j,
                    p.slots - t,
                    p.reserve_per_slot_j,
                ),
                b_pot,
            };
            rec.parts[u] = parts;
            rec.reward[u] = parts.total(&p.xi, &p.constraints);
        }
        &self.record
    }

    // ---- read access -------------------------------------------------------------

    /// Current slot t (1-based); `T + 1` once the episode is over.
    pub fn slot(&self) -> usize {
        self.slot
    }

    /// Whether all T slots have been played.
    pub fn done(&self) -> bool {
        self.slot > self.p.slots
    }

    /// The record of the last closed slot.
    pub fn record(&self) -> &SlotRecord {
        &self.record
    }

    pub fn wn_positions(&self) -> &[[f64; 2]] {
        &self.wn_xy
    }

    pub fn uav_positions(&self) -> &[[f64; 2]] {
        &self.uav_xy
    }

    pub fn uav_batteries_j(&self) -> &[f64] {
        &self.uav_battery_j
    }

    pub fn is_grounded(&self, u: usize) -> bool {
        self.grounded[u]
    }

    /// F[t] for every WN (`true` = I-node).
    pub fn inodes(&self) -> &[bool] {
        &self.is_inode
    }

    pub fn wn_batteries_j(&self) -> &[f64] {
        &self.wn_battery_j
    }

    pub fn hoe(&self) -> &[u32] {
        &self.hoe
    }

    /// Σ_{t'<t} C_w[t'] per WN.
    pub fn data_accumulated(&self) -> &[f64] {
        &self.data_acc
    }

    /// G_w^u at q_u[t] for every WN (row of UAV u).
    pub fn gains(&self, u: usize) -> &[f64] {
        &self.gain[u * self.p.wns..(u + 1) * self.p.wns]
    }

    /// Horizontal distances from UAV u at q_u[t] to every WN.
    pub fn horizontal_distances(&self, u: usize) -> &[f64] {
        &self.horizontal_m[u * self.p.wns..(u + 1) * self.p.wns]
    }

    /// B_w^u[t]: UAV u's view of the WN batteries.
    pub fn seen_batteries_j(&self, u: usize) -> &[f64] {
        &self.seen_battery_j[u * self.p.wns..(u + 1) * self.p.wns]
    }

    /// C_w^u[t]: UAV u's view of the accumulated data.
    pub fn seen_data(&self, u: usize) -> &[f64] {
        &self.seen_data[u * self.p.wns..(u + 1) * self.p.wns]
    }

    /// Sub-slot outcome of UAV u in sub-slot k (1-based) of the current/last slot.
    pub fn subslot_entry(&self, k: usize, u: usize) -> &SubslotEntry {
        &self.record.schedule[(k - 1) * self.p.uavs + u]
    }

    pub fn tier1_obs_len(&self) -> usize {
        observe::tier1_len(self.p.wns) + self.p.observe.extra_len(self.p.wns)
    }

    pub fn tier2_obs_len(&self) -> usize {
        observe::tier2_len(self.p.wns)
    }

    pub fn state_len(&self) -> usize {
        self.p.uavs * self.tier1_obs_len()
    }

    /// `o_u^S[t]`, scaled (§7), then the `[observe]` extras.
    pub fn tier1_obs(&self, u: usize, out: &mut [f32]) {
        let (base, extras) = out.split_at_mut(observe::tier1_len(self.p.wns));
        observe::fill_tier1_extras(
            extras,
            &self.p.observe,
            self.slot,
            self.p.slots,
            self.uav_xy[u],
            &self.wn_xy,
            self.p.area_m,
        );
        observe::fill_tier1(
            base,
            &self.p.input_scale(),
            &self.is_inode,
            self.seen_batteries_j(u),
            self.seen_data(u),
            self.uav_xy[u],
            self.uav_battery_j[u],
        );
    }

    /// Central state `s[t] = (o_1^S, …, o_U^S)`.
    pub fn central_state(&self, out: &mut [f32]) {
        let n = self.tier1_obs_len();
        for u in 0..self.p.uavs {
            self.tier1_obs(u, &mut out[u * n..(u + 1) * n]);
        }
    }

    /// `o_u^{D,t}[k]`, scaled, `k` 1-based.
    pub fn tier2_obs(&self, u: usize, k: usize, out: &mut [f32]) {
        observe::fill_tier2(
            out,
            &self.p.input_scale(),
            self.uav_xy[u],
            self.seen_data(u),
            k,
        );
    }

    /// Episode results; meaningful once [`Env::done`].
    pub fn summary(&self) -> EpisodeSummary {
        let wn_min_data = self.data_acc.iter().copied().fold(f64::INFINITY, f64::min);
        let uav_min = self
            .uav_battery_j
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        EpisodeSummary {
            c_total: self.c_total,
            wn_min_data,
            wn_cmin_met: self.data_acc.iter().filter(|&&c| c >= self.p.c_min).count(),
            uav_min_end_battery_j: uav_min,
            uav_battery_ok: self
                .uav_battery_j
                .iter()
                .all(|&b| b >= self.p.uav_battery_min_j),
            safety_violations: self.safety_violations,
        }
    }
}
