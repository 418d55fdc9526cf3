//! `trace`: replays recorded decisions (MODEL.md §14): `actions.csv`
//! (`slot,uav,heading,speed,wet`, one row per slot 1..T and UAV 1..U) and optional
//! `requests.csv` (`slot,subslot,uav,wn`: the single WN a UAV asks for; no row → silent).

use super::Controller;
use crate::env::{Env, Params, PreferenceOrders, Tier1Action};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// A loaded, validated trace.
#[derive(Debug, Clone)]
pub struct TracePolicy {
    slots: usize,
    uavs: usize,
    subslots: usize,
    /// `actions[(t−1)·U + u]`.
    actions: Vec<Tier1Action>,
    /// `requests[((t−1)·K + k−1)·U + u]` = 0-based WN.
    requests: Vec<Option<usize>>,
}

fn read_csv(path: &Path, header: &[&str]) -> Result<Vec<(u64, csv::StringRecord)>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(file);
    let got = rdr
        .headers()
        .with_context(|| format!("{}:1: cannot read the header", path.display()))?
        .clone();
    if got.iter().collect::<Vec<_>>() != header {
        bail!(
            "{}:1: header must be `{}`, found `{}`",
            path.display(),
            header.join(","),
            got.iter().collect::<Vec<_>>().join(",")
        );
    }
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            anyhow::anyhow!("{}:{}: malformed CSV: {}", path.display(), line, e)
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        if rec.len() != header.len() {
            bail!(
                "{}:{}: expected {} fields, found {}",
                path.display(),
                line,
                header.len(),
                rec.len()
            );
        }
        rows.push((line, rec));
    }
    Ok(rows)
}

fn field<T: std::str::FromStr>(
    path: &Path,
    line: u64,
    rec: &csv::StringRecord,
    col: usize,
    name: &str,
) -> Result<T> {
    rec[col].parse::<T>().map_err(|_| {
        anyhow::anyhow!(
            "{}:{}:{}: `{}` is not a valid {}",
            path.display(),
            line,
            col + 1,
            &rec[col],
            name
        )
    })
}

fn index(
    path: &Path,
    line: u64,
    rec: &csv::StringRecord,
    col: usize,
    name: &str,
    max: usize,
) -> Result<usize> {
    let v: usize = field(path, line, rec, col, name)?;
    if v < 1 || v > max {
        bail!(
            "{}:{}:{}: {} {} out of range 1..={}",
            path.display(),
            line,
            col + 1,
            name,
            v,
            max
        );
    }
    Ok(v - 1)
}

impl TracePolicy {
    /// Loads `dir/actions.csv` and, if present, `dir/requests.csv`, checking every row
    /// against the scenario shape and V_max.
    pub fn load(dir: &Path, p: &Params) -> Result<Self> {
        let (slots, uavs, subslots, wns) = (p.slots, p.uavs, p.subslots, p.wns);
        let apath = dir.join("actions.csv");
        let mut actions = vec![None; slots * uavs];
        for (line, rec) in read_csv(&apath, &["slot", "uav", "heading", "speed", "wet"])? {
            let t = index(&apath, line, &rec, 0, "slot", slots)?;
            let u = index(&apath, line, &rec, 1, "uav", uavs)?;
            let heading: f64 = field(&apath, line, &rec, 2, "heading (rad)")?;
            let speed: f64 = field(&apath, line, &rec, 3, "speed (m/s)")?;
            if !heading.is_finite() {
                bail!("{}:{}:3: heading must be finite", apath.display(), line);
            }
            if !(0.0..=p.v_max).contains(&speed) {
                bail!(
                    "{}:{}:4: speed {} outside [0, V_max = {}]",
                    apath.display(),
                    line,
                    speed,
                    p.v_max
                );
            }
            let wet = match &rec[4] {
                "0" => false,
                "1" => true,
                other => bail!(
                    "{}:{}:5: wet must be 0 or 1, found `{}`",
                    apath.display(),
                    line,
                    other
                ),
            };
            let slot = &mut actions[t * uavs + u];
            if slot.is_some() {
                bail!(
                    "{}:{}: duplicate row for slot {} uav {}",
                    apath.display(),
                    line,
                    t + 1,
                    u + 1
                );
            }
            *slot = Some(Tier1Action {
                heading,
                speed,
                wet,
            });
        }
        if let Some(i) = actions.iter().position(|a| a.is_none()) {
            bail!(
                "{}: missing row for slot {} uav {} (need one row per slot 1..={} and UAV 1..={})",
                apath.display(),
                i / uavs + 1,
                i % uavs + 1,
                slots,
                uavs
            );
        }
        let mut requests = vec![None; slots * subslots * uavs];
        let rpath = dir.join("requests.csv");
        if rpath.exists() {
            for (line, rec) in read_csv(&rpath, &["slot", "subslot", "uav", "wn"])? {
                let t = index(&rpath, line, &rec, 0, "slot", slots)?;
                let k = index(&rpath, line, &rec, 1, "subslot", subslots)?;
                let u = index(&rpath, line, &rec, 2, "uav", uavs)?;
                let w = index(&rpath, line, &rec, 3, "wn", wns)?;
                let r = &mut requests[(t * subslots + k) * uavs + u];
                if r.is_some() {
                    bail!(
                        "{}:{}: duplicate request for slot {} subslot {} uav {}",
                        rpath.display(),
                        line,
                        t + 1,
                        k + 1,
                        u + 1
                    );
                }
                *r = Some(w);
            }
        }
        Ok(Self {
            slots,
            uavs,
            subslots,
            actions: actions.into_iter().map(|a| a.unwrap_or_default()).collect(),
            requests,
        })
    }
}

impl Controller for TracePolicy {
    fn tier1(&mut self, env: &Env, actions: &mut [Tier1Action]) -> anyhow::Result<()> {
        let t = env.slot();
        debug_assert!(t <= self.slots);
        actions.copy_from_slice(&self.actions[(t - 1) * self.uavs..t * self.uavs]);
        Ok(())
    }

    fn tier2(&mut self, env: &Env, k: usize, prefs: &mut PreferenceOrders) -> anyhow::Result<()> {
        let t = env.slot();
        for u in 0..self.uavs {
            match self.requests[((t - 1) * self.subslots + k - 1) * self.uavs + u] {
                Some(w) => prefs.set(u, &[w]),
                None => prefs.clear(u),
            }
        }
        Ok(())
    }
}
