//! `firmware-sim classify --pose auto`: the core estimates the pose from a
//! simulated SAL image of a built-in vehicle (IG templates trained here on two
//! built-ins) and classifies there; the JSON says where the pose came from.

use std::path::{Path, PathBuf};
use std::process::Command;

use firmware_sim::plan::{build_packs_step, ig_source, load_targets, sal_source};
use host_gen::geometry::Look;
use host_gen::io::npy::{self, Dtype};
use host_gen::sim::Mode;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fs-pose-auto-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str], pack: &Path, image: &Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["classify", "--pack"])
        .arg(pack)
        .arg("--image")
        .arg(image)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn wrapped(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[test]
fn pose_auto_recovers_the_azimuth_of_sal_images() {
    let d = dir();
    let names = vec!["camry".to_string(), "tacoma".to_string()];
    let targets = load_targets(&names, &[]).unwrap();
    let packs = build_packs_step(&targets, &ig_source(), "ig", &[4], &[10.0], 1, 1, 4.0, false, None).unwrap();
    let pack = d.join("two.atrpack");
    std::fs::write(&pack, &packs[0].bytes).unwrap();
    let sal = sal_source(Mode::Sal, 20, 0.0);
    for (t, az) in [(0usize, 38.0f64), (1, 122.0), (1, 254.0)] {
        let img = targets[t].image(&sal, Look::new(az, 15.0), 7 + az as u64).unwrap();
        let p = d.join(format!("{}-{az}.npy", names[t]));
        npy::write(&p, &img, Dtype::F32).unwrap();
        let (ok, stdout, stderr) = run(&["--pose", "auto", "--json", "--algo", "qmse"], &pack, &p);
        assert!(ok, "{stderr}");
        let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(v["pose_source"], "core");
        let pose = v["pose_deg"].as_f64().unwrap();
        let axis = v["axis_deg"].as_f64().unwrap();
        assert!(
            wrapped(pose, az) <= 8.0,
            "{} az {az}: pose {pose} (axis {axis})",
            names[t]
        );
        assert!(wrapped(axis, az).min(wrapped(axis + 180.0, az)) <= 10.0, "axis {axis}");
        assert_eq!(v["class"], names[t], "{} az {az}: {v}", names[t]);
        // The given pose is still the default path and says so.
        let (ok, stdout, _) = run(&["--pose", &pose.to_string(), "--json", "--algo", "qmse"], &pack, &p);
        assert!(ok);
        let g: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(g["pose_source"], "given");
        assert!(g["axis_deg"].is_null());
        // Classifying at the pose the core chose gives the core's decision.
        assert_eq!(g["scores"], v["scores"]);
    }
}

#[test]
fn pose_that_is_neither_degrees_nor_auto_is_a_usage_error() {
    let d = dir();
    let pack = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../probe/data/probe.atrpack");
    let (ok, _, stderr) = run(&["--pose", "sideways"], &pack, &d.join("absent.npy"));
    assert!(!ok);
    assert!(stderr.contains("--pose") && stderr.contains("auto"), "{stderr}");
}
