//! firmware-sim's ANOVA (sums of squares, d.f., F and the `statrs` p-values)
//! against statsmodels' `anova_lm` (type I) on a committed unbalanced dataset:
//! `tests/fixtures/anova/dataset.csv`, expected numbers in `expected.csv`, both made
//! once by `make_fixture.py` (statsmodels 0.15.0), which the test does not need.

use std::path::PathBuf;

use firmware_sim::record::read_csv;
use firmware_sim::stats::anova::{Model, SsMethod, anova};

fn fixture(name: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "tests", "fixtures", "anova", name]
        .iter()
        .collect();
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn rel_close(got: f64, want: f64, tol: f64) -> bool {
    (got - want).abs() <= tol * want.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn anova_matches_statsmodels_anova_lm_to_1e_6() {
    let (header, rows) = read_csv(&fixture("dataset.csv")).unwrap();
    assert_eq!(header, ["nq", "bin", "sa", "f1"]);
    let data: Vec<(Vec<String>, f64)> = rows
        .iter()
        .map(|(_, r)| (r[..3].to_vec(), r[3].parse().unwrap()))
        .collect();
    assert_eq!(data.len(), 24);
    let (header, expected) = read_csv(&fixture("expected.csv")).unwrap();
    assert_eq!(header, ["model", "source", "sum_sq", "df", "f", "p"]);
    let mut checked = 0;
    for (model, name) in [(Model::MainEffects, "main_effects"), (Model::TwoWay, "two_way")] {
        let t = anova(&["nq", "bin", "sa"], &data, model).unwrap();
        assert_eq!(t.method, SsMethod::SequentialTypeI, "the fixture is unbalanced");
        let want: Vec<&Vec<String>> = expected.iter().map(|r| &r.1).filter(|r| r[0] == name).collect();
        // statsmodels lists the model's terms and Residual; firmware-sim adds Total.
        assert_eq!(t.rows.len(), want.len() + 1, "{name}");
        for w in want {
            let row = t.row(&w[1]).unwrap_or_else(|| panic!("{name}: no row {}", w[1]));
            let ss: f64 = w[2].parse().unwrap();
            assert!(rel_close(row.ss, ss, 1e-6), "{name} {}: SS {} vs {ss}", w[1], row.ss);
            assert_eq!(row.df.to_string(), w[3], "{name} {}", w[1]);
            if w[4].is_empty() {
                assert!(row.f.is_none() && row.p.is_none(), "{name} {}", w[1]);
            } else {
                let (f, p): (f64, f64) = (w[4].parse().unwrap(), w[5].parse().unwrap());
                let (gf, gp) = (row.f.unwrap(), row.p.unwrap());
                assert!(rel_close(gf, f, 1e-6), "{name} {}: F {gf} vs {f}", w[1]);
                assert!(rel_close(gp, p, 1e-6), "{name} {}: p {gp} vs {p}", w[1]);
            }
            checked += 1;
        }
        let total = t.row("Total").unwrap();
        assert_eq!(total.df, 23);
    }
    assert_eq!(checked, 4 + 7);
}
