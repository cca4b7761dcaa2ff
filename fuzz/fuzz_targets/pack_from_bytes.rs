//! `Pack::from_bytes` and `Pack::take_from_bytes` on arbitrary bytes: they must
//! never panic. Random bytes rarely carry a valid CRC, so each input is also tried
//! re-sealed (CRC rewritten over the length its preamble declares): that reaches
//! the header and table validation. Whatever validates is then classified (an
//! all-zero image without shifts and a ramp image with shift radius 1, with each
//! algorithm) to touch every table.
#![no_main]

use atr_core::pack::{MAX_PIXELS, PREAMBLE_LEN};
use atr_core::{Algorithm, Options, Pack, PackView, Pose, Scratch, classify};
use atr_model::pack_write::reseal;
use libfuzzer_sys::fuzz_target;
use std::sync::Mutex;

/// Scratch for the largest geometry a pack may declare (a static: 320 KiB).
static SCRATCH: Mutex<Scratch<MAX_PIXELS>> = Mutex::new(Scratch::new());

/// Classifies two images with every algorithm the pack holds.
fn exercise(p: &PackView<'_>) {
    let _ = (p.rows(), p.cols(), p.n_levels(), p.n_bins(), p.header());
    for c in 0..=p.n_classes() {
        let _ = p.class_name(c);
    }
    let mut scratch = SCRATCH.lock().unwrap_or_else(|e| e.into_inner());
    let zero = vec![0u16; p.pixels()];
    let ramp: Vec<u16> = (0..p.pixels()).map(|i| (i as u16).wrapping_mul(977)).collect();
    for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
        for (image, max_shift) in [(&zero, 0), (&ramp, 1)] {
            let opts = Options { algorithm, max_shift };
            if let Ok(d) = classify(p, image, Pose::from_millidegrees(200_000), &opts, &mut scratch) {
                assert!(usize::from(d.class) < p.n_classes().max(1));
                assert!(usize::from(d.bin) < p.n_bins().max(1));
            }
        }
    }
}

fn check(data: &[u8]) {
    if let Ok(p) = Pack::from_bytes(data) {
        exercise(&p);
    }
    if let Ok((p, rest)) = Pack::take_from_bytes(data) {
        assert_eq!(p.as_bytes().len() + rest.len(), data.len());
        exercise(&p);
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    // Re-seal over the declared length, if the input has that many bytes.
    let declared = data
        .get(6..10)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .unwrap_or(0);
    if declared >= PREAMBLE_LEN + 4 && declared <= data.len() {
        let mut sealed = data.to_vec();
        reseal(&mut sealed[..declared]);
        check(&sealed);
    }
});
