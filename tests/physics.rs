//! Unit tests of the physics of MODEL.md §2–§8 and §11 against hand-computed values.
//!
//! Every expected number is derived from MODEL.md's formulas, not from the code; the
//! arithmetic is written next to it (evaluated with python3 in double precision).

use mahdrl::config::{
    ChannelConfig, CminForm, Config, HarvesterConfig, HarvesterModel, TxEnergy, UavConfig, WdcForm,
    WetRatio,
};
use mahdrl::env::channel::{dbm_to_w, w_to_dbm, Channel};
use mahdrl::env::harvester::Harvester;
use mahdrl::env::node::{enode_battery, inode_battery, next_hoe, next_type};
use mahdrl::env::propulsion::Propulsion;
use mahdrl::env::reward::{
    b_cmin, b_cmin_credit, b_pot, b_res, b_wdc, b_wet, coverage_potential, tier2,
    ConstraintWeights, RewardParts,
};
use mahdrl::env::schedule::{associate, data_bits_per_hz, sinr, PreferenceOrders};
use mahdrl::env::{Env, Tier1Action};

mod common;
use common::model_config;

/// `|actual − expected| ≤ rel·|expected| + abs`.
#[track_caller]
fn close(actual: f64, expected: f64, rel: f64, abs: f64) {
    assert!(
        (actual - expected).abs() <= rel * expected.abs() + abs,
        "actual {actual:e} != expected {expected:e} (rel {rel:e}, abs {abs:e}, diff {:e})",
        (actual - expected).abs()
    );
}

/// Relative 1e-9 (hand values carry ~16 digits; this leaves room for reordered arithmetic).
#[track_caller]
fn near(actual: f64, expected: f64) {
    close(actual, expected, 1e-9, 1e-300);
}

fn channel() -> Channel {
    Channel::from_config(&ChannelConfig::default())
}

fn harvester(model: HarvesterModel) -> Harvester {
    Harvester::from_config(&HarvesterConfig {
        model,
        ..HarvesterConfig::default()
    })
}

// ---------------------------------------------------------------------------------------
// §2 channel

#[test]
fn dbm_conversions() {
    // 0 dBm = 1 mW; 30 dBm = 1 W; −90 dBm = 1e−12 W; 7 dBm = 10^0.7 mW = 5.011872336272722 mW.
    near(dbm_to_w(0.0), 1e-3);
    near(dbm_to_w(30.0), 1.0);
    near(dbm_to_w(-90.0), 1e-12);
    near(dbm_to_w(7.0), 5.011872336272722e-3);
    near(dbm_to_w(-10.0), 1e-4);
    // inverse: 1 W = 30 dBm, 1e−4 W = −10 dBm, 2 mW = 10·log10(2) = 3.010299956639812 dBm.
    close(w_to_dbm(1.0), 30.0, 0.0, 1e-12);
    close(w_to_dbm(1e-4), -10.0, 0.0, 1e-12);
    close(w_to_dbm(2e-3), 3.010299956639812, 0.0, 1e-12);
    for dbm in [-90.0, -10.0, 0.0, 7.0, 9.5] {
        close(w_to_dbm(dbm_to_w(dbm)), dbm, 0.0, 1e-12);
    }
}

#[test]
fn elevation_angle_is_in_degrees() {
    let ch = channel();
    // β = (180/π)·asin(h/d), h = 5, d = sqrt(r² + 25)
    // r = 0:   d = 5,            β = asin(1)            = 90°
    // r = 5:   d = 7.0710678,    β = asin(1/√2)         = 45°
    // r = 12:  d = 13,           β = asin(5/13)         = 22.61986494804043°
    // r = 20:  d = 20.61552813,  β = asin(5/20.6155)    = atan(0.25) = 14.036243467926479°
    // r = 100: d = 100.12492197, β = asin(5/100.1249)   = atan(0.05) = 2.8624052261117474°
    for (r, beta) in [
        (0.0, 90.0),
        (5.0, 45.0),
        (12.0, 22.61986494804043),
        (20.0, 14.036243467926479),
        (100.0, 2.8624052261117474),
    ] {
        close(ch.elevation_deg(r), beta, 1e-12, 1e-12);
    }
}

#[test]
fn los_probability_and_gain() {
    let ch = channel();
    // P_LoS = 1/(1 + a·exp(−b(β − a))), a = 12.08, b = 0.11;
    // G = P_LoS·d^−3 + (1 − P_LoS)·d^−5 (G0 = 1).
    // r = 0:   exp(−0.11·(90 − 12.08))      = 1.8948513117058015e−4,
    //          P = 1/(1 + 12.08·1.89485e−4) = 0.997716247081094,
    //          G = 0.99771625·0.008 + 0.00228375·3.2e−4        = 7.9824607775828e−3
    // r = 5:   exp(−0.11·(45 − 12.08))      = 0.026750556556663,  P = 0.7557740819386456,
    //          G = 0.75577·2.8284271e−3 + 0.24423·5.6568542e−5 = 2.15146741775963e−3
    // r = 12:  exp(−0.11·(22.6199 − 12.08)) = 0.31367898892115575, P = 0.20880130115119908,
    //          G = 0.2088·4.5516614e−4 + 0.7912·2.6932907e−6   = 9.71702094933151e−5
    // r = 20:  exp(−0.11·(14.0362 − 12.08)) = 0.8063908072481301,  P = 0.09309945922341262,
    //          G = 0.0931·1.1413441e−4 + 0.9069·2.6855156e−7   = 1.086940156805913e−5
    // r = 100: exp(−0.11·(2.8624 − 12.08))  = 2.7564274115055882,  P = 0.029156522393706762,
    //          G = 0.02916·9.9626168e−7 + 0.97084·9.9377724e−11 = 2.9144006334277914e−8
    for (r, p_los, g) in [
        (0.0, 0.997716247081094, 7.9824607775828e-3),
        (5.0, 0.7557740819386456, 2.15146741775963e-3),
        (12.0, 0.20880130115119908, 9.71702094933151e-5),
        (20.0, 0.09309945922341262, 1.086940156805913e-5),
        (100.0, 0.029156522393706762, 2.9144006334277914e-8),
    ] {
        near(ch.los_probability(ch.elevation_deg(r)), p_los);
        near(ch.gain(r), g);
    }
    // G decreases with distance.
    let mut prev = f64::INFINITY;
    for i in 0..400 {
        let g = ch.gain(i as f64 * 0.5);
        assert!(g < prev);
        prev = g;
    }
}

#[test]
fn model_md_section2_claims() {
    let ch = channel();
    // Directly above: P_U·G = 1 W · 7.9824607775828e−3 = 10·log10(7.98246) dBm = 9.02136793 dBm
    // ("≈ 9 dBm", above P_sat = 7 dBm, so the harvester saturates).
    let above = w_to_dbm(1.0 * ch.gain(0.0));
    close(above, 9.02136793278353, 0.0, 1e-9);
    assert!(above > 7.0);
    // −10 dBm = 1e−4 W contour: bisection of G(r) = 1e−4 on [0, 20] gives r = 11.92040808501828
    // ("≈ 12 m", inside d_cov = 20 m). At r = 12 G = 9.717e−5 (−10.12 dBm) < 1e−4.
    let (mut lo, mut hi) = (0.0, 20.0);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if ch.gain(m) > 1e-4 {
            lo = m;
        } else {
            hi = m;
        }
    }
    close(lo, 11.92040808501828, 0.0, 1e-9);
    assert!(ch.gain(11.9) > 1e-4 && ch.gain(12.0) < 1e-4);
    // Noise −90 dBm = 1e−12 W.
    near(ch.noise_w, 1e-12);
    near(ch.g0, 1.0);
}

#[test]
fn g0_db_scales_gain() {
    // G0 = −30 dB = 1e−3: G(0) = 1e−3 · 7.9824607775828e−3 = 7.9824607775828e−6.
    let ch = Channel::from_config(&ChannelConfig {
        g0_db: -30.0,
        ..ChannelConfig::default()
    });
    near(ch.gain(0.0), 7.9824607775828e-6);
}

// ---------------------------------------------------------------------------------------
// §3 harvester

#[test]
fn piecewise_efficiency_interpolation() {
    let h = harvester(HarvesterModel::Piecewise);
    // table points
    near(h.efficiency(-10.0), 0.02);
    near(h.efficiency(-7.0), 0.25);
    near(h.efficiency(5.0), 0.56);
    // −9.25 between (−10, 0.02) and (−8.5, 0.10): 0.02 + 0.08·0.75/1.5 = 0.06
    near(h.efficiency(-9.25), 0.06);
    // −4 between (−5, 0.52) and (−3, 0.485): 0.52 − 0.035·1/2 = 0.5025
    near(h.efficiency(-4.0), 0.5025);
    // 6 between (5, 0.56) and (8, 0.52): 0.56 − 0.04/3 = 0.5466666666666667
    near(h.efficiency(6.0), 0.5466666666666667);
    // 7 between (5, 0.56) and (8, 0.52): 0.56 − 0.04·2/3 = 0.5333333333333333
    near(h.efficiency(7.0), 0.5333333333333333);
    // 2 between (0.1, 0.51) and (4, 0.55): 0.51 + 0.04·1.9/3.9 = 0.5294871794871795
    near(h.efficiency(2.0), 0.5294871794871795);
    // clamps: below the first point η = 0.02, above the last η = 0.51
    near(h.efficiency(-30.0), 0.02);
    near(h.efficiency(20.0), 0.51);
}

#[test]
fn piecewise_harvester_regions() {
    let h = harvester(HarvesterModel::Piecewise);
    // just below P_sen: 0
    assert_eq!(h.dc_power_w(dbm_to_w(-10.01)), 0.0);
    assert_eq!(h.dc_power_w(0.0), 0.0);
    // at P_sen: η(−10)·1e−4 W = 0.02·1e−4 = 2e−6 W
    near(h.dc_power_w(dbm_to_w(-10.0)), 2e-6);
    // −9.25 dBm = 1.1885022274370184e−4 W; ·0.06 = 7.13101336462211e−6 W
    near(h.dc_power_w(dbm_to_w(-9.25)), 7.13101336462211e-6);
    // −7 dBm (table point) = 1.9952623149688798e−4 W; ·0.25 = 4.9881557874221996e−5 W
    near(h.dc_power_w(dbm_to_w(-7.0)), 4.9881557874221996e-5);
    // −4 dBm = 3.981071705534972e−4 W; ·0.5025 = 2.000488532031323e−4 W
    near(h.dc_power_w(dbm_to_w(-4.0)), 2.000488532031323e-4);
    // 6 dBm = 3.9810717055349725e−3 W; ·0.54666667 = 2.1763191990257853e−3 W
    near(h.dc_power_w(dbm_to_w(6.0)), 2.1763191990257853e-3);
    // saturation: f(P_sat) = η(7)·10^0.7 mW = 0.53333333·5.011872336272722e−3
    //           = 2.6729985793454516e−3 W, for every p ≥ P_sat
    let sat = 2.6729985793454516e-3;
    near(h.saturated_output_w, sat);
    near(h.dc_power_w(dbm_to_w(7.0)), sat);
    near(h.dc_power_w(dbm_to_w(9.0)), sat);
    near(h.dc_power_w(1.0), sat);
    // continuity at P_sat from below
    close(h.dc_power_w(dbm_to_w(7.0 - 1e-9)), sat, 1e-7, 0.0);
    // non-decreasing over [P_sen, 12 dBm]
    let mut prev = 0.0;
    for i in 0..=2200 {
        let p = h.dc_power_w(dbm_to_w(-10.0 + i as f64 * 0.01));
        assert!(p >= prev, "not monotone at {} dBm", -10.0 + i as f64 * 0.01);
        prev = p;
    }
}

#[test]
fn logistic_harvester() {
    let h = harvester(HarvesterModel::Logistic);
    // M = 0.024, a = 150, b = 0.014: Ω = 1/(1 + exp(150·0.014)) = 1/(1 + e^2.1) = 0.10909682119561293
    // Φ(p) = (M/(1 + exp(−a(p − b))) − M·Ω)/(1 − Ω); f(p) = Φ(p) − Φ(P_sen)
    // Φ(1e−4)                  = 3.9505758800665e−5   → f(P_sen) = 0
    // Φ(−9.9 dBm = 1.0233e−4)  = 4.043148477822375e−5 → f = 9.257259775587512e−7
    // Φ(P_sat = 5.011872e−3)   = 2.614825565967148e−3 → f = 2.575319807166483e−3
    assert_eq!(h.dc_power_w(dbm_to_w(-10.01)), 0.0);
    close(h.dc_power_w(dbm_to_w(-10.0)), 0.0, 0.0, 1e-15);
    let above = h.dc_power_w(dbm_to_w(-9.9));
    assert!(above > 0.0);
    near(above, 9.257259775587512e-7);
    let sat = 2.575319807166483e-3;
    near(h.saturated_output_w, sat);
    near(h.dc_power_w(dbm_to_w(7.0)), sat);
    near(h.dc_power_w(dbm_to_w(10.0)), sat);
    close(h.dc_power_w(dbm_to_w(7.0 - 1e-9)), sat, 1e-7, 0.0);
}

// ---------------------------------------------------------------------------------------
// §6 propulsion

#[test]
fn propulsion_heavy_100n() {
    let p = Propulsion::HEAVY_100N;
    // P(V) = P0(1 + 3V²/U²) + Pi·sqrt(sqrt(1 + V⁴/(4v0⁴)) − V²/(2v0²)) + ½·d0·ρ·s·A·V³
    //   P0 = 580.65, Pi = 790.67, U = 200, v0 = 7.2, d0 = 0.3, ρ = 1.225, s = 0.05, A = 0.79
    // V = 0:    580.65 + 790.67                                   = 1371.32
    // V = 10:   580.65·1.0075 + 790.67·0.65179458 + 0.007258125·1000 = 1107.6174204128304
    // V = 21.5: 580.65·1.03466875 + 790.67·0.33282283 + 0.007258125·9938.375
    //           = 936.0674052288576
    // V = 30:   580.65·1.0675 + 790.67·0.23960416 + 0.007258125·27000 = 1005.2610731361201
    for (v, w) in [
        (0.0, 1371.32),
        (10.0, 1107.6174204128304),
        (21.5, 936.0674052288576),
        (30.0, 1005.2610731361201),
    ] {
        near(p.power_w(v), w);
    }
    // golden-section minimum on [0, 30]: V* = 21.50249025879493, P = 936.0673988190317
    let v = p.min_power_speed(30.0);
    close(v, 21.50249025879493, 0.0, 1e-3);
    close(p.power_w(v), 936.0673988190317, 1e-9, 0.0);
    // Hovering all T = 300 s: 300·1371.32 = 411396 J ("411 kJ", §6)
    near(300.0 * p.power_w(0.0), 411396.0);
}

#[test]
fn propulsion_zeng2019() {
    let p = Propulsion::ZENG2019;
    // P0 = 79.86, Pi = 88.63, U = 120, v0 = 4.03, d0 = 0.6, ρ = 1.225, s = 0.05, A = 0.503
    // V = 0: 79.86 + 88.63 = 168.49; V = 10: 126.0336867737212; V = 21.5: 196.010098016222;
    // V = 30: 356.28865091975166 (same formula as above, python3)
    for (v, w) in [
        (0.0, 168.49),
        (10.0, 126.0336867737212),
        (21.5, 196.010098016222),
        (30.0, 356.28865091975166),
    ] {
        near(p.power_w(v), w);
    }
    // minimum at V* = 10.212524929466817, P = 126.00732132076065
    let v = p.min_power_speed(30.0);
    close(v, 10.212524929466817, 0.0, 1e-3);
    close(p.power_w(v), 126.00732132076065, 1e-9, 0.0);
}

#[test]
fn propulsion_from_config() {
    let mut c = UavConfig::default();
    assert_eq!(Propulsion::from_config(&c), Propulsion::HEAVY_100N);
    c.airframe = mahdrl::config::Airframe::Zeng2019;
    assert_eq!(Propulsion::from_config(&c), Propulsion::ZENG2019);
}

// ---------------------------------------------------------------------------------------
// §5 SINR and association

#[test]
fn sinr_with_two_interferers() {
    // gains G_j^u = [1e−3, 1e−5, 2e−6], P_W = 1e−4 W, σ² = 1e−12 W, ρ = 0.25 s; all three WNs
    // transmit (to three UAVs).
    let gains = [1e-3, 1e-5, 2e-6];
    let assoc = [Some(0), Some(1), Some(2)];
    // w = 0: I = 1e−4·(1e−5 + 2e−6) = 1.2e−9; Γ = 1e−7/(1.2e−9 + 1e−12) = 83.26394671107411;
    //        M = log2(84.26394671) · 0.25 = 1.5992108961432046
    let g = sinr(&gains, 0, &assoc, 1e-4, 1e-12);
    near(g, 83.26394671107411);
    near(data_bits_per_hz(g, 0.25), 1.5992108961432046);
    // w = 1: I = 1e−4·(1e−3 + 2e−6) = 1.002e−7; Γ = 1e−9/(1.002e−7 + 1e−12) = 0.009979940319956885
    //        M = log2(1.00997994) · 0.25 = 0.003581659806566177
    let g = sinr(&gains, 1, &assoc, 1e-4, 1e-12);
    near(g, 0.009979940319956885);
    near(data_bits_per_hz(g, 0.25), 0.003581659806566177);
    // w = 2: I = 1e−4·(1e−3 + 1e−5) = 1.01e−7; Γ = 2e−10/(1.01e−7 + 1e−12) = 0.001980178414075108
    let g = sinr(&gains, 2, &assoc, 1e-4, 1e-12);
    near(g, 0.001980178414075108);
    near(data_bits_per_hz(g, 0.25), 0.0007134922064918228);
    // silent UAVs and the WN itself do not interfere: only w2 transmits besides w0:
    // Γ = 1e−7/(2e−10 + 1e−12) = 497.5124378109453
    let assoc = [Some(0), None, Some(2)];
    near(sinr(&gains, 0, &assoc, 1e-4, 1e-12), 497.5124378109453);
    // no interferer: Γ = 1e−7/1e−12 = 1e5
    near(sinr(&gains, 0, &[Some(0), None, None], 1e-4, 1e-12), 1e5);
    // M = log2(1 + 3)·0.25 = 0.5; log2(2)·0.5 = 0.5; M(0) = 0
    near(data_bits_per_hz(3.0, 0.25), 0.5);
    near(data_bits_per_hz(1.0, 0.5), 0.5);
    assert_eq!(data_bits_per_hz(0.0, 0.25), 0.0);
}

fn run_assoc(
    orders: &[&[usize]],
    wns: usize,
    is_inode: &[bool],
    grounded: &[bool],
) -> Vec<Option<usize>> {
    let mut prefs = PreferenceOrders::new(orders.len(), wns);
    for (u, o) in orders.iter().enumerate() {
        prefs.set(u, o);
    }
    let mut taken = vec![false; wns];
    let mut assoc = vec![Some(99); orders.len()];
    associate(&prefs, is_inode, grounded, &mut taken, &mut assoc);
    assoc
}

#[test]
fn association_rules() {
    let inode = [true, true, false, true];
    let free = [false; 3];
    // Lower-index UAV wins a contested I-node: both want w1; UAV 0 gets it, UAV 1 its next.
    assert_eq!(
        run_assoc(&[&[1, 0], &[1, 3], &[1, 3, 0]], 4, &inode, &free),
        vec![Some(1), Some(3), Some(0)]
    );
    // Full orders; E-node w2 skipped.
    assert_eq!(
        run_assoc(&[&[2, 0, 1, 3], &[2, 1, 0, 3]], 4, &inode, &free[..2]),
        vec![Some(0), Some(1)]
    );
    // Only E-nodes in the order → silent.
    assert_eq!(
        run_assoc(&[&[2], &[2, 0]], 4, &inode, &free[..2]),
        vec![None, Some(0)]
    );
    // Short (trace) orders: a single request, taken by a lower index → silent.
    assert_eq!(
        run_assoc(&[&[3], &[3], &[]], 4, &inode, &free),
        vec![Some(3), None, None]
    );
    // A grounded UAV is silent and does not take its WN from a higher-index UAV.
    assert_eq!(
        run_assoc(&[&[0, 1], &[0, 1]], 4, &inode, &[true, false]),
        vec![None, Some(0)]
    );
    // More UAVs than I-nodes: the last is silent.
    assert_eq!(
        run_assoc(
            &[&[0, 1, 3], &[0, 1, 3], &[0, 1, 3], &[0, 1, 3]],
            4,
            &inode,
            &[false; 4]
        ),
        vec![Some(0), Some(1), Some(3), None]
    );
}

#[test]
fn preference_orders_helpers() {
    let mut p = PreferenceOrders::new(2, 4);
    assert_eq!(p.uavs(), 2);
    assert!(p.order(0).is_empty());
    p.set_by_scores(0, &[0.1, 0.7, 0.7, -1.0]);
    // descending, ties by lower index
    assert_eq!(p.order(0), &[1, 2, 0, 3]);
    p.set(1, &[2]);
    assert_eq!(p.order(1), &[2]);
    p.clear(1);
    assert!(p.order(1).is_empty());
}

// ---------------------------------------------------------------------------------------
// §4 type rule, §8 HoE, battery updates

#[test]
fn type_rule_hysteresis() {
    let (be, bi) = (2e-3, 4e-3);
    // F[0] = 0; batteries (mJ): 3 → keep 0; 4 → 1 (≥ B_I); 3 → keep 1; 2.5 → keep 1;
    // 2 → 0 (≤ B_E); 3.9 → keep 0; 1 → 0; 4.2 → 1; 2.0000001 → keep 1; 1.9 → 0
    let seq = [
        (3e-3, false),
        (4e-3, true),
        (3e-3, true),
        (2.5e-3, true),
        (2e-3, false),
        (3.9e-3, false),
        (1e-3, false),
        (4.2e-3, true),
        (2.0000001e-3, true),
        (1.9e-3, false),
    ];
    let mut f = false;
    for (i, (b, expected)) in seq.into_iter().enumerate() {
        f = next_type(b, f, be, bi);
        assert_eq!(f, expected, "step {i}, battery {b}");
    }
}

#[test]
fn hoe_sequence() {
    // E_exp = (B_I − B_E)/T = 2e−3/300 = 6.666666666666667e−6 J
    let e_exp = 6.666666666666667e-6;
    // (prev H, is I-node, E_har[t−1]) → H[t]
    let seq: [(bool, f64, u32); 10] = [
        (false, 0.0, 1),   // H[0] = 0, E_har[0] = 0 < E_exp → 1
        (false, 0.0, 2),   // starving → 2
        (false, 1e-6, 3),  // 1e−6 < E_exp → 3
        (false, 1e-5, 2),  // fed → max(3 − 1, 1) = 2
        (false, e_exp, 1), // E_har = E_exp is not < E_exp → max(1, 1) = 1
        (false, 1e-3, 1),  // floor: max(1 − 1, 1) = 1
        (false, 1e-3, 1),  // stays at the floor
        (true, 0.0, 0),    // I-node → 0
        (true, 1e-3, 0),   // I-node → 0 whatever it harvested
        (false, 5e-3, 1),  // E-node again from 0, fed: max(0 − 1, 1) = 1 (no underflow)
    ];
    let mut h = 0;
    for (i, (inode, e, expected)) in seq.into_iter().enumerate() {
        h = next_hoe(h, inode, e, e_exp);
        assert_eq!(h, expected, "step {i}");
    }
}

#[test]
fn battery_updates() {
    // E-node: min(B_max, B + E): 2e−3 + 5e−4 = 2.5e−3; 3.5e−3 + 1e−3 = 4.5e−3 → 4e−3
    near(enode_battery(2e-3, 5e-4, 4e-3), 2.5e-3);
    assert_eq!(enode_battery(3.5e-3, 1e-3, 4e-3), 4e-3);
    assert_eq!(enode_battery(4e-3, 0.0, 4e-3), 4e-3);
    // I-node: max(B − n·P_W·τ, 0): 4e−3 − 3·1e−4 = 3.7e−3; 2.5e−4 − 3e−4 < 0 → 0
    near(inode_battery(4e-3, 3, 1e-4), 3.7e-3);
    assert_eq!(inode_battery(2.5e-4, 3, 1e-4), 0.0);
    assert_eq!(inode_battery(4e-3, 0, 1e-4), 4e-3);
    // τ_tx = ρ = 0.25: 4e−3 − 2·1e−4·0.25 = 3.95e−3
    near(inode_battery(4e-3, 2, 1e-4 * 0.25), 3.95e-3);
}

// ---------------------------------------------------------------------------------------
// §8 rewards

#[test]
fn b_wet_parts() {
    // w0: E-node, H = 2, ΔB = 1e−4, e = 3e−4, E_har = 4e−4 → ratio 3e−4/4e−4 = 0.75
    // w1: E-node, H = 1, ΔB = 2e−4, e = 1e−4, E_har = 2e−4 → ratio 0.5
    // w2: I-node (ignored even with ΔB, e, E_har > 0)
    // N_u = 1.25, Σ H·ΔB = 2·1e−4 + 1·2e−4 = 4e−4 → b_WET = 1.25·4e−4 = 5e−4
    let enode = [true, true, false];
    let h = [2.0, 1.0, 7.0];
    let delta = [1e-4, 2e-4, 5e-4];
    let share = [3e-4, 1e-4, 5e-4];
    let har = [4e-4, 2e-4, 5e-4];
    let bw = |ratio| b_wet(|w| enode[w], |w| h[w], &delta, &share, &har, ratio);
    near(bw(WetRatio::Harvested), 5e-4);
    // BatteryIncrease: ratios 3e−4/1e−4 = 3 and 1e−4/2e−4 = 0.5 → N = 3.5 → 3.5·4e−4 = 1.4e−3
    near(bw(WetRatio::BatteryIncrease), 1.4e-3);

    // Zero cases.
    for ratio in [WetRatio::Harvested, WetRatio::BatteryIncrease] {
        // no E-node
        assert_eq!(b_wet(|_| false, |_| 1.0, &delta, &share, &har, ratio), 0.0);
        // nothing observed (ΔB = 0 everywhere) → ratio 0 and Σ H·ΔB = 0
        assert_eq!(
            b_wet(|_| true, |_| 1.0, &[0.0; 3], &share, &har, ratio),
            0.0
        );
        // ΔB > 0 (a stale view refreshed) but nothing harvested and no share → N = 0
        assert_eq!(
            b_wet(|_| true, |_| 1.0, &delta, &[0.0; 3], &[0.0; 3], ratio),
            0.0
        );
        // ΔB < 0 → ratio 0 → N = 0
        assert_eq!(
            b_wet(|_| true, |_| 1.0, &[-1e-4; 3], &share, &har, ratio),
            0.0
        );
    }
    // Harvested: w0 H = 1, ΔB = 1e−4, e = E_har = 1e−4 → ratio 1; w1 H = 3, ΔB = 2e−4, E_har = 0
    // → ratio 0 but its H·ΔB still counts: b = 1·(1e−4 + 3·2e−4) = 7e−4
    near(
        b_wet(
            |_| true,
            |w| [1.0, 3.0][w],
            &[1e-4, 2e-4],
            &[1e-4, 0.0],
            &[1e-4, 0.0],
            WetRatio::Harvested,
        ),
        7e-4,
    );
    // Battery cap: ΔB = 5e−4 (clipped) < E_har = 1e−3, e = 6e−4, H = 1:
    // Harvested: (6e−4/1e−3)·5e−4 = 3e−4; BatteryIncrease: (6e−4/5e−4)·5e−4 = 6e−4
    let one = |_: usize| 1.0;
    near(
        b_wet(
            |_| true,
            one,
            &[5e-4],
            &[6e-4],
            &[1e-3],
            WetRatio::Harvested,
        ),
        3e-4,
    );
    near(
        b_wet(
            |_| true,
            one,
            &[5e-4],
            &[6e-4],
            &[1e-3],
            WetRatio::BatteryIncrease,
        ),
        6e-4,
    );
}

#[test]
fn b_wdc_and_tier2() {
    // I = {w0, w2}, Σ C = [30, 50, 10], t = 3, T = 10, C_min = 100: (t/T)·C_min = 30
    // b_WDC = (30 − 30) + (10 − 30) = −20 (w1 is an E-node, ignored)
    let inode = [true, false, true];
    let acc = [30.0, 50.0, 10.0];
    near(b_wdc(&inode, &acc, 3, 10, 100.0), -20.0);
    // no I-node → 0
    assert_eq!(b_wdc(&[false; 3], &acc, 3, 10, 100.0), 0.0);
    // t = T: 30 + 10 − 2·100 = −160
    near(b_wdc(&inode, &acc, 10, 10, 100.0), -160.0);
    // tier-2: own 2.5 + Σ_{I} (C^u − ((t−1)/T)·C_min) = 2.5 + (30 − 20) + (10 − 20) = 2.5
    near(tier2(2.5, &inode, &acc, 3, 10, 100.0), 2.5);
    // t = 1: expected 0 → 0.75 + 30 + 10 = 40.75
    near(tier2(0.75, &inode, &acc, 1, 10, 100.0), 40.75);
}

#[test]
fn weighted_reward() {
    // ξ = (20, 0.01, 1e−6, 1): 20·1e−3 + 0.01·(−20) + 1e−6·3.7e5 + 1·(−1)
    //   = 0.02 − 0.2 + 0.37 − 1 = −0.81
    let parts = RewardParts {
        b_wet: 1e-3,
        b_wdc: -20.0,
        b_es: 3.7e5,
        b_sd: -1.0,
        b_bat: -1.0,
        b_cmin: -0.5,
        b_res: -0.25,
        b_pot: 0.125,
    };
    let xi = [20.0, 0.01, 1e-6, 1.0];
    close(parts.weighted(&xi), -0.81, 0.0, 1e-12);
    assert_eq!(RewardParts::default().weighted(&xi), 0.0);
    // With ξ_B = 5 and b_BAT = −1: −0.81 − 5 = −5.81; all weights 0 is the paper's sum, bit
    // for bit.
    let battery_only = ConstraintWeights {
        battery: 5.0,
        ..Default::default()
    };
    close(parts.total(&xi, &battery_only), -5.81, 0.0, 1e-12);
    assert_eq!(
        parts.total(&xi, &ConstraintWeights::default()),
        parts.weighted(&xi)
    );
    // ξ_B = 5, ξ_C = 2, ξ_R = 4: −0.81 − 5 + 2·(−0.5) + 4·(−0.25) = −7.81; κ = 8 adds
    // 8·0.125 = 1 → −6.81.
    let mut all = ConstraintWeights {
        battery: 5.0,
        cmin: 2.0,
        reserve: 4.0,
        potential: 0.0,
    };
    close(parts.total(&xi, &all), -7.81, 0.0, 1e-12);
    all.potential = 8.0;
    close(parts.total(&xi, &all), -6.81, 0.0, 1e-12);
    assert_eq!(parts.weighted_terms(&xi, &all)[7], 1.0);
}

const SHARE: mahdrl::config::PotentialOwed = mahdrl::config::PotentialOwed::Share;
const FULL: mahdrl::config::PotentialOwed = mahdrl::config::PotentialOwed::Full;

/// Φ = −Σ_w max(0, 1 − C_w/C_min)·min_u d(u, w)/D and b_POT = γ·Φ' − Φ by hand.
#[test]
fn coverage_potential_by_hand() {
    // Area 60 × 80: D = 100. WNs (0, 0), (30, 40), (60, 0) with 0, 50, 100 of C_min = 100
    // sent: owed 1, 0.5, 0. UAVs (0, 0), (60, 40). WN 1's nearest UAV is at 0 m; WN 2's at
    // min(50, 30) = 30 m; WN 3 owes nothing. Φ = −(1·0 + 0.5·30)/100 = −0.15.
    let wns = [[0.0, 0.0], [30.0, 40.0], [60.0, 0.0]];
    let uavs = [[0.0, 0.0], [60.0, 40.0]];
    let sent = [0.0, 50.0, 100.0];
    near(
        coverage_potential(&uavs, &wns, &sent, 100.0, [60.0, 80.0], SHARE),
        -0.15,
    );
    // UAV 2 moved to (60, 0): WN 2's nearest is min(50, √(30² + 40²) = 50) = 50 → −0.25.
    near(
        coverage_potential(
            &[[0.0, 0.0], [60.0, 0.0]],
            &wns,
            &sent,
            100.0,
            [60.0, 80.0],
            SHARE,
        ),
        -0.25,
    );
    // `reward.potential_owed = "full"`: WN 2, at 50 of 100, weighs 1 instead of 0.5, and so
    // it does at 99.9; WN 3 at C_min still weighs 0: Φ = −(1·0 + 1·30)/100 = −0.3.
    for sent_2 in [50.0, 99.9] {
        near(
            coverage_potential(
                &uavs,
                &wns,
                &[0.0, sent_2, 100.0],
                100.0,
                [60.0, 80.0],
                FULL,
            ),
            -0.3,
        );
    }
    // More than C_min sent owes nothing (not a negative debt); C_min = 0: nothing is owed.
    let surplus = [0.0, 150.0, 400.0];
    near(
        coverage_potential(&uavs, &wns, &surplus, 100.0, [60.0, 80.0], SHARE),
        0.0,
    );
    assert_eq!(
        coverage_potential(&uavs, &wns, &sent, 0.0, [60.0, 80.0], SHARE),
        0.0
    );
    // One UAV at the far corner (60, 80): WN 1 owes 1 at the full diagonal, 100 m; WN 2
    // owes 0.5 at √(30² + 40²) = 50 m: Φ = −1 − 0.5·50/100 = −1.25.
    near(
        coverage_potential(&[[60.0, 80.0]], &wns, &sent, 100.0, [60.0, 80.0], SHARE),
        -1.25,
    );
    // b_POT = 0.99·(−0.15) − (−0.3) = 0.1515; the shaping telescopes: over Φ0 → Φ1 → Φ2,
    // b(Φ0, Φ1) + γ·b(Φ1, Φ2) = γ²·Φ2 − Φ0 = 0.9801·(−0.15) + 0.3 = 0.152985.
    near(b_pot(-0.3, -0.15, 0.99), 0.1515);
    near(
        b_pot(-0.3, -0.2, 0.99) + 0.99 * b_pot(-0.2, -0.15, 0.99),
        0.152985,
    );
}

/// b_CMIN counts every WN's shortfall below (t/T)·C_min and no surplus; b_RES the UAV's
/// shortfall below the reserve it needs, in units of B_U^max − B_U^min.
#[test]
fn constraint_terms_by_hand() {
    // t = 5 of T = 10, C_min = 100: pro-rata 50. Data 80, 20, 50, 0 → shortfalls 0, 30, 0, 50:
    // b_CMIN = −80/100 = −0.8 (b_WDC's sum would let WN 1's surplus offset WN 2's).
    let acc = [80.0, 20.0, 50.0, 0.0];
    near(b_cmin(&acc, 5, 10, 100.0), -0.8);
    // t = T: shortfalls 20, 80, 50, 100 → −2.5; at t = 0 nothing is due.
    near(b_cmin(&acc, 10, 10, 100.0), -2.5);
    assert_eq!(b_cmin(&acc, 0, 10, 100.0), 0.0);
    assert_eq!(b_cmin(&acc, 5, 10, 0.0), 0.0, "C_min = 0: nothing is due");
    // The credit form: min(80, 50) + 20 + 50 + 0 = 120 → 1.2 = −0.8 + W·t/T = −0.8 + 4·0.5;
    // at t = T: 80 + 20 + 50 + 0 = 150 → 1.5 = −2.5 + 4.
    near(b_cmin_credit(&acc, 5, 10, 100.0), 1.2);
    near(b_cmin_credit(&acc, 10, 10, 100.0), 1.5);
    assert_eq!(b_cmin_credit(&acc, 0, 10, 100.0), 0.0);
    assert_eq!(b_cmin_credit(&acc, 5, 10, 0.0), 0.0);
    // B = 2e5 J, B_min = 3e4, B_max = 4e5, 200 slots left at 936 J: margin 1.7e5 − 187200 =
    // −17200 → −17200/3.7e5 = −0.0464865; 100 slots left: margin 76400 > 0 → 0.
    close(
        b_res(2e5, 3e4, 4e5, 200, 936.0),
        -17200.0 / 3.7e5,
        0.0,
        1e-15,
    );
    assert_eq!(b_res(2e5, 3e4, 4e5, 100, 936.0), 0.0);
    // the last slot (none left): the battery below B_min by 1e4 J → −1e4/3.7e5
    close(b_res(2e4, 3e4, 4e5, 0, 936.0), -1e4 / 3.7e5, 0.0, 1e-15);
}

/// One UAV hovering with WET on for T = 3 slots (K = 1) over a WN at 28 m that it never
/// schedules, B_U^min = 100 J; `weigh` sets the reward keys. Per slot: the reward parts, the
/// reward and B_u[t+1].
fn hover_three_slots(
    battery_max_j: f64,
    weigh: impl Fn(&mut Config),
) -> Vec<(RewardParts, f64, f64)> {
    let mut c = one_uav_one_wn([10.0, 10.0]);
    c.uav.battery_max_j = battery_max_j;
    c.uav.battery_min_j = 100.0;
    c.schemes.phase_split_grid = vec![1];
    weigh(&mut c);
    c.validate().unwrap();
    let mut env = Env::new(&c);
    env.reset(3);
    let mut out = Vec::new();
    for _ in 0..3 {
        env.begin_slot(&[Tier1Action {
            heading: 0.0,
            speed: 0.0,
            wet: true,
        }]);
        env.subslot(&prefs_of(&[&[]], 1));
        let rec = env.end_slot().clone();
        out.push((rec.parts[0], rec.reward[0], env.uav_batteries_j()[0]));
    }
    out
}

/// 1 UAV starting at `uav_start`, 1 WN at (30, 30) in a 40 × 40 m area, T = 3, K = 1.
fn one_uav_one_wn(uav_start: [f64; 2]) -> Config {
    let mut c = model_config();
    c.scenario.uavs = 1;
    c.scenario.wns = 1;
    c.scenario.area_m = [40.0, 40.0];
    c.scenario.slots = 3;
    c.scenario.subslots = 1;
    c.scenario.wn_positions = Some(vec![[30.0, 30.0]]);
    c.scenario.uav_start = Some(vec![uav_start]);
    c
}

/// b_BAT and ξ_B (`reward.battery_penalty`), [`hover_three_slots`] with B_U^max = 1500 J.
/// Slot 1 uses P_pro(0)·θ + P_U·θ = 1371.32 + 1 = 1372.32 J → B_u[2] = 127.68 J ≥ 100:
/// b_BAT = 0. Slot 2: B_u[3] = max(127.68 − 1372.32, 0) = 0 < 100: b_BAT = −1.
/// Slot 3: grounded at 0 J, still below: −1. With ξ_B = 7 the reward is 7 lower exactly there.
#[test]
fn battery_penalty_applies_while_a_uav_is_below_its_minimum() {
    let paper = hover_three_slots(1500.0, |_| {});
    let penalised = hover_three_slots(1500.0, |c| c.reward.battery_penalty = 7.0);
    near(paper[0].2, 127.68);
    assert_eq!(paper[1].2, 0.0);
    let want_bat = [0.0, -1.0, -1.0];
    for t in 0..3 {
        assert_eq!(paper[t].0.b_bat, want_bat[t], "b_BAT of slot {}", t + 1);
        assert_eq!(penalised[t].0.b_bat, want_bat[t]);
        close(penalised[t].1, paper[t].1 + 7.0 * want_bat[t], 0.0, 1e-12);
    }
    assert_eq!(penalised[0].1, paper[0].1);
}

/// b_CMIN, b_RES and their weights (`reward.cmin_penalty`, `reward.reserve_penalty`),
/// [`hover_three_slots`] with B_U^max = 3000 J: the WN never transmits, C_min = 100. Each
/// slot costs 1371.32 + 1 = 1372.32 J: B_u[2] = 1627.68, B_u[3] = 255.36, B_u[4] = 0.
/// b_CMIN = −((t/3)·100 − 0)/100 = −1/3, −2/3, −1.
/// P_min = P_pro(21.5 m/s) = 936.0674 W (the 100 N airframe's cheapest speed), θ = 1 s:
/// b_RES = min(0, B_u[t+1] − 100 − (3 − t)·936.0674)/2900 =
///   (1527.68 − 1872.1348)/2900 = −0.118778, (155.36 − 936.0674)/2900 = −0.269209,
///   (0 − 100 − 0)/2900 = −0.034483.
/// With ξ_C = 2, ξ_R = 3 the reward is 2·b_CMIN + 3·b_RES above the paper's; both 0 (the
/// default) is the paper's reward to the bit.
#[test]
fn cmin_and_reserve_penalties_weigh_the_shortfalls() {
    let paper = hover_three_slots(3000.0, |_| {});
    let weighed = hover_three_slots(3000.0, |c| {
        c.reward.cmin_penalty = 2.0;
        c.reward.reserve_penalty = 3.0;
    });
    near(paper[0].2, 1627.68);
    near(paper[1].2, 255.36);
    assert_eq!(paper[2].2, 0.0);
    let want_cmin = [-1.0 / 3.0, -2.0 / 3.0, -1.0];
    // The credit form: nothing sent, nothing credited: 0 = b_CMIN + W·t/T in every slot.
    let credit = hover_three_slots(3000.0, |c| c.reward.cmin_form = CminForm::Credit);
    for (t, slot) in credit.iter().enumerate() {
        assert_eq!(slot.0.b_cmin, 0.0, "slot {}", t + 1);
        close(
            slot.0.b_cmin,
            want_cmin[t] + (t + 1) as f64 / 3.0,
            0.0,
            1e-15,
        );
    }
    let want_res = [-0.118778, -0.269209, -0.034483];
    let xi = model_config().reward.xi;
    for t in 0..3 {
        let parts = paper[t].0;
        close(parts.b_cmin, want_cmin[t], 0.0, 1e-12);
        close(parts.b_res, want_res[t], 0.0, 1e-6);
        assert_eq!(
            weighed[t].0, parts,
            "the parts do not depend on the weights"
        );
        assert_eq!(
            paper[t].1,
            parts.weighted(&xi),
            "slot {}: weights 0 give the paper's reward",
            t + 1
        );
        close(
            weighed[t].1,
            paper[t].1 + 2.0 * want_cmin[t] + 3.0 * parts.b_res,
            0.0,
            1e-12,
        );
    }
}

/// b_POT through Env: [`hover_three_slots`] (40 × 40 m, D = 40√2 = 56.5685 m; the WN at
/// (30, 30) never transmits, so it owes all of C_min). Hovering at (10, 10), 28.2843 m away:
/// Φ = −0.5 in every slot, so b_POT = 0.99·(−0.5) + 0.5 = 0.005 (γ = `sac.gamma` = 0.99), and
/// with κ = 4 the reward is 0.02 above the paper's. κ = 0 (the paper's; the default is 300)
/// leaves b_POT at 0.
#[test]
fn potential_shaping_through_env() {
    let paper = hover_three_slots(3000.0, |_| {});
    let shaped = hover_three_slots(3000.0, |c| c.reward.potential_weight = 4.0);
    for t in 0..3 {
        assert_eq!(paper[t].0.b_pot, 0.0, "κ = 0: b_POT not computed");
        close(shaped[t].0.b_pot, 0.005, 0.0, 1e-12);
        close(shaped[t].1, paper[t].1 + 4.0 * 0.005, 0.0, 1e-12);
    }
    // γ is the tier-1 discount: with sac.gamma = 0.9, b_POT = 0.9·(−0.5) + 0.5 = 0.05.
    let gamma = hover_three_slots(3000.0, |c| {
        c.reward.potential_weight = 1.0;
        c.sac.gamma = 0.9;
    });
    close(gamma[0].0.b_pot, 0.05, 0.0, 1e-12);
    // `reward.potential_form = "difference"`: b_POT = Φ' − Φ = −0.5 + 0.5 = 0 while hovering,
    // whatever γ: the invariant form's (1 − γ)·|Φ| = 0.005 is gone.
    let difference = hover_three_slots(3000.0, |c| {
        c.reward.potential_weight = 4.0;
        c.reward.potential_form = mahdrl::config::PotentialForm::Difference;
    });
    for t in 0..3 {
        assert_eq!(difference[t].0.b_pot, 0.0, "slot {}", t + 1);
        close(difference[t].1, paper[t].1, 0.0, 1e-12);
    }

    // `reward.potential_lasting_weight = κ_L = 2` beside κ = 4: the reward adds
    // 4·0.005 + 2·0 = 0.02, as κ alone; b_POT's weight is κ + κ_L = 6, so b_POT = 0.02/6.
    let lasting = hover_three_slots(3000.0, |c| {
        c.reward.potential_weight = 4.0;
        c.reward.potential_lasting_weight = 2.0;
    });
    for t in 0..3 {
        close(lasting[t].0.b_pot, 0.02 / 6.0, 0.0, 1e-12);
        close(lasting[t].1, paper[t].1 + 0.02, 0.0, 1e-12);
    }

    // Flying east at 10 m/s from (10, 30) towards the WN at (30, 30): q = (20, 30), (30, 30),
    // (40, 30) after slots 1–3, distances 20, 10, 0, 10 → Φ = −d/D = −0.353553, −0.176777,
    // 0, −0.176777. b_POT = 0.99·(−0.176777) + 0.353553 = 0.178544; 0 + 0.176777 = 0.176777;
    // 0.99·(−0.176777) − 0 = −0.175009: towards the WN pays, away from it costs.
    let mut c = one_uav_one_wn([10.0, 30.0]);
    c.schemes.phase_split_grid = vec![1];
    c.reward.potential_weight = 1.0;
    c.validate().unwrap();
    // Three slots east at 10 m/s: each slot's b_POT and the UAV's position after it.
    let fly_east = |c: &mahdrl::config::Config| -> Vec<(f64, [f64; 2])> {
        let mut env = Env::new(c);
        env.reset(3);
        (0..3)
            .map(|_| {
                env.begin_slot(&[Tier1Action {
                    heading: 0.0,
                    speed: 10.0,
                    wet: false,
                }]);
                env.subslot(&prefs_of(&[&[]], 1));
                (env.end_slot().parts[0].b_pot, env.uav_positions()[0])
            })
            .collect()
    };
    let want = [0.178544, 0.176777, -0.175009];
    for (t, ((b_pot, xy), want)) in fly_east(&c).into_iter().zip(want).enumerate() {
        close(b_pot, want, 0.0, 1e-6);
        assert_eq!(xy, [20.0 + 10.0 * t as f64, 30.0]);
    }
    // The same flight with the difference form: Φ' − Φ = 0.176777, 0.176777, −0.176777.
    c.reward.potential_form = mahdrl::config::PotentialForm::Difference;
    for ((b_pot, _), want) in fly_east(&c)
        .into_iter()
        .zip([0.176777, 0.176777, -0.176777])
    {
        close(b_pot, want, 0.0, 1e-6);
    }
    // Both at once: κ = 1 of the invariant form and κ_L = 1 of the lasting one. The weighted
    // shaping 2·b_POT is the sum of the two flights' b_POT: 0.178544 + 0.176777 = 0.355321,
    // 0.176777 + 0.176777 = 0.353554, −0.175009 − 0.176777 = −0.351786.
    c.reward.potential_form = mahdrl::config::PotentialForm::Invariant;
    c.reward.potential_lasting_weight = 1.0;
    for ((b_pot, _), want) in fly_east(&c)
        .into_iter()
        .zip([0.355321, 0.353554, -0.351786])
    {
        close(2.0 * b_pot, want, 0.0, 2e-6);
    }
}

// ---------------------------------------------------------------------------------------
// §11 end to end through Env

/// 2 UAVs, 3 WNs in a 60 × 40 m area, T = 10, K = 2 (ρ = 0.5 s), B_U^max = 1500 J,
/// B_U^min = 100 J.
/// WNs: w0 = (10, 10) B = 3.5 mJ (E-node: between the thresholds with F[0] = 0),
///      w1 = (25, 10) B = 4 mJ (I-node), w2 = (50, 30) B = 4 mJ (I-node).
/// UAVs: u0 = (16, 10), u1 = (10, 18).
fn e2e_config() -> Config {
    let mut c = model_config();
    // The hand-computed rewards below use the paper's ξ (README "Departures from the paper").
    c.reward.xi = [20.0, 0.01, 1e-6, 1.0];
    c.scenario.uavs = 2;
    c.scenario.wns = 3;
    c.scenario.area_m = [60.0, 40.0];
    c.scenario.slots = 10;
    c.scenario.subslots = 2;
    c.scenario.wn_positions = Some(vec![[10.0, 10.0], [25.0, 10.0], [50.0, 30.0]]);
    c.scenario.uav_start = Some(vec![[16.0, 10.0], [10.0, 18.0]]);
    c.scenario.wn_battery0_j = Some(vec![3.5e-3, 4e-3, 4e-3]);
    c.uav.battery_max_j = 1500.0;
    c.uav.battery_min_j = 100.0;
    c.schemes.phase_split_grid = vec![5];
    c.validate().unwrap();
    c
}

/// Slot 1's actions in the end-to-end scenario: u0 heading 0 at 30 m/s, u1 heading π/2 at
/// 25 m/s, both radiating.
fn e2e_slot1_actions() -> [Tier1Action; 2] {
    [
        Tier1Action {
            heading: 0.0,
            speed: 30.0,
            wet: true,
        },
        Tier1Action {
            heading: std::f64::consts::FRAC_PI_2,
            speed: 25.0,
            wet: true,
        },
    ]
}

fn prefs_of(orders: &[&[usize]], wns: usize) -> PreferenceOrders {
    let mut p = PreferenceOrders::new(orders.len(), wns);
    for (u, o) in orders.iter().enumerate() {
        p.set(u, o);
    }
    p
}

/// `reward.wdc_form = "slot"`: slot 1 of [`end_to_end_hand_built_slots`] with b_WDC the
/// slot's data, C_1[1] + C_2[1] = 9.915102215810105 + 0.01988034988457988 =
/// 9.934982565694686 instead of the paper's −10.065017434305314, so each UAV's reward is
/// 0.01·(9.934982565694686 + 10.065017434305314) = 0.01·20 = 0.2 higher; over an episode the
/// b_WDC of every slot sums to C_total.
#[test]
fn slot_form_of_b_wdc_is_the_slots_data() {
    let mut c = e2e_config();
    let paper_r = [-0.09321414635660816, -0.09768535845477958];
    c.reward.wdc_form = WdcForm::Slot;
    let mut env = Env::new(&c);
    env.reset(12345);
    let actions = e2e_slot1_actions();
    let mut wdc_sum = 0.0;
    for t in 1..=10 {
        env.begin_slot(&actions);
        env.subslot(&prefs_of(&[&[0, 1], &[1, 2]], 3));
        env.subslot(&prefs_of(&[&[], &[0, 1]], 3));
        let rec = env.end_slot();
        let slot_data: f64 = rec.wn_data.iter().sum();
        for u in 0..2 {
            assert_eq!(rec.parts[u].b_wdc, slot_data, "slot {t}, UAV {u}");
        }
        if t == 1 {
            near(rec.parts[0].b_wdc, 9.934982565694686);
            for (r, paper) in rec.reward.iter().zip(paper_r) {
                close(*r, paper + 0.2, 0.0, 1e-12);
            }
        }
        wdc_sum += rec.parts[0].b_wdc;
        if t == 10 {
            near(wdc_sum, rec.c_total_cum);
        }
    }
    assert!(wdc_sum > 9.9, "data flowed after slot 1 too: {wdc_sum}");
}

/// `reward.wdc_form = "log"`: slot 1 of [`end_to_end_hand_built_slots`] (C_min = 100, no
/// data before it) with b_WDC = 100·ln(1 + 9.915102215810105/100) +
/// 100·ln(1 + 0.01988034988457988/100) = 9.453808377679412 + 0.019878374004892403 =
/// 9.473686751684305, so each UAV's reward is 0.01·(9.473686751684305 + 10.065017434305314)
/// = 0.1953870418598962 above the paper's. Over the episode the terms telescope to the
/// utility 100·Σ_w ln(1 + C_w^cum[T]/100), and a slot without data adds nothing.
#[test]
fn log_form_of_b_wdc_is_the_rise_of_the_proportional_fair_utility() {
    let mut c = e2e_config();
    let paper_r = [-0.09321414635660816, -0.09768535845477958];
    c.reward.wdc_form = WdcForm::Log;
    let mut env = Env::new(&c);
    env.reset(12345);
    let actions = e2e_slot1_actions();
    let mut wdc_sum = 0.0;
    for t in 1..=10 {
        env.begin_slot(&actions);
        env.subslot(&prefs_of(&[&[0, 1], &[1, 2]], 3));
        env.subslot(&prefs_of(&[&[], &[0, 1]], 3));
        let rec = env.end_slot();
        if t == 1 {
            near(rec.parts[0].b_wdc, 9.473686751684305);
            for (r, paper) in rec.reward.iter().zip(paper_r) {
                close(*r, paper + 0.1953870418598962, 0.0, 1e-12);
            }
        }
        if rec.wn_data.iter().all(|&d| d == 0.0) {
            assert_eq!(rec.parts[0].b_wdc, 0.0, "slot {t}: no data, no rise");
        }
        assert_eq!(rec.parts[0].b_wdc, rec.parts[1].b_wdc, "slot {t}: shared");
        wdc_sum += rec.parts[0].b_wdc;
    }
    let utility: f64 = env
        .data_accumulated()
        .iter()
        .map(|&c| 100.0 * (c / 100.0).ln_1p())
        .sum();
    close(wdc_sum, utility, 0.0, 1e-12);
    assert!(
        env.data_accumulated().iter().sum::<f64>() > 9.9,
        "data flowed"
    );
}

#[test]
fn end_to_end_hand_built_slots() {
    let c = e2e_config();
    let mut env = Env::new(&c);
    env.reset(12345);
    assert_eq!(env.slot(), 1);
    assert_eq!(env.inodes(), &[false, true, true]);
    // H[1]: E-node w0: E_har[0] = 0 < E_exp → 1; I-nodes 0
    assert_eq!(env.hoe(), &[1, 0, 0]);
    assert_eq!(env.uav_positions(), &[[16.0, 10.0], [10.0, 18.0]]);
    assert_eq!(env.uav_batteries_j(), &[1500.0, 1500.0]);
    // o_0^S[1] = (F = 0,1,1; B/B_I = 0.875,1,1; C/C_min = 0; 16/60, 10/40, 1500/1500)
    let mut o = vec![0f32; env.tier1_obs_len()];
    env.tier1_obs(0, &mut o);
    let expected: Vec<f32> = vec![
        0.0,
        1.0,
        1.0,
        0.875,
        1.0,
        1.0,
        0.0,
        0.0,
        0.0,
        16.0 / 60.0,
        0.25,
        1.0,
    ];
    assert_eq!(o, expected);
    // o_1^D[1][k = 2] = (10/60, 18/40, 0, 0, 0, 2/2)
    let mut o2 = vec![0f32; env.tier2_obs_len()];
    env.tier2_obs(1, 2, &mut o2);
    assert_eq!(o2, vec![10.0 / 60.0, 0.45, 0.0, 0.0, 0.0, 1.0]);

    // ---- slot 1 -------------------------------------------------------------------
    // u0: heading 0, 30 m/s, WET → q = (46, 10), V_eff = 30.
    // u1: heading π/2, 25 m/s, WET → (10, 43) clipped to (10, 40), V_eff = 22.
    let actions = e2e_slot1_actions();
    env.begin_slot(&actions);
    // k = 1: u0 [w0, w1] → w0 E-node skipped → w1; u1 [w1, w2] → w1 taken → w2.
    assert_eq!(env.subslot(&prefs_of(&[&[0, 1], &[1, 2]], 3)), 1);
    // k = 2: u0 silent; u1 [w0, w1] → w1.
    assert_eq!(env.subslot(&prefs_of(&[&[], &[0, 1]], 3)), 2);
    let rec = env.end_slot().clone();
    assert_eq!(rec.slot, 1);

    // WET: w0 at r = 6 from u0, r = 8 from u1 (both ≤ 20 m):
    //   G(6) = 1.34757054883473e−3, G(8) = 5.145993592271469e−4 (§2 formula)
    //   Σ P_U·G = 1.8621699080618769e−3 W = 2.70019 dBm (in [P_sen, P_sat))
    //   η(2.70019) = 0.51 + 0.04·(2.70019 − 0.1)/3.9 = 0.5366686465989599
    //   E_har = 0.53666865·1.86216991e−3·1 s = 9.99368204296877e−4 J
    //   e_0 = η(1.2958 dBm = 0.52226169)·G(6) = 7.037844768454134e−4 J
    //   e_1 = η(−2.8854 dBm = 0.48592494)·G(8) = 2.500566621379939e−4 J
    //   I-nodes w1, w2 harvest nothing.
    let e_har = 9.99368204296877e-4;
    let (e0, e1) = (7.037844768454134e-4, 2.500566621379939e-4);
    near(rec.wn_harvested_j[0], e_har);
    assert_eq!(rec.wn_harvested_j[1], 0.0);
    assert_eq!(rec.wn_harvested_j[2], 0.0);
    assert_eq!(rec.wn_is_inode, vec![false, true, true]);
    assert_eq!(rec.wn_battery_j, vec![3.5e-3, 4e-3, 4e-3]);
    assert_eq!(rec.wn_hoe, vec![1, 0, 0]);

    // Data, P_W = 1e−4, σ² = 1e−12, ρ = 0.5:
    // k = 1 u0→w1: G(9) = 3.252317788085163e−4, interferer w2 at r = hypot(34, 20):
    //   G = 7.457600957122292e−7; Γ = 1e−4·3.2523e−4/(1e−4·7.4576e−7 + 1e−12)
    //   = 430.33732616170676; M = log2(431.337)·0.5 = 4.376336378078139
    // k = 1 u1→w2: r = hypot(40, 12), G = 6.03875094690472e−7; interferer w1 at r = 17:
    //   G = 2.1600723772174846e−5; Γ = 0.027943307269884168; M = 0.01988034988457988
    // k = 2 u1→w1: Γ = 1e−4·2.16007e−5/1e−12 = 2160.0723772174842; M = 5.538765837731967
    let (m01, m12, m11) = (4.376336378078139, 0.01988034988457988, 5.538765837731967);
    let s = &rec.schedule; // index (k−1)·U + u
    assert_eq!(s[0].wn, Some(1));
    assert_eq!(s[1].wn, Some(2));
    assert_eq!(s[2].wn, None);
    assert_eq!(s[3].wn, Some(1));
    near(s[0].sinr, 430.33732616170676);
    near(s[0].data, m01);
    near(s[1].sinr, 0.027943307269884168);
    near(s[1].data, m12);
    assert_eq!((s[2].sinr, s[2].data), (0.0, 0.0));
    near(s[3].sinr, 2160.0723772174842);
    near(s[3].data, m11);
    // tier-2 reward at t = 1: own M + Σ_{I} (C^u[1] − 0·C_min) = own M + 0
    near(s[0].dqn_reward, m01);
    near(s[1].dqn_reward, m12);
    assert_eq!(s[2].dqn_reward, 0.0);
    near(s[3].dqn_reward, m11);
    // C_w[1]: w1 = 4.376336378078139 + 5.538765837731967 = 9.915102215810105, w2 = 0.01988035
    let (c1, c2) = (9.915102215810105, 0.01988034988457988);
    assert_eq!(rec.wn_data[0], 0.0);
    near(rec.wn_data[1], c1);
    near(rec.wn_data[2], c2);
    near(rec.c_total_cum, 9.934982565694686);

    // UAVs: E_0 = P_pro(30)·1 + 1·1·1 + 1·0.01·0.5 = 1005.2610731361201 + 1.005
    //           = 1006.2660731361201
    //       E_1 = P_pro(22)·1 + 1 + 2·0.01·0.5 = 936.3215791248472 + 1.01 = 937.3315791248472
    assert_eq!(rec.uav_xy, vec![[16.0, 10.0], [10.0, 18.0]]);
    near(rec.uav_speed[0], 30.0);
    near(rec.uav_speed[1], 22.0);
    assert_eq!(rec.uav_wet, vec![true, true]);
    assert_eq!(rec.uav_battery_j, vec![1500.0, 1500.0]);
    near(rec.uav_energy_j[0], 1006.2660731361201);
    near(rec.uav_energy_j[1], 937.3315791248472);
    assert!(!rec.safety_violation);

    // State at t = 2.
    let pos = env.uav_positions();
    close(pos[0][0], 46.0, 0.0, 1e-12);
    close(pos[0][1], 10.0, 0.0, 1e-12);
    close(pos[1][0], 10.0, 0.0, 1e-12);
    assert_eq!(pos[1][1], 40.0);
    // B_u[2] = 1500 − E: 493.7339268638799, 562.6684208751528
    near(env.uav_batteries_j()[0], 493.7339268638799);
    near(env.uav_batteries_j()[1], 562.6684208751528);
    // B_w[2]: w0 = min(4e−3, 3.5e−3 + 9.99e−4) = 4e−3 (cap); w1 = 4e−3 − 2·1e−4·1 = 3.8e−3;
    //         w2 = 4e−3 − 1e−4 = 3.9e−3.  F[2]: w0 ≥ B_I → I; w1, w2 keep I. H[2] = 0.
    assert_eq!(env.wn_batteries_j()[0], 4e-3);
    near(env.wn_batteries_j()[1], 3.8e-3);
    near(env.wn_batteries_j()[2], 3.9e-3);
    assert_eq!(env.inodes(), &[true, true, true]);
    assert_eq!(env.hoe(), &[0, 0, 0]);
    // I-node reports reach both UAVs (u1 is 30 m from w0 now).
    for u in 0..2 {
        assert_eq!(env.seen_batteries_j(u)[0], 4e-3);
        near(env.seen_data(u)[1], c1);
    }

    // Tier-1 rewards of slot 1:
    // b_WET: E[1] = {w0}, ΔB_0^u = 4e−3 − 3.5e−3 = 5e−4 (w0 is an I-node at t = 2, so it
    //   reports to both), H = 1: b_0 = (e_0/E_har)·5e−4 = 3.521147029790553e−4,
    //   b_1 = (e_1/E_har)·5e−4 = 1.251073733699211e−4
    // b_WDC: I[1] = {w1, w2}: (9.9151022 − 10) + (0.0198803 − 10) = −10.065017434305314
    // b_ES = B_u[2] − 100; b_SD = 0 (46,10)–(10,40) far apart.
    // r_0 = 20·3.5211e−4 + 0.01·(−10.0650) + 1e−6·393.7339 = −0.09321414635660816
    // r_1 = 20·1.2511e−4 + 0.01·(−10.0650) + 1e−6·462.6684 = −0.09768535845477958
    near(rec.parts[0].b_wet, 3.521147029790553e-4);
    near(rec.parts[1].b_wet, 1.251073733699211e-4);
    near(
        rec.parts[0].b_wet / 5e-4 + rec.parts[1].b_wet / 5e-4,
        (e0 + e1) / e_har,
    );
    for u in 0..2 {
        near(rec.parts[u].b_wdc, -10.065017434305314);
        assert_eq!(rec.parts[u].b_sd, 0.0);
    }
    near(rec.parts[0].b_es, 393.7339268638799);
    near(rec.parts[1].b_es, 462.6684208751528);
    near(rec.reward[0], -0.09321414635660816);
    near(rec.reward[1], -0.09768535845477958);

    // ---- slot 2 -------------------------------------------------------------------
    // Both hover; u0 WET on, u1 off. u0 asks for w0 (now an I-node) in both sub-slots, u1 silent.
    let actions = [
        Tier1Action {
            heading: 1.0,
            speed: 0.0,
            wet: true,
        },
        Tier1Action {
            heading: 2.0,
            speed: 0.0,
            wet: false,
        },
    ];
    env.begin_slot(&actions);
    env.subslot(&prefs_of(&[&[0], &[]], 3));
    env.subslot(&prefs_of(&[&[0], &[]], 3));
    let rec = env.end_slot().clone();
    assert_eq!(rec.slot, 2);
    assert_eq!(rec.wn_harvested_j, vec![0.0; 3]); // no E-node
                                                  // u0 → w0 at r = 36: G(36) = 1.050336434491686e−6, Γ = 1e−4·G/1e−12 = 105.0336434491686,
                                                  //   M = log2(106.0336)·0.5 = 3.3641891401884934
    let m = 3.3641891401884934;
    for k in 0..2 {
        let e = rec.schedule[2 * k];
        assert_eq!(e.wn, Some(0));
        near(e.sinr, 105.0336434491686);
        near(e.data, m);
        // tier-2, t = 2: M + Σ_{I[2]} (C^u[2] − (1/10)·100)
        //   = 3.36419 + (0 − 10) + (9.91510 − 10) + (0.01988 − 10) = −16.70082829411682
        near(e.dqn_reward, -16.70082829411682);
        let e = rec.schedule[2 * k + 1];
        assert_eq!(e.wn, None);
        // u1: 0 + (−10) + (−0.08490) + (−9.98012) = −20.065017434305314
        near(e.dqn_reward, -20.065017434305314);
    }
    // E_0 = 1371.32 + 1 + 2·0.01·0.5 = 1372.33 > 493.73 → B = 0; E_1 = 1371.32 > 562.67 → 0
    near(rec.uav_energy_j[0], 1372.33);
    near(rec.uav_energy_j[1], 1371.32);
    assert_eq!(rec.uav_speed, vec![0.0, 0.0]);
    assert_eq!(env.uav_batteries_j(), &[0.0, 0.0]);
    // b_WDC over I[2] = {w0, w1, w2}: (2·3.36419 − 20) + (9.91510 − 20) + (0.01988 − 20)
    //   = −43.33663915392833; b_WET = 0 (E[2] empty); b_ES = 0 − 100
    // r = 0.01·(−43.33663915392833) + 1e−6·(−100) = −0.4334663915392833
    for u in 0..2 {
        assert_eq!(rec.parts[u].b_wet, 0.0);
        near(rec.parts[u].b_wdc, -43.33663915392833);
        near(rec.parts[u].b_es, -100.0);
        near(rec.reward[u], -0.4334663915392833);
    }
    // B_w[3]: w0 = 4e−3 − 2e−4 = 3.8e−3
    near(env.wn_batteries_j()[0], 3.8e-3);

    // ---- slot 3: both UAVs are grounded (battery 0 at the start of the slot) ---------
    assert!(env.is_grounded(0) && env.is_grounded(1));
    let before = env.uav_positions().to_vec();
    let go = Tier1Action {
        heading: 0.5,
        speed: 30.0,
        wet: true,
    };
    env.begin_slot(&[go, go]);
    env.subslot(&prefs_of(&[&[0, 1, 2], &[1, 2, 0]], 3));
    env.subslot(&prefs_of(&[&[0, 1, 2], &[1, 2, 0]], 3));
    let rec = env.end_slot().clone();
    assert_eq!(env.uav_positions(), &before[..]);
    assert_eq!(rec.uav_speed, vec![0.0, 0.0]);
    assert_eq!(rec.uav_wet, vec![false, false]);
    assert_eq!(rec.uav_energy_j, vec![0.0, 0.0]);
    assert!(rec.schedule.iter().all(|e| e.wn.is_none() && e.data == 0.0));
    assert_eq!(rec.wn_data, vec![0.0; 3]);
    assert_eq!(env.uav_batteries_j(), &[0.0, 0.0]);
}

/// 1 UAV, W = 2: w0 = (10, 10) E-node with 1 mJ, w1 = (50, 35) I-node with 4 mJ.
/// Area 60 × 40, T = 10, K = 1, default UAV battery.
#[test]
fn end_to_end_reports_and_hoe() {
    let mut c = model_config();
    c.scenario.uavs = 1;
    c.scenario.wns = 2;
    c.scenario.area_m = [60.0, 40.0];
    c.scenario.slots = 10;
    c.scenario.subslots = 1;
    c.scenario.wn_positions = Some(vec![[10.0, 10.0], [50.0, 35.0]]);
    c.scenario.uav_start = Some(vec![[10.0, 10.0]]);
    c.scenario.wn_battery0_j = Some(vec![1e-3, 4e-3]);
    c.schemes.phase_split_grid = vec![5];
    c.validate().unwrap();
    let mut env = Env::new(&c);
    env.reset(1);
    let silent = prefs_of(&[&[]], 2);
    let act = |heading: f64, speed: f64| Tier1Action {
        heading,
        speed,
        wet: true,
    };
    // Saturated harvest directly above (9.02 dBm ≥ 7 dBm): f(P_sat) = 2.6729985793454516e−3 J
    let sat = 2.6729985793454516e-3;

    // slot 1 at (10, 10): E_har = sat; B_w0[2] = 1e−3 + sat = 3.6729985793454516e−3 (E-node,
    // between the thresholds). The UAV flies to (40, 10): 30 m from w0 → no report, so its
    // ΔB = 0 and b_WET = 0 although it delivered all the energy.
    env.begin_slot(&[act(0.0, 30.0)]);
    env.subslot(&silent);
    let rec = env.end_slot().clone();
    near(rec.wn_harvested_j[0], sat);
    assert_eq!(rec.wn_hoe, vec![1, 0]);
    assert_eq!(rec.parts[0].b_wet, 0.0);
    // b_WDC = Σ_{I} (0 − (1/10)·100) = −10; energy P_pro(30) + 1 = 1006.2610731361201
    near(rec.parts[0].b_wdc, -10.0);
    near(rec.uav_energy_j[0], 1006.2610731361201);
    near(env.wn_batteries_j()[0], 1e-3 + sat);
    assert_eq!(env.inodes(), &[false, true]);
    assert_eq!(env.seen_batteries_j(0)[0], 1e-3); // stale
    assert_eq!(env.seen_batteries_j(0)[1], 4e-3); // I-node reports reach any distance
                                                  // H[2] = max(1 − 1, 1) = 1 (E_har[1] = 2.67e−3 ≥ E_exp = 6.67e−6)
    assert_eq!(env.hoe(), &[1, 0]);

    // slot 2 at (40, 10): r = 30 > d_cov → no harvest despite WET. Flies back to (10, 10):
    // the report arrives, ΔB = 3.673e−3 − 1e−3 > 0 but E_har[2] = 0 → ratio 0 → b_WET = 0.
    env.begin_slot(&[act(std::f64::consts::PI, 30.0)]);
    env.subslot(&silent);
    let rec = env.end_slot().clone();
    assert_eq!(rec.wn_harvested_j[0], 0.0);
    assert_eq!(rec.parts[0].b_wet, 0.0);
    near(env.seen_batteries_j(0)[0], 1e-3 + sat);
    // H[3] = H[2] + 1 = 2 (E_har[2] = 0 < E_exp)
    assert_eq!(env.hoe(), &[2, 0]);

    // slot 3 hovering at (10, 10): E_har = sat, B_w0[4] = min(4e−3, 3.673e−3 + 2.673e−3) = 4e−3
    // → I-node at t = 4. ΔB = 4e−3 − 3.6729985793454516e−3 = 3.2700142065454846e−4, ratio 1,
    // H[3] = 2 → b_WET = 1·2·3.2700142065454846e−4 = 6.540028413090969e−4.
    // Energy P_pro(0) + 1 = 1372.32.
    env.begin_slot(&[act(0.0, 0.0)]);
    env.subslot(&silent);
    let rec = env.end_slot().clone();
    assert_eq!(rec.wn_hoe, vec![2, 0]);
    near(rec.wn_harvested_j[0], sat);
    close(rec.parts[0].b_wet, 6.540028413090969e-4, 1e-9, 0.0);
    near(rec.uav_energy_j[0], 1372.32);
    assert_eq!(env.wn_batteries_j()[0], 4e-3);
    assert_eq!(env.inodes(), &[true, true]);
    assert_eq!(env.hoe(), &[0, 0]);
    // B_u[4] = 4e5 − 2·1006.2610731361201 − 1372.32 = 396615.15785372775
    near(env.uav_batteries_j()[0], 396615.15785372775);
}

#[test]
fn end_to_end_safety_and_tx_energy_subslot() {
    // Two UAVs 1 m apart (< d_min = 2 m) hovering; one I-node both ask for.
    // τ_tx = ρ = 0.25 s ("subslot"): I-node spends 1e−4·0.25 per transmitted sub-slot.
    let mut c = model_config();
    c.scenario.uavs = 2;
    c.scenario.wns = 1;
    c.scenario.area_m = [50.0, 50.0];
    c.scenario.slots = 5;
    c.scenario.wn_positions = Some(vec![[20.0, 20.0]]);
    c.scenario.uav_start = Some(vec![[20.0, 20.0], [21.0, 20.0]]);
    c.scenario.wn_battery0_j = Some(vec![4e-3]);
    c.power.tx_energy = TxEnergy::Subslot;
    c.schemes.phase_split_grid = vec![5];
    c.validate().unwrap();
    let mut env = Env::new(&c);
    env.reset(3);
    let hover = Tier1Action {
        heading: 0.0,
        speed: 0.0,
        wet: false,
    };
    env.begin_slot(&[hover, hover]);
    for _ in 0..4 {
        env.subslot(&prefs_of(&[&[0], &[0]], 1));
    }
    let rec = env.end_slot().clone();
    assert!(rec.safety_violation);
    assert_eq!(rec.parts[0].b_sd, -1.0);
    assert_eq!(rec.parts[1].b_sd, -1.0);
    // u0 wins all 4 sub-slots: Γ = 1e−4·G(0)/1e−12 = 7.9824607775828e5,
    // M = log2(1 + 7.98246e5)·0.25 = 4.9016189601974585; u1 silent.
    for k in 0..4 {
        assert_eq!(rec.schedule[2 * k].wn, Some(0));
        assert_eq!(rec.schedule[2 * k + 1].wn, None);
        near(rec.schedule[2 * k].sinr, 7.9824607775828e5);
        near(rec.schedule[2 * k].data, 4.9016189601974585);
    }
    // B_w[2] = 4e−3 − 4·1e−4·0.25 = 3.9e−3
    near(env.wn_batteries_j()[0], 3.9e-3);
    // E_0 = 1371.32 + 4·0.01·0.25 = 1371.33; E_1 = 1371.32
    near(rec.uav_energy_j[0], 1371.33);
    near(rec.uav_energy_j[1], 1371.32);
    assert_eq!(env.summary().safety_violations, 1);
}
