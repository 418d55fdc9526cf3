//! End-to-end tests of `mahdrl stats`: hand-computed statistics of small tidy CSV files,
//! the bootstrap's determinism and exact atoms, strata, several metrics, concatenated files
//! and bad input.

use std::collections::HashMap;
use std::path::Path;

mod common;
use common::{fails, ok, p, read};

const SUMMARY_HEADER: &str =
    "scheme,metric,n,mean,std,ci95_t,iqm,iqm_lo,iqm_hi,mean_lo,mean_hi,min,max";

/// `stats --input INPUT --out OUT <extra>…`
fn stats_args(input: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a = vec![
        "stats".to_string(),
        "--input".to_string(),
        p(input),
        "--out".to_string(),
        p(out),
    ];
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// A CSV file as (header, rows as column → field maps).
fn table(path: &Path) -> (Vec<String>, Vec<HashMap<String, String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| {
            let rec = rec.unwrap();
            header
                .iter()
                .cloned()
                .zip(rec.iter().map(String::from))
                .collect()
        })
        .collect();
    (header, rows)
}

fn num(row: &HashMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("{col}: {}", row[col]))
}

/// `got` equals `want` to 1e-12 relative.
fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
        "{what}: {got} vs {want}"
    );
}

#[test]
fn per_seed_table_gives_hand_computed_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("seeds.csv");
    std::fs::write(
        &input,
        "scheme,seed,c_total\na,1,1\nb,1,2\na,2,2\nb,2,2\na,3,3\nb,3,5\na,4,4\n",
    )
    .unwrap();
    let out = dir.path().join("stats");
    let args = stats_args(&input, &out, &["--value", "c_total", "--group", "scheme"]);
    ok(&args);

    let summary = read(&out.join("summary.csv"));
    assert_eq!(summary.lines().next().unwrap(), SUMMARY_HEADER);
    let (_, rows) = table(&out.join("summary.csv"));
    assert_eq!(rows.len(), 2);
    let (a, b) = (&rows[0], &rows[1]);
    assert_eq!(
        (a["scheme"].as_str(), a["metric"].as_str()),
        ("a", "c_total")
    );
    // a = 1, 2, 3, 4: mean 2.5; squared deviations 2.25+0.25+0.25+2.25 = 5, std √(5/3) =
    // 1.2909944487358056; half-width t(3)·std/√4 = 3.1824463052837078·1.2909944/2 =
    // 2.0542602567605206; IQM cuts ⌊4/4⌋ = 1 each end → mean(2, 3) = 2.5.
    assert_eq!(a["n"], "4");
    assert_eq!(a["mean"], "2.5");
    assert_close(num(a, "std"), (5.0f64 / 3.0).sqrt(), "std a");
    assert_close(num(a, "ci95_t"), 2.0542602567605206, "ci95_t a");
    assert_eq!(
        (a["iqm"].as_str(), a["min"].as_str(), a["max"].as_str()),
        ("2.5", "1", "4")
    );
    // b = 2, 2, 5: mean 3, std √((1+1+4)/2) = √3, half-width t(2)·√3/√3 = 4.302652729749462;
    // IQM cuts ⌊3/4⌋ = 0 → the mean, 3.
    assert_eq!((b["scheme"].as_str(), b["n"].as_str()), ("b", "3"));
    assert_eq!((b["mean"].as_str(), b["iqm"].as_str()), ("3", "3"));
    assert_close(num(b, "std"), 3f64.sqrt(), "std b");
    assert_close(num(b, "ci95_t"), 4.302652729749462, "ci95_t b");
    for r in &rows {
        for (lo, hi, est) in [("iqm_lo", "iqm_hi", "iqm"), ("mean_lo", "mean_hi", "mean")] {
            let (lo, hi, est) = (num(r, lo), num(r, hi), num(r, est));
            assert!(num(r, "min") <= lo && lo < est && est < hi && hi <= num(r, "max"));
        }
    }

    // P(a > b): a = 1 beats nothing; a = 2 ties both 2s (½ + ½); a = 3 and a = 4 beat both
    // 2s → U = 0 + 1 + 2 + 2 = 5 of 4·3 = 12 pairs → 5/12. P(b > a): each 2 beats 1 and
    // ties 2 (1.5 each), 5 beats all four → 7/12.
    let (header, imp) = table(&out.join("improvement.csv"));
    assert_eq!(
        header,
        ["metric", "scheme_x", "scheme_y", "p_improve", "lo", "hi"]
    );
    let pairs: Vec<_> = imp
        .iter()
        .map(|r| (r["scheme_x"].as_str(), r["scheme_y"].as_str()))
        .collect();
    assert_eq!(pairs, [("a", "b"), ("b", "a")]);
    assert_close(num(&imp[0], "p_improve"), 5.0 / 12.0, "P(a > b)");
    assert_close(num(&imp[1], "p_improve"), 7.0 / 12.0, "P(b > a)");
    for r in &imp {
        let (lo, hi, est) = (num(r, "lo"), num(r, "hi"), num(r, "p_improve"));
        assert!((0.0..=1.0).contains(&lo) && lo < est && est < hi && hi <= 1.0);
    }

    // Same seed: the same bytes. Another seed: other intervals, same plain statistics.
    let improvement = read(&out.join("improvement.csv"));
    ok(&args);
    assert_eq!(read(&out.join("summary.csv")), summary);
    assert_eq!(read(&out.join("improvement.csv")), improvement);
    // Another seed: the same plain statistics; the intervals of these few values sit on
    // atoms of the bootstrap distribution (e.g. a's IQM interval [1, 4]), so compare them on
    // eight irregular values, whose replicate means are nearly all distinct.
    let spread = dir.path().join("spread.csv");
    std::fs::write(
        &spread,
        "scheme,c_total\nc,1.13\nc,2.71\nc,3.14\nc,7.39\nc,11.2\nc,0.577\nc,4.67\nc,9.81\n",
    )
    .unwrap();
    let run = |input: &Path, name: &str, seed: &str| {
        let o = dir.path().join(name);
        ok(&stats_args(
            input,
            &o,
            &["--value", "c_total", "--group", "scheme", "--seed", seed],
        ));
        table(&o.join("summary.csv")).1
    };
    let rows2 = run(&input, "seed2", "2");
    for (r, r2) in rows.iter().zip(&rows2) {
        for c in ["n", "mean", "std", "ci95_t", "iqm", "min", "max"] {
            assert_eq!(r[c], r2[c], "{c}");
        }
    }
    let (s1, s2) = (run(&spread, "spread1", "1"), run(&spread, "spread2", "2"));
    assert_eq!(s1, run(&spread, "spread1b", "1"));
    assert_ne!(s1[0]["mean_lo"], s2[0]["mean_lo"]);
    assert_eq!(s1[0]["mean"], s2[0]["mean"]);
}

#[test]
fn two_seeds_give_the_outer_atoms_and_constant_ones_no_spread() {
    // a = 1, 3: a resample's mean (and IQM: n = 2 cuts nothing) is 1, 2 or 3 with
    // probability ¼, ½, ¼; of 2000 sorted replicates the ~500 lowest are 1 and the ~500
    // highest 3, so the 2.5 % and 97.5 % quantiles are exactly 1 and 3. b = 10, 10: every
    // replicate is 10, std 0, half-width 0. P(a > b) = 0 and P(b > a) = 1 in every resample.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("two.csv");
    std::fs::write(&input, "scheme,c\na,1\na,3\nb,10\nb,10\n").unwrap();
    let out = dir.path().join("stats");
    ok(&stats_args(
        &input,
        &out,
        &["--value", "c", "--group", "scheme", "--bootstrap", "2000"],
    ));
    // std √2; one degree of freedom: half-width t(1)·√2/√2 = 12.706204736174707 (compared
    // to 1e-12, the rest exactly).
    let text = read(&out.join("summary.csv"));
    let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(lines[0].join(","), SUMMARY_HEADER);
    let sqrt2 = 2f64.sqrt().to_string();
    let want_a = [
        "a", "c", "2", "2", &sqrt2, "T", "2", "1", "3", "1", "3", "1", "3",
    ];
    let want_b = [
        "b", "c", "2", "10", "0", "0", "10", "10", "10", "10", "10", "10", "10",
    ];
    let mut a = lines[1].clone();
    assert_close(a[5].parse().unwrap(), 12.706204736174707, "t(1)");
    a[5] = "T";
    assert_eq!(a, want_a);
    assert_eq!(lines[2], want_b);
    assert_eq!(lines.len(), 3);
    assert_eq!(
        read(&out.join("improvement.csv")),
        "metric,scheme_x,scheme_y,p_improve,lo,hi\nc,a,b,0,0,0\nc,b,a,1,1,1\n"
    );
}

#[test]
fn tasks_are_strata_and_improvement_is_averaged_over_them() {
    // Task u = 1: a = 3, 5, b = 1, 3. Task u = 2: a = 0, 0, b = 9, 9.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("tasks.csv");
    std::fs::write(
        &input,
        "seed,u,scheme,c\n1,1,a,3\n2,1,a,5\n1,1,b,1\n2,1,b,3\n1,2,a,0\n2,2,a,0\n1,2,b,9\n2,2,b,9\n",
    )
    .unwrap();
    let out = dir.path().join("stats");
    ok(&stats_args(
        &input,
        &out,
        &["--value", "c", "--group", "scheme", "--task", "u"],
    ));
    let (_, rows) = table(&out.join("summary.csv"));
    let a = &rows[0];
    // a pooled: 3, 5, 0, 0 → n 4, mean 2, IQM mean(0, 3) = 1.5. Stratified resamples keep
    // u = 2's two 0s and redraw u = 1 as (3,3), (3,5)/(5,3), (5,5) with ¼, ½, ¼: the mean is
    // 6/4, 8/4, 10/4 = 1.5, 2, 2.5 → interval [1.5, 2.5]; the IQM, the mean of the middle
    // two of 0, 0, x, y, is 1.5, 1.5, 2.5 → P(1.5) = ¾, P(2.5) = ¼ → interval [1.5, 2.5].
    // (Unstratified resamples could draw four 0s: mean 0.)
    assert_eq!(
        [
            &a["scheme"],
            &a["n"],
            &a["mean"],
            &a["iqm"],
            &a["mean_lo"],
            &a["mean_hi"],
            &a["iqm_lo"],
            &a["iqm_hi"],
        ],
        ["a", "4", "2", "1.5", "1.5", "2.5", "1.5", "2.5"]
    );
    // P(a > b): u = 1: 3>1, 5>1, 5>3 and the tie 3=3 → 3.5/4 = 0.875; u = 2: 0 → mean
    // 0.4375. P(b > a): u = 1: 0.5/4 = 0.125; u = 2: 1 → 0.5625.
    let (_, imp) = table(&out.join("improvement.csv"));
    assert_eq!(imp[0]["p_improve"], "0.4375");
    assert_eq!(imp[1]["p_improve"], "0.5625");
    // u = 2's term is the same in every resample (0 and 1), u = 1's lies in [0, 1]: the
    // intervals stay inside [0, 0.5] and [0.5, 1].
    assert!(num(&imp[0], "lo") >= 0.0 && num(&imp[0], "hi") <= 0.5);
    assert!(num(&imp[1], "lo") >= 0.5 && num(&imp[1], "hi") <= 1.0);
}

#[test]
fn several_metrics_and_group_columns_compare_schemes_within_each_point() {
    // Group u × scheme (the scheme column found by name), metrics c and d; scheme z exists
    // only at u = 1 under task k = 2, so it is compared there on no common task.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sweep.csv");
    std::fs::write(
        &input,
        "u,scheme,k,c,d\n\
         1,a,1,1,10\n1,a,1,2,20\n1,b,1,3,5\n1,b,1,4,5\n\
         2,a,1,9,0\n2,a,1,8,0\n2,b,1,1,0\n2,b,1,2,0\n1,z,2,5,5\n",
    )
    .unwrap();
    let out = dir.path().join("stats");
    let e = ok(&stats_args(
        &input,
        &out,
        &["--value", "c,d", "--group", "u,scheme", "--task", "k"],
    ));
    let (header, rows) = table(&out.join("summary.csv"));
    assert_eq!(header[..3], ["u", "scheme", "metric"]);
    let keys: Vec<String> = rows
        .iter()
        .map(|r| format!("{}/{}/{}", r["u"], r["scheme"], r["metric"]))
        .collect();
    assert_eq!(
        keys,
        [
            "1/a/c", "1/a/d", "1/b/c", "1/b/d", "2/a/c", "2/a/d", "2/b/c", "2/b/d", "1/z/c",
            "1/z/d"
        ]
    );
    // u = 1, a, d: 10, 20 → mean 15.
    assert_eq!(rows[1]["mean"], "15");
    let (header, imp) = table(&out.join("improvement.csv"));
    assert_eq!(
        header,
        [
            "u",
            "metric",
            "scheme_x",
            "scheme_y",
            "p_improve",
            "lo",
            "hi"
        ]
    );
    let got: Vec<String> = imp
        .iter()
        .map(|r| {
            format!(
                "{} {} {}>{} {}",
                r["u"], r["metric"], r["scheme_x"], r["scheme_y"], r["p_improve"]
            )
        })
        .collect();
    // u = 1, c: a (1, 2) never beats b (3, 4) → 0; d: a (10, 20) always beats b (5, 5) → 1;
    // z shares no task with a or b → NaN. u = 2, c: a (9, 8) beats b (1, 2) → 1; d: all
    // ties → ½.
    assert_eq!(
        got,
        [
            "1 c a>b 0",
            "1 c a>z NaN",
            "1 c b>a 1",
            "1 c b>z NaN",
            "1 c z>a NaN",
            "1 c z>b NaN",
            "1 d a>b 1",
            "1 d a>z NaN",
            "1 d b>a 0",
            "1 d b>z NaN",
            "1 d z>a NaN",
            "1 d z>b NaN",
            "2 c a>b 1",
            "2 c b>a 0",
            "2 d a>b 0.5",
            "2 d b>a 0.5",
        ]
    );
    assert!(
        e.contains(
            "warning: a vs z at 1 (c): 2 task(s) only one of them has are left out (0 compared)"
        ),
        "{e}"
    );
}

#[test]
fn concatenated_eval_files_with_repeated_headers_and_quoted_fields() {
    // Two eval.csv files joined by `cat`: the second header line is skipped; the run
    // folder "s,1/mahdrl" is one quoted field and stays one in summary.csv.
    let header = "scheme,episodes,c_total_mean,c_total_std,c_total_ci95,wn_cmin_met_mean,uav_battery_ok_rate,safety_violations_mean,phase_split,run,episodes_trained,episodes_planned";
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("evals.csv");
    std::fs::write(
        &input,
        format!(
            "{header}\nmahdrl,10,4,1,0.7,3,1,0,,\"s,1/mahdrl\",2,2\ngreedy,10,2,1,0.7,3,1,0,,,,\n\
             {header}\nmahdrl,10,6,1,0.7,3,1,0,,\"s,1/mahdrl\",2,2\ngreedy,10,2,1,0.7,3,1,0,,,,\n"
        ),
    )
    .unwrap();
    let out = dir.path().join("stats");
    ok(&stats_args(
        &input,
        &out,
        &["--value", "c_total_mean", "--group", "run,scheme"],
    ));
    let text = read(&out.join("summary.csv"));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    // mahdrl: 4, 6 → mean 5; greedy: 2, 2 → mean 2, std 0.
    assert!(
        lines[1].starts_with("\"s,1/mahdrl\",mahdrl,c_total_mean,2,5,"),
        "{}",
        lines[1]
    );
    assert!(
        lines[2].starts_with(",greedy,c_total_mean,2,2,0,0,2,"),
        "{}",
        lines[2]
    );
    // improvement.csv: different runs, one scheme each → no pairs.
    assert_eq!(
        read(&out.join("improvement.csv")),
        "run,metric,scheme_x,scheme_y,p_improve,lo,hi\n"
    );
}

#[test]
fn bad_input_gives_one_error_line_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stats");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let good = write("good.csv", "scheme,seed,c_total\na,1,1\n");
    let cases: Vec<(Vec<String>, String)> = vec![
        (
            stats_args(&good, &out, &["--value", "c_tot", "--group", "scheme"]),
            format!(
                "error: {}: no column 'c_tot' (--value); the header has scheme, seed, c_total",
                p(&good)
            ),
        ),
        (
            stats_args(
                &write("word.csv", "scheme,seed,c_total\na,1,1\na,2,abc\n"),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}:3: column 'c_total': 'abc' is not a number",
                p(&dir.path().join("word.csv"))
            ),
        ),
        (
            stats_args(
                &write("inf.csv", "scheme,seed,c_total\na,1,1\na,2,1\na,3,inf\n"),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}:4: column 'c_total': 'inf' is not a finite number",
                p(&dir.path().join("inf.csv"))
            ),
        ),
        (
            stats_args(
                &write("short.csv", "scheme,seed,c_total\na,1,1\na,2\n"),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}:3: 2 fields where the header has 3",
                p(&dir.path().join("short.csv"))
            ),
        ),
        (
            stats_args(
                &write("empty.csv", ""),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}: empty file (no header line)",
                p(&dir.path().join("empty.csv"))
            ),
        ),
        (
            stats_args(
                &write("header.csv", "scheme,seed,c_total\n"),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}: no data rows below the header",
                p(&dir.path().join("header.csv"))
            ),
        ),
        (
            stats_args(
                &dir.path().join("absent.csv"),
                &out,
                &["--value", "c_total", "--group", "scheme"],
            ),
            format!(
                "error: {}: cannot open: No such file or directory (os error 2)",
                p(&dir.path().join("absent.csv"))
            ),
        ),
        (
            stats_args(
                &good,
                &out,
                &[
                    "--value", "c_total", "--group", "scheme", "--scheme", "seed",
                ],
            ),
            "error: --scheme seed: must be one of the --group columns (scheme)".to_string(),
        ),
        (
            stats_args(
                &good,
                &out,
                &["--value", "c_total", "--group", "scheme,c_total"],
            ),
            "error: column 'c_total' is named by both --group and --value".to_string(),
        ),
    ];
    for (args, want) in cases {
        assert_eq!(fails(&args), want, "{args:?}");
        assert!(!out.join("summary.csv").exists() && !out.join("improvement.csv").exists());
    }
    let e = fails(&stats_args(
        &good,
        &out,
        &[
            "--value",
            "c_total",
            "--group",
            "scheme",
            "--bootstrap",
            "0",
        ],
    ));
    assert!(
        e.contains("--bootstrap") && e.contains("positive integer"),
        "{e}"
    );
}
