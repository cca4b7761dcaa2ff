//! atr-core throughput, instruction and memory figures (README "Measured figures").
//!
//! ```text
//! cargo run --release -p atr-model --example bench              # timing table, medians of 5 passes
//! cargo run --release -p atr-model --example bench -- --json    # the same rates as one JSON object
//! cargo run --release -p atr-model --example bench -- prepare DIR
//! valgrind --tool=callgrind target/release/examples/bench count DIR mpm 0 K
//! ```
//!
//! The data: 5 structured classes (a shared body plus distinct blobs), 51 x 51
//! images, nQ = 4, 10-degree bins, training azimuths 0:2:358, both algorithms; test
//! images at random poses with noise. `count` classifies the first K prepared
//! images and nothing else, so the instruction count of K minus that of 0, over K,
//! is the cost of one classification.

#[path = "../tests/common/mod.rs"]
mod common;

use atr_core::{Algorithm, Options, Pack, Pose, Scratch, classify};
use atr_model::train::FrontEnd;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Instant;

const N: usize = ROWS * COLS;

fn data() -> (Vec<u8>, Vec<(Vec<u16>, i64)>) {
    let cls = classes(5, 7, 2);
    let t = train(&cls, &config(5, 4, 10.0), FrontEnd::Fixed, 2.0, 1, 0.4, 11);
    let pack = pack_bytes(&t);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let images = (0..200)
        .map(|k| {
            let az: f64 = rng.random_range(0.0..360.0);
            let img = cls[k % 5].image(az, 0.6, &mut rng);
            (img, ((az + rng.random_range(-4.0..4.0)) * 1000.0) as i64)
        })
        .collect();
    (pack, images)
}

fn algo(s: &str) -> Algorithm {
    match s {
        "qmse" => Algorithm::Qmse,
        "mpm" => Algorithm::Mpm,
        _ => {
            eprintln!("algorithm must be qmse or mpm");
            std::process::exit(2)
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("prepare") => {
            let dir = std::path::PathBuf::from(&args[1]);
            std::fs::create_dir_all(&dir).unwrap();
            let (pack, images) = data();
            std::fs::write(dir.join("bench.atrpack"), &pack).unwrap();
            let mut raw = Vec::new();
            for (img, pose) in &images {
                raw.extend_from_slice(&pose.to_le_bytes());
                raw.extend(img.iter().flat_map(|v| v.to_le_bytes()));
            }
            std::fs::write(dir.join("bench.images"), raw).unwrap();
        }
        Some("count") => {
            let dir = std::path::PathBuf::from(&args[1]);
            let (algorithm, max_shift, k): (Algorithm, u8, usize) =
                (algo(&args[2]), args[3].parse().unwrap(), args[4].parse().unwrap());
            let pack = std::fs::read(dir.join("bench.atrpack")).unwrap();
            let raw = std::fs::read(dir.join("bench.images")).unwrap();
            let view = Pack::from_bytes(&pack).unwrap();
            let mut scratch = Box::new(Scratch::<N>::new());
            let rec = 8 + 2 * N;
            let mut img = vec![0u16; N];
            let mut sum = 0i64;
            for r in raw.chunks_exact(rec).cycle().take(k) {
                let pose = i64::from_le_bytes(r[..8].try_into().unwrap());
                for (p, b) in img.iter_mut().zip(r[8..].chunks_exact(2)) {
                    *p = u16::from_le_bytes([b[0], b[1]]);
                }
                let d = classify(
                    &view,
                    &img,
                    Pose::from_millidegrees(pose),
                    &Options { algorithm, max_shift },
                    &mut scratch,
                )
                .unwrap();
                sum += i64::from(d.class);
            }
            println!("{sum}");
        }
        Some("--json") => timing(true),
        None => timing(false),
        Some(other) => {
            eprintln!("unknown argument {other:?} (expected prepare, count or --json)");
            std::process::exit(2)
        }
    }
}

/// Registration search radii measured, for both algorithms.
const SHIFTS: [u8; 4] = [0, 1, 2, 3];

fn timing(json: bool) {
    let (pack, images) = data();
    let view = Pack::from_bytes(&pack).unwrap();
    let mut scratch = Box::new(Scratch::<N>::new());
    let h = view.header();
    if !json {
        println!(
            "pack: 5 classes x 36 bins x nQ 4, QMSE + MPM: {} bytes ({:.3} MiB)",
            pack.len(),
            pack.len() as f64 / 1048576.0
        );
        println!(
            "palette: {} rows, {}-byte indices, MPM Q{}.{}",
            h.palette_rows,
            h.index_width,
            15 - h.mpm_frac_bits,
            h.mpm_frac_bits
        );
        println!("scratch: {} bytes (Scratch<{N}>)", Scratch::<N>::bytes());
        println!(
            "{:<6} {:>3} {:>14} {:>10} {:>10} {:>9}",
            "algo", "s", "classif./s", "min", "max", "vs s=0"
        );
    }
    // The 8 configurations are timed round-robin, 5 passes, so that a load change
    // on a shared machine hits them alike; a ratio is the median over the passes
    // of (rate at s) / (rate at s = 0 in the same pass).
    let configs: Vec<(Algorithm, u8)> = [Algorithm::Mpm, Algorithm::Qmse]
        .into_iter()
        .flat_map(|a| SHIFTS.map(|s| (a, s)))
        .collect();
    let mut rates = vec![Vec::new(); configs.len()];
    for _ in 0..5 {
        for (&(algorithm, max_shift), r) in configs.iter().zip(&mut rates) {
            let opts = Options { algorithm, max_shift };
            let start = Instant::now();
            let mut n = 0usize;
            while start.elapsed().as_secs_f64() < 0.4 {
                for (img, pose) in &images {
                    let d = classify(
                        &view,
                        black_box(img),
                        Pose::from_millidegrees(*pose),
                        &opts,
                        &mut scratch,
                    )
                    .unwrap();
                    black_box(d);
                    n += 1;
                }
            }
            r.push(n as f64 / start.elapsed().as_secs_f64());
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    // (algorithm, s, median rate, median ratio to s = 0)
    let mut medians: Vec<(Algorithm, u8, f64, f64)> = Vec::new();
    for (k, &(algorithm, max_shift)) in configs.iter().enumerate() {
        let base = configs.iter().position(|c| *c == (algorithm, 0)).unwrap();
        let ratio = median(rates[k].iter().zip(&rates[base]).map(|(r, b)| r / b).collect());
        let mut sorted = rates[k].clone();
        sorted.sort_by(f64::total_cmp);
        medians.push((algorithm, max_shift, sorted[2], ratio));
        if !json {
            println!(
                "{:<6} {:>3} {:>14.0} {:>10.0} {:>10.0} {:>8.3}x",
                algorithm.to_string(),
                max_shift,
                sorted[2],
                sorted[0],
                sorted[4],
                ratio
            );
        }
    }
    if json {
        // {"mpm": {"s0": rate, ..., "ratio_s1": r, ...}, "qmse": {...}}: median rates in
        // classifications/s and median same-pass ratios to s = 0.
        let mut out = String::from("{");
        for (k, algorithm) in [Algorithm::Mpm, Algorithm::Qmse].into_iter().enumerate() {
            let find = |s: u8| medians.iter().find(|m| m.0 == algorithm && m.1 == s);
            let rate = |s: u8| find(s).map_or(0.0, |m| m.2);
            let ratio = |s: u8| find(s).map_or(0.0, |m| m.3);
            if k > 0 {
                out.push_str(", ");
            }
            out.push_str(&format!("\"{algorithm}\": {{"));
            let mut fields: Vec<String> = SHIFTS.iter().map(|&s| format!("\"s{s}\": {:.0}", rate(s))).collect();
            fields.extend(
                SHIFTS
                    .iter()
                    .skip(1)
                    .map(|&s| format!("\"ratio_s{s}\": {:.4}", ratio(s))),
            );
            out.push_str(&fields.join(", "));
            out.push('}');
        }
        out.push('}');
        println!("{out}");
    }
}
