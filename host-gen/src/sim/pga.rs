//! Phase-gradient autofocus (Wahl, Eichel, Ghiglia and Jakowatz, IEEE TAES 1994) on a
//! SAL phase history (`DESIGN.md` section 5a; imaging-notes section 4).
//!
//! A phase error `phi(m)` common to every frequency multiplies slow-time sample `m`
//! (the section 5 QPE is `qpe ((m - mc)/mc)^2`). Per iteration:
//! 1. range-compress (inverse DFT over frequency, as [`super::pfa`]) and form the
//!    cross-range image of every range bin (forward DFT over slow time, by FFT);
//! 2. circularly shift the brightest pixel of each range bin to the centre column;
//! 3. window the shifted bins about the centre: the first iteration keeps the whole
//!    row, later ones `min(shrink x previous, 2 x` the -10 dB width of the bins'
//!    summed intensity `+ 1)`, never below `min_window`;
//! 4. back to slow time and estimate the phase gradient with the maximum-likelihood
//!    (Jakowatz) kernel `dphi(m) = arg sum_p G_p(m) G_p*(m - 1)` over the range bins
//!    whose peak lies within `bin_floor_db` of the brightest;
//! 5. integrate ([`PhaseModel::Free`]) or fit the gradient of a quadratic
//!    ([`PhaseModel::Quadratic`]), remove the mean and the linear trend (they shift,
//!    not blur), apply `exp(-j phi)`;
//! 6. stop when the RMS of the correction is below `tol_rad` or after
//!    `max_iterations`; with `sharpness_guard`, also undo and stop at the first
//!    correction that lowers the image sharpness `sum I^2`.
//!
//! [`pga_joint`] estimates one phase error from several histories that share it (the
//! speckle looks of one SAL image: the QPE is the same in every look): steps 2-4 run
//! per history, the window's intensity, the bin floor and the kernel are summed over
//! all of them, and the one correction is applied to each. [`pga`] is the single
//! history case.
//!
//! The corrected history is written back; the report holds the total estimated
//! phase error per slow-time sample (mean and linear trend removed).

use std::f64::consts::TAU;
use std::fmt;
use std::sync::Arc;

use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlannerScalar};

use super::phase_history::PhaseHistory;

/// The model each iteration's phase estimate is fitted to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PhaseModel {
    /// Free form: the integrated kernel phase, one value per slow-time sample (Wahl
    /// 1994).
    #[default]
    Free,
    /// A quadratic `c ((m - mc)/mc)^2`: `c` from the least-squares line through the
    /// kernel's phase gradient, weighted by the kernel's magnitude (one parameter
    /// instead of one per sample, so far less estimator noise on diffuse scenes).
    Quadratic,
}

/// PGA settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PgaOptions {
    /// Iterations at most (1..=100).
    pub max_iterations: usize,
    /// Stop when the RMS of an iteration's correction is below this, radians.
    pub tol_rad: f64,
    /// Smallest window, pixels (at least 3).
    pub min_window: usize,
    /// Window shrink factor per iteration, in (0, 1].
    pub shrink: f64,
    /// Range bins whose peak is more than this many dB below the brightest bin's peak
    /// are left out of the estimate.
    pub bin_floor_db: f64,
    /// Free-form or quadratic estimate.
    pub model: PhaseModel,
    /// Undo and stop at the first iteration whose correction lowers the sharpness
    /// `sum I^2` of the (look-summed) image, so a focused image is not made worse.
    pub sharpness_guard: bool,
}

impl Default for PgaOptions {
    /// Wahl's PGA: free-form, no guard.
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tol_rad: 0.01,
            min_window: 5,
            shrink: 0.6,
            bin_floor_db: 30.0,
            model: PhaseModel::Free,
            sharpness_guard: false,
        }
    }
}

impl PgaOptions {
    /// The quadratic model with the sharpness guard (for a phase error known to be a
    /// QPE, estimated jointly over speckle looks: [`super::Autofocus::PgaQuadratic`]).
    pub fn quadratic() -> Self {
        Self {
            model: PhaseModel::Quadratic,
            sharpness_guard: true,
            ..Self::default()
        }
    }
}

/// What PGA did.
#[derive(Clone, Debug, PartialEq)]
pub struct PgaReport {
    /// The total estimated phase error of slow-time sample `m` (the history was
    /// multiplied by `exp(-j phase_error[m])`), mean and linear trend removed.
    pub phase_error: Vec<f64>,
    /// Iterations run (a correction the guard undid included).
    pub iterations: usize,
    /// RMS of the last iteration's correction, radians.
    pub rms: f64,
    /// Whether the last correction fell below the tolerance.
    pub converged: bool,
    /// Whether the sharpness guard undid the last correction.
    pub reverted: bool,
}

/// Why PGA could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum PgaError {
    /// The history's shape or data, or an option, is unusable (the message says which).
    Params(String),
}

impl fmt::Display for PgaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PgaError::Params(s) => write!(f, "pga: {s}"),
        }
    }
}

impl std::error::Error for PgaError {}

/// Removes the mean and the least-squares linear trend of `phi` in place.
pub fn detrend(phi: &mut [f64]) {
    let n = phi.len();
    if n < 2 {
        phi.iter_mut().for_each(|x| *x = 0.0);
        return;
    }
    let nf = n as f64;
    let tm = (nf - 1.0) / 2.0;
    let mean = phi.iter().sum::<f64>() / nf;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (m, &y) in phi.iter().enumerate() {
        let t = m as f64 - tm;
        sxy += t * (y - mean);
        sxx += t * t;
    }
    let slope = sxy / sxx;
    for (m, y) in phi.iter_mut().enumerate() {
        *y -= mean + slope * (m as f64 - tm);
    }
}

/// RMS of a phase function after [`detrend`].
pub fn detrended_rms(phi: &[f64]) -> f64 {
    let mut v = phi.to_vec();
    detrend(&mut v);
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Multiplies every frequency row of `ph` by `exp(-j phase_error[m])` (a
/// [`PgaReport::phase_error`] applied to another history with the same error).
pub fn apply_correction(ph: &mut PhaseHistory, phase_error: &[f64]) {
    let corr: Vec<Complex64> = phase_error.iter().map(|&e| Complex64::from_polar(1.0, -e)).collect();
    if ph.n_slow == 0 || corr.len() != ph.n_slow {
        return;
    }
    for row in ph.data.chunks_exact_mut(ph.n_slow) {
        for (v, c) in row.iter_mut().zip(&corr) {
            *v *= c;
        }
    }
}

/// Runs PGA on `ph` (corrected in place).
pub fn pga(ph: &mut PhaseHistory, opts: &PgaOptions) -> Result<PgaReport, PgaError> {
    pga_joint(std::slice::from_mut(ph), opts)
}

/// Runs PGA on histories that share one phase error (all of one shape): one estimate
/// ([`pga_estimate`]) from all of them, applied to each in place. With one history it
/// is [`pga`].
pub fn pga_joint(hs: &mut [PhaseHistory], opts: &PgaOptions) -> Result<PgaReport, PgaError> {
    let rep = pga_estimate(hs, opts)?;
    hs.par_iter_mut().for_each(|ph| apply_correction(ph, &rep.phase_error));
    Ok(rep)
}

/// The range-compression twiddles of `nf` frequency samples, `[n * nf + p]`.
fn range_twiddles(nf: usize) -> Vec<Complex64> {
    let nc = nf.saturating_sub(1) / 2;
    (0..nf * nf)
        .map(|k| {
            let (n, p) = (k / nf, k % nf);
            Complex64::from_polar(1.0, TAU * (n as f64 - nc as f64) * (p as f64 - nc as f64) / nf as f64)
        })
        .collect()
}

/// Range compression: `g[p][m] = sum_n S(n, m) exp(+j 2 pi (n - nc)(p - nc)/nf)`, with
/// `tw` from [`range_twiddles`].
fn range_compress(ph: &PhaseHistory, tw: &[Complex64]) -> Vec<Complex64> {
    let (nf, nm) = (ph.n_freq, ph.n_slow);
    let mut g = vec![Complex64::new(0.0, 0.0); nf * nm];
    for p in 0..nf {
        for n in 0..nf {
            let w = tw[n * nf + p];
            let (grow, srow) = (&mut g[p * nm..(p + 1) * nm], &ph.data[n * nm..(n + 1) * nm]);
            for (o, s) in grow.iter_mut().zip(srow) {
                *o += w * s;
            }
        }
    }
    g
}

/// Checks that `hs` is a non-empty set of finite histories of one shape, at least
/// 1 x 3: their shape.
fn check_histories(hs: &[PhaseHistory]) -> Result<(usize, usize), PgaError> {
    let Some(first) = hs.first() else {
        return Err(PgaError::Params("no history to estimate from".into()));
    };
    let (nf, nm) = (first.n_freq, first.n_slow);
    let which = |k: usize| {
        if hs.len() > 1 {
            format!("history {k}: ")
        } else {
            String::new()
        }
    };
    for (k, ph) in hs.iter().enumerate() {
        if nf == 0 || nm < 3 || ph.n_freq != nf || ph.n_slow != nm || ph.data.len() != nf * nm {
            return Err(PgaError::Params(format!(
                "{}history {} x {} with {} samples: expected at least 1 x 3, row-major{}",
                which(k),
                ph.n_freq,
                ph.n_slow,
                ph.data.len(),
                if hs.len() > 1 { ", all of one shape" } else { "" }
            )));
        }
        if ph.data.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
            return Err(PgaError::Params(format!("{}history has a non-finite sample", which(k))));
        }
    }
    Ok((nf, nm))
}

/// The per-history image of one iteration: the peak intensity of every range bin,
/// the rows with their peak shifted to the centre column, and (for the guard) the
/// pixel intensities.
struct Rows {
    peaks: Vec<f64>,
    shifted: Vec<Complex64>,
    intensity: Vec<f64>,
}

/// Forms the cross-range image of every range bin of `g` (`nf x nm`, range
/// compressed) and centre-shifts each bin's brightest pixel.
fn image_rows(g: &[Complex64], nf: usize, nm: usize, fwd: &Arc<dyn Fft<f64>>) -> Rows {
    let mc = (nm - 1) / 2;
    let mut scratch = vec![Complex64::new(0.0, 0.0); fwd.get_inplace_scratch_len()];
    let mut buf = vec![Complex64::new(0.0, 0.0); nm];
    let mut x = vec![Complex64::new(0.0, 0.0); nm];
    let mut rows = Rows {
        peaks: vec![0.0; nf],
        shifted: vec![Complex64::new(0.0, 0.0); nf * nm],
        intensity: vec![0.0; nf * nm],
    };
    for p in 0..nf {
        let grow = &g[p * nm..(p + 1) * nm];
        for (k, b) in buf.iter_mut().enumerate() {
            *b = grow[(k + mc) % nm];
        }
        fwd.process_with_scratch(&mut buf, &mut scratch);
        for (q, xq) in x.iter_mut().enumerate() {
            *xq = buf[(q + nm - mc) % nm];
        }
        let (qmax, pk) = x
            .iter()
            .enumerate()
            .map(|(q, v)| (q, v.norm_sqr()))
            .fold((0, -1.0), |a, b| if b.1 > a.1 { b } else { a });
        rows.peaks[p] = pk;
        for q in 0..nm {
            rows.shifted[p * nm + q] = x[(q + qmax + nm - mc) % nm];
            rows.intensity[p * nm + q] = x[q].norm_sqr();
        }
    }
    rows
}

/// `sum_pixels (sum_histories I)^2`: the sharpness of the look-summed image (the
/// total energy does not change under a phase correction, so it needs no norm).
fn sharpness(rows: &[Rows]) -> f64 {
    let Some(first) = rows.first() else {
        return 0.0;
    };
    let mut sum = first.intensity.clone();
    for r in &rows[1..] {
        for (s, v) in sum.iter_mut().zip(&r.intensity) {
            *s += v;
        }
    }
    sum.iter().map(|v| v * v).sum()
}

/// Adds `b` into `a` element-wise; the first of a fold is taken as it is (so one
/// history gives exactly its own sums).
fn sum_in_order<T: Copy + std::ops::AddAssign>(parts: Vec<Vec<T>>) -> Option<Vec<T>> {
    let mut it = parts.into_iter();
    let mut acc = it.next()?;
    for part in it {
        for (a, b) in acc.iter_mut().zip(part) {
            *a += b;
        }
    }
    Some(acc)
}

/// The quadratic `c t^2` (`t = (m - mc)/mc`) whose gradient is the least-squares line
/// through `arg acc(m)`, weighted by `|acc(m)|`, for `m = 1..nm`.
fn quadratic_fit(acc: &[Complex64]) -> Vec<f64> {
    let nm = acc.len();
    let mc = ((nm - 1) / 2).max(1) as f64;
    let t = |m: usize| (m as f64 - mc) / mc;
    let pts: Vec<(f64, f64, f64)> = (1..nm)
        .map(|m| (t(m) * t(m) - t(m - 1) * t(m - 1), acc[m].arg(), acc[m].norm()))
        .collect();
    let w: f64 = pts.iter().map(|p| p.2).sum();
    let c = if w > 0.0 {
        let xb = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / w;
        let db = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / w;
        let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - xb) * (p.0 - xb)).sum();
        let sxd: f64 = pts.iter().map(|p| p.2 * (p.0 - xb) * (p.1 - db)).sum();
        if sxx > 0.0 { sxd / sxx } else { 0.0 }
    } else {
        0.0
    };
    (0..nm).map(|m| c * t(m) * t(m)).collect()
}

/// The PGA loop on `hs` (left unchanged): the one phase error they share, estimated
/// from all of them. The same bits whatever the thread count (per-history work runs
/// in parallel, sums run in history order).
pub fn pga_estimate(hs: &[PhaseHistory], opts: &PgaOptions) -> Result<PgaReport, PgaError> {
    let (nf, nm) = check_histories(hs)?;
    let ok = (1..=100).contains(&opts.max_iterations)
        && opts.tol_rad.is_finite()
        && opts.tol_rad >= 0.0
        && opts.min_window >= 3
        && opts.shrink > 0.0
        && opts.shrink <= 1.0
        && opts.bin_floor_db.is_finite()
        && opts.bin_floor_db > 0.0;
    if !ok {
        return Err(PgaError::Params(format!(
            "options {opts:?}: expected 1..100 iterations, tol >= 0, window >= 3, shrink in (0, 1], floor > 0 dB"
        )));
    }
    let mc = (nm - 1) / 2;
    let tw_f = range_twiddles(nf);
    let mut gs: Vec<Vec<Complex64>> = hs.par_iter().map(|ph| range_compress(ph, &tw_f)).collect();
    // Cross-range transform X(q) = sum_m g(m) exp(-j 2 pi (m - mc)(q - mc)/nm) by FFT:
    // with a[k] = g[(k + mc) mod nm], X(q) = FFT(a)[(q - mc) mod nm]; the way back
    // (exp(+j ...)) is the unnormalised inverse FFT with the same index shifts.
    // The scalar planner: the same bits on every CPU (`crate::sim`, "FFT determinism").
    let mut planner = FftPlannerScalar::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(nm), planner.plan_fft_inverse(nm));
    let mut total = vec![0.0; nm];
    let mut window = nm;
    let mut report = PgaReport {
        phase_error: vec![0.0; nm],
        iterations: 0,
        rms: 0.0,
        converged: false,
        reverted: false,
    };
    let guard = opts.sharpness_guard;
    // The sharpness before the last correction and that correction (guard only).
    let mut last: Option<(f64, Vec<f64>)> = None;
    for it in 0..=opts.max_iterations {
        if !guard && it == opts.max_iterations {
            break;
        }
        // 1-2: image rows, centre-shift the brightest pixel of each.
        let rows: Vec<Rows> = gs.par_iter().map(|g| image_rows(g, nf, nm, &fwd)).collect();
        if guard {
            let s = sharpness(&rows);
            if let Some((before, phi)) = &last
                && s < *before
            {
                for (t, e) in total.iter_mut().zip(phi) {
                    *t -= e;
                }
                report.reverted = true;
                break;
            }
            last = Some((s, Vec::new()));
        }
        if report.converged || it == opts.max_iterations {
            break;
        }
        let top = rows.iter().flat_map(|r| r.peaks.iter().copied()).fold(0.0, f64::max);
        if top <= 0.0 {
            break;
        }
        let floor = top * 10f64.powf(-opts.bin_floor_db / 10.0);
        let used: Vec<Vec<usize>> = rows
            .iter()
            .map(|r| (0..nf).filter(|&p| r.peaks[p] >= floor).collect())
            .collect();
        // 3: window.
        if it > 0 {
            let parts: Vec<Vec<f64>> = rows
                .iter()
                .zip(&used)
                .map(|(r, u)| {
                    let mut sum = vec![0.0; nm];
                    for &p in u {
                        for (s, v) in sum.iter_mut().zip(&r.shifted[p * nm..(p + 1) * nm]) {
                            *s += v.norm_sqr();
                        }
                    }
                    sum
                })
                .collect();
            let sum = sum_in_order(parts).unwrap_or_else(|| vec![0.0; nm]);
            let s10 = sum[mc] / 10.0;
            let mut half = 0;
            while half < mc && sum[mc - half - 1] >= s10 && sum[mc + half + 1] >= s10 {
                half += 1;
            }
            let energy_w = 2 * (2 * half + 1) + 1;
            let shrunk = (window as f64 * opts.shrink).floor() as usize;
            window = shrunk.min(energy_w).max(opts.min_window).min(nm);
        }
        let half_w = window / 2;
        // 4: back to slow time, ML phase-difference kernel.
        let (q_lo, q_hi) = (mc - half_w.min(mc), (mc + half_w).min(nm - 1));
        let parts: Vec<Vec<Complex64>> = rows
            .par_iter()
            .zip(&used)
            .map(|(r, u)| {
                let mut scratch = vec![Complex64::new(0.0, 0.0); inv.get_inplace_scratch_len()];
                let mut buf = vec![Complex64::new(0.0, 0.0); nm];
                let mut acc = vec![Complex64::new(0.0, 0.0); nm];
                let mut gm = vec![Complex64::new(0.0, 0.0); nm];
                for &p in u {
                    let row = &r.shifted[p * nm..(p + 1) * nm];
                    // gm(m) = sum over the window of row(q) exp(+j 2 pi (m - mc)(q - mc)/nm).
                    for (k, b) in buf.iter_mut().enumerate() {
                        let q = (k + mc) % nm;
                        *b = if (q_lo..=q_hi).contains(&q) {
                            row[q]
                        } else {
                            Complex64::new(0.0, 0.0)
                        };
                    }
                    inv.process_with_scratch(&mut buf, &mut scratch);
                    for (m, o) in gm.iter_mut().enumerate() {
                        *o = buf[(m + nm - mc) % nm];
                    }
                    for m in 1..nm {
                        acc[m] += gm[m] * gm[m - 1].conj();
                    }
                }
                acc
            })
            .collect();
        let acc = sum_in_order(parts).unwrap_or_else(|| vec![Complex64::new(0.0, 0.0); nm]);
        // 5: integrate (or fit a quadratic), detrend, correct.
        let mut phi = match opts.model {
            PhaseModel::Free => {
                let mut phi = vec![0.0; nm];
                for m in 1..nm {
                    phi[m] = phi[m - 1] + acc[m].arg();
                }
                phi
            }
            PhaseModel::Quadratic => quadratic_fit(&acc),
        };
        detrend(&mut phi);
        let rms = (phi.iter().map(|v| v * v).sum::<f64>() / nm as f64).sqrt();
        let corr: Vec<Complex64> = phi.iter().map(|&e| Complex64::from_polar(1.0, -e)).collect();
        gs.par_iter_mut().for_each(|g| {
            for row in g.chunks_exact_mut(nm) {
                for (v, c) in row.iter_mut().zip(&corr) {
                    *v *= c;
                }
            }
        });
        for (t, e) in total.iter_mut().zip(&phi) {
            *t += e;
        }
        report.iterations = it + 1;
        report.rms = rms;
        if rms < opts.tol_rad {
            report.converged = true;
            if !guard {
                break;
            }
        }
        if let Some(l) = &mut last {
            l.1 = phi;
        }
    }
    detrend(&mut total);
    report.phase_error = total;
    Ok(report)
}
