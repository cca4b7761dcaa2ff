//! Polar-format image formation without polar reformatting: for SAL the 3.75 urad
//! aperture makes the k-space samples a rectangle to 2e-5 of a sample, so the image is
//! a 2-D DFT of the phase history (`DESIGN.md` section 5):
//!
//! `image(p, q) = 1/(N_f N_m) sum_n sum_m S(n, m) exp(+j 2 pi (n - nc)(p - pc)/P_f)
//!                exp(-j 2 pi (m - mc)(q - qc)/P_m)`,
//!
//! an inverse DFT over frequency (a plain forward DFT would mirror range) and a
//! forward DFT over slow time. With `P = N` (the default) pixel `p` is centred on
//! `r = (p - pc) res`; zero padding (`P > N`) samples the same image more finely.
//! Because indices are centred, samples are rotated left by the centre index before
//! the FFT and the output right by the output centre after it; fftshift on both sides
//! is wrong for odd sizes.
//!
//! For SAR this plain transform loses 3-4 dB at the scene edge (the history is a polar
//! annulus sector, not a rectangle); SAR images come from [`crate::sim::backprojection`].

use std::sync::Arc;

use rustfft::num_complex::{Complex, Complex64};
use rustfft::{Fft, FftPlanner, FftPlannerAvx, FftPlannerScalar, FftPlannerSse};

use super::phase_history::PhaseHistory;

/// Which rustfft planner plans a [`Pfa`]'s transforms.
///
/// rustfft's default planner picks AVX, SSE or scalar code at run time from the CPU's
/// features, and the three round differently. [`FftKind::Scalar`] is what every image
/// uses (the same bits on every CPU); the others exist so that tests can compare the
/// planners bit for bit (see [`crate::sim`], "FFT determinism").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FftKind {
    /// `FftPlannerScalar`: plain Rust, the same code and bits on every CPU. The default.
    #[default]
    Scalar,
    /// `FftPlanner`: the fastest instruction set this CPU has (AVX, SSE or scalar).
    Auto,
    /// `FftPlannerSse` (SSE4.1); `None` from [`Pfa::padded_with`] without it.
    Sse,
    /// `FftPlannerAvx` (AVX and FMA); `None` from [`Pfa::padded_with`] without them.
    Avx,
}

/// Planned transforms for one history size and one output size.
pub struct Pfa {
    n_freq: usize,
    n_slow: usize,
    p_f: usize,
    p_m: usize,
    inv_f: Arc<dyn Fft<f64>>,
    fwd_m: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Pfa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pfa")
            .field("history", &(self.n_freq, self.n_slow))
            .field("image", &(self.p_f, self.p_m))
            .finish()
    }
}

impl Pfa {
    /// Transforms for an `n_freq x n_slow` history imaged on the same number of pixels.
    pub fn new(n_freq: usize, n_slow: usize) -> Self {
        Self::padded(n_freq, n_slow, n_freq, n_slow)
    }

    /// Transforms for an `n_freq x n_slow` history zero-padded to a `p_f x p_m` image
    /// (`p >= n`; pixel spacing `res n / p`), planned by the scalar planner
    /// ([`FftKind::Scalar`]: the same bits on every CPU).
    pub fn padded(n_freq: usize, n_slow: usize, p_f: usize, p_m: usize) -> Self {
        let (p_f, p_m) = (p_f.max(n_freq).max(1), p_m.max(n_slow).max(1));
        let mut planner = FftPlannerScalar::new();
        Self {
            n_freq,
            n_slow,
            p_f,
            p_m,
            inv_f: planner.plan_fft_inverse(p_f),
            fwd_m: planner.plan_fft_forward(p_m),
        }
    }

    /// As [`Pfa::padded`], planned by `kind` (`None`: this CPU lacks the instruction
    /// set `kind` asks for).
    pub fn padded_with(n_freq: usize, n_slow: usize, p_f: usize, p_m: usize, kind: FftKind) -> Option<Self> {
        let (p_f, p_m) = (p_f.max(n_freq).max(1), p_m.max(n_slow).max(1));
        let (inv_f, fwd_m) = match kind {
            FftKind::Scalar => return Some(Self::padded(n_freq, n_slow, p_f, p_m)),
            FftKind::Auto => {
                let mut planner = FftPlanner::new();
                (planner.plan_fft_inverse(p_f), planner.plan_fft_forward(p_m))
            }
            FftKind::Sse => {
                let mut planner = FftPlannerSse::new().ok()?;
                (planner.plan_fft_inverse(p_f), planner.plan_fft_forward(p_m))
            }
            FftKind::Avx => {
                let mut planner = FftPlannerAvx::new().ok()?;
                (planner.plan_fft_inverse(p_f), planner.plan_fft_forward(p_m))
            }
        };
        Some(Self {
            n_freq,
            n_slow,
            p_f,
            p_m,
            inv_f,
            fwd_m,
        })
    }

    /// Image size `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.p_f, self.p_m)
    }

    /// The complex image, row-major `[p * cols + q]`, normalised by `N_f N_m` so that a
    /// unit scatterer on a pixel centre gives amplitude 1 there. A history of another
    /// size than planned gives an all-zero image.
    pub fn form(&self, ph: &PhaseHistory) -> Vec<Complex64> {
        let (nf, nm, pf, pm) = (self.n_freq, self.n_slow, self.p_f, self.p_m);
        let zero = Complex::new(0.0, 0.0);
        if ph.n_freq != nf || ph.n_slow != nm || ph.data.len() != nf * nm {
            return vec![zero; pf * pm];
        }
        let (nc, mc) = ((nf - 1) / 2, (nm - 1) / 2);
        let (pc, qc) = ((pf - 1) / 2, (pm - 1) / 2);
        let norm = 1.0 / (nf * nm) as f64;
        // Every buffer below is built in order by appending, never zeroed and then
        // overwritten: the transposes gather instead of scattering.
        //
        // Slow time first: row n of S -> row[(m - mc) mod P_m] -> FFT -> out[(q - qc) mod P_m].
        // Rows are rotated by slice copies and transformed in one batched call (rustfft
        // runs the same algorithm on each `P_m` chunk, so the bits are those of one call
        // per row).
        let mut tmp = Vec::with_capacity(nf * pm);
        for src in ph.data.chunks_exact(nm) {
            let (before, after) = src.split_at(mc);
            tmp.extend(after.iter().map(|&x| x * norm));
            tmp.extend(std::iter::repeat_n(zero, pm - nm));
            tmp.extend(before.iter().map(|&x| x * norm));
        }
        let mut scratch = vec![
            zero;
            self.fwd_m
                .get_inplace_scratch_len()
                .max(self.inv_f.get_inplace_scratch_len())
        ];
        self.fwd_m.process_with_scratch(&mut tmp, &mut scratch);
        // Then frequency, per output column: column c holds column (c - qc) mod P_m of
        // the rotated rows, sample p row (p + nc) mod P_f (zero past the last row).
        let row_at: Vec<Option<usize>> = (0..pf)
            .map(|p| {
                let n = (p + nc) % pf;
                (n < nf).then_some(n * pm)
            })
            .collect();
        let mut cols = Vec::with_capacity(pm * pf);
        for c in 0..pm {
            let q = (c + pm - qc) % pm;
            cols.extend(row_at.iter().map(|o| o.map_or(zero, |o| tmp[o + q])));
        }
        self.inv_f.process_with_scratch(&mut cols, &mut scratch);
        // Image row r is sample (r - pc) mod P_f of every column, columns in order.
        let mut img = Vec::with_capacity(pf * pm);
        for r in 0..pf {
            let p = (r + pf - pc) % pf;
            img.extend(cols.chunks_exact(pf).map(|col| col[p]));
        }
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn history(n_freq: usize, n_slow: usize, seed: u64) -> PhaseHistory {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        PhaseHistory {
            n_freq,
            n_slow,
            data: (0..n_freq * n_slow)
                .map(|_| Complex::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5))
                .collect(),
        }
    }

    /// Why images use the scalar planner: rustfft's SIMD planners round differently
    /// from it (measured: at 51 x 51, AVX differs from scalar in 2565 of 2601 pixels;
    /// SSE agrees at 51 but not at 63, 64, 100, 101, 128, 255 or 256). On a CPU with
    /// neither SSE4.1 nor AVX there is nothing to compare and the test passes.
    #[test]
    fn simd_planners_round_differently_from_the_scalar_one() {
        let differ = |n: usize, kind: FftKind| {
            let ph = history(n, n, 7);
            let scalar = Pfa::padded(n, n, n, n).form(&ph);
            Pfa::padded_with(n, n, n, n, kind).map(|p| {
                p.form(&ph)
                    .iter()
                    .zip(&scalar)
                    .filter(|(a, b)| a.re.to_bits() != b.re.to_bits() || a.im.to_bits() != b.im.to_bits())
                    .count()
            })
        };
        for kind in [FftKind::Sse, FftKind::Avx] {
            if let Some(d) = differ(64, kind) {
                assert!(d > 0, "{kind:?} agrees with the scalar planner bit for bit at 64 x 64");
            }
        }
        // The scalar planner is the default, and planning twice gives the same bits.
        assert_eq!(differ(51, FftKind::Scalar), Some(0));
    }
}
