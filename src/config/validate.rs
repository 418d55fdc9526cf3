//! The range and relation checks of MODEL.md §1–§13, the run-seed check and the warnings.

use toml::Value;

use super::errors::one_line;
use super::{Config, ConfigError, HarvesterModel, TxEnergy, WarmUpPolicy};

/// The largest seed (`scenario.seed`, `train.seed`, `--seed`, and every episode seed of a
/// run): TOML integers are signed 64-bit, and an episode's seed must be one that can be
/// given back as `--seed` to replay it.
pub const MAX_SEED: u64 = i64::MAX as u64;

/// `key = value`, or `--flag value` for a command-line flag.
fn named(key: &str, value: impl std::fmt::Display) -> String {
    match key.starts_with("--") {
        true => format!("{key} {value}"),
        false => format!("{key} = {value}"),
    }
}

/// Checks that the episode seeds `seed ..= seed + episodes − 1` of a run stay within
/// `0..=MAX_SEED`; the message names `seed_key` and `episodes_key` with their values.
pub fn check_run_seeds(
    seed_key: &str,
    seed: u64,
    episodes_key: &str,
    episodes: usize,
) -> Result<(), String> {
    if episodes == 0 {
        return Ok(());
    }
    let last = seed as u128 + episodes as u128 - 1;
    if last <= MAX_SEED as u128 {
        return Ok(());
    }
    let advice = match (MAX_SEED as u128 + 1).checked_sub(episodes as u128) {
        Some(top) => format!("use a seed <= {top}"),
        None => format!("at most {} episodes fit", MAX_SEED as u128 + 1),
    };
    Err(format!(
        "{} with {}: the last episode's seed would be {seed} + {episodes} − 1 = {last}, \
         beyond the largest seed {MAX_SEED}; {advice}",
        named(seed_key, seed),
        named(episodes_key, episodes),
    ))
}

/// A validation error naming `keys` (the first is the main one).
fn invalid(keys: &[&str], message: String) -> ConfigError {
    ConfigError::Invalid {
        origin: "config".to_string(),
        keys: keys.iter().map(|k| k.to_string()).collect(),
        message,
    }
}

fn ensure(ok: bool, keys: &[&str], message: impl FnOnce() -> String) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(keys, message()))
    }
}

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure(v > 0.0, &[key], || format!("{key} = {v} must be > 0"))
}

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure(v >= 0.0, &[key], || format!("{key} = {v} must be >= 0"))
}

/// `v` finite and ≥ 0; `zero` says what 0 means for the key.
fn finite_non_negative(key: &str, v: f64, zero: &str) -> Result<(), ConfigError> {
    ensure(v >= 0.0 && v.is_finite(), &[key], || {
        format!("{key} = {v} must be finite and >= 0 (0: {zero})")
    })
}

fn unit_interval(key: &str, v: f64) -> Result<(), ConfigError> {
    ensure((0.0..=1.0).contains(&v), &[key], || {
        format!("{key} = {v} must be in [0, 1]")
    })
}

fn at_least_one(key: &str, v: usize) -> Result<(), ConfigError> {
    ensure(v >= 1, &[key], || format!("{key} = {v} must be >= 1"))
}

/// Rejects NaN and ±inf anywhere in the configuration, naming the key path.
fn check_finite(value: &Value, path: &str) -> Result<(), ConfigError> {
    match value {
        Value::Float(f) if !f.is_finite() => {
            let key = path.split('[').next().unwrap_or(path);
            Err(invalid(&[key], format!("{path} = {f} must be finite")))
        }
        Value::Array(a) => a
            .iter()
            .enumerate()
            .try_for_each(|(i, v)| check_finite(v, &format!("{path}[{i}]"))),
        Value::Table(t) => t.iter().try_for_each(|(k, v)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            check_finite(v, &p)
        }),
        _ => Ok(()),
    }
}

fn check_network(key: &str, hidden: &[usize]) -> Result<(), ConfigError> {
    ensure(!hidden.is_empty(), &[key], || {
        format!("{key} must not be empty")
    })?;
    ensure(hidden.iter().all(|&h| h >= 1), &[key], || {
        format!("{key} = {hidden:?}: every layer size must be >= 1")
    })
}

fn check_replay(section: &str, buffer: usize, batch: usize) -> Result<(), ConfigError> {
    let (kb, kt) = (format!("{section}.buffer"), format!("{section}.batch"));
    at_least_one(&kt, batch)?;
    ensure(buffer >= batch, &[&kb, &kt], || {
        format!("{kb} = {buffer} must be >= {kt} = {batch}")
    })
}

fn check_points(
    key: &str,
    points: &[[f64; 2]],
    count: usize,
    count_key: &str,
    area: [f64; 2],
) -> Result<(), ConfigError> {
    ensure(points.len() == count, &[key, count_key], || {
        format!(
            "{key} has {} points but {count_key} = {count}",
            points.len()
        )
    })?;
    for (i, p) in points.iter().enumerate() {
        let inside = (0.0..=area[0]).contains(&p[0]) && (0.0..=area[1]).contains(&p[1]);
        ensure(inside, &[key, "scenario.area_m"], || {
            format!(
                "{key}[{i}] = [{}, {}] is outside the area [0, {}] × [0, {}] (scenario.area_m)",
                p[0], p[1], area[0], area[1]
            )
        })?;
    }
    Ok(())
}

impl Config {
    /// Checks every range and relation of MODEL.md §1–§13; the error names the key(s).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, seed) in [
            ("scenario.seed", self.scenario.seed),
            ("train.seed", self.train.seed),
            ("train.validate_seed", self.train.validate_seed),
        ] {
            ensure(seed <= MAX_SEED, &[key], || {
                format!(
                    "{key} = {seed} must be in 0..={MAX_SEED} (TOML integers are signed 64-bit)"
                )
            })?;
        }
        check_run_seeds(
            "train.seed",
            self.train.seed,
            "train.episodes",
            self.train.episodes,
        )
        .map_err(|m| invalid(&["train.seed", "train.episodes"], m))?;
        if self.train.validate_every > 0 {
            check_run_seeds(
                "train.validate_seed",
                self.train.validate_seed,
                "train.validate_episodes",
                self.train.validate_episodes,
            )
            .map_err(|m| invalid(&["train.validate_seed", "train.validate_episodes"], m))?;
        }
        let as_value = Value::try_from(self).map_err(|e| {
            invalid(
                &[],
                format!("cannot be written as TOML: {}", one_line(&e.to_string())),
            )
        })?;
        check_finite(&as_value, "")?;

        let s = &self.scenario;
        at_least_one("scenario.uavs", s.uavs)?;
        at_least_one("scenario.wns", s.wns)?;
        at_least_one("scenario.slots", s.slots)?;
        at_least_one("scenario.subslots", s.subslots)?;
        ensure(
            s.area_m.iter().all(|&a| a > 0.0),
            &["scenario.area_m"],
            || format!("scenario.area_m = {:?}: both sides must be > 0", s.area_m),
        )?;
        positive("scenario.slot_s", s.slot_s)?;
        if let Some(p) = &s.wn_positions {
            check_points("scenario.wn_positions", p, s.wns, "scenario.wns", s.area_m)?;
        }
        if let Some(p) = &s.uav_start {
            check_points("scenario.uav_start", p, s.uavs, "scenario.uavs", s.area_m)?;
        }

        let c = &self.channel;
        positive("channel.altitude_m", c.altitude_m)?;
        positive("channel.alpha_los", c.alpha_los)?;
        positive("channel.alpha_nlos", c.alpha_nlos)?;

        let p = &self.power;
        non_negative("power.uav_wet_w", p.uav_wet_w)?;
        positive("power.wn_tx_w", p.wn_tx_w)?;
        non_negative("power.uav_rx_w", p.uav_rx_w)?;

        let h = &self.harvester;
        ensure(
            h.sensitivity_dbm < h.saturation_dbm,
            &["harvester.sensitivity_dbm", "harvester.saturation_dbm"],
            || {
                format!(
                    "harvester.sensitivity_dbm = {} must be < harvester.saturation_dbm = {}",
                    h.sensitivity_dbm, h.saturation_dbm
                )
            },
        )?;
        let curve = "harvester.efficiency_curve";
        ensure(!h.efficiency_curve.is_empty(), &[curve], || {
            format!("{curve} must not be empty")
        })?;
        for (i, [dbm, eta]) in h.efficiency_curve.iter().copied().enumerate() {
            ensure((0.0..=1.0).contains(&eta), &[curve], || {
                format!("{curve}[{i}] = [{dbm}, {eta}]: the efficiency must be in [0, 1]")
            })?;
            if i > 0 {
                let prev = h.efficiency_curve[i - 1][0];
                ensure(dbm > prev, &[curve], || {
                    format!(
                        "{curve}[{i}] = [{dbm}, {eta}]: input dBm must be strictly increasing \
                         (previous point is at {prev} dBm)"
                    )
                })?;
            }
        }
        ensure(h.efficiency_curve.len() >= 2, &[curve], || {
            format!(
                "{curve} has 1 point; linear interpolation needs at least 2 \
                 (for a constant efficiency give two points with the same efficiency, MODEL.md §3)"
            )
        })?;
        positive("harvester.logistic_m_w", h.logistic_m_w)?;
        positive("harvester.logistic_a", h.logistic_a)?;
        positive("harvester.logistic_b_w", h.logistic_b_w)?;

        let w = &self.wn;
        positive("wn.battery_max_j", w.battery_max_j)?;
        ensure(w.b_e_j < w.b_i_j, &["wn.b_e_j", "wn.b_i_j"], || {
            format!(
                "wn.b_e_j = {} must be < wn.b_i_j = {} (MODEL.md §4)",
                w.b_e_j, w.b_i_j
            )
        })?;
        ensure(
            w.b_i_j <= w.battery_max_j,
            &["wn.b_i_j", "wn.battery_max_j"],
            || {
                format!(
                    "wn.b_i_j = {} must be <= wn.battery_max_j = {} (MODEL.md §4)",
                    w.b_i_j, w.battery_max_j
                )
            },
        )?;
        let tau = self.tau_tx_s();
        let tx = p.wn_tx_w * tau;
        ensure(
            tx < w.b_e_j,
            &[
                "power.wn_tx_w",
                "wn.b_e_j",
                "power.tx_energy",
                "scenario.slot_s",
                "scenario.subslots",
            ],
            || {
                format!(
                    "power.wn_tx_w · τ_tx = {} W × {tau} s = {tx} J must be < wn.b_e_j = {} J \
                     (τ_tx from power.tx_energy = \"{}\", MODEL.md §4)",
                    p.wn_tx_w,
                    w.b_e_j,
                    match p.tx_energy {
                        TxEnergy::Slot => "slot",
                        TxEnergy::Subslot => "subslot",
                    }
                )
            },
        )?;
        let [lo, hi] = w.battery0_range_j;
        ensure(
            0.0 <= lo && lo <= hi && hi <= w.battery_max_j,
            &["wn.battery0_range_j", "wn.battery_max_j"],
            || {
                format!(
                    "wn.battery0_range_j = [{lo}, {hi}] must satisfy 0 <= lo <= hi <= \
                     wn.battery_max_j = {}",
                    w.battery_max_j
                )
            },
        )?;
        if let Some(b) = &s.wn_battery0_j {
            let key = "scenario.wn_battery0_j";
            ensure(b.len() == s.wns, &[key, "scenario.wns"], || {
                format!("{key} has {} values but scenario.wns = {}", b.len(), s.wns)
            })?;
            for (i, &v) in b.iter().enumerate() {
                ensure(
                    (0.0..=w.battery_max_j).contains(&v),
                    &[key, "wn.battery_max_j"],
                    || {
                        format!(
                            "{key}[{i}] = {v} must be in [0, wn.battery_max_j = {}]",
                            w.battery_max_j
                        )
                    },
                )?;
            }
        }
        non_negative("wn.report_range_m", w.report_range_m)?;
        positive("wn.c_min", w.c_min)?;

        let u = &self.uav;
        non_negative("uav.battery_min_j", u.battery_min_j)?;
        ensure(
            u.battery_min_j < u.battery_max_j,
            &["uav.battery_min_j", "uav.battery_max_j"],
            || {
                format!(
                    "uav.battery_min_j = {} must be < uav.battery_max_j = {}",
                    u.battery_min_j, u.battery_max_j
                )
            },
        )?;
        positive("uav.v_max", u.v_max)?;
        non_negative("uav.safe_distance_m", u.safe_distance_m)?;
        for (key, v) in [
            ("uav.p0_w", u.p0_w),
            ("uav.pi_w", u.pi_w),
            ("uav.u_tip", u.u_tip),
            ("uav.v0", u.v0),
            ("uav.d0", u.d0),
            ("uav.rho_air", u.rho_air),
            ("uav.solidity", u.solidity),
            ("uav.rotor_area_m2", u.rotor_area_m2),
        ] {
            positive(key, v)?;
        }

        for (key, v) in [
            ("reward.battery_penalty", self.reward.battery_penalty),
            ("reward.cmin_penalty", self.reward.cmin_penalty),
            ("reward.reserve_penalty", self.reward.reserve_penalty),
            ("reward.potential_weight", self.reward.potential_weight),
            (
                "reward.potential_lasting_weight",
                self.reward.potential_lasting_weight,
            ),
        ] {
            finite_non_negative(key, v, "none")?;
        }
        for (key, v) in [
            ("reward.cmin_dual_lr", self.reward.cmin_dual_lr),
            ("reward.reserve_dual_lr", self.reward.reserve_dual_lr),
        ] {
            finite_non_negative(key, v, "the weight fixed")?;
        }
        finite_non_negative("reward.dual_max", self.reward.dual_max, "no ceiling")?;
        let r = &self.reward;
        for (key, start, lr) in [
            ("reward.cmin_penalty", r.cmin_penalty, r.cmin_dual_lr),
            (
                "reward.reserve_penalty",
                r.reserve_penalty,
                r.reserve_dual_lr,
            ),
        ] {
            ensure(
                lr == 0.0 || r.dual_max == 0.0 || start <= r.dual_max,
                &[key, "reward.dual_max"],
                || {
                    format!(
                        "{key} = {start}, where the dual ascent starts, is above reward.dual_max = {}",
                        r.dual_max
                    )
                },
            )?;
        }
        for (i, &x) in self.reward.xi.iter().enumerate() {
            ensure(x >= 0.0, &["reward.xi"], || {
                format!("reward.xi[{i}] = {x} must be >= 0")
            })?;
        }

        let q = &self.sac;
        check_network("sac.hidden", &q.hidden)?;
        positive("sac.lr", q.lr)?;
        finite_non_negative("sac.alpha_lr", q.alpha_lr, "α fixed at sac.alpha0")?;
        positive("sac.alpha0", q.alpha0)?;
        finite_non_negative("sac.alpha_min", q.alpha_min, "no floor")?;
        finite_non_negative(
            "sac.ddpg_noise_std",
            q.ddpg_noise_std,
            "no exploration noise",
        )?;
        unit_interval("sac.gamma", q.gamma)?;
        ensure((0.0..1.0).contains(&q.tau), &["sac.tau"], || {
            format!("sac.tau = {} must be in [0, 1) (keep-fraction)", q.tau)
        })?;
        check_replay("sac", q.buffer, q.batch)?;
        at_least_one("sac.n_step", q.n_step)?;
        positive("sac.reward_scale", q.reward_scale)?;

        let d = &self.dqn;
        check_network("dqn.hidden", &d.hidden)?;
        positive("dqn.lr_start", d.lr_start)?;
        positive("dqn.lr_end", d.lr_end)?;
        unit_interval("dqn.eps_start", d.eps_start)?;
        unit_interval("dqn.eps_end", d.eps_end)?;
        unit_interval("dqn.gamma", d.gamma)?;
        at_least_one("dqn.target_sync", d.target_sync)?;
        check_replay("dqn", d.buffer, d.batch)?;
        finite_non_negative("dqn.huber_delta", d.huber_delta, "off")?;
        finite_non_negative("dqn.grad_clip_norm", d.grad_clip_norm, "off")?;

        let t = &self.train;
        finite_non_negative("sac.bc_weight", q.bc_weight, "no behaviour cloning")?;
        ensure(
            q.bc_weight == 0.0 || (t.warm_up_policy == WarmUpPolicy::Greedy && t.random_steps > 0),
            &[
                "sac.bc_weight",
                "train.warm_up_policy",
                "train.random_steps",
            ],
            || {
                format!(
                    "sac.bc_weight = {} clones demonstrations, which only a greedy warm-up stores: \
                     set train.warm_up_policy = \"greedy\" and train.random_steps > 0 (now \"{}\", {})",
                    q.bc_weight,
                    t.warm_up_policy.name(),
                    t.random_steps
                )
            },
        )?;
        ensure(
            q.bc_decay_episodes == 0 || q.bc_weight > 0.0,
            &["sac.bc_decay_episodes", "sac.bc_weight"],
            || {
                format!(
                    "sac.bc_decay_episodes = {} decays the behaviour-cloning weight, but \
                     sac.bc_weight = 0 (no behaviour cloning): set sac.bc_weight > 0 or \
                     sac.bc_decay_episodes = 0",
                    q.bc_decay_episodes
                )
            },
        )?;
        at_least_one("train.episodes", t.episodes)?;
        at_least_one("train.updates_per_slot", t.updates_per_slot)?;
        at_least_one("train.checkpoint_every", t.checkpoint_every)?;
        at_least_one("train.validate_episodes", t.validate_episodes)?;

        let grid = &self.schemes.phase_split_grid;
        let key = "schemes.phase_split_grid";
        ensure(!grid.is_empty(), &[key], || {
            format!("{key} must not be empty")
        })?;
        for (i, &g) in grid.iter().enumerate() {
            ensure(g >= 1, &[key], || {
                format!("{key}[{i}] = {g} must be at least 1")
            })?;
            if let Some(j) = grid[..i].iter().position(|&h| h == g) {
                return Err(invalid(
                    &[key],
                    format!("{key}[{i}] = {g} repeats {key}[{j}]; list each T̄ once"),
                ));
            }
        }
        Ok(())
    }

    /// The T̄ grid against the episode length, checked only where `phase-division` runs
    /// (so `--set scenario.slots=30` stays usable for every other scheme).
    pub fn check_phase_split_grid(&self) -> Result<(), ConfigError> {
        let key = "schemes.phase_split_grid";
        let slots = self.scenario.slots;
        for (i, &g) in self.schemes.phase_split_grid.iter().enumerate() {
            ensure((1..=slots).contains(&g), &[key, "scenario.slots"], || {
                format!(
                    "{key}[{i}] = {g} must be in 1..=scenario.slots = {slots} for phase-division"
                )
            })?;
        }
        Ok(())
    }

    /// Settings that are valid but probably not meant, one line each (the commands print
    /// them as `warning:` lines). `training` adds those that matter only to `train`.
    pub fn warnings(&self, training: bool) -> Vec<String> {
        let mut out = Vec::new();
        let h = &self.harvester;
        if h.model == HarvesterModel::Piecewise {
            let (lo, hi) = (h.sensitivity_dbm, h.saturation_dbm);
            let first = h.efficiency_curve.first().copied();
            let last = h.efficiency_curve.last().copied();
            if let (Some([first_dbm, first_eta]), Some([last_dbm, last_eta])) = (first, last) {
                let span = format!(
                    "harvester.efficiency_curve spans [{first_dbm}, {last_dbm}] dBm, less than \
                     [harvester.sensitivity_dbm, harvester.saturation_dbm] = [{lo}, {hi}] dBm"
                );
                if first_dbm > lo {
                    out.push(format!(
                        "{span}: from {lo} to {first_dbm} dBm the efficiency is held at the \
                         first point's {first_eta} (MODEL.md §3)"
                    ));
                }
                if last_dbm < hi {
                    out.push(format!(
                        "{span}: from {last_dbm} to {hi} dBm the efficiency is held at the \
                         last point's {last_eta} (MODEL.md §3)"
                    ));
                }
            }
        }
        let d = &self.dqn;
        if training && d.lr_end > d.lr_start {
            out.push(format!(
                "dqn.lr_end = {} > dqn.lr_start = {}: the DQN learning rate grows during \
                 training instead of decaying (MODEL.md §9)",
                d.lr_end, d.lr_start
            ));
        }
        if training && d.eps_end > d.eps_start {
            out.push(format!(
                "dqn.eps_end = {} > dqn.eps_start = {}: exploration grows during training \
                 instead of decaying (MODEL.md §9)",
                d.eps_end, d.eps_start
            ));
        }
        out
    }
}
