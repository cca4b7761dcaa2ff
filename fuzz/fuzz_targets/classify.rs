//! `classify` never panics and always declares a class of the pack.
//!
//! Input layout: byte 0 = mode (bit 0: mutate the pack; bit 1: Mpm, else Qmse;
//! bit 2: pass the image with its raw length, else repeat it to the pack's pixel
//! count; bit 3: the small golden pack `nq8_15x15` (2-byte MPM indices), else the
//! probe's pack), byte 1 = shift radius (mod 5: 4 tests the error path), bytes 2..10 =
//! pose in millidegrees (i64 LE, any value: wrap-around), then with the mutate bit
//! a byte `n` and `n` patches of (u32 LE offset, u8 xor) applied to a copy of the
//! embedded pack, which is then re-sealed (CRC rewritten) and re-validated;
//! the rest is the image, `u16` LE.
#![no_main]

use atr_core::pack::MAX_PIXELS;
use atr_core::{Algorithm, ClassifyError, Options, Pack, PackView, Pose, Scratch, classify};
use atr_model::pack_write::reseal;
use libfuzzer_sys::fuzz_target;
use std::sync::{Mutex, OnceLock};

/// The packs bits 3-4 of the mode byte choose from: two generated small ones, the
/// golden `nq8_15x15` (15 x 15, nQ = 8, 6 bins, 2 classes, 2-byte MPM indices) and
/// the probe's (51 x 51, 3 classes).
static PACKS: [&[u8]; 4] = [
    include_bytes!("../packs/tiny.atrpack"),
    include_bytes!("../packs/wide.atrpack"),
    include_bytes!("../../tests/golden/nq8_15x15.atrpack"),
    include_bytes!("../../probe/data/probe.atrpack"),
];
/// The embedded packs, validated on first use.
static VALID: OnceLock<[PackView<'static>; 4]> = OnceLock::new();
/// Scratch for the largest geometry a (mutated) pack may declare.
static SCRATCH: Mutex<Scratch<MAX_PIXELS>> = Mutex::new(Scratch::new());

fn take<'a>(data: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
    let (head, tail) = data.split_at_checked(n)?;
    *data = tail;
    Some(head)
}

fuzz_target!(|input: &[u8]| {
    let mut data = input;
    let Some(&[mode, shift]) = take(&mut data, 2) else {
        return;
    };
    let Some(pose) = take(&mut data, 8) else { return };
    let pose = i64::from_le_bytes(pose.try_into().unwrap_or([0; 8]));
    let which = usize::from(mode >> 3) % PACKS.len();
    let base = PACKS[which];
    let mutated: Vec<u8>;
    let pack = if mode & 1 != 0 {
        let Some(&[n]) = take(&mut data, 1) else { return };
        let mut copy = base.to_vec();
        for _ in 0..n {
            let Some(p) = take(&mut data, 5) else { break };
            let at = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize % copy.len();
            copy[at] ^= p[4];
        }
        reseal(&mut copy);
        mutated = copy;
        let Ok(pack) = Pack::from_bytes(&mutated) else { return };
        pack
    } else {
        // The embedded packs are validated once (pack_from_bytes fuzzes validation).
        VALID.get_or_init(|| PACKS.map(|b| Pack::from_bytes(b).expect("embedded pack is valid")))[which].clone()
    };
    let raw: Vec<u16> = data.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
    let image: Vec<u16> = if mode & 4 != 0 || raw.is_empty() {
        raw
    } else {
        raw.iter().copied().cycle().take(pack.pixels()).collect()
    };
    let algorithm = if mode & 2 != 0 { Algorithm::Mpm } else { Algorithm::Qmse };
    let opts = Options {
        algorithm,
        max_shift: shift % 5,
    };
    let mut scratch = SCRATCH.lock().unwrap_or_else(|e| e.into_inner());
    match classify(&pack, &image, Pose::from_millidegrees(pose), &opts, &mut scratch) {
        Ok(d) => {
            assert!(usize::from(d.class) < pack.n_classes().max(1));
            assert!(usize::from(d.bin) < pack.n_bins().max(1));
            assert_eq!(d.scores().len(), pack.n_classes().min(atr_core::MAX_CLASSES));
        }
        Err(ClassifyError::ImageSize { .. } | ClassifyError::ShiftTooLarge { .. }) => {}
        Err(ClassifyError::AlgorithmNotInPack { .. }) => {}
        Err(e) => panic!("unexpected error {e}"),
    }
});
