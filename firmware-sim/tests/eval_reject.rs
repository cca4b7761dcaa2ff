//! Out-of-library rejection through `firmware-sim eval`: a pack with thresholds
//! beside it (calibrated on held-apart looks, as `host-gen pack --accept` does),
//! a confuser mesh that is not in the pack, and the report's figures: the JSON's
//! `in_library_acceptance` and `confuser_rejection`, `roc.csv`, `roc.png`; with
//! `--no-reject` every decision is accepted; without confusers the report prints no
//! NaN; a malformed confuser fails in one line.

use std::process::Command;

use atr_model::calibrate::{CalibrationPose, Granularity};
use firmware_sim::plan::{ig_speckle_source, load_targets};
use host_gen::train::{
    TrainSpec, calibrate_pack, held_apart_set, pack_templates, pack_templates_with, train_from_set, training_set,
};

#[test]
fn eval_rejects_a_confuser_and_reports_the_roc() {
    let d = std::env::temp_dir().join(format!("fs-eval-reject-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let names = ["avalon".to_string(), "tacoma".to_string()];
    let t = load_targets(&names, &[]).unwrap();
    let src = ig_speckle_source(20, 0.0);
    let spec = TrainSpec {
        n_levels: 4,
        bin_deg: 30.0,
        az_step_deg: 15.0,
        n_dups: 2,
        ..TrainSpec::default()
    };
    let train = training_set(&t, &src, &spec, false).unwrap();
    let templates = train_from_set(&train, &names, &src.grid(), &spec).unwrap();
    let plain = pack_templates(&templates, &src, &spec, true, true, "").unwrap().0;
    let set = held_apart_set(&t, &src, &spec, 2, false).unwrap();
    assert_eq!(set.len(), 2 * 24 * 2);
    // Held-apart azimuths are half a step off the training grid.
    assert_eq!(set[0].az_deg, 7.5);
    let cal = calibrate_pack(&plain, &set, 0.95, Granularity::Bin, CalibrationPose::True).unwrap();
    let bytes = pack_templates_with(&templates, &src, &spec, true, true, "", Some(cal.pack_thresholds()))
        .unwrap()
        .0;
    let pack = d.join("p.atrpack");
    std::fs::write(&pack, &bytes).unwrap();
    // The same thresholds as a host-side file.
    let thr = d.join("p.thresholds.json");
    std::fs::write(&thr, host_gen::io::thresholds::to_json(&cal, &bytes)).unwrap();
    // The confuser: a built-in of another shape (an MPV), written as a mesh file.
    let mpv = host_gen::targets::builtin("mpv").unwrap();
    let obj = d.join("mpv.obj");
    std::fs::write(&obj, host_gen::mesh::obj::to_obj_string(&mpv)).unwrap();
    let run = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
            .arg("eval")
            .arg("--pack")
            .arg(&pack)
            .args(["--test-source", "ig-speckle", "--sa", "20", "--algo", "qmse"])
            .args(["--runs", "2", "--az-step", "30", "--json", "--out"])
            .arg(d.join("out"))
            // Each run is another job (thresholds differ) into the same folder.
            .arg("--force")
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // Scaled to 0.7 (a 3.4 m van), unlike both library classes.
    let conf = format!("van={},scale=0.7", obj.display());
    let (ok, stdout, err) = run(&["--confuser", &conf]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let acc = v["in_library_acceptance"][0].as_f64().unwrap();
    let rej = v["confuser_rejection"][0].as_f64().unwrap();
    assert!(acc >= 0.9, "{stdout}");
    assert!(rej >= 0.5, "{stdout}");
    // The confuser's scores lie above the library's, relative to the thresholds.
    let r = &v["rejection"][0];
    assert!(
        r["confuser_margin"][2].as_f64().unwrap() > r["in_library_margin"][2].as_f64().unwrap(),
        "{stdout}"
    );
    assert_eq!(v["rejection"][0]["confuser_images"], 24, "{stdout}");
    // The library's F1 is computed without the confuser's images.
    assert_eq!(v["cells"][0]["confusion"].as_array().unwrap().len(), 2, "{stdout}");
    let roc = std::fs::read_to_string(d.join("out/roc.csv")).unwrap();
    assert_eq!(roc.lines().count(), 1 + 401);
    assert!(roc.lines().nth(1).unwrap().starts_with("0,0.00,"), "{roc}");
    assert!(d.join("out/roc.png").exists());
    let results = std::fs::read_to_string(d.join("out/results.csv")).unwrap();
    assert!(results.lines().next().unwrap().ends_with(",accepted"));
    // The host-side copy of the thresholds decides exactly as the core does.
    let (ok, _, err) = run(&["--confuser", &conf, "--thresholds", thr.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_to_string(d.join("out/results.csv")).unwrap(), results);
    // Without confusers: the confuser figures do not exist, and the report and the
    // summary say so rather than printing NaN.
    let (ok, _, err) = run(&[]);
    assert!(ok, "{err}");
    assert!(err.contains("no confusers") && !err.contains("NaN"), "{err}");
    let md = std::fs::read_to_string(d.join("out/report.md")).unwrap();
    assert!(md.contains("No confuser images") && !md.contains("NaN"), "{md}");
    // Without rejection: no thresholds, every decision accepted.
    let (ok, stdout, err) = run(&["--confuser", &conf, "--no-reject"]);
    assert!(ok, "{err}");
    assert!(!stdout.contains("confuser_rejection"), "{stdout}");
    let results = std::fs::read_to_string(d.join("out/results.csv")).unwrap();
    assert!(results.lines().skip(1).all(|l| l.ends_with(",1")));
    // A key before any mesh, and a confuser named like a class, fail in one line.
    for bad in ["scale=2", "avalon=x.obj"] {
        let (ok, _, err) = run(&["--confuser", bad]);
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
        assert!(!ok && errors.len() == 1 && errors[0].contains("--confuser"), "{err}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}
