//! Direct backprojection: the exact image former for any wavelength (`DESIGN.md`
//! section 5), the SAR production path and the reference SAL images are tested
//! against.
//!
//! A pixel at slant-plane coordinates `(r, c)` is the 3-D point `P = -r s_c + c v_c`
//! and `I(P) = 1/(N_f N_m) sum_m sum_n S(n, m) exp(+j k_n dR(P, phi_m))` with
//! `dR = -P.s_m`: it undoes the synthesis phase exactly, so a unit scatterer at `P`
//! gives amplitude 1 whatever the aperture. For SAL `exp(j k_c r)` makes the pixel
//! phase differ from the DFT image's; amplitudes agree.
//!
//! Cost per pixel: `N_m` f64 sincos pairs and `N_f N_m` complex multiply-adds (the
//! frequency phase advances by a fixed complex step). Pixels are independent, so they
//! run in parallel with identical results whatever the thread count.

use glam::DVec3;
use rayon::prelude::*;
use rustfft::num_complex::{Complex, Complex64};

use super::phase_history::{PhaseHistory, Waveform, cis};
use crate::geometry::{ImageGrid, Look};

/// The slant-plane point `P = -r s + c v` of look `(az, el)` of `wf`.
fn pixel_point(wf: &Waveform, r: f64, c: f64) -> DVec3 {
    let look = Look::new(wf.az0.to_degrees(), wf.el.to_degrees());
    -r * look.s() + c * look.v()
}

/// Backprojects `ph` to the slant-plane points `rc = [(r, c), ..]` (metres).
pub fn backproject_points(ph: &PhaseHistory, wf: &Waveform, rc: &[(f64, f64)]) -> Vec<Complex64> {
    let (nf, nm) = (ph.n_freq, ph.n_slow);
    let zero = Complex::new(0.0, 0.0);
    if nf != wf.n_freq || nm != wf.n_slow || ph.data.len() != nf * nm {
        return vec![zero; rc.len()];
    }
    // Slow-time-major copy so that the inner loop over frequency is contiguous.
    let mut st = vec![zero; nf * nm];
    for n in 0..nf {
        for m in 0..nm {
            st[m * nf + n] = ph.data[n * nm + m];
        }
    }
    let s: Vec<DVec3> = (0..nm).map(|m| wf.s(m)).collect();
    let (k_first, dk) = (wf.k(0), wf.dk());
    let norm = 1.0 / (nf * nm) as f64;
    rc.par_iter()
        .map(|&(r, c)| {
            let p = pixel_point(wf, r, c);
            let mut acc = zero;
            for m in 0..nm {
                let dr = -p.dot(s[m]);
                let mut e = cis(k_first * dr);
                let step = cis(dk * dr);
                let mut part = zero;
                for x in &st[m * nf..(m + 1) * nf] {
                    part += x * e;
                    e *= step;
                }
                acc += part;
            }
            acc * norm
        })
        .collect()
}

/// Backprojects `ph` onto `grid` (row-major `[i * cols + j]`, pixel `(i, j)` at
/// `r = (i - ic) pitch`, `c = (j - jc) pitch`).
pub fn backproject_grid(ph: &PhaseHistory, wf: &Waveform, grid: &ImageGrid) -> Vec<Complex64> {
    let rc: Vec<(f64, f64)> = (0..grid.rows)
        .flat_map(|i| (0..grid.cols).map(move |j| (grid.row_r(i), grid.col_c(j))))
        .collect();
    backproject_points(ph, wf, &rc)
}

/// The same sum with one `f64` sincos per sample and no recursion: slow, the
/// reference [`backproject_points`] is tested against.
pub fn backproject_points_direct(ph: &PhaseHistory, wf: &Waveform, rc: &[(f64, f64)]) -> Vec<Complex64> {
    let (nf, nm) = (ph.n_freq, ph.n_slow);
    let norm = 1.0 / (nf * nm) as f64;
    rc.iter()
        .map(|&(r, c)| {
            let p = pixel_point(wf, r, c);
            let mut acc = Complex::new(0.0, 0.0);
            for m in 0..nm {
                let dr = -p.dot(wf.s(m));
                for n in 0..nf {
                    acc += ph.data[n * nm + m] * cis(wf.k(n) * dr);
                }
            }
            acc * norm
        })
        .collect()
}
