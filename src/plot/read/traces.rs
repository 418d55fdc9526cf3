//! Readers of one episode's traces: UAV trajectories with their WET decisions (Fig. 8)
//! and the WNs' types and batteries over time (Fig. 7).

use super::*;

/// The scheme a trace figure shows: `wanted`, or the first row's.
fn first_scheme(path: &Path, wanted: Option<&str>) -> Result<String> {
    if let Some(w) = wanted {
        return Ok(w.to_string());
    }
    let mut t = Table::open(path)?;
    let c = t.column("scheme")?;
    let mut first = None;
    let mut record = csv::StringRecord::new();
    if t.reader
        .read_record(&mut record)
        .with_context(|| format!("{}: malformed CSV", path.display()))?
    {
        first = record.get(c).map(str::to_string);
    }
    first.with_context(|| format!("{}: no rows", path.display()))
}

/// UAV trajectories of one episode and scheme from `DIR/uav_trace.csv`, with the area and WN
/// positions of `DIR/config.toml` (the WN count checked against `DIR/wn_trace.csv`).
pub fn read_trajectories(dir: &Path, scheme: Option<&str>, episode: usize) -> Result<Trajectories> {
    if !dir.is_dir() {
        bail!("{}: no such folder", dir.display());
    }
    let cfg_path = dir.join("config.toml");
    if !cfg_path.is_file() {
        bail!("{}: no such file", cfg_path.display());
    }
    let cfg = crate::config::Config::load(Some(&cfg_path), &[])?;
    let wn_positions = crate::env::wn_positions(&cfg);
    let uav_path = dir.join("uav_trace.csv");
    let scheme = first_scheme(&uav_path, scheme)?;
    let mut t = Table::open(&uav_path)?;
    let (c_scheme, c_episode, c_slot, c_uav, c_x, c_y, c_wet) = (
        t.column("scheme")?,
        t.column("episode")?,
        t.column("slot")?,
        t.column("uav")?,
        t.column("x")?,
        t.column("y")?,
        t.column("wet")?,
    );
    let mut uavs: Vec<UavPath> = Vec::new();
    let mut episodes_seen = 0;
    t.for_each(|row| {
        if row.str(c_scheme) != scheme {
            return Ok(());
        }
        let e = row.index(c_episode)?;
        episodes_seen = episodes_seen.max(e);
        if e != episode {
            return Ok(());
        }
        row.index(c_slot)?;
        let u = row.index(c_uav)?;
        let p = (row.f64(c_x)?, row.f64(c_y)?);
        let wet = match row.str(c_wet).trim() {
            "0" => false,
            "1" => true,
            _ => return Err(row.bad(c_wet, "0 or 1")),
        };
        while uavs.len() < u {
            uavs.push(UavPath {
                uav: uavs.len() + 1,
                points: Vec::new(),
                wet: Vec::new(),
            });
        }
        uavs[u - 1].points.push(p);
        if wet {
            uavs[u - 1].wet.push(p);
        }
        Ok(())
    })?;
    if uavs.is_empty() {
        bail!(
            "{}: no rows of scheme `{scheme}` in episode {episode}{}",
            uav_path.display(),
            if episodes_seen > 0 {
                format!(" (its episodes: 1..{episodes_seen})")
            } else {
                String::new()
            }
        );
    }
    let nodes = read_nodes(dir, Some(&scheme), episode)?;
    if nodes.wns.len() != wn_positions.len() {
        bail!(
            "{}: {} WNs, but {} has {}",
            dir.join("wn_trace.csv").display(),
            nodes.wns.len(),
            cfg_path.display(),
            wn_positions.len()
        );
    }
    Ok(Trajectories {
        scheme,
        episode,
        area_m: cfg.scenario.area_m,
        wn_positions,
        uavs,
    })
}

/// WN types and batteries of one episode and scheme from `DIR/wn_trace.csv`.
pub fn read_nodes(dir: &Path, scheme: Option<&str>, episode: usize) -> Result<NodeTraces> {
    let path = file_in(dir, "wn_trace.csv")?;
    let scheme = first_scheme(&path, scheme)?;
    let mut t = Table::open(&path)?;
    let (c_scheme, c_episode, c_slot, c_wn, c_type, c_battery) = (
        t.column("scheme")?,
        t.column("episode")?,
        t.column("slot")?,
        t.column("wn")?,
        t.column("node_type")?,
        t.column("battery_j")?,
    );
    let mut wns: Vec<NodeTrace> = Vec::new();
    let mut episodes_seen = 0;
    t.for_each(|row| {
        if row.str(c_scheme) != scheme {
            return Ok(());
        }
        let e = row.index(c_episode)?;
        episodes_seen = episodes_seen.max(e);
        if e != episode {
            return Ok(());
        }
        let slot = row.index(c_slot)?;
        let w = row.index(c_wn)?;
        let inode = match row.str(c_type).trim() {
            "0" => false,
            "1" => true,
            _ => return Err(row.bad(c_type, "0 (E-node) or 1 (I-node)")),
        };
        let battery = row.f64(c_battery)?;
        while wns.len() < w {
            wns.push(NodeTrace {
                wn: wns.len() + 1,
                slots: Vec::new(),
                inode: Vec::new(),
                battery_j: Vec::new(),
            });
        }
        let n = &mut wns[w - 1];
        n.slots.push(slot);
        n.inode.push(inode);
        n.battery_j.push(battery);
        Ok(())
    })?;
    if wns.is_empty() {
        bail!(
            "{}: no rows of scheme `{scheme}` in episode {episode}{}",
            path.display(),
            if episodes_seen > 0 {
                format!(" (its episodes: 1..{episodes_seen})")
            } else {
                String::new()
            }
        );
    }
    Ok(NodeTraces {
        scheme,
        episode,
        wns,
    })
}
