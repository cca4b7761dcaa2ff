//! Runs one classification of an image at a given pose, or at the core's own
//! estimate, for instruction counts under callgrind:
//!
//! ```text
//! host-gen sal --target camry --az 38 --el 15 --sa 20 --out /tmp/c.npy
//! cargo build --release -p atr-core --example auto_cost
//! valgrind --tool=callgrind --toggle-collect='*classify_auto*' \
//!     target/release/examples/auto_cost PACK.atrpack /tmp/c.npy auto
//! ```
//!
//! The third argument is `auto` (`classify_auto`, default refinement), `axis`
//! (`estimate_axis` alone) or a pose in millidegrees (`classify`). The image is a
//! little-endian f32 `.npy` (what `host-gen sal` writes), converted to `u16` with
//! peak gain as `host_gen::sensor` does. Prints the decision.

use atr_core::pose_estimate::COL_SCALE_E3;
use atr_core::{Algorithm, AutoOptions, Options, Pack, Pose, Scratch, classify, classify_auto, estimate_axis};

/// Reads a little-endian f32 `.npy` (format 1.0 or 2.0) as its flat data.
fn read_npy_f32(path: &str) -> Vec<f32> {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(b.starts_with(b"\x93NUMPY"), "{path}: not a .npy file");
    let (len, start) = match b[6] {
        1 => (usize::from(u16::from_le_bytes([b[8], b[9]])), 10),
        _ => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
    };
    let header = String::from_utf8_lossy(&b[start..start + len]);
    assert!(
        header.contains("'<f4'"),
        "{path}: expected little-endian f32, header {header}"
    );
    b[start + len..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert!(args.len() == 4, "usage: auto_cost PACK IMAGE.npy auto|axis|POSE_MDEG");
    let bytes = std::fs::read(&args[1]).unwrap_or_else(|e| panic!("{}: {e}", args[1]));
    let pack = Pack::from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", args[1]));
    let data = read_npy_f32(&args[2]);
    let max = data.iter().copied().fold(0f32, f32::max);
    let image: Vec<u16> = data
        .iter()
        .map(|&a| {
            if max > 0.0 {
                (65535.0 * f64::from(a) / f64::from(max)).round() as u16
            } else {
                0
            }
        })
        .collect();
    let mut scratch = Box::new(Scratch::<{ 51 * 51 }>::new());
    let opts = Options {
        algorithm: Algorithm::Qmse,
        max_shift: 0,
    };
    let h = pack.header();
    match args[3].as_str() {
        "auto" => {
            let a = classify_auto(&pack, &image, &opts, &AutoOptions::DEFAULT, &mut scratch).expect("classify");
            println!(
                "auto: class {} pose {} mdeg axis {:?}",
                a.decision.class,
                a.pose.millidegrees(),
                a.axis
            );
        }
        "axis" => {
            let axis = estimate_axis(&image, pack.rows(), pack.cols(), h.n_levels, h.floor_q32, COL_SCALE_E3);
            println!("axis: {axis:?}");
        }
        p => {
            let mdeg: i64 = p.parse().expect("pose in millidegrees");
            let d = classify(&pack, &image, Pose::from_millidegrees(mdeg), &opts, &mut scratch).expect("classify");
            println!("given: class {} bin {}", d.class, d.bin);
        }
    }
}
