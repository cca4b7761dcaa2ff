//! A quick, small version of the cad-templates comparison (issue 10) for trying
//! template sources against SAL tests: for each SA, templates from each named
//! source (K = 10 draws per training look) and SAL-trained templates (10 draws),
//! all tested on the same SAL images with atr-core; macro F1 per source and its gap
//! to SAL-trained.
//!
//! `cargo run --release -p firmware-sim --example fidelity_quick -- SA,SA NQ,NQ TRAIN_STEP TEST_STEP RUNS SOURCE,SOURCE`
//! (defaults `1,80 4 4 8 2 fo,fo-sal`). Sources: `fo` (first-order on the IG ray
//! grid, the ig-speckle default), `fo-sal` (first-order on the IG of the SAL
//! scatterer grid), `corr`, `corr-sal` (the correlated model on those IGs),
//! `fo-exp` (first-order on the SAL-grid IG, trained from the analytic expected
//! level counts instead of draws: `host-gen pack --expected-levels`).

use std::collections::BTreeMap;

use firmware_sim::eval::EvalRecord;
use firmware_sim::eval::PackEntry;
use firmware_sim::factors::Factors;
use firmware_sim::job::{Kind, Shard};
use firmware_sim::plan::{Plan, StudyOptions, load_targets, sal_source};
use firmware_sim::stats::{Confusion, macro_f1};
use firmware_sim::studies::run_eval;
use firmware_sim::studies::sources::{K_DRAWS, Size, cross, packs, push, tests};
use host_gen::ig::IgParams;
use host_gen::provenance::{Build, ClassRecord, Provenance, SourceParams};
use host_gen::raycast::GridSpec;
use host_gen::sim::Mode;
use host_gen::source::{IgSpeckleParams, ImageSource, SpeckleModel, TargetModel};
use host_gen::train::{TrainSpec, pack_templates, train_expected};

/// `fo-exp` packs: expected-level training of `src`, one pack per (nQ, bin) of `size`.
fn expected_packs(t: &[TargetModel], src: &ImageSource, label: &str, size: &Size) -> Vec<PackEntry> {
    let t0 = std::time::Instant::now();
    let classes: Vec<ClassRecord> = t.iter().map(|m| ClassRecord::builtin(&m.name)).collect();
    let mut out = Vec::new();
    for &nq in &size.nqs {
        for &bin in &size.bins {
            let spec = TrainSpec {
                n_levels: nq,
                bin_deg: bin,
                n_dups: K_DRAWS,
                az_step_deg: size.train_az_step,
                ..TrainSpec::default()
            };
            let tpl = train_expected(t, src, &spec, false).expect("expected-level training");
            let prov = Provenance {
                build: Build::current("host-gen", env!("CARGO_PKG_VERSION")),
                command_line: host_gen::provenance::command_line(),
                source: SourceParams {
                    expected_levels: true,
                    ..SourceParams::of(src, &spec)
                },
                classes: classes.clone(),
            }
            .to_json();
            let (bytes, _) = pack_templates(&tpl, src, &spec, true, true, &prov).expect("pack");
            out.push(PackEntry {
                label: format!("{label}-nq{nq}-bin{bin}"),
                factors: Factors {
                    train: Some("fo-exp".to_string()),
                    nq: Some(nq),
                    bin: Some(bin),
                    ndups: Some(K_DRAWS),
                    ..Factors::default()
                },
                bytes,
                thresholds: None,
                no_reject: false,
            });
        }
    }
    eprintln!(
        "  packs {label}: {} (expected levels) in {:.1} s",
        out.len(),
        t0.elapsed().as_secs_f64()
    );
    out
}

fn source(name: &str, sa: usize) -> ImageSource {
    let (model, spec) = match name {
        "fo" => (SpeckleModel::FirstOrder, GridSpec::ig()),
        "fo-sal" | "fo-exp" => (SpeckleModel::FirstOrder, GridSpec::sal()),
        "corr" => (SpeckleModel::Correlated, GridSpec::ig()),
        "corr-sal" => (SpeckleModel::Correlated, GridSpec::sal()),
        other => panic!("unknown source {other}"),
    };
    ImageSource::IgSpeckle(IgSpeckleParams {
        ig: IgParams {
            spec,
            ..IgParams::default()
        },
        sa,
        qpe: 0.0,
        model,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let list = |i: usize, d: &str| -> Vec<String> {
        args.get(i)
            .map(String::as_str)
            .unwrap_or(d)
            .split(',')
            .map(String::from)
            .collect()
    };
    let sas: Vec<usize> = list(1, "1,80").iter().map(|s| s.parse().expect("SA")).collect();
    let nqs: Vec<u8> = list(2, "4").iter().map(|s| s.parse().expect("nQ")).collect();
    let train_step: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let test_step: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(8.0);
    let runs: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(2);
    let names = list(6, "fo,fo-sal");
    let seed = 1;
    let o = StudyOptions {
        full: false,
        runs: Some(runs),
        seed,
        sa: None,
        progress: false,
        pack_cache: None,
    };
    let size = Size::quick(sas.clone(), nqs.clone(), train_step, test_step, runs);
    let classes: Vec<String> = host_gen::targets::builtin_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let t = load_targets(&classes, &[]).expect("targets");
    let mut plan = Plan::empty(runs, seed);
    // (label, sa) of each pack range, for the table.
    let mut labels: Vec<(String, usize)> = Vec::new();
    for &sa in &sas {
        let sal_src = sal_source(Mode::Sal, sa, 0.0);
        let set = tests(&format!("sal-sa{sa}"), "sal", sal_src.clone(), Some(sa), None, &size);
        let ti = push(&mut plan, set);
        for nm in names.iter().map(String::as_str).chain(["sal"]) {
            let src = if nm == "sal" { sal_src.clone() } else { source(nm, sa) };
            let label = format!("{nm}-sa{sa}");
            let p = if nm == "fo-exp" {
                expected_packs(&t, &src, &label, &size)
            } else {
                packs(&t, &src, &label, nm, K_DRAWS, &size, &o).expect("packs")
            };
            let r = plan.add_packs(p);
            cross(&mut plan, r, ti, &[0.0]);
            labels.push((nm.to_string(), sa));
        }
    }
    let out = std::env::temp_dir().join(format!("fidelity_quick_{}", std::process::id()));
    let fin = run_eval(Kind::Eval, &t, &plan, Shard::from_arg(None).expect("shard"), &out, None)
        .expect("eval")
        .expect("whole run");
    let recs: Vec<(usize, EvalRecord)> = fin.records().expect("records");
    // (cell, run) -> confusion.
    let mut conf: BTreeMap<(usize, usize), Confusion> = BTreeMap::new();
    for (_, r) in &recs {
        conf.entry((r.cell, r.run))
            .or_insert_with(|| Confusion::new(classes.len()))
            .add(r.true_class, r.declared_class)
            .expect("class");
    }
    let f1 = |cell: usize| -> f64 { (0..runs).map(|run| macro_f1(&conf[&(cell, run)])).sum::<f64>() / runs as f64 };
    // Table: SA, algo, nQ -> per source F1.
    let mut rows: BTreeMap<(usize, String, u8), BTreeMap<String, f64>> = BTreeMap::new();
    for (ci, c) in plan.cells.iter().enumerate() {
        let label = &plan.packs[c.pack].label;
        let train = label.rsplit_once("-sa").map(|(a, _)| a.to_string()).unwrap_or_default();
        let key = (
            c.factors.sa.unwrap_or(0),
            c.algorithm.to_string(),
            c.factors.nq.unwrap_or(0),
        );
        rows.entry(key).or_default().insert(train, f1(ci));
    }
    print!("| SA | algo | nQ | sal |");
    for nm in &names {
        print!(" {nm} | gap {nm} |");
    }
    println!();
    for ((sa, algo, nq), m) in &rows {
        let s = m["sal"];
        print!("| {sa} | {algo} | {nq} | {s:.4} |");
        for nm in &names {
            print!(" {:.4} | {:+.4} |", m[nm], m[nm] - s);
        }
        println!();
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = labels;
}
