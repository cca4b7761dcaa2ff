//! The bad-input suite of the host-gen command line: for each bad mesh and bad pack
//! the command exits non-zero with one line that names the file and the problem,
//! never a panic or a backtrace, and writes no output file.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("hg-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_host-gen"))
        .args(args)
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn assert_one_line(stderr: &str, must: &[&str]) {
    let errs: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errs.len(), 1, "expected one error line: {stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
    for m in must {
        assert!(
            errs[0].to_lowercase().contains(&m.to_lowercase()),
            "{m:?} not in {stderr}"
        );
    }
}

const CUBE_FACES: &str = "f 1 2 3\nf 1 3 4\n";

fn bad_mesh(d: &Path, name: &str, body: &[u8]) -> PathBuf {
    let p = d.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn bad_meshes_fail_in_one_line_for_ig_sal_and_export() {
    let d = dir();
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (
            bad_mesh(
                &d,
                "nan.obj",
                format!("v 0 0 0\nv 1 0 nan\nv 1 1 0\nv 0 1 0\n{CUBE_FACES}").as_bytes(),
            ),
            vec!["nan.obj", "line 2"],
        ),
        (
            bad_mesh(&d, "index.obj", b"v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n"),
            vec!["index.obj", "line 4"],
        ),
        (bad_mesh(&d, "empty.obj", b""), vec!["empty.obj"]),
        (
            bad_mesh(
                &d,
                "garbage.obj",
                &(0..2048u32)
                    .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                    .collect::<Vec<u8>>(),
            ),
            vec!["garbage.obj"],
        ),
        (
            bad_mesh(
                &d,
                "huge.obj",
                format!("v 0 0 0\nv 1e9 0 0\nv 1e9 1 0\nv 0 1 1\n{CUBE_FACES}").as_bytes(),
            ),
            vec!["huge.obj"],
        ),
        (
            bad_mesh(
                &d,
                "garbage.stl",
                b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 zz\n",
            ),
            vec!["garbage.stl"],
        ),
        (bad_mesh(&d, "trunc.stl", &[0u8; 90]), vec!["trunc.stl"]),
        (
            bad_mesh(&d, "bad.facet", b"FACET FILE\n1\npart\n0\n3 0 0\n0 0 0\n1 0 0\n"),
            vec!["bad.facet"],
        ),
    ];
    for (mesh, must) in &cases {
        let m = mesh.to_str().unwrap();
        let out = d.join("out.npy");
        for cmd in [
            vec![
                "ig",
                "--mesh",
                m,
                "--az",
                "0",
                "--el",
                "17",
                "--out",
                out.to_str().unwrap(),
            ],
            vec![
                "sal",
                "--mesh",
                m,
                "--az",
                "0",
                "--el",
                "17",
                "--out",
                out.to_str().unwrap(),
            ],
            vec!["export-mesh", "--mesh", m, "--out", d.join("o.obj").to_str().unwrap()],
        ] {
            let (ok, e) = run(&cmd);
            assert!(!ok, "{cmd:?} succeeded");
            assert_one_line(&e, must);
            assert!(!out.exists(), "{cmd:?} left an output file");
        }
    }
}

#[test]
fn bad_packs_fail_in_one_line_for_inspect() {
    let d = dir();
    let good = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../probe/data/probe.atrpack")).unwrap();
    let (ok, e) = run(&[
        "inspect",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../probe/data/probe.atrpack"),
        "--json",
    ]);
    assert!(ok, "{e}");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("trunc.atrpack", good[..good.len() - 100].to_vec(), "truncated"),
        (
            "flip.atrpack",
            {
                let mut b = good.clone();
                b[200] ^= 1;
                b
            },
            "corrupted",
        ),
        (
            "version.atrpack",
            {
                let mut b = good.clone();
                b[4] = 1;
                atr_model::pack_write::reseal(&mut b);
                b
            },
            "version.atrpack: pack format version 1, this build reads version 2; rebuild it with host-gen pack",
        ),
        (
            "magic.atrpack",
            b"PK\x03\x04 not a pack at all, a zip file perhaps".to_vec(),
            "magic",
        ),
    ];
    for (name, bytes, what) in cases {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        let (ok, e) = run(&["inspect", p.to_str().unwrap()]);
        assert!(!ok);
        assert_one_line(&e, &[name, what]);
    }
    // Gigabytes after the pack (a sparse file): refused, naming both lengths, before
    // the rest is read, so under a 1 GiB address-space limit it still is.
    #[cfg(target_os = "linux")]
    {
        let big = d.join("huge.atrpack");
        let f = std::fs::File::create(&big).unwrap();
        std::io::Write::write_all(&mut &f, &good).unwrap();
        let size: u64 = 5 << 30;
        f.set_len(size).unwrap();
        drop(f);
        let out = Command::new("sh")
            .args(["-c", "ulimit -v 1048576 && exec \"$0\" \"$@\""])
            .arg(env!("CARGO_BIN_EXE_host-gen"))
            .arg("inspect")
            .arg(&big)
            .output()
            .unwrap();
        std::fs::remove_file(&big).unwrap();
        assert!(!out.status.success());
        let what = format!("pack declares {} bytes but {size} were given", good.len());
        assert_one_line(&String::from_utf8_lossy(&out.stderr), &["huge.atrpack", &what]);
    }
    // Wrong geometry: a 3 x 3 pack rebuilt from the probe's header.
    let v = atr_core::Pack::from_bytes(&good).unwrap();
    let mut h = v.header().clone();
    h.rows = 49;
    let blobs = atr_model::pack_write::blobs_of(&good, v.header());
    let bytes = atr_model::pack_write::assemble(h, &blobs).unwrap();
    let p = d.join("geometry.atrpack");
    std::fs::write(&p, bytes).unwrap();
    let (ok, e) = run(&["inspect", p.to_str().unwrap()]);
    assert!(!ok);
    assert_one_line(&e, &["geometry.atrpack", "dimensions imply"]);
}

#[test]
fn bad_pack_arguments_fail_in_one_line_before_any_work() {
    let d = dir();
    let out = d.join("args.atrpack");
    let o = out.to_str().unwrap();
    let base = ["pack", "--source", "ig", "--bin", "10", "--az-step", "90"];
    let manifest = d.join("classes.toml");
    std::fs::write(&manifest, "[van]\nfile = \"van.obj\"\nup = \"y\"\nforward = \"y\"\n").unwrap();
    let m = manifest.to_str().unwrap();
    let missing = d.join("missing.toml");
    std::fs::write(&missing, "[van]\nfile = \"nonexistent-van.obj\"\n").unwrap();
    let mm = missing.to_str().unwrap();
    for (extra, must) in [
        (
            vec!["--nq", "4", "--mesh", "van=van.obj,upp=y", "--out", o],
            vec!["--mesh van=van.obj,upp=y", "unknown key \"upp\""],
        ),
        (
            vec!["--nq", "4", "--mesh", "van=van.obj,forward=q", "--out", o],
            vec!["forward=q", "expected forward=x|y|z|-x|-y|-z"],
        ),
        (
            vec!["--nq", "4", "--classes", m, "--out", o],
            vec!["classes.toml: class van", "up=y and forward=y"],
        ),
        (
            vec!["--nq", "4", "--classes", mm, "--out", o],
            vec!["missing.toml: class van: file", "nonexistent-van.obj", "no such file"],
        ),
        (
            vec!["--nq", "4", "--mesh", "van.obj", "--out", o],
            vec!["--mesh van.obj", "NAME=FILE"],
        ),
        (
            vec!["--nq", "4", "--mesh", "van|2=van.obj", "--out", o],
            vec!["--mesh van|2=van.obj", "class name \"van|2\" holds '|'", "markdown"],
        ),
        (
            vec!["--nq", "4", "--targets", "avalon,avalon", "--out", o],
            vec!["avalon", "twice"],
        ),
        (
            vec!["--nq", "17", "--targets", "avalon", "--out", o],
            vec!["--nq 17", "2..=16"],
        ),
        (
            vec!["--nq", "4", "--targets", "avalon", "--algorithms", "knn", "--out", o],
            vec!["knn", "qmse, mpm"],
        ),
        (
            vec!["--nq", "4", "--targets", "avalon", "--out", "x.pack"],
            vec!["x.pack", ".atrpack"],
        ),
        // Negative numbers reach the options' own checks (not "unexpected argument").
        (
            vec!["--nq", "4", "--targets", "avalon", "--el", "-5", "--out", o],
            vec!["el -5", "(0, 90]"],
        ),
        (
            vec!["--nq", "4", "--targets", "avalon", "--accept", "-1", "--out", o],
            vec!["--accept -1", "(0, 1]"],
        ),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(extra);
        let (ok, e) = run(&args);
        assert!(!ok, "{args:?} succeeded");
        assert_one_line(&e, &must);
        assert!(!out.exists(), "{args:?} wrote a pack");
    }
}

/// A fresh folder of this test's own (tests run in parallel in one process).
fn case_dir(name: &str) -> PathBuf {
    let d = dir().join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Asserts that `path` still holds `want`: a failing `run` leaves existing files as
/// they were.
fn assert_kept(path: &Path, want: &[u8], run: &impl std::fmt::Debug) {
    let now = std::fs::read(path).unwrap();
    assert!(
        now == want,
        "{run:?} replaced {} ({} bytes now)",
        path.display(),
        now.len()
    );
}

const LOOK: [&str; 6] = ["--target", "avalon", "--az", "30", "--el", "17"];

#[test]
fn ig_and_sal_refuse_a_png_that_would_replace_the_image() {
    let d = case_dir("png-clash");
    let keep = d.join("keep.npy");
    std::fs::write(&keep, b"ORIG").unwrap();
    let k = keep.to_str().unwrap();
    // The same file by another spelling of its folder.
    std::fs::create_dir(d.join("sub")).unwrap();
    let dotted = format!("{}/sub/../keep.npy", d.display());
    let txt = d.join("a.txt");
    for cmd in ["ig", "sal"] {
        for (png, must) in [
            (k, vec![k, "--png and --out name the same file"]),
            (dotted.as_str(), vec!["--png and --out name the same file"]),
            (txt.to_str().unwrap(), vec!["a.txt", "--png must end in .png"]),
        ] {
            let mut args = vec![cmd];
            args.extend(LOOK);
            args.extend(["--out", k, "--png", png]);
            let (ok, e) = run(&args);
            assert!(!ok, "{args:?} succeeded");
            assert_one_line(&e, &must);
            assert_kept(&keep, b"ORIG", &args);
            assert!(!txt.exists(), "{args:?} wrote a.txt");
        }
    }
}

#[test]
fn ig_and_sal_check_every_output_before_writing_any() {
    let d = case_dir("outputs-first");
    let keep = d.join("keep.npy");
    let k = keep.to_str().unwrap();
    let keep_png = d.join("keep.png");
    let folder = d.join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    let nodir = d.join("nodir/x.png");
    let under_file = d.join("keep.npy/x.png");
    for cmd in ["ig", "sal"] {
        for (out, png, must) in [
            (k, nodir.to_str().unwrap(), vec!["nodir/x.png", "does not exist"]),
            (k, folder.to_str().unwrap(), vec!["folder.png", "is a folder"]),
            (
                k,
                under_file.to_str().unwrap(),
                vec!["keep.npy/x.png", "keep.npy is not a folder"],
            ),
            (
                d.join("nodir/x.npy").to_str().unwrap(),
                keep_png.to_str().unwrap(),
                vec!["nodir/x.npy", "does not exist"],
            ),
        ] {
            std::fs::write(&keep, b"ORIG").unwrap();
            std::fs::write(&keep_png, b"ORIG PNG").unwrap();
            let mut args = vec![cmd];
            args.extend(LOOK);
            args.extend(["--out", out, "--png", png]);
            let (ok, e) = run(&args);
            assert!(!ok, "{args:?} succeeded");
            assert_one_line(&e, &must);
            assert_kept(&keep, b"ORIG", &args);
            assert_kept(&keep_png, b"ORIG PNG", &args);
            assert!(folder.is_dir());
        }
    }
    // The same outputs, all writable: both are written.
    let (ok, e) = run(&[
        "ig",
        "--target",
        "avalon",
        "--az",
        "30",
        "--el",
        "17",
        "--out",
        k,
        "--png",
        keep_png.to_str().unwrap(),
    ]);
    assert!(ok, "{e}");
    assert!(std::fs::read(&keep).unwrap().starts_with(b"\x93NUMPY"));
    assert!(std::fs::read(&keep_png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn pack_checks_its_outputs_before_training() {
    let d = case_dir("pack-outputs");
    let pack = |out: &Path| {
        run(&[
            "pack",
            "--targets",
            "avalon",
            "--source",
            "ig",
            "--nq",
            "4",
            "--bin",
            "90",
            "--az-step",
            "30",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    // A pack that already exists, with a folder where its stale thresholds file would be.
    let kept = d.join("kept.atrpack");
    std::fs::write(&kept, b"ORIG").unwrap();
    let side = d.join("kept.atrpack.thresholds.json");
    std::fs::create_dir(&side).unwrap();
    let folder = d.join("folder.atrpack");
    std::fs::create_dir(&folder).unwrap();
    let afile = d.join("afile");
    std::fs::write(&afile, b"x").unwrap();
    for (out, must) in [
        (d.join("nodir/x.atrpack"), vec!["nodir/x.atrpack", "does not exist"]),
        (folder.clone(), vec!["folder.atrpack", "is a folder, not a file"]),
        (
            afile.join("x.atrpack"),
            vec!["afile/x.atrpack", "afile is not a folder"],
        ),
        (
            kept.clone(),
            vec!["kept.atrpack.thresholds.json", "is a folder", "stale thresholds file"],
        ),
    ] {
        let (ok, e) = pack(&out);
        assert!(!ok, "{out:?} succeeded");
        assert_one_line(&e, &must);
        // Refused before any work: training and calibration print nothing.
        assert_eq!(e.lines().count(), 1, "work was done before the check: {e}");
        assert!(!out.is_file() || out == kept, "{out:?} was written");
        assert_kept(&kept, b"ORIG", &out);
        assert!(side.is_dir() && folder.is_dir());
    }
    // A stale thresholds file (not a folder) is still removed, and the pack written.
    std::fs::remove_dir(&side).unwrap();
    std::fs::write(&side, b"{}").unwrap();
    let (ok, e) = pack(&kept);
    assert!(ok, "{e}");
    assert!(!side.exists(), "stale thresholds file left beside the pack");
    let (ok, e) = run(&["inspect", kept.to_str().unwrap()]);
    assert!(ok, "the pack written over kept.atrpack does not validate: {e}");
}

#[test]
fn inspect_templates_onto_a_file_says_it_cannot_create_the_folder() {
    let d = case_dir("inspect-templates");
    let afile = d.join("afile");
    std::fs::write(&afile, b"mine").unwrap();
    let (ok, e) = run(&[
        "inspect",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../probe/data/probe.atrpack"),
        "--templates",
        afile.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_one_line(&e, &["afile: cannot create folder"]);
    assert!(!e.contains("cannot read"), "{e}");
    assert_kept(&afile, b"mine", &"inspect --templates afile");
}

/// The lines of `stderr` that warn about a class's training images.
fn class_warnings(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.starts_with("warning: class ")).collect()
}

#[test]
fn pack_warns_of_a_class_trained_from_all_zero_images() {
    let d = case_dir("pack-zero");
    // A 2 m box read as millimetres is 2 mm across: no ray of the 51 x 51 grid hits it.
    let cube = d.join("cube.obj");
    std::fs::write(
        &cube,
        "v 0 0 0\nv 2 0 0\nv 2 2 0\nv 0 2 0\nv 0 0 2\nv 2 0 2\nv 2 2 2\nv 0 2 2\n\
         f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n\
         f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n",
    )
    .unwrap();
    // A vertical plate in the x-z plane: edge-on, so unseen, from az 0 and 180.
    let plate = d.join("plate.obj");
    std::fs::write(&plate, "v -1 0 0\nv 1 0 0\nv 1 0 1.5\nv -1 0 1.5\nf 1 2 3\nf 1 3 4\n").unwrap();
    let pack = |mesh: &str, source: &[&str], out: &Path| {
        let mut args = vec!["pack", "--targets", "avalon", "--mesh", mesh];
        args.extend(source);
        args.extend([
            "--nq",
            "4",
            "--bin",
            "90",
            "--az-step",
            "90",
            "--accept",
            "none",
            "--out",
            out.to_str().unwrap(),
        ]);
        run(&args)
    };
    let ig: &[&str] = &["--source", "ig"];
    // The expected-level training forms no images: its looks' expected amplitudes count.
    let expected: &[&str] = &["--source", "ig-speckle", "--sa", "4", "--expected-levels"];
    let tiny_warning = "warning: class tiny: every training image is all zero (no ray hit the mesh): \
                        is the mesh in the right units?";
    for (mesh, source, out, want) in [
        (
            format!("tiny={},units=mm", cube.display()),
            ig,
            d.join("tiny.atrpack"),
            tiny_warning,
        ),
        (
            format!("tiny={},units=mm", cube.display()),
            expected,
            d.join("tiny-expected.atrpack"),
            tiny_warning,
        ),
        (
            format!("plate={}", plate.display()),
            ig,
            d.join("plate.atrpack"),
            "warning: class plate: 2 of 4 training images are all zero (no ray hit the mesh); \
             2 of 4 pose bins hold no other (blank templates)",
        ),
    ] {
        let (ok, e) = pack(&mesh, source, &out);
        // A warning, not an error: the pack is written and valid.
        assert!(ok, "{e}");
        assert_eq!(class_warnings(&e), vec![want], "{e}");
        let (ok, e) = run(&["inspect", out.to_str().unwrap()]);
        assert!(ok, "{e}");
    }
}

#[test]
fn a_result_that_cannot_reach_stdout_is_an_error_or_a_quiet_end_not_a_panic() {
    let pack = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/nq8_15x15.atrpack");
    let pack = pack.to_str().unwrap();
    let cases: [&[&str]; 3] = [&["inspect", pack], &["inspect", pack, "--json"], &["targets"]];
    // A full disk: `println!` panicked ("failed printing to stdout", status 101).
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        for args in cases {
            let out = Command::new(env!("CARGO_BIN_EXE_host-gen"))
                .args(args)
                .stdout(full.try_clone().unwrap())
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
            assert_one_line(&err, &["stdout: cannot write the result", "no space left"]);
        }
    }
    // A reader that has gone (`| head -1`), closed before the command starts so that
    // its first write fails: a quiet end, status 141 (128 + SIGPIPE).
    for args in cases {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_host-gen"))
            .args(args)
            .stdout(writer)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.code() == Some(141) && err.is_empty(),
            "{args:?}: {:?} {err}",
            out.status
        );
    }
}
