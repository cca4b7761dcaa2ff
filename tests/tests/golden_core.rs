//! Bit-exact golden vectors for atr-core (`tests/golden/`).
//!
//! Each case is three files: `<case>.atrpack` (a template pack), `<case>.images.u16le`
//! (test images, `rows x cols` `u16` little-endian each, back to back) and
//! `<case>.expected.txt`, one query per line (lines starting with `#` are comments):
//!
//! ```text
//! image=<k> pose_mdeg=<i64> <qmse|mpm> s=<shift> => class=<c> bin=<b> aligned_max=<m> scores= <score>@<dr>,<dc> ...
//! ```
//!
//! The left of `=>` is the query (image `k` of the case, estimated pose, algorithm,
//! registration search radius); the right is what `atr_core::classify` must
//! return, every integer of it: declared class, pose bin, aligned-image maximum and
//! each class's integer score with its best shift. A port of the core (C, another
//! target, an FPGA model) can replay these files without Rust.
//!
//! The cases cover nQ = 2, 4, 8 and 16, both algorithms, shift radii 0 and 3, pose
//! wrap-around (negative poses, poses of 360 deg and more, bin edges), an all-zero
//! image, a saturated (all 65535) image, a clipped target image, and MPM packs with 1-byte and with 2-byte palette
//! indices (`nq8_15x15` has more than 256 distinct penalty rows).
//!
//! The tests:
//! - [`golden_vectors_match`] replays every committed query and compares the text
//!   bit for bit, classifying the queries in parallel in a 1-thread and in a
//!   2-thread rayon pool (the results must also be identical between the two).
//!   `.ci/run` runs it in debug and in release (`--release`), so both
//!   optimisation levels must give the same integers.
//! - [`emitted_golden_cases_replay`] replays, through the same code
//!   (`atr_model::golden`, which holds the format), every case in the directory
//!   `SALATR_GOLDEN_DIR` names, e.g. one written by `firmware-sim classify
//!   --emit-golden DIR` (without the variable it checks the committed cases' files
//!   through that replay instead).
//! - [`golden_files_are_reproducible`] rebuilds the packs and images from the
//!   seeded synthetic classes (trainer + pack writer) and checks the committed
//!   bytes. A failure here alone means the trainer, the pack writer or the
//!   synthetic data changed (or the host's `exp` differs), not the classifier.
//!
//! Regenerate everything with ONE command:
//!
//! ```text
//! SALATR_BLESS=1 cargo test -p salatr-tests --test golden_core
//! ```
//!
//! Reviewing a diff before accepting it (`git diff --stat tests/golden/`, then
//! `git diff tests/golden/*.expected.txt`):
//! 1. If a `.atrpack` or `.images.u16le` file changed, the trainer, writer or data
//!    generator changed: make sure that was the intent of your change; otherwise
//!    the classifier's expectations below are not comparable.
//! 2. With the packs and images unchanged, any change in `.expected.txt` is a change
//!    in the classifier's integers. A deliberate arithmetic change (rounding, a Q
//!    format) should move scores in the way you predicted and rarely move `class`;
//!    `bin` and `aligned_max` only change with alignment or pose-binning changes.
//!    A changed shift or class with no arithmetic change is a bug.
//! 3. Lines must only change, never appear or disappear, unless you changed the
//!    query list in this file.
//! 4. Re-run without `SALATR_BLESS` (debug and `--release`) and commit the
//!    regenerated files with the code change that explains them.

use atr_core::{Algorithm, Pack, PackView, Scratch};
use atr_model::golden::{self, Query, images_to_bytes};
use atr_model::pack_write::{PackMeta, write_pack};
use atr_model::templates::TrainConfig;
use atr_model::train::{FrontEnd, Trainer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::PathBuf;

/// Largest image of any case (21 x 21).
const MAX_PIXELS: usize = 21 * 21;

/// One golden case: how its pack and images are made.
struct Case {
    name: &'static str,
    size: usize,
    n_levels: u8,
    bin_deg: f64,
    n_classes: usize,
    /// Training azimuth step, degrees, and noisy copies per azimuth.
    az_step: f64,
    dups: usize,
    /// Training and test noise.
    noise: f64,
    /// Require a 2-byte MPM palette index (more than 256 distinct penalty rows).
    wide_index: bool,
    seed: u64,
}

const CASES: &[Case] = &[
    Case {
        name: "nq2_15x15",
        size: 15,
        n_levels: 2,
        bin_deg: 90.0,
        n_classes: 3,
        az_step: 15.0,
        dups: 1,
        noise: 0.3,
        wide_index: false,
        seed: 101,
    },
    Case {
        name: "nq4_21x21",
        size: 21,
        n_levels: 4,
        bin_deg: 120.0,
        n_classes: 3,
        az_step: 20.0,
        dups: 1,
        noise: 0.3,
        wide_index: false,
        seed: 202,
    },
    Case {
        name: "nq8_15x15",
        size: 15,
        n_levels: 8,
        bin_deg: 60.0,
        n_classes: 2,
        az_step: 10.0,
        dups: 2,
        noise: 0.3,
        // 6 bins x 2 classes of noisy 8-level histograms: 305 distinct rows.
        wide_index: true,
        seed: 303,
    },
    Case {
        name: "nq16_15x15",
        size: 15,
        n_levels: 16,
        bin_deg: 180.0,
        n_classes: 4,
        az_step: 30.0,
        dups: 1,
        noise: 0.3,
        wide_index: false,
        seed: 404,
    },
];

/// A blob-shaped synthetic class in the aligned frame, scaled to the image size.
struct Class {
    blobs: Vec<(f64, f64, f64, f64, f64)>, // di, dj, sigma_i, sigma_j, amplitude
}

fn classes(case: &Case) -> Vec<Class> {
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed);
    let r = case.size as f64 / 4.0;
    let blob = |rng: &mut ChaCha8Rng, amp: f64| {
        (
            rng.random_range(-r..r),
            rng.random_range(-r / 2.0..r / 2.0),
            rng.random_range(0.6..r / 2.0),
            rng.random_range(0.6..r / 3.0),
            amp * rng.random_range(0.3..1.0),
        )
    };
    let common: Vec<_> = (0..2).map(|_| blob(&mut rng, 1.0)).collect();
    (0..case.n_classes)
        .map(|_| {
            let mut blobs = common.clone();
            blobs.extend((0..2).map(|_| blob(&mut rng, 0.7)));
            Class { blobs }
        })
        .collect()
}

impl Class {
    /// The class seen at `pose_deg` with seeded multiplicative and additive noise.
    fn image(&self, size: usize, pose_deg: f64, noise: f64, rng: &mut ChaCha8Rng) -> Vec<u16> {
        let (s, c) = pose_deg.to_radians().sin_cos();
        let mid = (size as f64 - 1.0) / 2.0;
        let mut img = vec![0u16; size * size];
        for i in 0..size {
            for j in 0..size {
                let (x, y) = (i as f64 - mid, j as f64 - mid);
                let (di, dj) = (x * c + y * s, -x * s + y * c);
                let v: f64 = self
                    .blobs
                    .iter()
                    .map(|&(bi, bj, si, sj, a)| {
                        a * (-0.5 * (((di - bi) / si).powi(2) + ((dj - bj) / sj).powi(2))).exp()
                    })
                    .sum();
                let mult = 1.0 + noise * (rng.random::<f64>() - 0.5) * 2.0;
                let add = noise * 0.15 * rng.random::<f64>();
                img[i * size + j] = ((v * mult + add).max(0.0) * 20_000.0).min(65_535.0) as u16;
            }
        }
        img
    }
}

/// Estimated poses (millidegrees) of the per-class test images: plain, negative,
/// one and two turns up, a bin edge, just below a full turn.
fn query_poses(case: &Case) -> Vec<i64> {
    let bin = (case.bin_deg * 1000.0) as i64;
    vec![37_250, -45_000, 400_125, 720_000 + bin, bin, 359_999, -1]
}

/// A case's pack bytes, test images and queries (image index, pose in mdeg).
type Built = (Vec<u8>, Vec<Vec<u16>>, Vec<(usize, i64)>);

/// Builds the case's pack, its test images and the queries.
fn build(case: &Case) -> Built {
    let cls = classes(case);
    let cfg = TrainConfig {
        rows: case.size,
        cols: case.size,
        n_levels: case.n_levels,
        tau_db: 20.0,
        bin_deg: case.bin_deg,
        hedge: 0.01,
        class_names: (0..case.n_classes).map(|c| format!("class{c}")).collect(),
    };
    let mut trainer = Trainer::new(cfg, FrontEnd::Fixed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 1);
    for (k, c) in cls.iter().enumerate() {
        let mut az = 0.0;
        while az < 360.0 {
            for _ in 0..case.dups {
                trainer
                    .add(k, az, &c.image(case.size, az, case.noise, &mut rng))
                    .unwrap();
            }
            az += case.az_step;
        }
    }
    let templates = trainer.finish().unwrap();
    let meta = PackMeta {
        pitch_m: 0.2,
        train_el_deg: 17.0,
        az_step_deg: case.az_step,
        n_dups: case.dups as u16,
        source: "golden".into(),
        ..PackMeta::default()
    };
    let (pack, report) = write_pack(&templates, &meta).unwrap();
    assert!(
        !case.wide_index || report.index_width == 2,
        "{}: {} palette rows, index width {}",
        case.name,
        report.palette_rows,
        report.index_width
    );

    let poses = query_poses(case);
    let mut images = Vec::new();
    let mut queries = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 2);
    for (k, c) in cls.iter().enumerate() {
        // One image per class, queried at two of the poses (rotating through the list).
        let pose = poses[k % poses.len()];
        let img = c.image(case.size, pose as f64 / 1000.0, case.noise, &mut rng);
        images.push(img);
        queries.push((images.len() - 1, pose));
        queries.push((images.len() - 1, poses[(k + 3) % poses.len()]));
    }
    let pixels = case.size * case.size;
    // The all-zero image, the saturated image and a clipped (x40) target.
    images.push(vec![0; pixels]);
    queries.push((images.len() - 1, 10_000));
    images.push(vec![u16::MAX; pixels]);
    queries.push((images.len() - 1, -250_000));
    let clipped = cls[0]
        .image(case.size, 100.0, case.noise, &mut rng)
        .iter()
        .map(|&v| v.saturating_mul(40))
        .collect();
    images.push(clipped);
    queries.push((images.len() - 1, 100_000 + 360_000 * 3));
    (pack, images, queries)
}

/// Classifies `queries` in parallel in a rayon pool of `threads` threads.
fn run_all(pack: &PackView<'_>, images: &[Vec<u16>], queries: &[Query], threads: usize) -> Vec<String> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        queries
            .par_iter()
            .map_init(Scratch::<MAX_PIXELS>::new, |scratch, q| {
                q.run(pack, images, scratch)
                    .unwrap_or_else(|| panic!("{}: no such image or refused", q.left()))
            })
            .collect()
    })
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden")
}

fn bless() -> bool {
    std::env::var_os("SALATR_BLESS").is_some()
}

fn read(name: &str) -> Vec<u8> {
    let path = golden_dir().join(name);
    std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (SALATR_BLESS=1 cargo test -p salatr-tests --test golden_core regenerates)",
            path.display()
        )
    })
}

fn images_from_bytes(bytes: &[u8], pixels: usize) -> Vec<Vec<u16>> {
    golden::images_from_bytes(bytes, pixels).expect("image file length")
}

/// Writes every case's files (SALATR_BLESS=1), once per test process.
fn bless_all() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        std::fs::create_dir_all(golden_dir()).unwrap();
        for case in CASES {
            let (pack, images, picks) = build(case);
            let view = Pack::from_bytes(&pack).unwrap();
            let mut queries = Vec::new();
            for &(image, pose_mdeg) in &picks {
                for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
                    for max_shift in [0, 3] {
                        queries.push(Query {
                            image,
                            pose_mdeg,
                            algorithm,
                            max_shift,
                        });
                    }
                }
            }
            let mut text = format!(
                "# golden vectors {}: {}x{}, nQ={}, bin {} deg, {} classes, MPM index width {} \
                 (tests/tests/golden_core.rs; regenerate: SALATR_BLESS=1 cargo test -p salatr-tests --test golden_core)\n",
                case.name,
                case.size,
                case.size,
                case.n_levels,
                case.bin_deg,
                case.n_classes,
                view.header().index_width
            );
            for line in run_all(&view, &images, &queries, 1) {
                text.push_str(&line);
                text.push('\n');
            }
            let dir = golden_dir();
            std::fs::write(dir.join(format!("{}.atrpack", case.name)), &pack).unwrap();
            std::fs::write(dir.join(format!("{}.images.u16le", case.name)), images_to_bytes(&images)).unwrap();
            std::fs::write(dir.join(format!("{}.expected.txt", case.name)), text).unwrap();
        }
    });
}

#[test]
fn golden_vectors_match() {
    if bless() {
        bless_all();
    }
    let mut total = 0;
    for case in CASES {
        let pack_bytes = read(&format!("{}.atrpack", case.name));
        let pack = Pack::from_bytes(&pack_bytes).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        assert!(!case.wide_index || pack.header().index_width == 2, "{}", case.name);
        assert_eq!(pack.n_levels(), case.n_levels, "{}", case.name);
        let images = images_from_bytes(&read(&format!("{}.images.u16le", case.name)), pack.pixels());
        let expected_text = String::from_utf8(read(&format!("{}.expected.txt", case.name))).unwrap();
        let expected: Vec<&str> = expected_text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .collect();
        let queries: Vec<Query> = expected
            .iter()
            .map(|l| Query::parse(l).unwrap_or_else(|| panic!("{}: unparsable line {l:?}", case.name)))
            .collect();
        let one = run_all(&pack, &images, &queries, 1);
        let two = run_all(&pack, &images, &queries, 2);
        assert_eq!(one, two, "{}: 1- and 2-thread pools disagree", case.name);
        for (have, want) in one.iter().zip(&expected) {
            assert_eq!(
                have, want,
                "{}: golden vector differs (see this file's docs)",
                case.name
            );
        }
        total += queries.len();
    }
    assert!(total >= 100, "only {total} golden queries");
}

#[test]
fn golden_files_are_reproducible() {
    if bless() {
        bless_all();
    }
    for case in CASES {
        let (pack, images, _) = build(case);
        assert!(
            read(&format!("{}.atrpack", case.name)) == pack,
            "{}.atrpack differs from what the trainer and pack writer produce now",
            case.name
        );
        assert!(
            read(&format!("{}.images.u16le", case.name)) == images_to_bytes(&images),
            "{}.images.u16le differs from what the synthetic data produce now",
            case.name
        );
    }
}

#[test]
fn golden_queries_cover_the_brief() {
    if bless() {
        bless_all();
    }
    let mut widths = Vec::new();
    let mut seen_levels: Vec<u8> = CASES.iter().map(|c| c.n_levels).collect();
    seen_levels.sort_unstable();
    seen_levels.dedup();
    assert_eq!(seen_levels, [2, 4, 8, 16]);
    assert!(CASES.iter().any(|c| c.wide_index));
    for case in CASES {
        let pack = Pack::from_bytes(&read(&format!("{}.atrpack", case.name))).map(|p| p.header().index_width);
        widths.push(pack.unwrap_or(0));
    }
    assert!(widths.contains(&1) && widths.contains(&2), "index widths {widths:?}");
    for case in CASES {
        let poses = query_poses(case);
        assert!(poses.iter().any(|&p| p < 0) && poses.iter().any(|&p| p >= 360_000));
    }
}

#[test]
fn emitted_golden_cases_replay() {
    let dir = std::env::var_os("SALATR_GOLDEN_DIR").map_or_else(golden_dir, PathBuf::from);
    let names = golden::case_names(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    assert!(!names.is_empty(), "{}: no NAME.expected.txt", dir.display());
    for name in names {
        let n = golden::replay_case(&dir, &name).unwrap_or_else(|e| panic!("{e}"));
        assert!(n > 0, "{name}");
    }
}
