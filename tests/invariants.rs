//! Property tests of the environment's invariants (MODEL.md §1–§8, §11) over random
//! scenarios, random tier-1 actions (speeds at 0, at V_max and in between) and random
//! preference orders (full, truncated and silent).

// The checks index several parallel per-UAV / per-WN arrays by the same u, w, k.
#![allow(clippy::needless_range_loop)]

use mahdrl::config::{Config, HarvesterModel, ObserveConfig, TxEnergy, WdcForm, WetRatio};
use mahdrl::env::{node, Env, PreferenceOrders, SlotRecord, Tier1Action};
use mahdrl::schemes::greedy::GreedyPolicy;
use mahdrl::schemes::heuristics::{HoverPolicy, RandomPolicy};
use mahdrl::schemes::{run_episode, Controller};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone)]
struct Scenario {
    uavs: usize,
    wns: usize,
    subslots: usize,
    slots: usize,
    area: [f64; 2],
    scenario_seed: u64,
    env_seed: u64,
    action_seed: u64,
    /// Small batteries so that UAVs run dry and are grounded within T slots.
    small_uav_battery: bool,
    tx_subslot: bool,
    harvest_within_range: bool,
    logistic: bool,
    wet_ratio_battery: bool,
    hoe: bool,
    battery0: [f64; 2],
    wdc_form: WdcForm,
    observe: ObserveConfig,
}

fn scenario() -> impl Strategy<Value = Scenario> {
    (
        (1usize..=5, 1usize..=12, 1usize..=5, 1usize..=8),
        (10.0f64..400.0, 10.0f64..400.0, prop::bool::weighted(0.4)),
        (any::<u64>(), any::<u64>(), any::<u64>()),
        (
            any::<bool>(),
            any::<bool>(),
            prop::bool::weighted(0.8),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
        ),
        (0.0f64..=1.0, 0.0f64..=1.0),
        (
            prop_oneof![
                Just(WdcForm::Cumulative),
                Just(WdcForm::Slot),
                Just(WdcForm::Log)
            ],
            any::<bool>(),
            any::<bool>(),
        ),
    )
        .prop_map(
            |(
                (uavs, wns, subslots, slots),
                (x, y, tiny),
                (scenario_seed, env_seed, action_seed),
                (small_uav_battery, tx_subslot, harvest_within_range, logistic, wrb, hoe),
                (a, b),
                (wdc_form, slot_index, wn_offsets),
            )| {
                // A tiny area puts UAVs within WET range of the WNs.
                let area = if tiny {
                    [x / 10.0 + 1.0, y / 10.0 + 1.0]
                } else {
                    [x, y]
                };
                let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
                Scenario {
                    uavs,
                    wns,
                    subslots,
                    slots,
                    area,
                    scenario_seed,
                    env_seed,
                    action_seed,
                    small_uav_battery,
                    tx_subslot,
                    harvest_within_range,
                    logistic,
                    wet_ratio_battery: wrb,
                    hoe,
                    battery0: [lo * 4e-3, hi * 4e-3],
                    wdc_form,
                    observe: ObserveConfig {
                        slot_index,
                        wn_offsets,
                    },
                }
            },
        )
}

fn config(s: &Scenario) -> Config {
    let mut c = Config::default();
    c.scenario.uavs = s.uavs;
    c.scenario.wns = s.wns;
    c.scenario.subslots = s.subslots;
    c.scenario.slots = s.slots;
    c.scenario.area_m = s.area;
    c.scenario.seed = s.scenario_seed >> 1; // TOML integers are i64
    c.schemes.phase_split_grid = vec![1];
    if s.small_uav_battery {
        // 1500–4000 J: one to three slots of flight.
        c.uav.battery_max_j = 1500.0 + (s.action_seed % 2500) as f64;
        c.uav.battery_min_j = 100.0;
    }
    if s.tx_subslot {
        c.power.tx_energy = TxEnergy::Subslot;
    }
    c.wn.harvest_within_report_range = s.harvest_within_range;
    if s.logistic {
        c.harvester.model = HarvesterModel::Logistic;
    }
    if s.wet_ratio_battery {
        c.reward.wet_ratio = WetRatio::BatteryIncrease;
    }
    c.reward.hoe = s.hoe;
    c.reward.wdc_form = s.wdc_form;
    c.observe = s.observe;
    c.wn.battery0_range_j = s.battery0;
    c.validate().expect("generated config is valid");
    c
}

/// Random tier-1 actions: headings anywhere, speeds 0, V_max or uniform, random WET.
fn random_actions(rng: &mut ChaCha8Rng, v_max: f64, out: &mut [Tier1Action]) {
    for a in out.iter_mut() {
        let speed = match rng.random_range(0..4) {
            0 => 0.0,
            1 => v_max,
            _ => rng.random::<f64>() * v_max,
        };
        *a = Tier1Action {
            heading: rng.random_range(-7.0..14.0),
            speed,
            wet: rng.random(),
        };
    }
}

/// Random preference orders: silent, a single request, a truncated or a full permutation.
fn random_prefs(rng: &mut ChaCha8Rng, wns: usize, prefs: &mut PreferenceOrders) {
    for u in 0..prefs.uavs() {
        match rng.random_range(0..4) {
            0 => prefs.clear(u),
            1 => prefs.set(u, &[rng.random_range(0..wns)]),
            2 => {
                prefs.set_random(u, rng);
                let len = rng.random_range(0..=wns);
                let order = prefs.order(u)[..len].to_vec();
                prefs.set(u, &order);
            }
            _ => prefs.set_random(u, rng),
        }
    }
}

#[track_caller]
fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs())),
        "{what}: {a:e} vs {b:e}"
    );
}

fn check_observations(env: &Env) {
    let (u, w, k) = (env.p.uavs, env.p.wns, env.p.subslots);
    // o_u^S (3W + 3, MODEL.md §7), then the [observe] extras (t/T, 2W offsets by default)
    let n1 = 3 * w + 3 + env.p.observe.extra_len(w);
    assert_eq!(env.tier1_obs_len(), n1);
    assert_eq!(env.state_len(), u * n1);
    assert_eq!(env.tier2_obs_len(), w + 3);
    let mut o1 = vec![f32::NAN; n1];
    let mut s = vec![f32::NAN; u * n1];
    let mut o2 = vec![f32::NAN; w + 3];
    env.central_state(&mut s);
    assert!(s.iter().all(|x| x.is_finite()), "central state {s:?}");
    for uu in 0..u {
        env.tier1_obs(uu, &mut o1);
        assert!(o1.iter().all(|x| x.is_finite()), "tier-1 obs {o1:?}");
        assert_eq!(&o1[..], &s[uu * n1..(uu + 1) * n1]);
        for kk in 1..=k {
            env.tier2_obs(uu, kk, &mut o2);
            assert!(o2.iter().all(|x| x.is_finite()), "tier-2 obs {o2:?}");
        }
    }
}

/// HoE is 0 exactly for I-nodes and ≥ 1 for E-nodes (H[1] = 1 already: E_har[0] = 0 < E_exp).
fn check_hoe(inode: &[bool], hoe: &[u32]) {
    for (w, (&i, &h)) in inode.iter().zip(hoe).enumerate() {
        if i {
            assert_eq!(h, 0, "I-node {w} has HoE {h}");
        } else {
            assert!(h >= 1, "E-node {w} has HoE {h}");
        }
    }
}

/// How often the generated episodes reach the cases the invariants are about.
#[derive(Debug, Default)]
struct Coverage {
    grounded_slots: usize,
    harvesting_enodes: usize,
    capped_enodes: usize,
    interfered_links: usize,
    silent_with_order: usize,
    area_clipped: usize,
    nonzero_b_wet: usize,
}

/// Plays one episode with random actions and checks every invariant per slot.
fn play_and_check(s: &Scenario) -> Vec<SlotRecord> {
    play_and_check_cov(s, &mut Coverage::default())
}

fn play_and_check_cov(s: &Scenario, cov: &mut Coverage) -> Vec<SlotRecord> {
    let c = config(s);
    let mut env = Env::new(&c);
    env.reset(s.env_seed);
    let p = env.p.clone();
    let (nu, nw, nk) = (p.uavs, p.wns, p.subslots);
    let mut rng = ChaCha8Rng::seed_from_u64(s.action_seed);
    let mut actions = vec![Tier1Action::default(); nu];
    let mut prefs = PreferenceOrders::new(nu, nw);
    let mut c_total = 0.0;
    let mut records = Vec::new();
    let tau_tx = match c.power.tx_energy {
        TxEnergy::Slot => p.slot_s,
        TxEnergy::Subslot => p.subslot_s,
    };

    // t = 1: everything full, F[1] from F[0] = 0.
    assert!(env
        .uav_batteries_j()
        .iter()
        .all(|&b| b == p.uav_battery_max_j));
    for w in 0..nw {
        let b = env.wn_batteries_j()[w];
        assert!(b >= s.battery0[0] && b <= s.battery0[1]);
        assert_eq!(env.inodes()[w], node::next_type(b, false, p.b_e_j, p.b_i_j));
    }
    for u in 0..nu {
        let q = env.uav_positions()[u];
        assert!(q[0] >= 0.0 && q[0] <= p.area_m[0] && q[1] >= 0.0 && q[1] <= p.area_m[1]);
        // slot 1: every UAV knows every WN's true state
        assert_eq!(env.seen_batteries_j(u), env.wn_batteries_j());
    }
    check_hoe(env.inodes(), env.hoe());
    check_observations(&env);

    while !env.done() {
        let t = env.slot();
        // state at the start of slot t
        let q: Vec<[f64; 2]> = env.uav_positions().to_vec();
        let b_u: Vec<f64> = env.uav_batteries_j().to_vec();
        let b_w: Vec<f64> = env.wn_batteries_j().to_vec();
        let f: Vec<bool> = env.inodes().to_vec();
        let h: Vec<u32> = env.hoe().to_vec();
        let grounded: Vec<bool> = (0..nu).map(|u| env.is_grounded(u)).collect();
        let gains: Vec<Vec<f64>> = (0..nu).map(|u| env.gains(u).to_vec()).collect();
        let dist: Vec<Vec<f64>> = (0..nu)
            .map(|u| env.horizontal_distances(u).to_vec())
            .collect();
        let seen_b: Vec<Vec<f64>> = (0..nu).map(|u| env.seen_batteries_j(u).to_vec()).collect();
        let seen_c: Vec<Vec<f64>> = (0..nu).map(|u| env.seen_data(u).to_vec()).collect();
        for u in 0..nu {
            assert_eq!(grounded[u], b_u[u] <= 0.0);
        }
        cov.grounded_slots += grounded.iter().filter(|&&g| g).count();

        random_actions(&mut rng, p.v_max, &mut actions);
        env.begin_slot(&actions);
        let mut orders: Vec<Vec<Vec<usize>>> = Vec::new();
        for k in 1..=nk {
            random_prefs(&mut rng, nw, &mut prefs);
            orders.push((0..nu).map(|u| prefs.order(u).to_vec()).collect());
            assert_eq!(env.subslot(&prefs), k);
        }
        let rec = env.end_slot().clone();
        assert_eq!(rec.slot, t);

        // the record holds slot t's state
        assert_eq!(rec.uav_xy, q);
        assert_eq!(rec.uav_battery_j, b_u);
        assert_eq!(rec.wn_battery_j, b_w);
        assert_eq!(rec.wn_is_inode, f);
        assert_eq!(rec.wn_hoe, h);
        check_hoe(&f, &h);

        // ---- WET (§3): E_har recomputed from the gains at q[t]; grounded UAVs emit nothing
        for w in 0..nw {
            let expected = if f[w] {
                0.0
            } else {
                let rf: f64 = (0..nu)
                    .filter(|&u| {
                        !grounded[u]
                            && actions[u].wet
                            && (!p.harvest_within_report_range || dist[u][w] <= p.report_range_m)
                    })
                    .map(|u| p.uav_wet_w * gains[u][w])
                    .sum();
                p.harvester.dc_power_w(rf) * p.slot_s
            };
            close(rec.wn_harvested_j[w], expected, 1e-12, "E_har");
            if expected > 0.0 {
                cov.harvesting_enodes += 1;
            }
            assert!(rec.wn_harvested_j[w] >= 0.0);
        }

        // ---- sub-slots (§5)
        let mut served = vec![0u32; nu];
        let mut tx = vec![0u32; nw];
        let mut data_w = vec![0.0; nw];
        for k in 0..nk {
            let row = &rec.schedule[k * nu..(k + 1) * nu];
            let assoc: Vec<Option<usize>> = row.iter().map(|e| e.wn).collect();
            let mut taken = vec![false; nw];
            for u in 0..nu {
                let e = row[u];
                // tier-2 reward: own M + Σ_{I[t]} (C_w^u[t] − ((t−1)/T)·C_min)
                let backlog: f64 = (0..nw)
                    .filter(|&w| f[w])
                    .map(|w| seen_c[u][w] - (t - 1) as f64 / p.slots as f64 * p.c_min)
                    .sum();
                close(e.dqn_reward, e.data + backlog, 1e-12, "tier-2 reward");
                match e.wn {
                    None => {
                        assert_eq!((e.sinr, e.data), (0.0, 0.0));
                        // silent only when no I-node of its order was free (or grounded)
                        if !grounded[u] && !orders[k][u].is_empty() {
                            cov.silent_with_order += 1;
                        }
                        if !grounded[u] {
                            let lower: Vec<usize> = assoc[..u].iter().filter_map(|&a| a).collect();
                            assert!(
                                orders[k][u].iter().all(|&w| !f[w] || lower.contains(&w)),
                                "UAV {u} silent although its order {:?} has a free I-node",
                                orders[k][u]
                            );
                        }
                    }
                    Some(w) => {
                        assert!(!grounded[u], "grounded UAV {u} collected");
                        assert!(f[w], "E-node {w} scheduled");
                        assert!(!taken[w], "WN {w} served by two UAVs in sub-slot {k}");
                        taken[w] = true;
                        // the first free I-node of u's order
                        let lower: Vec<usize> = assoc[..u].iter().filter_map(|&a| a).collect();
                        let first = orders[k][u]
                            .iter()
                            .copied()
                            .find(|&x| f[x] && !lower.contains(&x));
                        assert_eq!(first, Some(w));
                        let interference: f64 = assoc
                            .iter()
                            .filter_map(|&a| a)
                            .filter(|&j| j != w)
                            .map(|j| p.wn_tx_w * gains[u][j])
                            .sum();
                        let sinr = p.wn_tx_w * gains[u][w] / (interference + p.channel.noise_w);
                        close(e.sinr, sinr, 1e-12, "SINR");
                        if interference > 0.0 {
                            cov.interfered_links += 1;
                        }
                        close(e.data, (1.0 + sinr).log2() * p.subslot_s, 1e-12, "M");
                        assert!(e.data >= 0.0);
                        served[u] += 1;
                        tx[w] += 1;
                        data_w[w] += e.data;
                        c_total += e.data;
                    }
                }
            }
        }
        for w in 0..nw {
            close(rec.wn_data[w], data_w[w], 1e-12, "C_w[t]");
        }
        close(rec.c_total_cum, c_total, 1e-12, "C_total");

        // ---- WN batteries and types (§4)
        let b_w1 = env.wn_batteries_j();
        for w in 0..nw {
            assert!(
                b_w1[w] >= 0.0 && b_w1[w] <= p.wn_battery_max_j,
                "B_w = {}",
                b_w1[w]
            );
            if f[w] {
                let expected = (b_w[w] - tx[w] as f64 * p.wn_tx_w * tau_tx).max(0.0);
                close(b_w1[w], expected, 1e-12, "I-node battery");
            } else {
                let room = p.wn_battery_max_j - b_w[w];
                if rec.wn_harvested_j[w] > room {
                    cov.capped_enodes += 1;
                }
                close(
                    b_w1[w] - b_w[w],
                    rec.wn_harvested_j[w].min(room),
                    1e-12,
                    "E-node increase",
                );
            }
            assert_eq!(
                env.inodes()[w],
                node::next_type(b_w1[w], f[w], p.b_e_j, p.b_i_j)
            );
        }
        // slot t+1's types and HoE (formed even after t = T, for the last rewards)
        check_hoe(env.inodes(), env.hoe());

        // ---- UAVs (§6)
        let q1 = env.uav_positions();
        let b_u1 = env.uav_batteries_j();
        for u in 0..nu {
            assert!(b_u1[u] >= 0.0 && b_u1[u] <= p.uav_battery_max_j);
            assert!(b_u1[u] <= b_u[u], "UAV battery increased");
            assert!(
                q1[u][0] >= 0.0
                    && q1[u][0] <= p.area_m[0]
                    && q1[u][1] >= 0.0
                    && q1[u][1] <= p.area_m[1]
            );
            let e = rec.uav_energy_j[u];
            if grounded[u] {
                assert_eq!(q1[u], q[u], "grounded UAV moved");
                assert_eq!(rec.uav_speed[u], 0.0);
                assert!(!rec.uav_wet[u]);
                assert_eq!(e, 0.0);
                assert_eq!(served[u], 0);
            } else {
                let a = actions[u];
                let expected_q = [
                    (q[u][0] + a.speed * p.slot_s * a.heading.cos()).clamp(0.0, p.area_m[0]),
                    (q[u][1] + a.speed * p.slot_s * a.heading.sin()).clamp(0.0, p.area_m[1]),
                ];
                let raw = [
                    q[u][0] + a.speed * p.slot_s * a.heading.cos(),
                    q[u][1] + a.speed * p.slot_s * a.heading.sin(),
                ];
                if raw != expected_q {
                    cov.area_clipped += 1;
                }
                close(q1[u][0], expected_q[0], 1e-12, "x");
                close(q1[u][1], expected_q[1], 1e-12, "y");
                let v_eff = (q1[u][0] - q[u][0]).hypot(q1[u][1] - q[u][1]) / p.slot_s;
                close(rec.uav_speed[u], v_eff, 1e-12, "V_eff");
                assert!(rec.uav_speed[u] <= p.v_max * (1.0 + 1e-12));
                assert_eq!(rec.uav_wet[u], a.wet);
                let expected = p.propulsion.power_w(v_eff) * p.slot_s
                    + if a.wet { p.uav_wet_w * p.slot_s } else { 0.0 }
                    + served[u] as f64 * p.uav_rx_w * p.subslot_s;
                close(e, expected, 1e-12, "E_u");
            }
            // B_u[t] − B_u[t+1] = min(E_u[t], B_u[t])
            close(
                b_u[u] - b_u1[u],
                e.min(b_u[u]),
                1e-12,
                "UAV battery bookkeeping",
            );
        }

        // ---- reports of slot t+1 (§7)
        for u in 0..nu {
            for w in 0..nw {
                let r = (q1[u][0] - env.wn_positions()[w][0])
                    .hypot(q1[u][1] - env.wn_positions()[w][1]);
                let reaches = env.inodes()[w] || r <= p.report_range_m;
                let (eb, ec) = if reaches {
                    (b_w1[w], env.data_accumulated()[w])
                } else {
                    (seen_b[u][w], seen_c[u][w])
                };
                assert_eq!(
                    env.seen_batteries_j(u)[w],
                    eb,
                    "report of WN {w} to UAV {u}"
                );
                assert_eq!(env.seen_data(u)[w], ec, "report of WN {w} to UAV {u}");
            }
        }

        // ---- rewards (§8)
        let acc: Vec<f64> = env.data_accumulated().to_vec(); // Σ_{t' ≤ t} C_w[t']
        for u in 0..nu {
            let parts = rec.parts[u];
            let wdc: f64 = match p.wdc_form {
                // b_WDC = Σ_{I[t]} (Σ_{t'≤t} C_w − (t/T)·C_min)
                WdcForm::Cumulative => (0..nw)
                    .filter(|&w| f[w])
                    .map(|w| acc[w] - t as f64 / p.slots as f64 * p.c_min)
                    .sum(),
                // Σ_w C_w[t]
                WdcForm::Slot => rec.wn_data.iter().sum(),
                // Σ_w C_min·(ln(1 + C^cum[t]/C_min) − ln(1 + C^cum[t−1]/C_min))
                WdcForm::Log => (0..nw)
                    .map(|w| {
                        let before = acc[w] - rec.wn_data[w];
                        p.c_min * ((1.0 + acc[w] / p.c_min).ln() - (1.0 + before / p.c_min).ln())
                    })
                    .sum(),
            };
            close(parts.b_wdc, wdc, 1e-12, "b_WDC");
            // b_WET = N_u · Σ_{E[t]} H_w·ΔB_w^u, ratio = e_{u,w}/E_har (or /ΔB)
            let (mut n_u, mut gain) = (0.0, 0.0);
            for w in (0..nw).filter(|&w| !f[w]) {
                let delta = env.seen_batteries_j(u)[w] - seen_b[u][w];
                let share = if !grounded[u]
                    && actions[u].wet
                    && (!p.harvest_within_report_range || dist[u][w] <= p.report_range_m)
                {
                    p.harvester.dc_power_w(p.uav_wet_w * gains[u][w]) * p.slot_s
                } else {
                    0.0
                };
                let denom = match p.wet_ratio {
                    WetRatio::Harvested => rec.wn_harvested_j[w],
                    WetRatio::BatteryIncrease => delta,
                };
                if delta > 0.0 && denom > 0.0 {
                    n_u += share / denom;
                }
                gain += if p.hoe { h[w] as f64 } else { 1.0 } * delta;
            }
            close(parts.b_wet, n_u * gain, 1e-9, "b_WET");
            if parts.b_wet != 0.0 {
                cov.nonzero_b_wet += 1;
            }
            assert!(parts.b_wet.is_finite() && parts.b_wdc.is_finite());
            close(parts.b_es, b_u1[u] - p.uav_battery_min_j, 1e-12, "b_ES");
            let too_close = (0..nu).any(|j| {
                j != u && (q1[u][0] - q1[j][0]).hypot(q1[u][1] - q1[j][1]) < p.safe_distance_m
            });
            assert_eq!(parts.b_sd, if too_close { -1.0 } else { 0.0 });
            // the paper's four terms plus the shaping (κ·b_POT, on by default)
            close(
                rec.reward[u],
                parts.total(&p.xi, &p.constraints),
                1e-12,
                "reward",
            );
            if p.wet_ratio == WetRatio::Harvested {
                // N_u ≤ number of E-nodes; |b_WET| ≤ N_u · Σ H·|ΔB|
                let max_h = rec.wn_hoe.iter().copied().max().unwrap_or(0).max(1) as f64;
                let bound = nw as f64 * nw as f64 * max_h * p.wn_battery_max_j;
                assert!(parts.b_wet.abs() <= bound * (1.0 + 1e-12));
            }
        }
        assert_eq!(
            rec.safety_violation,
            (0..nu).any(|u| (u + 1..nu)
                .any(|j| (q1[u][0] - q1[j][0]).hypot(q1[u][1] - q1[j][1]) < p.safe_distance_m))
        );

        check_observations(&env);
        records.push(rec);
    }
    assert_eq!(env.slot(), p.slots + 1);
    let summary = env.summary();
    close(summary.c_total, c_total, 1e-12, "summary C_total");
    assert_eq!(
        summary.safety_violations,
        records.iter().filter(|r| r.safety_violation).count()
    );
    records
}

/// The generator reaches every case the invariants guard (not a vacuous pass).
#[test]
fn generator_covers_edge_cases() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config as RunnerConfig, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        RunnerConfig::default(),
        TestRng::deterministic_rng(RunnerConfig::default().rng_algorithm),
    );
    let mut cov = Coverage::default();
    for _ in 0..300 {
        let s = scenario().new_tree(&mut runner).unwrap().current();
        play_and_check_cov(&s, &mut cov);
    }
    eprintln!("{cov:?}");
    assert!(cov.grounded_slots > 0, "{cov:?}");
    assert!(cov.harvesting_enodes > 0, "{cov:?}");
    assert!(cov.capped_enodes > 0, "{cov:?}");
    assert!(cov.interfered_links > 0, "{cov:?}");
    assert!(cov.silent_with_order > 0, "{cov:?}");
    assert!(cov.area_clipped > 0, "{cov:?}");
    assert!(cov.nonzero_b_wet > 0, "{cov:?}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn env_invariants(s in scenario()) {
        play_and_check(&s);
    }

    #[test]
    fn deterministic_given_seed_and_actions(s in scenario()) {
        let a = play_and_check(&s);
        let b = play_and_check(&s);
        prop_assert_eq!(a.len(), s.slots);
        prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }

    #[test]
    fn policies_keep_invariants(s in scenario(), which in 0usize..3) {
        let c = config(&s);
        let mut env = Env::new(&c);
        let mut random = RandomPolicy::new();
        let mut greedy = GreedyPolicy::new();
        let mut hover = HoverPolicy;
        let ctl: &mut dyn Controller = match which {
            0 => &mut random,
            1 => &mut greedy,
            _ => &mut hover,
        };
        let mut prev_battery: Vec<f64> = vec![c.uav.battery_max_j; c.scenario.uavs];
        let mut c_sum = 0.0;
        let mut slots = 0;
        let mut log = Vec::new();
        let summary = run_episode(&mut env, ctl, s.env_seed, |env, rec| {
            slots += 1;
            assert_eq!(rec.slot, slots);
            for (u, &b) in env.uav_batteries_j().iter().enumerate() {
                assert!(b >= 0.0 && b <= prev_battery[u]);
                prev_battery[u] = b;
            }
            for &b in env.wn_batteries_j() {
                assert!((0.0..=c.wn.battery_max_j).contains(&b));
            }
            for k in 0..c.scenario.subslots {
                let row = &rec.schedule[k * c.scenario.uavs..(k + 1) * c.scenario.uavs];
                let mut seen = vec![false; c.scenario.wns];
                for e in row {
                    if let Some(w) = e.wn {
                        assert!(rec.wn_is_inode[w]);
                        assert!(!seen[w]);
                        seen[w] = true;
                    }
                    c_sum += e.data;
                }
            }
            let v_max = c.uav.v_max * (1.0 + 1e-12);
            assert!(rec.uav_speed.iter().all(|&v| (0.0..=v_max).contains(&v)));
            assert!(rec.reward.iter().all(|r| r.is_finite()));
            log.push(format!("{rec:?}"));
        })
        .unwrap();
        prop_assert_eq!(slots, s.slots);
        close(summary.c_total, c_sum, 1e-12, "C_total");
        // the same seed replays the same episode
        let mut log2 = Vec::new();
        let mut random = RandomPolicy::new();
        let mut greedy = GreedyPolicy::new();
        let mut hover = HoverPolicy;
        let ctl: &mut dyn Controller = match which {
            0 => &mut random,
            1 => &mut greedy,
            _ => &mut hover,
        };
        let summary2 = run_episode(&mut env, ctl, s.env_seed, |_, rec| log2.push(format!("{rec:?}"))).unwrap();
        prop_assert_eq!(summary, summary2);
        prop_assert_eq!(log, log2);
    }
}
