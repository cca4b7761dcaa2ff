//! Golden IG and SAL images of one built-in target at two looks, as `.npy` files
//! with their SHA-256 (`tests/golden/images.sha256`): a change to the mesh
//! generator, the ray caster, the IG formula, the speckle RNG or the image former
//! shows up here as a failing test.
//!
//! Regenerate after a deliberate change with
//! `SALATR_BLESS=1 cargo test -p salatr-tests --test golden_images`, then review
//! before committing: `git diff --stat tests/golden/` names the images that moved,
//! and `host-gen ig|sal ... --png` (or the `.npy` files in NumPy) shows how. A
//! change that only moves the last bits of a few pixels is numerical noise in a
//! refactor; a change in where the target lies or how bright it is means the physics
//! changed and needs a reason in the commit message.

use std::fmt::Write as _;
use std::path::PathBuf;

use host_gen::geometry::Look;
use host_gen::ig::IgParams;
use host_gen::io::npy::{self, Dtype};
use host_gen::sim::{Mode, SalParams};
use host_gen::source::{ImageSource, TargetModel};
use sha2::{Digest, Sha256};

fn golden() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden")
}

fn images() -> Vec<(String, Vec<u8>)> {
    let t = TargetModel::new("avalon", &host_gen::targets::builtin("avalon").unwrap());
    let sal = ImageSource::Simulated(SalParams {
        sa: 4,
        ..SalParams::for_mode(Mode::Sal)
    });
    let mut out = Vec::new();
    for az in [30.0, 212.0] {
        let look = Look::new(az, 17.0);
        let ig = t.image(&ImageSource::Ig(IgParams::default()), look, 0).unwrap();
        out.push((format!("avalon_ig_az{az:.0}.npy"), npy::to_bytes(&ig, Dtype::F64)));
        let s = t.image(&sal, look, 7).unwrap();
        out.push((
            format!("avalon_sal_sa4_seed7_az{az:.0}.npy"),
            npy::to_bytes(&s, Dtype::F64),
        ));
    }
    out
}

#[test]
fn ig_and_sal_images_match_their_golden_sha256() {
    let imgs = images();
    let mut manifest = String::new();
    for (name, bytes) in &imgs {
        let digest = Sha256::digest(bytes);
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        let _ = writeln!(manifest, "{hex}  {name}");
    }
    let path = golden().join("images.sha256");
    if std::env::var_os("SALATR_BLESS").is_some() {
        for (name, bytes) in &imgs {
            std::fs::write(golden().join(name), bytes).unwrap();
        }
        std::fs::write(&path, &manifest).unwrap();
        return;
    }
    let want =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e} (SALATR_BLESS=1 writes it)", path.display()));
    if manifest != want {
        let moved: Vec<&str> = manifest
            .lines()
            .zip(want.lines())
            .filter(|(a, b)| a != b)
            .filter_map(|(a, _)| a.split_whitespace().nth(1))
            .collect();
        panic!(
            "an IG or SAL image changed ({}): see this file's doc comment before blessing. \
             The images' last bits still depend on a few libm sines and cosines, whose \
             code glibc picks for the CPU (the look's own angles, and the SAL phases \
             libm is asked for where the inline kernels cannot vouch for its f32; IG \
             point-spread rows no longer call it): the digests came from x86-64 CPUs \
             with FMA (__sin_fma, __sincos_fma); this CPU {}",
            moved.join(", "),
            fma_note()
        );
    }
    // The committed .npy files are the images the digests describe.
    for (name, bytes) in &imgs {
        assert_eq!(&std::fs::read(golden().join(name)).unwrap(), bytes, "{name}");
    }
}

/// Whether this CPU has FMA, for the golden images' failure message.
fn fma_note() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("fma") {
            "has FMA too"
        } else {
            "lacks FMA, so glibc takes other code paths: expect the digests to differ"
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        "is not x86-64: expect the digests to differ"
    }
}

/// FFT determinism (`host_gen::sim`, "FFT determinism"): the golden path plans its
/// FFTs with rustfft's scalar planner, so the golden SAL images are the same bits on
/// every CPU. This forms them with each planner this CPU has: the default
/// (`TargetModel::image`, what the hashes above check) must be the scalar planner's
/// bits; a SIMD planner may differ (it does on AVX machines, which is why the
/// default is fixed), and how many pixels differ is printed.
#[test]
fn golden_sal_images_use_the_scalar_fft_planner() {
    use host_gen::sim::pfa::FftKind;
    let t = TargetModel::new("avalon", &host_gen::targets::builtin("avalon").unwrap());
    let p = SalParams {
        sa: 4,
        ..SalParams::for_mode(Mode::Sal)
    };
    let bits = |img: &host_gen::image::Image| img.data.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for az in [30.0, 212.0] {
        let look = Look::new(az, 17.0);
        let golden_path = t.image(&ImageSource::Simulated(p.clone()), look, 7).unwrap();
        let prepared = t.simulator().prepare(look, &p).unwrap();
        let scalar = prepared.clone().with_fft(FftKind::Scalar).unwrap().image(p.sa, 7);
        assert_eq!(
            bits(&golden_path),
            bits(&scalar),
            "az {az}: the golden path is not the scalar planner's"
        );
        for kind in [FftKind::Auto, FftKind::Sse, FftKind::Avx] {
            if let Some(pl) = prepared.clone().with_fft(kind) {
                let img = pl.image(p.sa, 7);
                let differ = bits(&img).iter().zip(bits(&scalar)).filter(|(a, b)| **a != *b).count();
                eprintln!(
                    "az {az}: {kind:?} planner differs from scalar in {differ} of {} pixels",
                    img.data.len()
                );
            }
        }
    }
}
