//! An independent, deliberately plain re-implementation of the environment of MODEL.md
//! (§1–§8, §11, §14), written from the contract alone, compared with
//! `mahdrl simulate --policy trace` on random scenarios and random traces.
//!
//! Every quantity of every output CSV (episodes, slots, wn_trace, uav_trace, schedule) must
//! agree with the reference to 1e-7 relative (absolute floor 1e-12); integers exactly.

use mahdrl::config::{Airframe, Config, HarvesterModel, TxEnergy, WetRatio};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

mod common;
use common::{
    model_config, EPISODES_HEADER, SCHEDULE_HEADER, SLOTS_HEADER, UAV_TRACE_HEADER, WN_TRACE_HEADER,
};

// ------------------------------------------------------------------------------------------
// A small deterministic random number generator (SplitMix64), so the test needs no crate API.
// ------------------------------------------------------------------------------------------

struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unif(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unif()
    }
    fn index(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unif() < p
    }
}

// ------------------------------------------------------------------------------------------
// Reference physics (MODEL.md §2, §3, §6).
// ------------------------------------------------------------------------------------------

fn dbm_to_w(dbm: f64) -> f64 {
    10f64.powf((dbm - 30.0) / 10.0)
}

fn w_to_dbm(w: f64) -> f64 {
    10.0 * w.log10() + 30.0
}

fn hdist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The rotor constants (P0, Pi, U_tip, v0, d0, ρ_air, s, A) of MODEL.md §6.
fn airframe(cfg: &Config) -> [f64; 8] {
    let u = &cfg.uav;
    match u.airframe {
        Airframe::Heavy100n => [580.65, 790.67, 200.0, 7.2, 0.3, 1.225, 0.05, 0.79],
        Airframe::Zeng2019 => [79.86, 88.63, 120.0, 4.03, 0.6, 1.225, 0.05, 0.503],
        Airframe::Custom => [
            u.p0_w,
            u.pi_w,
            u.u_tip,
            u.v0,
            u.d0,
            u.rho_air,
            u.solidity,
            u.rotor_area_m2,
        ],
    }
}

struct Physics {
    cfg: Config,
}

impl Physics {
    /// Channel gain G at horizontal distance r (§2).
    fn gain(&self, r: f64) -> f64 {
        let c = &self.cfg.channel;
        let h = c.altitude_m;
        let d = (r * r + h * h).sqrt();
        let beta_deg = (h / d).asin() * 180.0 / PI;
        let p_los = 1.0 / (1.0 + c.los_a * (-c.los_b * (beta_deg - c.los_a)).exp());
        let g0 = 10f64.powf(c.g0_db / 10.0);
        p_los * g0 * d.powf(-c.alpha_los) + (1.0 - p_los) * g0 * d.powf(-c.alpha_nlos)
    }

    /// The harvester's f(p) (§3), p in watts.
    fn f(&self, p: f64) -> f64 {
        let h = &self.cfg.harvester;
        match h.model {
            HarvesterModel::Piecewise => {
                let x = w_to_dbm(p);
                let c = &h.efficiency_curve;
                let eta = if x <= c[0][0] {
                    c[0][1]
                } else if x >= c[c.len() - 1][0] {
                    c[c.len() - 1][1]
                } else {
                    let mut e = c[c.len() - 1][1];
                    for i in 0..c.len() - 1 {
                        if x >= c[i][0] && x < c[i + 1][0] {
                            e = c[i][1]
                                + (c[i + 1][1] - c[i][1]) * (x - c[i][0]) / (c[i + 1][0] - c[i][0]);
                            break;
                        }
                    }
                    e
                };
                eta * p
            }
            HarvesterModel::Logistic => {
                let (m, a, b) = (h.logistic_m_w, h.logistic_a, h.logistic_b_w);
                let omega = 1.0 / (1.0 + (a * b).exp());
                let phi = |p: f64| {
                    let psi = m / (1.0 + (-a * (p - b)).exp());
                    (psi - m * omega) / (1.0 - omega)
                };
                phi(p) - phi(dbm_to_w(h.sensitivity_dbm))
            }
        }
    }

    /// P̄(p): zero below the sensitivity, f(P_sat) above the saturation (§3).
    fn harvested_power(&self, p: f64) -> f64 {
        let h = &self.cfg.harvester;
        let p_sen = dbm_to_w(h.sensitivity_dbm);
        let p_sat = dbm_to_w(h.saturation_dbm);
        if p < p_sen {
            0.0
        } else if p < p_sat {
            self.f(p)
        } else {
            self.f(p_sat)
        }
    }

    /// Rotary-wing propulsion power P_pro(V) (§6).
    fn propulsion(&self, v: f64) -> f64 {
        let [p0, pi, u_tip, v0, d0, rho, s, a] = airframe(&self.cfg);
        let blade = p0 * (1.0 + 3.0 * v * v / (u_tip * u_tip));
        let induced =
            pi * ((1.0 + v.powi(4) / (4.0 * v0.powi(4))).sqrt() - v * v / (2.0 * v0 * v0)).sqrt();
        let parasite = 0.5 * d0 * rho * s * a * v.powi(3);
        blade + induced + parasite
    }
}

// ------------------------------------------------------------------------------------------
// Traces and the reference episode (§4–§8, §11).
// ------------------------------------------------------------------------------------------

/// What the trace policy says: per slot and UAV (heading, speed, wet); per slot, sub-slot
/// and UAV an optional requested WN (0-based).
#[derive(Clone, Default)]
struct Trace {
    actions: Vec<Vec<(f64, f64, bool)>>,
    requests: Vec<Vec<Vec<Option<usize>>>>,
}

trait Driver {
    /// Tier-1 action of UAV u (0-based) in slot t (1-based).
    fn action(&mut self, t: usize, u: usize, inode: &[bool]) -> (f64, f64, bool);
    /// Requested WN (0-based) of UAV u in sub-slot k (1-based) of slot t.
    fn request(&mut self, t: usize, k: usize, u: usize, inode: &[bool]) -> Option<usize>;
}

struct Replay<'a>(&'a Trace);

impl Driver for Replay<'_> {
    fn action(&mut self, t: usize, u: usize, _: &[bool]) -> (f64, f64, bool) {
        self.0.actions[t - 1][u]
    }
    fn request(&mut self, t: usize, k: usize, u: usize, _: &[bool]) -> Option<usize> {
        self.0.requests[t - 1][k - 1][u]
    }
}

/// How random traces are drawn.
#[derive(Clone)]
struct GenOpts {
    wet_p: f64,
    /// Typical speed is uniform in [0, speed_frac·V_max]; sometimes 0 or exactly V_max.
    speed_frac: f64,
    silent_p: f64,
    /// Probability of asking for a (currently) I-node rather than any WN.
    inode_p: f64,
    /// UAVs (0-based) that always hover.
    hover: Vec<usize>,
}

impl Default for GenOpts {
    fn default() -> Self {
        Self {
            wet_p: 0.65,
            speed_frac: 0.4,
            silent_p: 0.2,
            inode_p: 0.6,
            hover: vec![],
        }
    }
}

/// Draws a random trace while the reference runs (so requests can target current
/// I-nodes and make association contested) and records it.
struct Generator {
    rng: SplitMix,
    opts: GenOpts,
    v_max: f64,
    wns: usize,
    trace: Trace,
}

impl Driver for Generator {
    fn action(&mut self, t: usize, u: usize, _: &[bool]) -> (f64, f64, bool) {
        let heading = self.rng.range(0.0, 2.0 * PI);
        let roll = self.rng.unif();
        let speed = if self.opts.hover.contains(&u) || roll < 0.2 {
            0.0
        } else if roll < 0.27 {
            self.v_max
        } else {
            self.rng.range(0.0, self.opts.speed_frac * self.v_max)
        };
        let wet = self.rng.chance(self.opts.wet_p);
        if self.trace.actions.len() < t {
            self.trace.actions.push(vec![]);
        }
        self.trace.actions[t - 1].push((heading, speed, wet));
        (heading, speed, wet)
    }

    fn request(&mut self, t: usize, k: usize, _u: usize, inode: &[bool]) -> Option<usize> {
        let inodes: Vec<usize> = (0..self.wns).filter(|&w| inode[w]).collect();
        let req = if self.rng.chance(self.opts.silent_p) {
            None
        } else if !inodes.is_empty() && self.rng.chance(self.opts.inode_p) {
            Some(inodes[self.rng.index(inodes.len())])
        } else {
            Some(self.rng.index(self.wns))
        };
        if self.trace.requests.len() < t {
            self.trace.requests.push(vec![]);
        }
        if self.trace.requests[t - 1].len() < k {
            self.trace.requests[t - 1].push(vec![]);
        }
        self.trace.requests[t - 1][k - 1].push(req);
        req
    }
}

#[derive(Clone, Debug)]
struct SchedOut {
    wn: usize, // 1-based, 0 = silent
    sinr: f64,
    data: f64,
    dqn_reward: f64,
}

#[derive(Clone, Debug)]
struct SlotOut {
    c_total_cum: f64,
    inodes: usize,
    wn_type: Vec<bool>,
    wn_battery: Vec<f64>,
    wn_harvested: Vec<f64>,
    wn_data: Vec<f64>,
    wn_hoe: Vec<i64>,
    uav_xy: Vec<[f64; 2]>,
    uav_speed: Vec<f64>,
    uav_wet: Vec<bool>,
    uav_battery: Vec<f64>,
    uav_energy: Vec<f64>,
    /// [b_wet, b_wdc, b_es, b_sd, reward] per UAV.
    uav_reward: Vec<[f64; 5]>,
    /// [k][u]
    schedule: Vec<Vec<SchedOut>>,
}

#[derive(Clone, Debug)]
struct EpisodeOut {
    slots: Vec<SlotOut>,
    c_total: f64,
    wn_min_data: f64,
    wn_cmin_met: usize,
    uav_min_end_battery: f64,
    uav_battery_ok: bool,
    safety_violations: usize,
}

/// F[t] from B_w[t] and F[t−1] (§4).
fn node_type(cfg: &Config, b: f64, prev: bool) -> bool {
    if b >= cfg.wn.b_i_j {
        true
    } else if b <= cfg.wn.b_e_j {
        false
    } else {
        prev
    }
}

/// H[t] from F[t], H[t−1] and E_har[t−1] (§8).
fn hoe(e_exp: f64, inode: bool, h_prev: i64, har_prev: f64) -> i64 {
    if inode {
        0
    } else if har_prev < e_exp {
        h_prev + 1
    } else {
        (h_prev - 1).max(1)
    }
}

fn run_reference(cfg: &Config, drv: &mut dyn Driver) -> EpisodeOut {
    let ph = Physics { cfg: cfg.clone() };
    let s = &cfg.scenario;
    let (nu, nw, nt, nk) = (s.uavs, s.wns, s.slots, s.subslots);
    let theta = s.slot_s;
    let rho = theta / nk as f64;
    let area = s.area_m;
    let wn_pos = s.wn_positions.clone().expect("explicit wn_positions");
    let mut q = s.uav_start.clone().expect("explicit uav_start");
    let mut bw = s.wn_battery0_j.clone().expect("explicit wn_battery0_j");
    let mut bu = vec![cfg.uav.battery_max_j; nu];

    let (b_e, b_i, bw_max) = (cfg.wn.b_e_j, cfg.wn.b_i_j, cfg.wn.battery_max_j);
    let e_exp = (b_i - b_e) / nt as f64;
    let tau_tx = match cfg.power.tx_energy {
        TxEnergy::Slot => theta,
        TxEnergy::Subslot => rho,
    };
    let (p_u, p_w, p_i) = (cfg.power.uav_wet_w, cfg.power.wn_tx_w, cfg.power.uav_rx_w);
    let sigma2 = dbm_to_w(cfg.channel.noise_dbm);
    let d_cov = cfg.wn.report_range_m;
    let only_in_range = cfg.wn.harvest_within_report_range;
    let c_min = cfg.wn.c_min;
    let xi = cfg.reward.xi;
    let b_min = cfg.uav.battery_min_j;
    let d_min = cfg.uav.safe_distance_m;
    assert_eq!(cfg.reward.wet_ratio, WetRatio::Harvested);

    // Slot 1: F[0] = 0, H[0] = 0, E_har[0] = 0; every UAV knows every WN's true state.
    let mut f: Vec<bool> = bw.iter().map(|&b| node_type(cfg, b, false)).collect();
    let mut h: Vec<i64> = f.iter().map(|&i| hoe(e_exp, i, 0, 0.0)).collect();
    let mut cum = vec![0.0; nw];
    let mut obs_b: Vec<Vec<f64>> = vec![bw.clone(); nu];
    let mut obs_c: Vec<Vec<f64>> = vec![cum.clone(); nu];
    let mut safety = 0;
    let mut slots = Vec::with_capacity(nt);

    for t in 1..=nt {
        // 4. tier-1 actions (grounded UAVs: V = 0, Z = 0, silent, E_u = 0).
        let grounded: Vec<bool> = bu.iter().map(|&b| b <= 0.0).collect();
        let mut heading = vec![0.0; nu];
        let mut speed = vec![0.0; nu];
        let mut z = vec![false; nu];
        for u in 0..nu {
            let (phi, v, wet) = drv.action(t, u, &f);
            if !grounded[u] {
                heading[u] = phi;
                speed[u] = v;
                z[u] = wet;
            }
        }

        // 5. WET.
        let mut har = vec![0.0; nw];
        let mut e_uw = vec![vec![0.0; nw]; nu];
        for w in 0..nw {
            if f[w] {
                continue; // I-nodes harvest nothing
            }
            let mut p_sum = 0.0;
            for u in 0..nu {
                let r = hdist(q[u], wn_pos[w]);
                if z[u] && (!only_in_range || r <= d_cov) {
                    let p = p_u * ph.gain(r);
                    p_sum += p;
                    e_uw[u][w] = ph.harvested_power(p) * theta;
                }
            }
            har[w] = ph.harvested_power(p_sum) * theta;
        }

        // 6. sub-slots: association in UAV index order, SINR, data, tier-2 reward.
        let shared: Vec<f64> = (0..nu)
            .map(|u| {
                (0..nw)
                    .filter(|&w| f[w])
                    .map(|w| obs_c[u][w] - ((t - 1) as f64 / nt as f64) * c_min)
                    .sum()
            })
            .collect();
        let mut c_t = vec![0.0; nw];
        let mut n_w = vec![0usize; nw];
        let mut n_u = vec![0usize; nu];
        let mut schedule = Vec::with_capacity(nk);
        for k in 1..=nk {
            let mut taken = vec![false; nw];
            let mut assoc: Vec<Option<usize>> = vec![None; nu];
            for u in 0..nu {
                let req = drv.request(t, k, u, &f);
                if grounded[u] {
                    continue;
                }
                if let Some(w) = req {
                    if f[w] && !taken[w] {
                        taken[w] = true;
                        assoc[u] = Some(w);
                    }
                }
            }
            let transmitting: Vec<usize> = assoc.iter().flatten().copied().collect();
            let mut row = Vec::with_capacity(nu);
            for u in 0..nu {
                match assoc[u] {
                    Some(w) => {
                        let signal = p_w * ph.gain(hdist(q[u], wn_pos[w]));
                        let interference: f64 = transmitting
                            .iter()
                            .filter(|&&j| j != w)
                            .map(|&j| p_w * ph.gain(hdist(q[u], wn_pos[j])))
                            .sum();
                        let sinr = signal / (interference + sigma2);
                        let m = (1.0 + sinr).log2() * rho;
                        c_t[w] += m;
                        n_w[w] += 1;
                        n_u[u] += 1;
                        row.push(SchedOut {
                            wn: w + 1,
                            sinr,
                            data: m,
                            dqn_reward: m + shared[u],
                        });
                    }
                    None => row.push(SchedOut {
                        wn: 0,
                        sinr: 0.0,
                        data: 0.0,
                        dqn_reward: shared[u],
                    }),
                }
            }
            schedule.push(row);
        }

        // 7. batteries, UAV energy, positions.
        let bw_next: Vec<f64> = (0..nw)
            .map(|w| {
                if f[w] {
                    (bw[w] - n_w[w] as f64 * p_w * tau_tx).max(0.0)
                } else {
                    (bw[w] + har[w]).min(bw_max)
                }
            })
            .collect();
        let mut q_next = q.clone();
        let mut v_eff = vec![0.0; nu];
        let mut e_u = vec![0.0; nu];
        let mut bu_next = bu.clone();
        for u in 0..nu {
            let nx = (q[u][0] + speed[u] * theta * heading[u].cos()).clamp(0.0, area[0]);
            let ny = (q[u][1] + speed[u] * theta * heading[u].sin()).clamp(0.0, area[1]);
            q_next[u] = [nx, ny];
            v_eff[u] = hdist(q_next[u], q[u]) / theta;
            e_u[u] = if grounded[u] {
                0.0
            } else {
                ph.propulsion(v_eff[u]) * theta
                    + if z[u] { p_u * theta } else { 0.0 }
                    + n_u[u] as f64 * p_i * rho
            };
            bu_next[u] = (bu[u] - e_u[u]).max(0.0);
        }

        // 8. accumulated data.
        for w in 0..nw {
            cum[w] += c_t[w];
        }

        // 9. observation of slot t+1.
        let f_next: Vec<bool> = (0..nw).map(|w| node_type(cfg, bw_next[w], f[w])).collect();
        let h_next: Vec<i64> = (0..nw)
            .map(|w| hoe(e_exp, f_next[w], h[w], har[w]))
            .collect();
        let mut obs_b_next = obs_b.clone();
        let mut obs_c_next = obs_c.clone();
        for u in 0..nu {
            for w in 0..nw {
                if f_next[w] || hdist(q_next[u], wn_pos[w]) <= d_cov {
                    obs_b_next[u][w] = bw_next[w];
                    obs_c_next[u][w] = cum[w];
                }
            }
        }

        // 10. tier-1 rewards of slot t.
        let b_wdc: f64 = (0..nw)
            .filter(|&w| f[w])
            .map(|w| cum[w] - (t as f64 / nt as f64) * c_min)
            .sum();
        let mut uav_reward = Vec::with_capacity(nu);
        let mut violated = false;
        for u in 0..nu {
            let mut n = 0.0;
            let mut weighted = 0.0;
            for w in (0..nw).filter(|&w| !f[w]) {
                let db = obs_b_next[u][w] - obs_b[u][w];
                if db > 0.0 && har[w] > 0.0 {
                    n += e_uw[u][w] / har[w];
                }
                let weight = if cfg.reward.hoe { h[w] as f64 } else { 1.0 };
                weighted += weight * db;
            }
            let b_wet = n * weighted;
            let b_es = bu_next[u] - b_min;
            let close = (0..nu).any(|j| j != u && hdist(q_next[u], q_next[j]) < d_min);
            violated |= close;
            let b_sd = if close { -1.0 } else { 0.0 };
            let r = xi[0] * b_wet + xi[1] * b_wdc + xi[2] * b_es + xi[3] * b_sd;
            uav_reward.push([b_wet, b_wdc, b_es, b_sd, r]);
        }
        if violated {
            safety += 1;
        }

        slots.push(SlotOut {
            c_total_cum: cum.iter().sum(),
            inodes: f.iter().filter(|&&i| i).count(),
            wn_type: f.clone(),
            wn_battery: bw.clone(),
            wn_harvested: har.clone(),
            wn_data: c_t.clone(),
            wn_hoe: h.clone(),
            uav_xy: q.clone(),
            uav_speed: v_eff.clone(),
            uav_wet: z.clone(),
            uav_battery: bu.clone(),
            uav_energy: e_u.clone(),
            uav_reward,
            schedule,
        });

        bw = bw_next;
        f = f_next;
        h = h_next;
        obs_b = obs_b_next;
        obs_c = obs_c_next;
        q = q_next;
        bu = bu_next;
    }

    EpisodeOut {
        slots,
        c_total: cum.iter().sum(),
        wn_min_data: cum.iter().copied().fold(f64::INFINITY, f64::min),
        wn_cmin_met: cum.iter().filter(|&&c| c >= c_min).count(),
        uav_min_end_battery: bu.iter().copied().fold(f64::INFINITY, f64::min),
        uav_battery_ok: bu.iter().all(|&b| b >= b_min),
        safety_violations: safety,
    }
}

// ------------------------------------------------------------------------------------------
// Writing the scenario, running the binary, reading its CSVs.
// ------------------------------------------------------------------------------------------

fn write_trace(dir: &Path, tr: &Trace) {
    std::fs::create_dir_all(dir).unwrap();
    let mut a = String::from("slot,uav,heading,speed,wet\n");
    for (t, row) in tr.actions.iter().enumerate() {
        for (u, &(phi, v, wet)) in row.iter().enumerate() {
            writeln!(a, "{},{},{},{},{}", t + 1, u + 1, phi, v, u8::from(wet)).unwrap();
        }
    }
    std::fs::write(dir.join("actions.csv"), a).unwrap();
    let mut r = String::from("slot,subslot,uav,wn\n");
    for (t, slot) in tr.requests.iter().enumerate() {
        for (k, sub) in slot.iter().enumerate() {
            for (u, req) in sub.iter().enumerate() {
                if let Some(w) = req {
                    writeln!(r, "{},{},{},{}", t + 1, k + 1, u + 1, w + 1).unwrap();
                }
            }
        }
    }
    std::fs::write(dir.join("requests.csv"), r).unwrap();
}

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("{}: cannot read: {e}", path.display()));
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap_or_default()
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Csv { header, rows }
    }
    fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }
}

fn num(s: &str) -> f64 {
    s.parse()
        .unwrap_or_else(|_| panic!("not a number in output: {s:?}"))
}

fn int(s: &str) -> i64 {
    s.parse()
        .unwrap_or_else(|_| panic!("not an integer in output: {s:?}"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-7 * a.abs().max(b.abs()) + 1e-12
}

#[derive(Default)]
struct Mismatches {
    count: usize,
    lines: Vec<String>,
}

impl Mismatches {
    fn push(&mut self, line: String) {
        self.count += 1;
        if self.lines.len() < 40 {
            self.lines.push(line);
        }
    }
    fn num(&mut self, what: &str, got: f64, want: f64) {
        if !close(got, want) {
            self.push(format!("{what}: binary {got:e}, reference {want:e}"));
        }
    }
    fn int(&mut self, what: &str, got: i64, want: i64) {
        if got != want {
            self.push(format!("{what}: binary {got}, reference {want}"));
        }
    }
}

/// Compares every output file in `out` with the reference episodes.
fn compare(out: &Path, cfg: &Config, eps: &[EpisodeOut], seed: u64) -> Mismatches {
    let s = &cfg.scenario;
    let (nu, nw, nt, nk) = (s.uavs, s.wns, s.slots, s.subslots);
    let ne = eps.len();
    let mut mm = Mismatches::default();

    let load = |name: &str, header: &str, rows: usize| -> Csv {
        let c = Csv::read(&out.join(name));
        assert_eq!(c.header.join(","), header, "{name} header");
        assert_eq!(c.rows.len(), rows, "{name} row count");
        c
    };

    // episodes.csv
    let c = load("episodes.csv", EPISODES_HEADER, ne);
    for row in &c.rows {
        assert_eq!(row[0], "trace");
        let e = int(&row[c.col("episode")]) as usize;
        let r = &eps[e - 1];
        let w = |n: &str| format!("episodes.csv episode {e} {n}");
        mm.int(
            &w("seed"),
            int(&row[c.col("seed")]),
            (seed + e as u64 - 1) as i64,
        );
        mm.num(&w("c_total"), num(&row[c.col("c_total")]), r.c_total);
        mm.num(
            &w("wn_min_data"),
            num(&row[c.col("wn_min_data")]),
            r.wn_min_data,
        );
        mm.int(
            &w("wn_cmin_met"),
            int(&row[c.col("wn_cmin_met")]),
            r.wn_cmin_met as i64,
        );
        mm.num(
            &w("uav_min_end_battery_j"),
            num(&row[c.col("uav_min_end_battery_j")]),
            r.uav_min_end_battery,
        );
        mm.int(
            &w("uav_battery_ok"),
            int(&row[c.col("uav_battery_ok")]),
            i64::from(r.uav_battery_ok),
        );
        mm.int(
            &w("safety_violations"),
            int(&row[c.col("safety_violations")]),
            r.safety_violations as i64,
        );
    }

    // slots.csv
    let c = load("slots.csv", SLOTS_HEADER, ne * nt);
    let mut seen = HashMap::new();
    for row in &c.rows {
        let (e, t) = (int(&row[1]) as usize, int(&row[2]) as usize);
        assert!(seen.insert((e, t), ()).is_none(), "slots.csv duplicate row");
        let r = &eps[e - 1].slots[t - 1];
        let w = |n: &str| format!("slots.csv ep {e} slot {t} {n}");
        mm.num(&w("c_total_cum"), num(&row[3]), r.c_total_cum);
        mm.int(&w("inodes"), int(&row[4]), r.inodes as i64);
    }

    // wn_trace.csv
    let c = load("wn_trace.csv", WN_TRACE_HEADER, ne * nt * nw);
    let mut seen = HashMap::new();
    for row in &c.rows {
        let (e, t, wn) = (
            int(&row[1]) as usize,
            int(&row[2]) as usize,
            int(&row[3]) as usize,
        );
        assert!(seen.insert((e, t, wn), ()).is_none(), "wn_trace duplicate");
        let r = &eps[e - 1].slots[t - 1];
        let i = wn - 1;
        let w = |n: &str| format!("wn_trace.csv ep {e} slot {t} wn {wn} {n}");
        mm.int(&w("node_type"), int(&row[4]), i64::from(r.wn_type[i]));
        mm.num(&w("battery_j"), num(&row[5]), r.wn_battery[i]);
        mm.num(&w("harvested_j"), num(&row[6]), r.wn_harvested[i]);
        mm.num(&w("data"), num(&row[7]), r.wn_data[i]);
        mm.int(&w("hoe"), int(&row[8]), r.wn_hoe[i]);
    }

    // uav_trace.csv
    let c = load("uav_trace.csv", UAV_TRACE_HEADER, ne * nt * nu);
    let mut seen = HashMap::new();
    for row in &c.rows {
        let (e, t, uav) = (
            int(&row[1]) as usize,
            int(&row[2]) as usize,
            int(&row[3]) as usize,
        );
        assert!(
            seen.insert((e, t, uav), ()).is_none(),
            "uav_trace duplicate"
        );
        let r = &eps[e - 1].slots[t - 1];
        let u = uav - 1;
        let w = |n: &str| format!("uav_trace.csv ep {e} slot {t} uav {uav} {n}");
        mm.num(&w("x"), num(&row[4]), r.uav_xy[u][0]);
        mm.num(&w("y"), num(&row[5]), r.uav_xy[u][1]);
        mm.num(&w("speed"), num(&row[6]), r.uav_speed[u]);
        mm.int(&w("wet"), int(&row[7]), i64::from(r.uav_wet[u]));
        mm.num(&w("battery_j"), num(&row[8]), r.uav_battery[u]);
        mm.num(&w("energy_j"), num(&row[9]), r.uav_energy[u]);
        let names = ["b_wet", "b_wdc", "b_es", "b_sd", "reward"];
        for (j, n) in names.iter().enumerate() {
            mm.num(&w(n), num(&row[10 + j]), r.uav_reward[u][j]);
        }
    }

    // schedule.csv
    let c = load("schedule.csv", SCHEDULE_HEADER, ne * nt * nk * nu);
    let mut seen = HashMap::new();
    for row in &c.rows {
        let (e, t, k, uav) = (
            int(&row[1]) as usize,
            int(&row[2]) as usize,
            int(&row[3]) as usize,
            int(&row[4]) as usize,
        );
        assert!(
            seen.insert((e, t, k, uav), ()).is_none(),
            "schedule duplicate"
        );
        let r = &eps[e - 1].slots[t - 1].schedule[k - 1][uav - 1];
        let w = |n: &str| format!("schedule.csv ep {e} slot {t} subslot {k} uav {uav} {n}");
        mm.int(&w("wn"), int(&row[5]), r.wn as i64);
        mm.num(&w("sinr"), num(&row[6]), r.sinr);
        mm.num(&w("data"), num(&row[7]), r.data);
        mm.num(&w("dqn_reward"), num(&row[8]), r.dqn_reward);
    }
    mm
}

/// What a scenario exercised, to make sure the random cases really cover the features.
#[derive(Default, Debug, Clone, Copy)]
struct Coverage {
    e_to_i: usize,
    i_to_e: usize,
    served: usize,
    contested: usize,
    interfered: usize,
    partial_harvest: usize,
    saturated: usize,
    grounded: usize,
    unsafe_slots: usize,
    clipped: usize,
}

fn coverage(cfg: &Config, ep: &EpisodeOut, tr: &Trace) -> Coverage {
    let mut c = Coverage::default();
    let ph = Physics { cfg: cfg.clone() };
    let sat = ph.harvested_power(dbm_to_w(cfg.harvester.saturation_dbm)) * cfg.scenario.slot_s;
    for (i, s) in ep.slots.iter().enumerate() {
        if let Some(n) = ep.slots.get(i + 1) {
            for w in 0..s.wn_type.len() {
                c.e_to_i += usize::from(!s.wn_type[w] && n.wn_type[w]);
                c.i_to_e += usize::from(s.wn_type[w] && !n.wn_type[w]);
            }
            for u in 0..s.uav_xy.len() {
                let (phi, v, _) = tr.actions[i][u];
                let free = [
                    s.uav_xy[u][0] + v * cfg.scenario.slot_s * phi.cos(),
                    s.uav_xy[u][1] + v * cfg.scenario.slot_s * phi.sin(),
                ];
                c.clipped += usize::from(s.uav_battery[u] > 0.0 && hdist(free, n.uav_xy[u]) > 1e-9);
            }
        }
        for (k, row) in s.schedule.iter().enumerate() {
            let served: Vec<usize> = row.iter().filter(|x| x.wn > 0).map(|x| x.wn).collect();
            c.served += served.len();
            c.interfered += usize::from(served.len() > 1);
            let reqs = &tr.requests[i][k];
            for (u, r) in reqs.iter().enumerate() {
                if let Some(w) = r {
                    if s.wn_type[*w] && row[u].wn == 0 {
                        c.contested += 1;
                    }
                }
            }
        }
        for &hv in &s.wn_harvested {
            if hv > 0.0 && hv < sat * (1.0 - 1e-9) {
                c.partial_harvest += 1;
            } else if hv > 0.0 {
                c.saturated += 1;
            }
        }
        c.grounded += s.uav_battery.iter().filter(|&&b| b <= 0.0).count();
        c.unsafe_slots += usize::from(s.uav_reward.iter().any(|r| r[3] < 0.0));
    }
    c
}

/// Builds a scenario, draws a trace, runs reference and binary, compares.
fn run_case(
    name: &str,
    seed: u64,
    episodes: usize,
    setup: impl FnOnce(&mut Config, &mut SplitMix),
    opts: GenOpts,
) -> Coverage {
    let mut rng = SplitMix(seed.wrapping_mul(0x1234_5678_9ABC_DEF1) ^ 0xA5A5);
    let mut cfg = model_config();
    // Small, dense scenarios: UAVs come close to WNs and within d_cov often.
    cfg.scenario.uavs = 2;
    cfg.scenario.wns = 4;
    cfg.scenario.slots = 30;
    cfg.scenario.subslots = 4;
    cfg.scenario.area_m = [60.0, 60.0];
    // A P_W·θ that is not a round fraction of B_E, so no I-node battery lands exactly on B_E.
    cfg.power.wn_tx_w = 1.37e-4;
    setup(&mut cfg, &mut rng);
    let s = &cfg.scenario;
    if cfg.scenario.wn_positions.is_none() {
        let a = s.area_m;
        let p = (0..s.wns)
            .map(|_| [rng.range(0.0, a[0]), rng.range(0.0, a[1])])
            .collect();
        cfg.scenario.wn_positions = Some(p);
    }
    if cfg.scenario.uav_start.is_none() {
        let a = cfg.scenario.area_m;
        let p = (0..cfg.scenario.uavs)
            .map(|_| [rng.range(0.0, a[0]), rng.range(0.0, a[1])])
            .collect();
        cfg.scenario.uav_start = Some(p);
    }
    if cfg.scenario.wn_battery0_j.is_none() {
        let bmax = cfg.wn.battery_max_j;
        let b = (0..cfg.scenario.wns)
            .map(|_| match rng.index(5) {
                0 => bmax,
                1 => cfg.wn.b_e_j,
                2 => rng.range(cfg.wn.b_e_j, cfg.wn.b_i_j),
                _ => rng.range(0.0, bmax),
            })
            .collect();
        cfg.scenario.wn_battery0_j = Some(b);
    }
    cfg.validate()
        .unwrap_or_else(|e| panic!("{name}: invalid test config: {e}"));

    let mut generator = Generator {
        rng: SplitMix(rng.next_u64()),
        opts,
        v_max: cfg.uav.v_max,
        wns: cfg.scenario.wns,
        trace: Trace::default(),
    };
    let first = run_reference(&cfg, &mut generator);
    let trace = generator.trace;
    let mut eps = vec![first];
    for _ in 1..episodes {
        eps.push(run_reference(&cfg, &mut Replay(&trace)));
    }

    let dir = tempfile::tempdir().unwrap();
    let cfg_path = dir.path().join("scenario.toml");
    std::fs::write(&cfg_path, cfg.to_toml_string()).unwrap();
    let trace_dir = dir.path().join("trace");
    write_trace(&trace_dir, &trace);
    let out = dir.path().join("out");
    let run_seed = 7;
    let o = Command::new(env!("CARGO_BIN_EXE_mahdrl"))
        .arg("simulate")
        .arg("--config")
        .arg(&cfg_path)
        .args(["--policy", "trace", "--trace"])
        .arg(&trace_dir)
        .args(["--episodes", &episodes.to_string()])
        .args(["--seed", &run_seed.to_string()])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run mahdrl");
    assert!(
        o.status.success(),
        "{name}: mahdrl failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mm = compare(&out, &cfg, &eps, run_seed);
    if mm.count > 0 {
        // Keep the inputs for a human to look at.
        let keep = std::env::temp_dir().join(format!("mahdrl_reference_{name}_{seed}"));
        let _ = std::fs::remove_dir_all(&keep);
        let _ = std::fs::create_dir_all(&keep);
        let _ = std::fs::copy(&cfg_path, keep.join("scenario.toml"));
        write_trace(&keep.join("trace"), &trace);
        panic!(
            "{name} (seed {seed}): {} mismatches between the binary and the MODEL.md \
             reference (inputs kept in {}):\n{}",
            mm.count,
            keep.display(),
            mm.lines.join("\n")
        );
    }
    let c = coverage(&cfg, &eps[0], &trace);
    eprintln!("{name} seed {seed}: {c:?}"); // shown with --nocapture
    c
}

fn sum(a: Coverage, b: Coverage) -> Coverage {
    Coverage {
        e_to_i: a.e_to_i + b.e_to_i,
        i_to_e: a.i_to_e + b.i_to_e,
        served: a.served + b.served,
        contested: a.contested + b.contested,
        interfered: a.interfered + b.interfered,
        partial_harvest: a.partial_harvest + b.partial_harvest,
        saturated: a.saturated + b.saturated,
        grounded: a.grounded + b.grounded,
        unsafe_slots: a.unsafe_slots + b.unsafe_slots,
        clipped: a.clipped + b.clipped,
    }
}

// ------------------------------------------------------------------------------------------
// Sanity of the reference itself against the numbers quoted in MODEL.md.
// ------------------------------------------------------------------------------------------

#[test]
fn reference_matches_model_md_quoted_numbers() {
    let ph = Physics {
        cfg: model_config(),
    };
    // §2: directly above a WN ≈ 9 dBm; the −10 dBm contour ≈ 12 m away horizontally.
    let above = w_to_dbm(ph.gain(0.0));
    assert!((above - 9.0).abs() < 0.1, "{above}");
    let at12 = w_to_dbm(ph.gain(12.0));
    assert!((at12 + 10.0).abs() < 0.3, "{at12}");
    // §6: hover 1371 W, minimum ≈ 936 W at ≈ 21.5 m/s.
    assert!((ph.propulsion(0.0) - 1371.32).abs() < 1e-9);
    let (mut vmin, mut pmin) = (0.0, f64::INFINITY);
    for i in 0..=3000 {
        let v = i as f64 * 0.01;
        if ph.propulsion(v) < pmin {
            (vmin, pmin) = (v, ph.propulsion(v));
        }
    }
    assert!((pmin - 936.0).abs() < 1.0, "{pmin}");
    assert!((vmin - 21.5).abs() < 0.3, "{vmin}");
    // §3: f(P_sat) with the default table; continuity of the logistic at P_sen.
    let p_sat = dbm_to_w(7.0);
    let want = (0.56 + (0.52 - 0.56) * 2.0 / 3.0) * p_sat;
    assert!(close(ph.harvested_power(p_sat), want));
    assert_eq!(ph.harvested_power(dbm_to_w(-10.0001)), 0.0);
    let mut cfg = model_config();
    cfg.harvester.model = HarvesterModel::Logistic;
    let lg = Physics { cfg };
    assert!(lg.harvested_power(dbm_to_w(-10.0)).abs() < 1e-15);
    assert!(lg.harvested_power(dbm_to_w(0.0)) > 0.0);
    assert!(lg.harvested_power(2.0 * p_sat) == lg.harvested_power(p_sat));
}

// ------------------------------------------------------------------------------------------
// The comparisons.
// ------------------------------------------------------------------------------------------

#[test]
fn default_physics_random_traces() {
    let mut total = Coverage::default();
    for seed in 1..=4 {
        let c = run_case(
            "default",
            seed,
            2,
            |cfg, _| {
                cfg.scenario.uavs = 2;
                cfg.scenario.wns = 4;
                cfg.scenario.slots = 30;
            },
            GenOpts::default(),
        );
        total = sum(total, c);
    }
    for seed in 11..=13 {
        let c = run_case(
            "dense",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 3;
                cfg.scenario.wns = 5;
                cfg.scenario.subslots = 3;
                cfg.scenario.slots = 25;
                cfg.scenario.area_m = [50.0, 40.0];
            },
            GenOpts {
                inode_p: 0.8,
                ..GenOpts::default()
            },
        );
        total = sum(total, c);
    }
    assert!(total.e_to_i > 0, "{total:?}");
    assert!(total.i_to_e > 0, "{total:?}");
    assert!(total.served > 20, "{total:?}");
    assert!(total.contested > 0, "{total:?}");
    assert!(total.interfered > 0, "{total:?}");
    assert!(total.partial_harvest > 0, "{total:?}");
    assert!(total.saturated > 0, "{total:?}");
    assert!(total.clipped > 0, "{total:?}");
}

#[test]
fn four_uavs_no_hoe_harvest_from_everyone() {
    let mut total = Coverage::default();
    for seed in 21..=23 {
        let c = run_case(
            "nohoe_allrange",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 4;
                cfg.scenario.wns = 3;
                cfg.scenario.subslots = 2;
                cfg.scenario.slots = 20;
                cfg.reward.hoe = false;
                cfg.wn.harvest_within_report_range = false;
            },
            GenOpts::default(),
        );
        total = sum(total, c);
    }
    assert!(total.served > 0 && total.e_to_i > 0, "{total:?}");
}

#[test]
fn hoe_on_harvest_from_everyone_wide_range() {
    for seed in 24..=25 {
        run_case(
            "allrange_wide",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 3;
                cfg.scenario.wns = 4;
                cfg.scenario.slots = 25;
                cfg.scenario.area_m = [80.0, 70.0];
                cfg.wn.report_range_m = 35.0;
                cfg.wn.harvest_within_report_range = false;
            },
            GenOpts::default(),
        );
    }
}

#[test]
fn logistic_harvester_subslot_tx_energy() {
    let mut total = Coverage::default();
    for seed in 31..=34 {
        let c = run_case(
            "logistic_subslot",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 3;
                cfg.scenario.wns = 5;
                cfg.scenario.subslots = 3;
                cfg.scenario.slots = 25;
                cfg.scenario.slot_s = 0.5;
                cfg.harvester.model = HarvesterModel::Logistic;
                cfg.power.tx_energy = TxEnergy::Subslot;
                // P_W·ρ is small: a larger P_W makes I-nodes run down within the episode.
                cfg.power.wn_tx_w = 7.3e-4;
            },
            GenOpts {
                inode_p: 0.9,
                silent_p: 0.05,
                ..GenOpts::default()
            },
        );
        total = sum(total, c);
    }
    assert!(total.partial_harvest > 0 && total.served > 0, "{total:?}");
    assert!(total.i_to_e > 0, "{total:?}");
}

#[test]
fn subslot_tx_energy_piecewise() {
    for seed in 35..=36 {
        run_case(
            "subslot_piecewise",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 2;
                cfg.scenario.wns = 3;
                cfg.scenario.subslots = 5;
                cfg.scenario.slots = 30;
                cfg.power.tx_energy = TxEnergy::Subslot;
                cfg.power.wn_tx_w = 9.1e-4;
            },
            GenOpts {
                inode_p: 0.9,
                ..GenOpts::default()
            },
        );
    }
}

#[test]
fn uav_grounding() {
    let mut total = Coverage::default();
    for seed in 41..=43 {
        let c = run_case(
            "grounding",
            seed,
            2,
            |cfg, _| {
                cfg.scenario.uavs = 3;
                cfg.scenario.wns = 4;
                cfg.scenario.slots = 20;
                cfg.uav.battery_max_j = 5000.0;
                cfg.uav.battery_min_j = 100.0;
            },
            GenOpts::default(),
        );
        total = sum(total, c);
    }
    assert!(total.grounded > 0, "{total:?}");
}

#[test]
fn uavs_closer_than_safe_distance() {
    let mut total = Coverage::default();
    for seed in 51..=53 {
        let c = run_case(
            "safety",
            seed,
            1,
            |cfg, rng| {
                cfg.scenario.uavs = 3;
                cfg.scenario.wns = 3;
                cfg.scenario.slots = 20;
                cfg.scenario.area_m = [30.0, 30.0];
                let x = rng.range(5.0, 25.0);
                let y = rng.range(5.0, 25.0);
                // UAVs 1 and 2 start 1.2 m apart and hover; UAV 3 roams (and is clipped
                // into corners, where it can meet others).
                cfg.scenario.uav_start = Some(vec![[x, y], [x + 1.2, y], [x, y + 3.0]]);
            },
            GenOpts {
                hover: vec![0, 1],
                speed_frac: 1.0,
                ..GenOpts::default()
            },
        );
        total = sum(total, c);
    }
    assert!(total.unsafe_slots > 0, "{total:?}");
}

#[test]
fn single_uav_zeng_airframe_long_episode() {
    for seed in 61..=62 {
        run_case(
            "single_zeng",
            seed,
            1,
            |cfg, _| {
                cfg.scenario.uavs = 1;
                cfg.scenario.wns = 6;
                cfg.scenario.subslots = 5;
                cfg.scenario.slots = 40;
                cfg.uav.airframe = Airframe::Zeng2019;
            },
            GenOpts::default(),
        );
    }
}
