//! Bad packs: every malformation is a distinct `PackError`, and no byte string or
//! image makes `Pack::from_bytes` or classification panic.

mod common;

use atr_core::pack::{ALGO_MPM, ALGO_QMSE, CRC_LEN, Header, Table};
use atr_core::{Algorithm, FORMAT_VERSION, Options, Pack, PackError, Pose, Scratch, classify};
use atr_model::pack_write::{assemble, blobs_of, reseal};
use atr_model::train::FrontEnd;
use common::*;
use proptest::prelude::*;
use std::sync::OnceLock;

/// A small valid pack: 3 classes, 9 x 7 images, nQ 4, 90-degree bins.
fn small_pack() -> &'static [u8] {
    static P: OnceLock<Vec<u8>> = OnceLock::new();
    P.get_or_init(|| pack_bytes(&small_templates()))
}

/// The templates of [`small_pack`].
fn small_templates() -> atr_model::templates::Templates {
    {
        let mut cfg = config(3, 4, 90.0);
        cfg.rows = 9;
        cfg.cols = 7;
        let mut t = atr_model::train::Trainer::new(cfg, FrontEnd::Fixed).unwrap();
        for class in 0..3usize {
            for az in (0..360).step_by(30) {
                let img: Vec<u16> = (0..63).map(|p| ((p * (class + 1) * 37 + az) % 500) as u16).collect();
                t.add(class, az as f64, &img).unwrap();
            }
        }
        t.finish().unwrap()
    }
}

fn header_of(bytes: &[u8]) -> Header<'_> {
    Pack::from_bytes(bytes).unwrap().header().clone()
}

/// Re-assembles a pack with a modified header and the original blobs.
fn rebuild(bytes: &[u8], f: impl FnOnce(&mut Header<'_>)) -> Vec<u8> {
    let v = Pack::from_bytes(bytes).unwrap();
    let h = v.header().clone();
    let blobs = blobs_of(bytes, &h);
    let mut h2 = h.clone();
    f(&mut h2);
    assemble(h2, &blobs).unwrap()
}

#[test]
fn valid_pack_round_trips() {
    let b = small_pack();
    let v = Pack::from_bytes(b).unwrap();
    assert_eq!(
        (v.rows(), v.cols(), v.n_classes(), v.n_levels(), v.n_bins()),
        (9, 7, 3, 4, 4)
    );
    assert_eq!(v.class_name(1), Some("class1"));
    assert!(v.has_qmse() && v.has_mpm());
    assert_eq!(v.as_bytes().len(), b.len());
    // Rebuilding with an unchanged header reproduces the bytes exactly.
    assert_eq!(rebuild(b, |_| {}), b);
}

#[test]
fn truncated() {
    let b = small_pack();
    for cut in [0, 3, 13, 17, b.len() / 2, b.len() - 1] {
        let e = Pack::from_bytes(&b[..cut]).unwrap_err();
        assert!(matches!(e, PackError::Truncated { .. }), "cut {cut}: {e:?}");
    }
}

#[test]
fn every_flipped_bit_is_rejected() {
    let b = small_pack().to_vec();
    for i in 0..b.len() * 8 {
        let mut m = b.clone();
        m[i / 8] ^= 1 << (i % 8);
        let e = Pack::from_bytes(&m);
        assert!(e.is_err(), "bit {i} flipped was accepted");
    }
    // A flip past the preamble is a CRC error specifically.
    let mut m = b.clone();
    let at = b.len() / 2;
    m[at] ^= 0x10;
    assert!(matches!(Pack::from_bytes(&m).unwrap_err(), PackError::BadCrc { .. }));
}

#[test]
fn wrong_magic() {
    let mut m = small_pack().to_vec();
    m[0] = b'X';
    reseal(&mut m);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadMagic);
}

#[test]
fn newer_version() {
    let mut m = small_pack().to_vec();
    m[4..6].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    reseal(&mut m);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::UnsupportedVersion {
            found: FORMAT_VERSION + 1,
            supported: FORMAT_VERSION
        }
    );
}

#[test]
fn trailing_bytes_and_take_from_bytes() {
    let mut m = small_pack().to_vec();
    m.extend_from_slice(&[0xff; 5]);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::TrailingBytes { .. }
    ));
    let (v, rest) = Pack::take_from_bytes(&m).unwrap();
    assert_eq!((v.n_classes(), rest.len()), (3, 5));
}

#[test]
fn older_version_is_refused_with_a_rebuild_hint() {
    let mut m = small_pack().to_vec();
    m[4..6].copy_from_slice(&1u16.to_le_bytes());
    reseal(&mut m);
    let e = Pack::from_bytes(&m).unwrap_err();
    assert_eq!(e, PackError::UnsupportedVersion { found: 1, supported: 2 });
    assert_eq!(
        e.to_string(),
        "pack format version 1, this build reads version 2; rebuild it with host-gen pack"
    );
}

#[test]
fn inconsistent_dimensions() {
    let b = small_pack();
    // 10 x 7 pixels need 3 mask words per template, 9 x 7 need 2.
    let m = rebuild(b, |h| h.rows = 10);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobLength { table: Table::Mask, .. }
    ));
    let m = rebuild(b, |h| h.algorithms = ALGO_MPM);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobLength {
            table: Table::QmsePalette,
            expected: 0,
            ..
        }
    ));
    let m = rebuild(b, |h| h.algorithms = ALGO_QMSE);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobLength {
            table: Table::MpmPalette,
            expected: 0,
            ..
        }
    ));
    let m = rebuild(b, |h| h.index_width = 2);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobLength {
            table: Table::FgIndex,
            ..
        }
    ));
    let m = rebuild(b, |h| h.palette_rows += 1);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobLength {
            table: Table::QmsePalette,
            ..
        }
    ));
    let m = rebuild(b, |h| h.n_bins = 5);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BinCountMismatch { expected: 4, found: 5 }
    );
    let m = rebuild(b, |h| h.cols = 0);
    assert!(matches!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadGeometry { rows: 9, cols: 0 }
    ));
}

#[test]
fn class_count_zero_and_other_header_errors() {
    let b = small_pack();
    let m = rebuild(b, |h| h.class_names.clear());
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::NoClasses);
    let m = rebuild(b, |h| h.class_names[1] = "");
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::EmptyClassName { class: 1 }
    );
    let m = rebuild(b, |h| h.n_levels = 17);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadLevels { n_levels: 17 });
    let m = rebuild(b, |h| h.bin_mdeg = 0);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadBinSize { bin_mdeg: 0 });
    let m = rebuild(b, |h| h.algorithms = 0);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadAlgorithms { flags: 0 });
    let m = rebuild(b, |h| h.algorithms = ALGO_QMSE | ALGO_MPM | 4);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadAlgorithms { flags: 7 });
    let m = rebuild(b, |h| h.floor_q32 = (1 << 32) + 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadFloor);
    let m = rebuild(b, |h| h.index_width = 3);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadQFormat { table: Table::FgIndex }
    );
    let m = rebuild(b, |h| h.palette_rows = 0);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadQFormat { table: Table::FgIndex }
    );
    let m = rebuild(b, |h| h.qmse_frac_bits = 12);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadQFormat {
            table: Table::QmsePalette
        }
    );
    let m = rebuild(b, |h| h.mpm_frac_bits = 16);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadQFormat {
            table: Table::MpmPalette
        }
    );
}

/// `b` with `f` applied to a copy and the CRC rewritten.
fn patched(b: &[u8], f: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut m = b.to_vec();
    f(&mut m);
    reseal(&mut m);
    m
}

#[test]
fn blob_out_of_bounds_and_bad_entries() {
    let b = small_pack();
    let h = header_of(b);
    let v = Pack::from_bytes(b).unwrap();
    assert!(h.palette_rows > 3 && h.palette_rows < 255 && h.index_width == 1);
    assert!(v.foreground_pixels(0, 0) > 5, "the test needs foreground pixels");
    // Point the mask blob into the header.
    let m = patched(b, |m| {
        let pos = find_fixint(m, h.mask.offset).unwrap();
        m[pos..pos + 4].copy_from_slice(&10u32.to_le_bytes());
    });
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BlobOutOfBounds { table: Table::Mask }
    );
    let entry = |table, index| PackError::BadTableEntry { table, index };
    let at = |blob: atr_core::pack::Blob, k: usize| blob.offset as usize + k;
    // 63 pixels: bit 31 of word 1 lies past the last pixel.
    let m = patched(b, |m| m[at(h.mask, 7)] |= 0x80);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::Mask, 1));
    // A rank entry that does not count the bits before it.
    let m = patched(b, |m| m[at(h.rank, 2)] ^= 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::Rank, 1));
    // A start that is not the running count.
    let m = patched(b, |m| m[at(h.fg_start, 4)] ^= 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::FgStart, 1));
    let m = patched(b, |m| m[at(h.fg_start, 0)] = 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::FgStart, 0));
    // A background row past the palette.
    let m = patched(b, |m| {
        m[at(h.background, 2)..at(h.background, 4)].copy_from_slice(&300u16.to_le_bytes())
    });
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::Background, 1));
    // A foreground row past the palette.
    let m = patched(b, |m| m[at(h.fg_index, 5)] = 255);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::FgIndex, 5));
    // A QMSE mean of 0 (below level 1).
    let m = patched(b, |m| {
        m[at(h.qmse_palette, 6)..at(h.qmse_palette, 8)].copy_from_slice(&0u16.to_le_bytes())
    });
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::QmsePalette, 3));
    // Base scores that are not the sums.
    let m = patched(b, |m| m[at(h.qmse_base, 8)] ^= 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::QmseBase, 1));
    let m = patched(b, |m| m[at(h.mpm_base, 8)] ^= 1);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), entry(Table::MpmBase, 2));
    // A bad CRC names both values.
    let mut m = b.to_vec();
    let n = m.len();
    m[n - CRC_LEN] ^= 1;
    assert!(Pack::from_bytes(&m).unwrap_err().to_string().contains("corrupted"));
}

#[test]
fn provenance_must_be_utf8() {
    let b = small_pack();
    let v = Pack::from_bytes(b).unwrap();
    assert_eq!(v.provenance(), "");
    let mut meta = atr_model::pack_write::PackMeta {
        provenance: "{\"tool\":\"test\",\"é\":1}".into(),
        ..meta()
    };
    let with = atr_model::pack_write::write_pack(&small_templates(), &meta).unwrap().0;
    let v = Pack::from_bytes(&with).unwrap();
    assert_eq!(v.provenance(), meta.provenance);
    let h = v.header().clone();
    let m = patched(&with, |m| m[h.provenance.offset as usize + 1] = 0xff);
    assert_eq!(
        Pack::from_bytes(&m).unwrap_err(),
        PackError::BadProvenance { valid_up_to: 1 }
    );
    meta.provenance.clear();
    assert_eq!(
        atr_model::pack_write::write_pack(&small_templates(), &meta).unwrap().0,
        b
    );
}

fn find_fixint(hay: &[u8], v: u32) -> Option<usize> {
    let needle = v.to_le_bytes();
    let h = u32::from_le_bytes(hay[10..14].try_into().unwrap()) as usize;
    (14..14 + h - 3).find(|&i| hay[i..i + 4] == needle)
}

#[test]
fn header_garbage_is_bad_header() {
    let b = small_pack();
    let mut m = b.to_vec();
    // Header length field pointing past the body.
    m[10..14].copy_from_slice(&(b.len() as u32).to_le_bytes());
    reseal(&mut m);
    assert_eq!(Pack::from_bytes(&m).unwrap_err(), PackError::BadHeader);
}

fn classify_any(bytes: &[u8], image: &[u16], pose: i64, shift: u8) {
    if let Ok(p) = Pack::from_bytes(bytes) {
        let mut s = Scratch::<63>::new();
        for algorithm in [Algorithm::Qmse, Algorithm::Mpm] {
            let _ = classify(
                &p,
                image,
                Pose::from_millidegrees(pose),
                &Options {
                    algorithm,
                    max_shift: shift,
                },
                &mut s,
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = Pack::from_bytes(&bytes);
        let _ = Pack::take_from_bytes(&bytes);
    }

    #[test]
    fn mutated_packs_never_panic(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8),
                                 cut in any::<usize>(), seal in any::<bool>(),
                                 image in proptest::collection::vec(any::<u16>(), 60..66),
                                 pose in any::<i64>(), shift in 0u8..5) {
        let mut m = small_pack().to_vec();
        for (at, x) in flips {
            let n = m.len();
            m[at % n] ^= x;
        }
        if seal { reseal(&mut m); }
        let cut = cut % (m.len() + 1);
        let m = if cut > m.len() - 8 { &m[..] } else { &m[..cut.max(m.len() - 8)] };
        classify_any(m, &image, pose, shift);
        // An intact pack with arbitrary images and poses.
        classify_any(small_pack(), &image, pose, shift);
    }
}
