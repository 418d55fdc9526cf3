//! The section structs and enums of [`Config`](super::Config) with their defaults, the one
//! source of every default value (MODEL.md §13).

use serde::{Deserialize, Serialize};

/// `[observe]`: our additions to the tier-1 observation of MODEL.md §7, appended after its
/// 3W + 3 entries. Both on by default, a departure; both off ([`ObserveConfig::PAPER`]) is
/// the paper's `o_u^S`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserveConfig {
    /// The slot index t/T (b_WDC and the terminal at T depend on t).
    pub slot_index: bool,
    /// The vector from the UAV to every WN, ((x_w − x_u)/X, (y_w − y_u)/Y).
    pub wn_offsets: bool,
}

impl Default for ObserveConfig {
    fn default() -> Self {
        Self {
            slot_index: true,
            wn_offsets: true,
        }
    }
}

impl ObserveConfig {
    /// No extras: the paper's `o_u^S` (MODEL.md §7).
    pub const PAPER: Self = Self {
        slot_index: false,
        wn_offsets: false,
    };

    /// Whether this is the paper's `o_u^S`.
    pub fn is_paper(&self) -> bool {
        *self == Self::PAPER
    }

    /// Entries added to `o_u^S` for `wns` WNs.
    pub fn extra_len(&self, wns: usize) -> usize {
        usize::from(self.slot_index) + if self.wn_offsets { 2 * wns } else { 0 }
    }
}

/// `[scenario]` (MODEL.md §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    pub uavs: usize,
    pub wns: usize,
    pub area_m: [f64; 2],
    pub slots: usize,
    pub subslots: usize,
    pub slot_s: f64,
    pub seed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wn_positions: Option<Vec<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav_start: Option<Vec<[f64; 2]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wn_battery0_j: Option<Vec<f64>>,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            uavs: 4,
            wns: 10,
            area_m: [400.0, 400.0],
            slots: 300,
            subslots: 4,
            slot_s: 1.0,
            seed: 1,
            wn_positions: None,
            uav_start: None,
            wn_battery0_j: None,
        }
    }
}

/// `[channel]` (MODEL.md §2, `equ: channel gain`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelConfig {
    pub altitude_m: f64,
    pub g0_db: f64,
    pub alpha_los: f64,
    pub alpha_nlos: f64,
    pub los_a: f64,
    pub los_b: f64,
    pub noise_dbm: f64,
}

impl Default for ChannelConfig {
    fn default() -> Self {
        Self {
            altitude_m: 5.0,
            g0_db: 0.0,
            alpha_los: 3.0,
            alpha_nlos: 5.0,
            los_a: 12.08,
            los_b: 0.11,
            noise_dbm: -90.0,
        }
    }
}

/// How much energy an I-node spends per sub-slot it transmits in (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TxEnergy {
    /// `P_W·θ` per transmitted sub-slot (paper's literal eq. 8).
    Slot,
    /// `P_W·ρ` per transmitted sub-slot (physically consistent).
    Subslot,
}

/// `[power]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PowerConfig {
    pub uav_wet_w: f64,
    pub wn_tx_w: f64,
    pub uav_rx_w: f64,
    pub tx_energy: TxEnergy,
}

impl Default for PowerConfig {
    fn default() -> Self {
        Self {
            uav_wet_w: 1.0,
            wn_tx_w: 1e-4,
            uav_rx_w: 0.01,
            tx_energy: TxEnergy::Slot,
        }
    }
}

/// Non-linear harvester model (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HarvesterModel {
    Piecewise,
    Logistic,
}

/// `[harvester]` (`equ: Energy Harvesting Conversion`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HarvesterConfig {
    pub model: HarvesterModel,
    pub sensitivity_dbm: f64,
    pub saturation_dbm: f64,
    pub efficiency_curve: Vec<[f64; 2]>,
    pub logistic_m_w: f64,
    pub logistic_a: f64,
    pub logistic_b_w: f64,
}

/// The default P2110-class efficiency table (input dBm, efficiency), MODEL.md §3.
pub const DEFAULT_EFFICIENCY_CURVE: [[f64; 2]; 11] = [
    [-10.0, 0.02],
    [-8.5, 0.10],
    [-7.0, 0.25],
    [-6.0, 0.43],
    [-5.0, 0.52],
    [-3.0, 0.485],
    [0.1, 0.51],
    [4.0, 0.55],
    [5.0, 0.56],
    [8.0, 0.52],
    [10.0, 0.51],
];

impl Default for HarvesterConfig {
    fn default() -> Self {
        Self {
            model: HarvesterModel::Piecewise,
            sensitivity_dbm: -10.0,
            saturation_dbm: 7.0,
            efficiency_curve: DEFAULT_EFFICIENCY_CURVE.to_vec(),
            logistic_m_w: 0.024,
            logistic_a: 150.0,
            logistic_b_w: 0.014,
        }
    }
}

/// `[wn]` (MODEL.md §4, §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WnConfig {
    pub battery_max_j: f64,
    pub b_e_j: f64,
    pub b_i_j: f64,
    pub battery0_range_j: [f64; 2],
    pub report_range_m: f64,
    pub harvest_within_report_range: bool,
    pub c_min: f64,
}

impl Default for WnConfig {
    fn default() -> Self {
        Self {
            battery_max_j: 4e-3,
            b_e_j: 2e-3,
            b_i_j: 4e-3,
            battery0_range_j: [2e-3, 4e-3],
            report_range_m: 20.0,
            harvest_within_report_range: true,
            c_min: 100.0,
        }
    }
}

/// Rotary-wing airframe preset (MODEL.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Airframe {
    /// The 100 N set (default): hover 1371 W, minimum ≈ 936 W at ≈ 21.5 m/s.
    Heavy100n,
    /// Zeng et al. 2019, 20 N.
    Zeng2019,
    /// The constants given by the `p0_w … rotor_area_m2` keys.
    Custom,
}

/// `[uav]` (MODEL.md §6). The propulsion constants are used only with `airframe = "custom"`;
/// their defaults are the 100 N set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavConfig {
    pub battery_max_j: f64,
    pub battery_min_j: f64,
    pub v_max: f64,
    pub safe_distance_m: f64,
    pub airframe: Airframe,
    pub p0_w: f64,
    pub pi_w: f64,
    pub u_tip: f64,
    pub v0: f64,
    pub d0: f64,
    pub rho_air: f64,
    pub solidity: f64,
    pub rotor_area_m2: f64,
}

impl Default for UavConfig {
    fn default() -> Self {
        Self {
            battery_max_j: 4e5,
            battery_min_j: 3e4,
            v_max: 30.0,
            safe_distance_m: 2.0,
            airframe: Airframe::Heavy100n,
            p0_w: 580.65,
            pi_w: 790.67,
            u_tip: 200.0,
            v0: 7.2,
            d0: 0.3,
            rho_air: 1.225,
            solidity: 0.05,
            rotor_area_m2: 0.79,
        }
    }
}

/// Denominator of u's share `ratio_{u,w}` in the WET weight N_u (MODEL.md §8, §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WetRatio {
    /// `e_{u,w} / E_har_w[t]` (default, bounded by 1 per WN).
    Harvested,
    /// `e_{u,w} / ΔB_w^u` (the paper's literal formula).
    BatteryIncrease,
}

/// Which form tier 1's data term b_WDC takes (`reward.wdc_form`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WdcForm {
    /// `Σ_{w∈I[t]} (Σ_{t'≤t} C_w[t'] − (t/T)·C_min)` (`equ: reward for information`).
    Cumulative,
    /// Our addition: `Σ_w C_w[t]`, the data of slot t, so the return is ξ2·C_total.
    Slot,
    /// Our addition: the slot's rise of the proportional-fair utility
    /// `C_min·Σ_w ln(1 + C_w^cum/C_min)` (Kelly 1998), so the return is ξ2 times that utility
    /// at T: a bit is worth 1 at a WN that has sent nothing and C_min/(C_min + C_w^cum) after.
    Log,
}

/// Which discount b_POT's difference of potentials takes (`reward.potential_form`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PotentialForm {
    /// `γ·Φ(s[t+1]) − Φ(s[t])` with γ = `sac.gamma`: the optimal policies unchanged (Ng,
    /// Harada & Russell 1999), so the pull fades as the critics learn the potential.
    Invariant,
    /// `Φ(s[t+1]) − Φ(s[t])`: the invariant form minus `(1 − γ)·|Φ(s[t+1])|`, a lasting
    /// penalty for being far from the WNs still short of C_min, which ends once they meet it.
    Difference,
}

/// How much of Φ's weight a WN short of C_min carries (`reward.potential_owed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PotentialOwed {
    /// `max(0, 1 − C_w^cum/C_min)`, the share of C_min still owed: the pull fades as the WN
    /// nears C_min.
    Share,
    /// 1 while `C_w^cum < C_min`, else 0: the whole pull until the WN has sent C_min.
    Full,
}

/// Which form b_CMIN takes (`reward.cmin_form`); both have the same optimal policies, as they
/// differ by W·t/T, which no action changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CminForm {
    /// `−Σ_w max(0, (t/T)·C_min − C_w^cum)/C_min`: minus the shortfalls (≤ 0).
    Shortfall,
    /// `Σ_w min(C_w^cum, (t/T)·C_min)/C_min`: the data credited up to the schedule (≥ 0), so
    /// nothing collected earns 0 instead of −W·t/T.
    Credit,
}

/// `[reward]` (MODEL.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// ξ1..ξ4. Default ξ1 = 2e3 and ξ2 = 3, departures from the paper's 20 and 0.01 (README
    /// "Departures from the paper"; `configs/paper_literal.toml` restores them).
    pub xi: [f64; 4],
    /// Our addition: ξ_B, the per-slot penalty `ξ_B·b_BAT` for a UAV whose battery is below
    /// B_U^min after the slot (0: none, the paper's reward).
    pub battery_penalty: f64,
    /// Our addition: ξ_C, the per-slot weight of b_CMIN, the WNs' summed shortfall below the
    /// pro-rata C_min in units of C_min (0: none, the paper's reward).
    pub cmin_penalty: f64,
    /// Our addition: ξ_R, the per-slot weight of b_RES, the UAV's shortfall below the energy
    /// that ends it above B_U^min at its most economical speed (0: none, the paper's reward).
    pub reserve_penalty: f64,
    /// The form of b_CMIN (default the shortfall).
    pub cmin_form: CminForm,
    /// Our addition: the step of ξ_C's dual ascent after each training episode,
    /// `ξ_C ← max(0, ξ_C + lr·(C_min − min_w C_w)/C_min)` from `cmin_penalty` (0: ξ_C fixed).
    pub cmin_dual_lr: f64,
    /// Our addition: the step of ξ_R's dual ascent after each training episode,
    /// `ξ_R ← max(0, ξ_R + lr·(B_U^min − min_u B_u[T+1])/(B_U^max − B_U^min))` from
    /// `reserve_penalty` (0: ξ_R fixed).
    pub reserve_dual_lr: f64,
    /// Our addition: the ceiling of both ascents (0: none), so that a multiplier does not
    /// wind up while the learners cannot yet meet its constraint.
    pub dual_max: f64,
    /// Our addition: κ, the per-slot weight of b_POT, potential-based shaping towards the WNs
    /// still short of C_min. Default 300, a departure (0: none, the paper's reward).
    pub potential_weight: f64,
    /// Our addition: the discount in b_POT (default `invariant`).
    pub potential_form: PotentialForm,
    /// Our addition: κ_L, the weight of a second, lasting shaping term `κ_L·(Φ(s') − Φ(s))`
    /// added to κ's. Default 100, a departure (0: none, the paper's reward).
    pub potential_lasting_weight: f64,
    /// Our addition: each WN's weight in Φ. Default `full` (no effect while κ = κ_L = 0).
    pub potential_owed: PotentialOwed,
    pub hoe: bool,
    /// Our addition (MODEL.md §12's last row): which denominator the WET share uses.
    pub wet_ratio: WetRatio,
    /// Our addition: the form of b_WDC. Default `log`, a departure (the paper's: `cumulative`).
    pub wdc_form: WdcForm,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            xi: [2e3, 3.0, 1e-6, 1.0],
            battery_penalty: 0.0,
            cmin_penalty: 0.0,
            reserve_penalty: 0.0,
            cmin_form: CminForm::Shortfall,
            cmin_dual_lr: 0.0,
            reserve_dual_lr: 0.0,
            dual_max: 0.0,
            potential_weight: 300.0,
            potential_form: PotentialForm::Invariant,
            potential_lasting_weight: 100.0,
            potential_owed: PotentialOwed::Full,
            hoe: true,
            wet_ratio: WetRatio::Harvested,
            wdc_form: WdcForm::Log,
        }
    }
}

/// How tier 1's squashed speed output a1 ∈ (−1, 1) becomes the UAV's speed, or (`Cartesian`)
/// how (a0, a1) become its velocity (`sac.speed_map`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedMap {
    /// V = V_max·(a1 + 1)/2 (MODEL.md §9): hovering is the edge of the range.
    Affine,
    /// V = V_max·max(a1, 0): every a1 ≤ 0 hovers (our addition).
    Rectified,
    /// (a0, a1) is the velocity over V_max: V = V_max·min(‖(a0, a1)‖, 1), φ = atan2(a1, a0)
    /// (our addition): no heading wraps at φ = 0, and hovering is the centre of the range.
    Cartesian,
}

impl SpeedMap {
    /// The key's value as the TOML spells it.
    pub fn name(self) -> &'static str {
        match self {
            SpeedMap::Affine => "affine",
            SpeedMap::Rectified => "rectified",
            SpeedMap::Cartesian => "cartesian",
        }
    }
}

/// How tier 1's rewards are scaled when a batch is drawn (`sac.reward_norm`; SAC and DDPG).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardNorm {
    /// Only by `sac.reward_scale` (MODEL.md §9 with the scale 1).
    None,
    /// Divided by the running std of each UAV's discounted return, then multiplied by
    /// `sac.reward_scale` (`agents::reward_norm`; our addition).
    ReturnStd,
}

/// `[sac]` (MODEL.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Hidden layer widths. Default [64, 64] (the paper: three of 256).
    pub hidden: Vec<usize>,
    pub lr: f64,
    /// Learning rate of log α; 0 keeps α fixed at `alpha0` (the default; the paper: 2e-4).
    pub alpha_lr: f64,
    /// Initial temperature. Default 0.2 (the paper: 1).
    pub alpha0: f64,
    pub target_entropy: f64,
    pub gamma: f64,
    pub tau: f64,
    pub buffer: usize,
    pub batch: usize,
    /// Floor of the auto-tuned temperature (0: none, the paper's).
    pub alpha_min: f64,
    /// β of the actor's behaviour-cloning term on the greedy warm-up's demonstrations
    /// (`agents::sac`; 0: none, the paper's). Needs `train.warm_up_policy = "greedy"`.
    pub bc_weight: f64,
    /// Episodes over which β falls linearly from `bc_weight` to 0, counted from the first
    /// training episode (the warm-up's included): β_e = β·max(0, 1 − (e − 1)/N). 0: β
    /// stays `bc_weight` (our addition).
    pub bc_decay_episodes: usize,
    /// σ of the `ddpg-dqn` benchmark's Gaussian exploration noise on its action (MODEL.md
    /// §9; DDPG takes its networks and optimiser from this section too).
    pub ddpg_noise_std: f64,
    /// Steps of the tier-1 return before the bootstrap (1: the one-step target of the
    /// paper; n > 1: Σ γ^i r_{t+i} over n steps, bootstrapped with γ^n; SAC and DDPG).
    /// Default 3, a departure (README "Departures from the paper").
    pub n_step: usize,
    /// Tier 1's speed mapping (SAC and DDPG). Default cartesian, a departure (the paper's:
    /// affine).
    pub speed_map: SpeedMap,
    /// Tier-1 reward normalisation (SAC and DDPG); default none, the paper's.
    pub reward_norm: RewardNorm,
    /// c, the factor of every tier-1 reward a batch carries (after `reward_norm`); default
    /// 1, the paper's.
    pub reward_scale: f64,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            lr: 3e-4,
            alpha_lr: 0.0,
            alpha0: 0.2,
            target_entropy: -3.0,
            gamma: 0.99,
            tau: 0.999,
            buffer: 131072,
            batch: 128,
            alpha_min: 0.0,
            bc_weight: 0.0,
            bc_decay_episodes: 0,
            ddpg_noise_std: 0.1,
            n_step: 3,
            speed_map: SpeedMap::Cartesian,
            reward_norm: RewardNorm::None,
            reward_scale: 1.0,
        }
    }
}

/// Which next observation a DQN transition stores (MODEL.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NextObs {
    /// `o_u^{D,t+1}[k]`: same sub-slot of the next slot (Algorithm 1).
    SameSubslot,
    /// `o_u^{D,t}[k+1]` (and the next slot's first sub-slot after the last).
    NextSubslot,
}

/// Which actions the DQN target's max runs over (`dqn.target_actions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetActions {
    /// Every WN (the paper's `max_a'`).
    All,
    /// The WNs the UAV knows to be I-nodes at the next observation (only they can be
    /// associated; the others' Q-values are never trained).
    KnownInodes,
}

/// `[dqn]` (MODEL.md §9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Hidden layer widths. Default [64, 64] (the paper: three of 256).
    pub hidden: Vec<usize>,
    pub lr_start: f64,
    pub lr_end: f64,
    pub eps_start: f64,
    pub eps_end: f64,
    pub gamma: f64,
    pub target_sync: usize,
    pub buffer: usize,
    pub batch: usize,
    pub next_obs: NextObs,
    /// Huber threshold δ on the TD error; 0: the paper's ½·MSE. Default 1.
    pub huber_delta: f64,
    /// Global gradient-norm limit of each update; 0: no clipping (the paper's). Default 10.
    pub grad_clip_norm: f64,
    /// Double-DQN target (the evaluate net picks a', the target net values it). Default
    /// on (the paper: off).
    pub double: bool,
    /// Default `known_inodes` (the paper: `all`).
    pub target_actions: TargetActions,
}

impl DqnConfig {
    /// The stabilisers of the DQN update these keys select.
    pub fn stability(&self) -> crate::agents::dqn::DqnStability {
        let on = |v: f64| (v > 0.0).then_some(v);
        crate::agents::dqn::DqnStability {
            huber_delta: on(self.huber_delta),
            grad_clip_norm: on(self.grad_clip_norm),
            double: self.double,
        }
    }
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            lr_start: 0.01,
            lr_end: 1e-6,
            eps_start: 0.9,
            eps_end: 0.02,
            gamma: 0.99,
            target_sync: 100,
            buffer: 131072,
            batch: 128,
            next_obs: NextObs::SameSubslot,
            huber_delta: 1.0,
            grad_clip_norm: 10.0,
            double: true,
            target_actions: TargetActions::KnownInodes,
        }
    }
}

/// Which implementation trains the networks. Both compute the same updates and
/// read each other's checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// candle autograd: the reference.
    Candle,
    /// Hand-written forward/backward on preallocated buffers with gemm (src/agents/fused).
    Fused,
}

/// Who flies tier 1 during the warm-up slots (`train.warm_up_policy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmUpPolicy {
    /// Uniform random actions in (−1, 1)³ (SB3's `learning_starts`).
    Uniform,
    /// The `greedy` reference, its actions stored as their squashed pre-images: learning
    /// from demonstrations (our addition; greedy knows the WN positions, the learners do not).
    Greedy,
}

impl WarmUpPolicy {
    /// The key's value as the TOML spells it.
    pub fn name(self) -> &'static str {
        match self {
            WarmUpPolicy::Uniform => "uniform",
            WarmUpPolicy::Greedy => "greedy",
        }
    }
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub episodes: usize,
    pub seed: u64,
    pub updates_per_slot: usize,
    pub checkpoint_every: usize,
    /// Our addition: the training backend.
    pub backend: Backend,
    /// Warm-up: for the run's first this many slots tier 1 takes `warm_up_policy`'s actions
    /// and makes no gradient step (as SB3's `learning_starts`); 0: none, the paper's.
    pub random_steps: usize,
    pub warm_up_policy: WarmUpPolicy,
    /// Our addition (as SB3's `EvalCallback`): every this many training episodes, and after
    /// the last, the test stage is played on `validate_episodes` episodes of seeds
    /// `validate_seed`, `validate_seed + 1`, …, and the best policy so far is kept in the
    /// run's `best/` folder. Default every 10 episodes, on 20; 0: never, the paper's.
    pub validate_every: usize,
    pub validate_episodes: usize,
    pub validate_seed: u64,
    /// What "best" means (`train.validate_score`).
    pub validate_score: ValidateScore,
}

/// How a validation is scored (`train.validate_score`); ties go to the higher mean
/// C_total, then to the earlier validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValidateScore {
    /// The mean over the validation episodes of C_total where every constraint holds (all
    /// W WNs at C_min, every UAV at or above B_U^min, no safety violation) and 0 where not.
    Constrained,
    /// The mean C_total, constraints ignored.
    CTotal,
}

impl ValidateScore {
    /// The key's value as the TOML spells it.
    pub fn name(self) -> &'static str {
        match self {
            ValidateScore::Constrained => "constrained",
            ValidateScore::CTotal => "c_total",
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            episodes: 2000,
            seed: 1,
            updates_per_slot: 1,
            checkpoint_every: 50,
            backend: Backend::Fused,
            random_steps: 0,
            warm_up_policy: WarmUpPolicy::Uniform,
            validate_every: 10,
            validate_episodes: 20,
            validate_seed: 2_000_001,
            validate_score: ValidateScore::Constrained,
        }
    }
}

/// How a learned scheme's tier 1 acts in the test stage (`schemes.test_tier1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TestTier1 {
    /// The deterministic action (SAC: tanh(mean); DDPG: μ(o)), MODEL.md §10.
    Mean,
    /// The training stage's stochastic action (SAC: a sample of π; DDPG: μ(o) plus its
    /// noise), drawn from a stream seeded by the episode and the UAV: our addition.
    Sample,
}

/// How a learned scheme's tier 2 decides in the test stage (`schemes.test_tier2`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TestTier2 {
    /// The scheme's own rule: its greedy DQN, or random orders for `random-wdc` (MODEL.md §10).
    Learned,
    /// Random orders for every learned scheme, as `random-wdc`'s: our addition, to measure
    /// what a trained DQN adds to its tier 1.
    Random,
}

/// `[schemes]` (MODEL.md §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SchemesConfig {
    pub phase_split_grid: Vec<usize>,
    pub test_tier1: TestTier1,
    pub test_tier2: TestTier2,
    /// Which policy of a trained run the test stage plays (`schemes.test_checkpoint`).
    /// Default the best validated one, a departure (the paper's: the last).
    pub test_checkpoint: TestCheckpoint,
    /// Our addition: the learned schemes' tier-1 actions pass the separation shield
    /// (`schemes::shield`) in the stages of `shield_stages`. Default on, a departure; false:
    /// the paper's (ξ4·b_SD only).
    pub separation_shield: bool,
    /// Who yields under the shield (`schemes.shield_rule`).
    pub shield_rule: ShieldRule,
    /// Where the shield applies (`schemes.shield_stages`).
    pub shield_stages: ShieldStages,
}

impl SchemesConfig {
    /// The shield's rule in training and validation where it applies there, else `None`.
    pub fn shield_in_training(&self) -> Option<ShieldRule> {
        match self.shield_stages {
            ShieldStages::All => self.shield_at_test(),
            ShieldStages::Test => None,
        }
    }

    /// The shield's rule in `eval`'s test stage where `schemes.separation_shield` is on,
    /// else `None`.
    pub fn shield_at_test(&self) -> Option<ShieldRule> {
        self.separation_shield.then_some(self.shield_rule)
    }
}

/// Where the separation shield applies (`schemes.shield_stages`, our addition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShieldStages {
    /// Training, validation and `eval`'s test stage: the replay stores the flown replacement.
    All,
    /// `eval`'s test stage only: training and validation fly the learners' own actions, so
    /// a run trains and validates the same with the shield on or off.
    Test,
}

/// Who yields under the separation shield (`schemes.shield_rule`, our addition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShieldRule {
    /// UAVs in index order, each against the lower-index ones' planned positions: UAV 1
    /// never yields, and a boxed-in UAV keeps its action.
    Ordered,
    /// `Ordered`, then each lower-index UAV still too close to a boxed-in one is turned or
    /// stopped where that clears every other UAV's planned position.
    Mutual,
}

/// Which policy of a trained run the test stage plays (`schemes.test_checkpoint`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TestCheckpoint {
    /// The newest checkpoint's, as MODEL.md §10 (the policy after the last training episode).
    Last,
    /// The one the run's validations scored best (`train.validate_every`): our addition.
    Best,
}

impl Default for SchemesConfig {
    fn default() -> Self {
        Self {
            phase_split_grid: vec![50, 100, 150, 200, 250],
            test_tier1: TestTier1::Mean,
            test_tier2: TestTier2::Learned,
            test_checkpoint: TestCheckpoint::Best,
            separation_shield: true,
            shield_rule: ShieldRule::Mutual,
            shield_stages: ShieldStages::Test,
        }
    }
}
