use super::*;

fn write(dir: &Path, rel: &str, text: &str) -> PathBuf {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(&p, text).unwrap();
    p
}

fn train_csv(scheme: &str, values: &[f64]) -> String {
    let mut s = String::from("scheme,episode,c_total,alpha\n");
    for (i, v) in values.iter().enumerate() {
        s += &format!("{scheme},{},{v},NaN\n", i + 1);
    }
    s
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

#[test]
fn rolling_mean_and_band_across_seeds_by_hand() {
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "s1/a/train.csv",
        &train_csv("a", &[1.0, 3.0, 5.0, 7.0]),
    );
    write(
        d.path(),
        "s2/a/train.csv",
        &train_csv("a", &[3.0, 5.0, 7.0, 9.0]),
    );
    write(d.path(), "s1/b/train.csv", &train_csv("b", &[10.0, 20.0]));
    // A checkpoint folder is not a run.
    write(
        d.path(),
        "s1/b/checkpoints/train.csv",
        &train_csv("b", &[99.0]),
    );
    let c = read_curves(&[d.path().to_path_buf()], "c_total", 2, CurveSource::Train).unwrap();
    assert_eq!(c.series.len(), 2);
    // Order of first appearance in path order: s1/a, s1/b, s2/a.
    let (a, b) = (&c.series[0], &c.series[1]);
    assert_eq!((a.name.as_str(), a.samples), ("a", 2));
    assert_eq!((b.name.as_str(), b.samples), ("b", 1));
    // Rolling means over 2 episodes: run 1 → 1, 2, 4, 6; run 2 → 3, 4, 6, 8.
    // Across seeds: means 2, 3, 5, 7; each pair differs by ±1 or ±2 from its mean:
    // s = |x1 − x2|/√2 → 2/√2, 2/√2, 2/√2, 2/√2; half = t₀.₉₇₅(1)·s/√2 = 12.7062·1.
    let means: Vec<f64> = a.points.iter().map(|p| p.mean).collect();
    assert_eq!(means.len(), 4);
    for (m, want) in means.iter().zip([2.0, 3.0, 5.0, 7.0]) {
        assert!(close(*m, want), "{means:?}");
    }
    let t1 = 12.706204736174698;
    for p in &a.points {
        assert_eq!(p.n, 2);
        assert!(close(p.half.unwrap(), t1 * 1.0), "{p:?}");
    }
    // One seed: the rolling mean 10, 15 and no band.
    assert!(close(b.points[0].mean, 10.0) && close(b.points[1].mean, 15.0));
    assert!(b.points.iter().all(|p| p.half.is_none() && p.n == 1));
}

#[test]
fn nan_values_are_left_out_of_the_window_and_all_nan_is_refused() {
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "r/train.csv",
        "scheme,episode,c_total\na,1,NaN\na,2,4\na,3,6\n",
    );
    let c = read_curves(&[d.path().join("r")], "c_total", 2, CurveSource::Train).unwrap();
    // Episode 1: nothing finite → no point; 2: mean(4) = 4; 3: mean(4, 6) = 5.
    let pts: Vec<(f64, f64)> = c.series[0].points.iter().map(|p| (p.x, p.mean)).collect();
    assert_eq!(pts, vec![(2.0, 4.0), (3.0, 5.0)]);
    let e = read_curves(&[d.path().join("r")], "missing", 2, CurveSource::Train).unwrap_err();
    assert!(
        format!("{e:#}").contains("train.csv: no column `missing`"),
        "{e:#}"
    );
    write(d.path(), "n/train.csv", &train_csv("a", &[1.0, 2.0]));
    let e = read_curves(&[d.path().join("n")], "alpha", 3, CurveSource::Train).unwrap_err();
    assert!(
        format!("{e:#}").contains("no finite value of column `alpha`"),
        "{e:#}"
    );
}

#[test]
fn out_of_order_episodes_and_bad_numbers_name_the_line() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "train.csv",
        "scheme,episode,c_total\na,1,1\na,3,2\n",
    );
    let e = read_curves(std::slice::from_ref(&p), "c_total", 2, CurveSource::Train).unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.ends_with("train.csv: line 3: episode 3 follows episode 1 (expected 2)"),
        "{msg}"
    );
    write(d.path(), "train.csv", "scheme,episode,c_total\na,1,x\n");
    let e = read_curves(&[p], "c_total", 2, CurveSource::Train).unwrap_err();
    assert!(format!("{e:#}").ends_with("train.csv: line 2: column `c_total`: `x` is not a number"));
}

#[test]
fn slot_curves_average_over_episodes() {
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "slots.csv",
        "scheme,episode,slot,c_total_cum,inodes\n\
         g,1,1,0,0\ng,1,2,2,1\ng,2,1,1,0\ng,2,2,6,2\nr,1,1,0,0\nr,1,2,1,0\n",
    );
    let s = read_slots(&[d.path().to_path_buf()]).unwrap();
    let g = &s.series[0];
    assert_eq!((g.name.as_str(), g.samples), ("g", 2));
    // Slot 1: (0 + 1)/2 = 0.5, s = 1/√2, half = t₀.₉₇₅(1)·(1/√2)/√2 = 12.7062/2;
    // slot 2: (2 + 6)/2 = 4, s = 4/√2, half = 12.7062·2.
    assert!(close(g.points[0].mean, 0.5) && close(g.points[1].mean, 4.0));
    assert!(close(g.points[0].half.unwrap(), 12.706204736174698 / 2.0));
    assert!(close(g.points[1].half.unwrap(), 12.706204736174698 * 2.0));
    assert_eq!(s.series[1].samples, 1);
    assert!(s.series[1].points.iter().all(|p| p.half.is_none()));
}

#[test]
fn slot_curves_pool_the_episodes_of_several_files() {
    let d = tempfile::tempdir().unwrap();
    let head = "scheme,episode,slot,c_total_cum,inodes\n";
    let a = write(d.path(), "a/slots.csv", &format!("{head}m,1,1,2,0\n"));
    let b = write(
        d.path(),
        "b/slots.csv",
        &format!("{head}m,1,1,4,0\ng,1,1,1,0\n"),
    );
    let s = read_slots(&[a, b]).unwrap();
    assert_eq!(s.inputs, 2);
    // m: episodes 2 and 4 → mean 3, s = √2, half = t₀.₉₇₅(1)·√2/√2 = 12.7062.
    let m = &s.series[0];
    assert_eq!((m.name.as_str(), m.samples), ("m", 2));
    assert!(close(m.points[0].mean, 3.0) && close(m.points[0].half.unwrap(), 12.706204736174698));
    assert_eq!((s.series[1].name.as_str(), s.series[1].samples), ("g", 1));
}

const STATS_HEAD: &str =
    "scenario.uavs,scenario.wns,wn.c_min,scheme,metric,n,mean,std,ci95_t,iqm,iqm_lo,iqm_hi,mean_lo,mean_hi,min,max\n";

#[test]
fn sweep_lines_have_one_line_per_series_value_sorted_by_x() {
    let d = tempfile::tempdir().unwrap();
    let rows = "4,8,50.0,m,c_total_mean,2,30,1,9,0,0,0,0,0,0,0\n\
                4,8,50.0,m,train_s,2,5,1,2,0,0,0,0,0,0,0\n\
                2,4,50.0,m,c_total_mean,2,20,1,8,0,0,0,0,0,0,0\n\
                2,4,150.0,m,c_total_mean,1,10,NaN,NaN,0,0,0,0,0,0,0\n";
    let f = write(d.path(), "stats.csv", &format!("{STATS_HEAD}{rows}"));
    let l = read_sweep(&f, "scenario.uavs", Some("wn.c_min"), "c_total_mean").unwrap();
    assert_eq!(l.series.len(), 2);
    let a = &l.series[0];
    assert_eq!((a.name.as_str(), a.samples), ("wn.c_min = 50.0", 2));
    let xs: Vec<(f64, f64, Option<f64>)> = a.points.iter().map(|p| (p.x, p.mean, p.half)).collect();
    assert_eq!(xs, vec![(2.0, 20.0, Some(8.0)), (4.0, 30.0, Some(9.0))]);
    let b = &l.series[1];
    assert_eq!((b.name.as_str(), b.samples), ("wn.c_min = 150.0", 1));
    assert_eq!(b.points[0].half, None);
    let t = read_sweep(&f, "scenario.uavs", None, "train_s").unwrap();
    assert_eq!(t.series[0].name, "m");
    assert_eq!(t.series[0].points.len(), 1);
}

#[test]
fn sweep_lines_refuse_a_key_that_varies_unnamed_and_a_missing_metric() {
    let d = tempfile::tempdir().unwrap();
    let rows = "2,4,50.0,m,c_total_mean,2,20,1,8,0,0,0,0,0,0,0\n\
                2,4,150.0,m,c_total_mean,2,10,1,8,0,0,0,0,0,0,0\n";
    let f = write(d.path(), "stats.csv", &format!("{STATS_HEAD}{rows}"));
    let e = read_sweep(&f, "scenario.uavs", None, "c_total_mean").unwrap_err();
    assert!(
        format!("{e:#}").ends_with(
            "stats.csv: lines 2 and 3: two rows of c_total_mean for scheme m at scenario.uavs = 2; another swept key varies too: name it with --series"
        ),
        "{e:#}"
    );
    let e = read_sweep(&f, "scenario.uavs", None, "eval_s").unwrap_err();
    assert!(
        format!("{e:#}").ends_with("stats.csv: no rows of metric `eval_s` (metrics: c_total_mean)"),
        "{e:#}"
    );
    let e = read_sweep(&f, "wn.cmin", None, "c_total_mean").unwrap_err();
    assert!(format!("{e:#}").contains("no column `wn.cmin`"), "{e:#}");
}

#[test]
fn bars_use_the_row_interval_for_one_row_and_t_across_rows_for_several() {
    let d = tempfile::tempdir().unwrap();
    let head = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95\n";
    let a = write(
        d.path(),
        "a/eval.csv",
        &format!("{head}m,5,10,1,2.5\ng,5,4,1,NaN\n"),
    );
    let b = write(d.path(), "b/eval.csv", &format!("{head}m,5,14,1,3\n"));
    let one = read_bars(std::slice::from_ref(&a)).unwrap();
    assert_eq!(one.bars[0].half, Some(2.5));
    assert_eq!(one.bars[1].half, None);
    let two = read_bars(&[a, d.path().join("b")]).unwrap();
    let m = &two.bars[0];
    // Rows 10 and 14: mean 12, s = 4/√2, half = t₀.₉₇₅(1)·(4/√2)/√2 = 12.7062·2.
    assert_eq!((m.name.as_str(), m.rows), ("m", 2));
    assert!(close(m.mean, 12.0) && close(m.half.unwrap(), 2.0 * 12.706204736174698));
    assert_eq!((two.bars[1].name.as_str(), two.bars[1].rows), ("g", 1));
    drop(b);
}

#[test]
fn validation_curves_take_the_scheme_of_the_run_and_its_validation_episodes() {
    let d = tempfile::tempdir().unwrap();
    let header = "episode,c_total,wn_min_data,wn_cmin_met,uav_min_end_battery_j,uav_battery_ok,safety_violations,constraints_met,score,best";
    for (run, values) in [("s1", [100.0, 300.0, 200.0]), ("s2", [300.0, 500.0, 600.0])] {
        write(
            d.path(),
            &format!("{run}/train.csv"),
            &train_csv("mahdrl", &[1.0; 25]),
        );
        let mut v = format!("{header}\n");
        for (i, c) in values.iter().enumerate() {
            v += &format!("{},{c},0,0,0,1,0,0,0,0\n", 10 * (i + 1));
        }
        write(d.path(), &format!("{run}/validate.csv"), &v);
    }
    let c = read_curves(
        &[d.path().to_path_buf()],
        "c_total",
        2,
        CurveSource::Validate,
    )
    .unwrap();
    assert_eq!(c.series.len(), 1);
    assert_eq!(
        (c.series[0].name.as_str(), c.series[0].samples),
        ("mahdrl", 2)
    );
    // Rolling means over 2 validations: s1 → 100, 200, 250; s2 → 300, 400, 550; across
    // the seeds 200, 300, 400 at training episodes 10, 20, 30.
    let pts: Vec<(f64, f64)> = c.series[0].points.iter().map(|p| (p.x, p.mean)).collect();
    assert_eq!(pts, vec![(10.0, 200.0), (20.0, 300.0), (30.0, 400.0)]);
    // Out of order, and without a train.csv beside it: refused, naming the file.
    write(d.path(), "s3/train.csv", &train_csv("mahdrl", &[1.0]));
    write(
        d.path(),
        "s3/validate.csv",
        &format!("{header}\n20,1,0,0,0,1,0,0,0,0\n10,1,0,0,0,1,0,0,0,0\n"),
    );
    let e = read_curves(&[d.path().join("s3")], "c_total", 2, CurveSource::Validate).unwrap_err();
    assert!(
        format!("{e:#}").contains(
            "validate.csv: line 3: episode 10 follows episode 20 (expected more than 20)"
        ),
        "{e:#}"
    );
    write(
        d.path(),
        "s4/validate.csv",
        &format!("{header}\n10,1,0,0,0,1,0,0,0,0\n"),
    );
    let e = read_curves(&[d.path().join("s4")], "c_total", 2, CurveSource::Validate).unwrap_err();
    assert!(format!("{e:#}").contains("the scheme of its run"), "{e:#}");
}
