//! `firmware-sim classify` prints the rejection test's outcome: the declared class,
//! its (best) score and the pack's threshold for (bin, class), "unknown" when the
//! score is above it, and "threshold MAX" when the pack never rejects; `--json`
//! carries `decision`, `accepted`, `best_score` and `threshold` (`null`: never).

use std::path::Path;
use std::process::Command;

use atr_model::pack_write::Thresholds;
use firmware_sim::plan::{ig_source, load_targets};
use host_gen::geometry::Look;
use host_gen::io::npy::{self, Dtype};
use host_gen::train::{TrainSpec, pack_templates_with, train_from_set, training_set};

fn classify(pack: &Path, image: &Path, json: bool) -> (bool, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_firmware-sim"));
    c.args(["classify", "--pack"])
        .arg(pack)
        .arg("--image")
        .arg(image)
        .args(["--pose", "60", "--algo", "mpm"]);
    if json {
        c.arg("--json");
    }
    let out = c.output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn classify_prints_accepted_unknown_and_never_reject() {
    let d = std::env::temp_dir().join(format!("fs-classify-accept-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let names = ["avalon".to_string(), "tacoma".to_string()];
    let t = load_targets(&names, &[]).unwrap();
    let src = ig_source();
    let spec = TrainSpec {
        n_levels: 4,
        bin_deg: 30.0,
        az_step_deg: 15.0,
        ..TrainSpec::default()
    };
    let set = training_set(&t, &src, &spec, false).unwrap();
    let templates = train_from_set(&set, &names, &src.grid(), &spec).unwrap();
    let n_templates = 12 * names.len();
    let write = |file: &str, th: Option<Thresholds>| {
        let bytes = pack_templates_with(&templates, &src, &spec, true, true, "", th)
            .unwrap()
            .0;
        let p = d.join(file);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let image = d.join("tacoma-60.npy");
    npy::write(&image, &t[1].image(&src, Look::new(60.0, 17.0), 1).unwrap(), Dtype::F32).unwrap();

    // No thresholds: accepted, threshold null in JSON and MAX in text.
    let plain = write("plain.atrpack", None);
    let (ok, stdout, e) = classify(&plain, &image, true);
    assert!(ok, "{e}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["class"], "tacoma", "{v}");
    let (bin, best) = (v["bin"].as_u64().unwrap(), v["best_score"].as_i64().unwrap());
    let class_index = usize::try_from(v["class_index"].as_u64().unwrap()).unwrap();
    assert_eq!(v["scores"][class_index]["score"].as_i64(), Some(best));
    assert_eq!(
        (&v["decision"], &v["accepted"], &v["threshold"]),
        (&"tacoma".into(), &true.into(), &serde_json::Value::Null)
    );
    let (ok, _, text) = classify(&plain, &image, false);
    assert!(ok, "{text}");
    // The existing lines stay: the declared line first, then one line per class.
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("declared tacoma (class 1), pose 60.000 deg (given)"),
        "{text}"
    );
    assert_eq!(lines.len(), 1 + names.len() + 1, "{text}");
    assert_eq!(
        lines[3],
        format!(
            "decision tacoma: accepted, best score {best}, threshold MAX at bin {bin}, class tacoma (this pack never rejects there)"
        )
    );

    // Every threshold at the best score: accepted (the test is score <= threshold).
    let all = |mpm: i64| Thresholds {
        accept_e6: 950_000,
        qmse: vec![0; n_templates],
        mpm: vec![i32::try_from(mpm).unwrap(); n_templates],
    };
    let at = write("at.atrpack", Some(all(best)));
    let (ok, stdout, e) = classify(&at, &image, true);
    assert!(ok, "{e}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(
        (&v["decision"], &v["accepted"]),
        (&"tacoma".into(), &true.into()),
        "{v}"
    );
    assert_eq!(
        (v["threshold"].as_i64(), v["best_score"].as_i64()),
        (Some(best), Some(best))
    );
    let (_, _, text) = classify(&at, &image, false);
    assert_eq!(
        text.lines().last().unwrap(),
        format!("decision tacoma: accepted, best score {best} <= threshold {best} at bin {bin}, class tacoma")
    );

    // One below: unknown; the best class is still named in the JSON's "class".
    let below = write("below.atrpack", Some(all(best - 1)));
    let (ok, stdout, e) = classify(&below, &image, true);
    assert!(ok, "{e}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(
        (&v["decision"], &v["accepted"], &v["class"]),
        (&"unknown".into(), &false.into(), &"tacoma".into()),
        "{v}"
    );
    assert_eq!(v["threshold"].as_i64(), Some(best - 1));
    let (_, _, text) = classify(&below, &image, false);
    assert_eq!(
        text.lines().last().unwrap(),
        format!(
            "decision unknown: best score {best} > threshold {} at bin {bin}, class tacoma (the best class is rejected)",
            best - 1
        )
    );

    // The sentinel in a pack with thresholds means never reject too.
    let sentinel = write("sentinel.atrpack", Some(all(i64::from(i32::MAX))));
    let (_, stdout, _) = classify(&sentinel, &image, true);
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(
        (&v["accepted"], &v["threshold"]),
        (&true.into(), &serde_json::Value::Null),
        "{v}"
    );
}
