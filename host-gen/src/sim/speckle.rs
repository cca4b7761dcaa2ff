//! Speckle: an independent circular complex Gaussian `A ~ CN(0, 1)` per scatterer and
//! per look (`DESIGN.md` section 5).
//!
//! Streams come from ChaCha8 (portable, specified output): look `k` of an image with
//! seed `s` reads `ChaCha8Rng::seed_from_u64(s)` on stream `k`, so every look is an
//! independent, reproducible unit whatever order or thread it runs on. `A` is drawn
//! by Box-Muller in polar form, `A = sqrt(-ln u1) exp(j 2 pi u2)`: `|A|^2` is exactly
//! Exp(1), so every pixel of a single look has exponential intensity (contrast 1)
//! however few scatterers share a cell.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::{Complex, Complex32};

use crate::num::{LN_NEAR_REL, SIN_COS_NEAR_REL, SIN_COS_NEAR_TINY, f32_within, f64_of_int, ln_near, sin_cos_near};

/// The random stream of speckle look `look` of an image seeded `seed`.
pub fn look_rng(seed: u64, look: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(look);
    rng
}

/// Fills `out` with independent `CN(0, 1)` samples from `rng`, one 64-bit draw each
/// ([`cn01_of`]). The draws go in blocks through a branch-free form of the same
/// arithmetic (`num::ln_near`, `num::sin_cos_near`) that keeps a sample only where
/// `num::f32_within` vouches for its bits; the rest (about one in ten million) take
/// [`cn01_of`] itself. The output is [`cn01_of`]'s, bit for bit.
pub fn fill_cn01(rng: &mut ChaCha8Rng, out: &mut [Complex32]) {
    crate::wide::wide(
        #[inline(always)]
        || fill_cn01_body(rng, out),
    );
}

/// [`fill_cn01`] of `n` samples into `out`, cleared first: the same samples (the
/// same draws, in the same blocks), appended, so a caller needs no zeroed buffer to
/// overwrite.
pub fn push_cn01(rng: &mut ChaCha8Rng, n: usize, out: &mut Vec<Complex32>) {
    out.clear();
    out.reserve(n);
    crate::wide::wide(
        #[inline(always)]
        || {
            let mut block = Block::default();
            for start in (0..n).step_by(BLOCK) {
                let len = (n - start).min(BLOCK);
                block.draw(rng, len);
                out.extend((0..len).map(|i| block.sample(i)));
            }
        },
    );
}

/// [`fill_cn01`]'s work, inlined into its wide dispatch ([`crate::wide`]).
#[inline(always)]
fn fill_cn01_body(rng: &mut ChaCha8Rng, out: &mut [Complex32]) {
    let mut block = Block::default();
    for chunk in out.chunks_mut(BLOCK) {
        block.draw(rng, chunk.len());
        for (i, a) in chunk.iter_mut().enumerate() {
            *a = block.sample(i);
        }
    }
}

/// Draws per block of [`fill_cn01`] and [`push_cn01`].
const BLOCK: usize = 64;

/// One block of draws and their branch-free samples ([`cn01_lanes`]).
struct Block {
    x: [u64; BLOCK],
    re: [f32; BLOCK],
    im: [f32; BLOCK],
    ok: [bool; BLOCK],
}

impl Default for Block {
    fn default() -> Self {
        Self {
            x: [0; BLOCK],
            re: [0.0; BLOCK],
            im: [0.0; BLOCK],
            ok: [false; BLOCK],
        }
    }
}

impl Block {
    /// The next `len` (at most [`BLOCK`]) draws of `rng` and their samples; entries
    /// past `len` are left from an earlier block and never read.
    ///
    /// The draws are taken as bytes (`Rng::fill`, the stream's 32-bit words in order,
    /// little-endian), without a call per draw: the same values as `len` calls of
    /// `next_u64`, which also reads the next two words, the first as the low half
    /// (across a refill of the buffer too).
    #[inline(always)]
    fn draw(&mut self, rng: &mut ChaCha8Rng, len: usize) {
        rng.fill(&mut self.x[..len]);
        cn01_lanes(&self.x, &mut self.re, &mut self.im, &mut self.ok);
    }

    /// Sample `i`: the branch-free value where it is vouched for, else [`cn01_of`]
    /// itself.
    #[inline(always)]
    fn sample(&self, i: usize) -> Complex32 {
        if self.ok[i] {
            Complex::new(self.re[i], self.im[i])
        } else {
            cn01_of(self.x[i])
        }
    }
}

/// The `CN(0, 1)` sample of one 64-bit draw `x` by Box-Muller in polar form: 32 bits
/// each for `u1` in (0, 1] (never 0, so ln is finite) and `u2` in [0, 1).
pub fn cn01_of(x: u64) -> Complex32 {
    let u1 = ((x >> 32) as f64 + 1.0) * (1.0 / 4_294_967_296.0);
    let u2 = (x & 0xffff_ffff) as f64 * (1.0 / 4_294_967_296.0);
    let rad = (-u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    Complex::new((rad * c) as f32, (rad * s) as f32)
}

/// [`cn01_of`] of each draw as `re[i]`, `im[i]`, with `ok[i]` whether both are
/// vouched for, without a branch. The gap to the library's values: `ln` within
/// [`LN_NEAR_REL`], so `rad` within half that plus its square root's rounding;
/// `sin`, `cos` within [`SIN_COS_NEAR_REL`] and [`SIN_COS_NEAR_TINY`]; the product's
/// rounding; twice their sum, and the rounding of `v +- tol`, is the tolerance.
#[inline(always)]
fn cn01_lanes(x: &[u64], re: &mut [f32], im: &mut [f32], ok: &mut [bool]) {
    const REL: f64 = 2.0 * (0.5 * LN_NEAR_REL + SIN_COS_NEAR_REL + 4.5e-16);
    // The 32-bit halves as f64, exactly, without a scalar conversion.
    let exact = |v: u64| f64_of_int(v as i64);
    let n = x.len().min(re.len()).min(im.len()).min(ok.len());
    let (x, re, im, ok) = (&x[..n], &mut re[..n], &mut im[..n], &mut ok[..n]);
    for i in 0..n {
        let u1 = (exact(x[i] >> 32) + 1.0) * (1.0 / 4_294_967_296.0);
        let u2 = exact(x[i] & 0xffff_ffff) * (1.0 / 4_294_967_296.0);
        let rad = (-ln_near(u1)).sqrt();
        let (s, c) = sin_cos_near::<false>(std::f64::consts::TAU * u2);
        let (vr, vi) = (rad * c, rad * s);
        let tiny = 2.0 * SIN_COS_NEAR_TINY * rad;
        let (fr, ok_r) = f32_within(vr, REL * vr.abs() + tiny);
        let (fi, ok_i) = f32_within(vi, REL * vi.abs() + tiny);
        (re[i], im[i], ok[i]) = (fr, fi, ok_r & ok_i);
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
    use rand::RngCore;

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

    /// `fill_cn01` gives `cn01_of` of each draw bit for bit, over blocks of every
    /// length and draws whose `u1` is 1 (radius 0), tiny, or whose `u2` puts the
    /// phase on a quadrant edge.
    #[test]
    fn blocks_give_the_library_bits() {
        let mut rng = look_rng(11, 5);
        let mut v = vec![Complex::new(0.0f32, 0.0); 2_000_003];
        fill_cn01(&mut rng, &mut v);
        let mut again = look_rng(11, 5);
        for (i, a) in v.iter().enumerate() {
            let b = cn01_of(again.next_u64());
            assert_eq!(
                (a.re.to_bits(), a.im.to_bits()),
                (b.re.to_bits(), b.im.to_bits()),
                "draw {i}"
            );
        }
        // `push_cn01` gives the same samples; draws taken as bytes are `next_u64`'s,
        // from an odd 32-bit word too (a pair then straddles a refill).
        for n in [0, 1, 63, 64, 65, 1000] {
            let mut want = vec![Complex::new(0.0f32, 0.0); n];
            fill_cn01(&mut look_rng(3, 9), &mut want);
            let mut got = vec![Complex::new(9.0f32, 9.0); 7];
            push_cn01(&mut look_rng(3, 9), n, &mut got);
            let bits = |v: &[Complex32]| v.iter().map(|a| (a.re.to_bits(), a.im.to_bits())).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{n} samples");
        }
        let (mut a, mut b) = (look_rng(2, 1), look_rng(2, 1));
        a.next_u32();
        b.next_u32();
        let mut x = vec![0u64; 300];
        a.fill(&mut x[..]);
        assert!(x.iter().all(|&x| x == b.next_u64()));
        let edges = [0u64, 1 << 30, 1 << 31, 3 << 30, 0xffff_ffff];
        let xs: Vec<u64> = [0u64, 1, 0xffff_fffe, 0xffff_ffff]
            .iter()
            .flat_map(|&hi| edges.iter().map(move |&lo| hi << 32 | lo))
            .collect();
        for len in [1, 5, 63, 64, 65] {
            let xs: Vec<u64> = xs.iter().cycle().take(len).copied().collect();
            let (mut re, mut im, mut ok) = (vec![0f32; len], vec![0f32; len], vec![false; len]);
            cn01_lanes(&xs, &mut re, &mut im, &mut ok);
            for (i, &x) in xs.iter().enumerate() {
                let b = cn01_of(x);
                if ok[i] {
                    assert_eq!(
                        (re[i].to_bits(), im[i].to_bits()),
                        (b.re.to_bits(), b.im.to_bits()),
                        "{x:#x}"
                    );
                }
            }
            // A radius of 0 is never vouched for (its signs of zero are the library's to give).
            assert!(xs.iter().zip(&ok).all(|(&x, &ok)| x >> 32 != 0xffff_ffff || !ok));
        }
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
