//! Noise or bias in a gap table over several seeds (issue 10): reads the `gap.csv`
//! of several runs of one study (`firmware-sim study cad-templates|prediction --seed
//! S --out DIR`), and for each row prints the signed gap candidate minus reference
//! of every seed, their mean, its standard error (sample standard deviation of the
//! per-seed gaps over sqrt(seeds)) and t = mean / SE; whether |mean| is within the
//! tolerance, and whether the mean lies within 2 SE of 0 (consistent with noise) or
//! beyond (a bias candidate). Then per seed and on the mean the rows within the
//! tolerance, and for each value of a factor (default `sa`) the per-seed mean signed
//! gap over that factor's rows with its mean, SE and a sign test of the rows' gaps.
//!
//! `cargo run --release -p firmware-sim --example gap_seeds -- [--candidate COL]
//! [--reference COL] [--tol T] [--by FACTOR] [--csv FILE] DIR DIR ...`
//!
//! The candidate column defaults to `f1_ig-speckle_to_*` (the source's default
//! model, trained on ig-speckle; tested on SAL or on its own domain), the reference
//! to `f1_sal_to_sal`. Key columns are the columns before the first `f1_` column;
//! rows are matched across runs by them, and a row missing from any run is skipped.
//! `DIR+DIR` joins the gap tables of one seed from two studies (for example
//! `--candidate f1_ig-speckle_to_ig-speckle --reference f1_ig-speckle_to_sal` over
//! `prediction-sN+cad-templates-sN`: the test-domain effect on ig-speckle templates).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use firmware_sim::stats::mean_std;

/// One run's gap table: key columns, and per row key the signed gap.
struct Table {
    keys: Vec<String>,
    gaps: BTreeMap<Vec<String>, f64>,
}

/// One gap table: key column names, the F1 column names in file order, and per row
/// key the F1 columns' values.
type Csv = (Vec<String>, Vec<String>, BTreeMap<Vec<String>, BTreeMap<String, f64>>);

fn read_csv(path: &Path) -> Csv {
    let path = if path.is_dir() {
        path.join("gap.csv")
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head: Vec<&str> = lines
        .next()
        .unwrap_or_else(|| panic!("{}: empty", path.display()))
        .split(',')
        .collect();
    let nkeys = head
        .iter()
        .position(|h| h.starts_with("f1_"))
        .unwrap_or_else(|| panic!("{}: no f1_ column", path.display()));
    let mut rows = BTreeMap::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let v: Vec<&str> = line.split(',').collect();
        let vals: BTreeMap<String, f64> = head
            .iter()
            .enumerate()
            .filter(|(_, h)| h.starts_with("f1_"))
            .filter_map(|(i, h)| Some((h.to_string(), v.get(i)?.parse().ok()?)))
            .collect();
        rows.insert(v[..nkeys].iter().map(|s| s.to_string()).collect(), vals);
    }
    let f1s = head
        .iter()
        .filter(|h| h.starts_with("f1_"))
        .map(|h| h.to_string())
        .collect();
    (head[..nkeys].iter().map(|s| s.to_string()).collect(), f1s, rows)
}

/// The run `arg` names: a directory (or gap.csv), or several joined by `+` (gap
/// tables of one seed from different studies, their F1 columns merged by row key;
/// a column two tables share keeps the first table's value).
fn read_table(arg: &str, candidate: Option<&str>, reference: &str) -> Table {
    let parts: Vec<Csv> = arg.split('+').map(|p| read_csv(Path::new(p))).collect();
    let (keys, mut f1s, mut rows) = parts[0].clone();
    for (k, f, r) in &parts[1..] {
        assert!(*k == keys, "{arg}: the joined gap tables have different key columns");
        f1s.extend(f.iter().filter(|c| !f1s.contains(c)).cloned().collect::<Vec<_>>());
        for (key, vals) in r {
            let row = rows.entry(key.clone()).or_default();
            for (c, v) in vals {
                row.entry(c.clone()).or_insert(*v);
            }
        }
    }
    let cand = match candidate {
        Some(c) => c.to_string(),
        None => f1s
            .iter()
            .find(|h| h.starts_with("f1_ig-speckle_to_"))
            .unwrap_or_else(|| panic!("{arg}: no f1_ig-speckle_to_* column"))
            .clone(),
    };
    for c in [cand.as_str(), reference] {
        assert!(
            f1s.iter().any(|h| h == c),
            "{arg}: no column {c} (columns: {})",
            f1s.join(", ")
        );
    }
    let gaps = rows
        .into_iter()
        .filter_map(|(k, v)| Some((k, v.get(&cand)? - v.get(reference)?)))
        .collect();
    Table { keys, gaps }
}

/// Numbers by value, other text alphabetically.
fn by_value(a: &str, b: &str) -> std::cmp::Ordering {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.cmp(b),
    }
}

/// Two-sided sign-test p-value of `pos` positive values out of `n` non-zero ones.
fn sign_test(pos: usize, n: usize) -> f64 {
    let k = pos.min(n - pos);
    let mut c = 1.0_f64;
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            c = c * (n - i + 1) as f64 / i as f64;
        }
        tail += c;
    }
    (2.0 * tail / 2f64.powi(n as i32)).min(1.0)
}

fn main() {
    let mut candidate = None;
    let mut reference = "f1_sal_to_sal".to_string();
    let mut tol = 0.02;
    let mut by = "sa".to_string();
    let mut csv_out = None;
    let mut dirs = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--candidate" => candidate = Some(val()),
            "--reference" => reference = val(),
            "--tol" => tol = val().parse().expect("--tol: a number"),
            "--by" => by = val(),
            "--csv" => csv_out = Some(PathBuf::from(val())),
            _ => dirs.push(a),
        }
    }
    assert!(dirs.len() >= 2, "give at least two run directories (or gap.csv files)");
    let tables: Vec<Table> = dirs
        .iter()
        .map(|d| read_table(d, candidate.as_deref(), &reference))
        .collect();
    let keys = tables[0].keys.clone();
    assert!(
        tables.iter().all(|t| t.keys == keys),
        "the runs' gap tables have different key columns"
    );
    let by_col = keys.iter().position(|k| *k == by);
    let n = tables.len();
    let nf = n as f64;
    // Rows present in every run.
    let mut rows: Vec<(Vec<String>, Vec<f64>)> = tables[0]
        .gaps
        .keys()
        .filter_map(|k| {
            let g: Option<Vec<f64>> = tables.iter().map(|t| t.gaps.get(k).copied()).collect();
            g.map(|g| (k.clone(), g))
        })
        .collect();
    rows.sort_by(|(a, _), (b, _)| {
        a.iter()
            .zip(b)
            .map(|(x, y)| by_value(x, y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut md = String::new();
    let mut csv = format!(
        "{},{},mean,se,t,mean_within_tol,within_2se\n",
        keys.join(","),
        (1..=n).map(|i| format!("gap_run{i}")).collect::<Vec<_>>().join(",")
    );
    let _ = writeln!(
        md,
        "| {} | signed gap per run | mean | SE | t | \\|mean\\| <= {tol} | within 2 SE |",
        keys.join(" | ")
    );
    let _ = writeln!(md, "|{}", " --- |".repeat(keys.len() + 6));
    let mut met = vec![0usize; n];
    let (mut met_mean, mut beyond, mut worst) = (0usize, Vec::new(), (0.0_f64, String::new()));
    for (k, g) in &rows {
        let (m, sd) = mean_std(g);
        let se = sd / nf.sqrt();
        let t = if se > 0.0 { m / se } else { f64::INFINITY * m.signum() };
        for (i, x) in g.iter().enumerate() {
            met[i] += usize::from(x.abs() <= tol);
        }
        met_mean += usize::from(m.abs() <= tol);
        let noise = m.abs() <= 2.0 * se;
        if !noise {
            beyond.push(format!("{} ({m:+.4} +- {se:.4})", k.join(" ")));
        }
        if m.abs() > worst.0.abs() {
            worst = (m, k.join(" "));
        }
        let per = g.iter().map(|x| format!("{x:+.3}")).collect::<Vec<_>>();
        let _ = writeln!(
            md,
            "| {} | {} | {m:+.4} | {se:.4} | {t:+.2} | {} | {} |",
            k.join(" | "),
            per.join(" / "),
            if m.abs() <= tol { "yes" } else { "no" },
            if noise { "yes" } else { "no" }
        );
        let _ = writeln!(
            csv,
            "{},{},{m:.6},{se:.6},{t:.3},{},{}",
            k.join(","),
            g.iter().map(|x| format!("{x:.6}")).collect::<Vec<_>>().join(","),
            m.abs() <= tol,
            noise
        );
    }
    println!("{md}");
    println!(
        "rows within {tol} per run: {} (of {}); on the {n}-run mean: {met_mean}; worst mean {:+.4} ({})",
        met.iter().map(|m| m.to_string()).collect::<Vec<_>>().join(" / "),
        rows.len(),
        worst.0,
        worst.1
    );
    println!(
        "rows whose mean is beyond 2 SE of 0: {} ({})",
        beyond.len(),
        beyond.join("; ")
    );
    if let Some(c) = by_col {
        println!(
            "\nby {by}, then all rows: per-run mean signed gap over the rows, its mean +- SE over runs, t, and the sign test of the rows x runs gaps (optimistic: the rows of one run share its test images)"
        );
        let mut levels: Vec<&String> = rows.iter().map(|(k, _)| &k[c]).collect();
        levels.sort_by(|a, b| by_value(a, b));
        levels.dedup();
        for lv in levels.into_iter().map(Some).chain([None]) {
            let group: Vec<&Vec<f64>> = rows
                .iter()
                .filter(|(k, _)| lv.is_none_or(|v| &k[c] == v))
                .map(|(_, g)| g)
                .collect();
            let name = lv.map_or("all rows".to_string(), |v| format!("{by} {v}"));
            let per_run: Vec<f64> = (0..n)
                .map(|i| group.iter().map(|g| g[i]).sum::<f64>() / group.len() as f64)
                .collect();
            let (m, sd) = mean_std(&per_run);
            let se = sd / nf.sqrt();
            let all: Vec<f64> = group
                .iter()
                .flat_map(|g| g.iter().copied())
                .filter(|x| *x != 0.0)
                .collect();
            let pos = all.iter().filter(|x| **x > 0.0).count();
            println!(
                "  {name}: {} -> {m:+.4} +- {se:.4} (t {:+.2}); {pos} of {} gaps positive, sign-test p {:.3}",
                per_run
                    .iter()
                    .map(|x| format!("{x:+.4}"))
                    .collect::<Vec<_>>()
                    .join(" / "),
                if se > 0.0 { m / se } else { 0.0 },
                all.len(),
                sign_test(pos, all.len())
            );
        }
    }
    if let Some(p) = csv_out {
        std::fs::write(&p, csv).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
}
