//! Speckle: an independent circular complex Gaussian `A ~ CN(0, 1)` per scatterer and
//! per look (`DESIGN.md` section 5).
//!
//! Streams come from ChaCha8 (portable, specified output): look `k` of an image with
//! seed `s` reads `ChaCha8Rng::seed_from_u64(s)` on stream `k`, so every look is an
//! independent, reproducible unit whatever order or thread it runs on. `A` is drawn
//! by Box-Muller in polar form, `A = sqrt(-ln u1) exp(j 2 pi u2)`: `|A|^2` is exactly
//! Exp(1), so every pixel of a single look has exponential intensity (contrast 1)
//! however few scatterers share a cell.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::{Complex, Complex32};

/// The random stream of speckle look `look` of an image seeded `seed`.
pub fn look_rng(seed: u64, look: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(look);
    rng
}

/// Fills `out` with independent `CN(0, 1)` samples from `rng`.
pub fn fill_cn01(rng: &mut ChaCha8Rng, out: &mut [Complex32]) {
    for a in out.iter_mut() {
        let x = rng.next_u64();
        // 32 bits each: u1 in (0, 1] (never 0, so ln is finite), u2 in [0, 1).
        let u1 = ((x >> 32) as f64 + 1.0) * (1.0 / 4_294_967_296.0);
        let u2 = (x & 0xffff_ffff) as f64 * (1.0 / 4_294_967_296.0);
        let rad = (-u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        *a = Complex::new((rad * c) as f32, (rad * s) as f32);
    }
}

/// A seed for image `index` of a family seeded `base` (SplitMix64 of both): callers
/// that make many images (one per look, per target, per repeat) give each its own
/// speckle without seeds that differ by one sharing structure.
pub fn derive_seed(base: u64, index: u64) -> u64 {
    let mut z = base ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cn01_moments() {
        let mut rng = look_rng(7, 3);
        let mut v = vec![Complex::new(0.0f32, 0.0); 200_000];
        fill_cn01(&mut rng, &mut v);
        let n = v.len() as f64;
        let m1 = v
            .iter()
            .map(|a| Complex::new(a.re as f64, a.im as f64))
            .sum::<Complex<f64>>()
            / n;
        let p: Vec<f64> = v.iter().map(|a| a.norm_sqr() as f64).collect();
        let mean = p.iter().sum::<f64>() / n;
        let var = p.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let pseudo = v
            .iter()
            .map(|a| a * a)
            .map(|a| Complex::new(a.re as f64, a.im as f64))
            .sum::<Complex<f64>>()
            / n;
        assert!(m1.norm() < 0.01, "mean {m1}");
        assert!((mean - 1.0).abs() < 0.01, "E|A|^2 {mean}");
        assert!((var.sqrt() / mean - 1.0).abs() < 0.02, "intensity contrast");
        assert!(pseudo.norm() < 0.01, "not circular: E[A^2] = {pseudo}");
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let draw = |s, k| {
            let mut v = vec![Complex::new(0.0f32, 0.0); 4];
            fill_cn01(&mut look_rng(s, k), &mut v);
            v
        };
        assert_eq!(draw(1, 0), draw(1, 0));
        assert_ne!(draw(1, 0), draw(1, 1));
        assert_ne!(draw(1, 0), draw(2, 0));
        assert_ne!(derive_seed(5, 0), derive_seed(5, 1));
    }
}
