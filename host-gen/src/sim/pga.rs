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
//! 5. integrate, remove the mean and the linear trend (they shift, not blur), apply
//!    `exp(-j phi)`;
//! 6. stop when the RMS of the correction is below `tol_rad` or after
//!    `max_iterations`.
//!
//! The corrected history is written back; the report holds the total estimated
//! phase error per slow-time sample (mean and linear trend removed).

use std::f64::consts::TAU;
use std::fmt;

use rustfft::FftPlannerScalar;
use rustfft::num_complex::Complex64;

use super::phase_history::PhaseHistory;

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
}

impl Default for PgaOptions {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            tol_rad: 0.01,
            min_window: 5,
            shrink: 0.6,
            bin_floor_db: 30.0,
        }
    }
}

/// What PGA did.
#[derive(Clone, Debug, PartialEq)]
pub struct PgaReport {
    /// The total estimated phase error of slow-time sample `m` (the history was
    /// multiplied by `exp(-j phase_error[m])`), mean and linear trend removed.
    pub phase_error: Vec<f64>,
    /// Iterations run.
    pub iterations: usize,
    /// RMS of the last iteration's correction, radians.
    pub rms: f64,
    /// Whether the last correction fell below the tolerance.
    pub converged: bool,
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

/// Runs PGA on `ph` (corrected in place).
pub fn pga(ph: &mut PhaseHistory, opts: &PgaOptions) -> Result<PgaReport, PgaError> {
    let (nf, nm) = (ph.n_freq, ph.n_slow);
    if nf == 0 || nm < 3 || ph.data.len() != nf * nm {
        return Err(PgaError::Params(format!(
            "history {nf} x {nm} with {} samples: expected at least 1 x 3, row-major",
            ph.data.len()
        )));
    }
    if ph.data.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return Err(PgaError::Params("history has a non-finite sample".into()));
    }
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
    let (nc, mc) = ((nf - 1) / 2, (nm - 1) / 2);
    // Range compression: g[p][m] = sum_n S(n, m) exp(+j 2 pi (n - nc)(p - nc)/nf).
    let tw_f: Vec<Complex64> = (0..nf * nf)
        .map(|k| {
            let (n, p) = (k / nf, k % nf);
            Complex64::from_polar(1.0, TAU * (n as f64 - nc as f64) * (p as f64 - nc as f64) / nf as f64)
        })
        .collect();
    let mut g = vec![Complex64::new(0.0, 0.0); nf * nm];
    for p in 0..nf {
        for n in 0..nf {
            let w = tw_f[n * nf + p];
            let (grow, srow) = (&mut g[p * nm..(p + 1) * nm], &ph.data[n * nm..(n + 1) * nm]);
            for (o, s) in grow.iter_mut().zip(srow) {
                *o += w * s;
            }
        }
    }
    // Cross-range transform X(q) = sum_m g(m) exp(-j 2 pi (m - mc)(q - mc)/nm) by FFT:
    // with a[k] = g[(k + mc) mod nm], X(q) = FFT(a)[(q - mc) mod nm]; the way back
    // (exp(+j ...)) is the unnormalised inverse FFT with the same index shifts.
    // The scalar planner: the same bits on every CPU (`crate::sim`, "FFT determinism").
    let mut planner = FftPlannerScalar::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(nm), planner.plan_fft_inverse(nm));
    let mut scratch = vec![Complex64::new(0.0, 0.0); fwd.get_inplace_scratch_len().max(inv.get_inplace_scratch_len())];
    let mut buf = vec![Complex64::new(0.0, 0.0); nm];
    let mut total = vec![0.0; nm];
    let mut window = nm;
    let mut report = PgaReport {
        phase_error: vec![0.0; nm],
        iterations: 0,
        rms: 0.0,
        converged: false,
    };
    let mut x = vec![Complex64::new(0.0, 0.0); nm];
    let mut shifted = vec![Complex64::new(0.0, 0.0); nf * nm];
    for it in 0..opts.max_iterations {
        // 1-2: image rows, centre-shift the brightest pixel of each.
        let mut peaks = vec![0.0f64; nf];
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
            peaks[p] = pk;
            for q in 0..nm {
                shifted[p * nm + q] = x[(q + qmax + nm - mc) % nm];
            }
        }
        let top = peaks.iter().copied().fold(0.0, f64::max);
        if top <= 0.0 {
            break;
        }
        let floor = top * 10f64.powf(-opts.bin_floor_db / 10.0);
        let used: Vec<usize> = (0..nf).filter(|&p| peaks[p] >= floor).collect();
        // 3: window.
        if it > 0 {
            let mut sum = vec![0.0; nm];
            for &p in &used {
                for (s, v) in sum.iter_mut().zip(&shifted[p * nm..(p + 1) * nm]) {
                    *s += v.norm_sqr();
                }
            }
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
        let mut acc = vec![Complex64::new(0.0, 0.0); nm];
        let mut gm = vec![Complex64::new(0.0, 0.0); nm];
        let (q_lo, q_hi) = (mc - half_w.min(mc), (mc + half_w).min(nm - 1));
        for &p in &used {
            let row = &shifted[p * nm..(p + 1) * nm];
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
        // 5: integrate, detrend, correct.
        let mut phi = vec![0.0; nm];
        for m in 1..nm {
            phi[m] = phi[m - 1] + acc[m].arg();
        }
        detrend(&mut phi);
        let rms = (phi.iter().map(|v| v * v).sum::<f64>() / nm as f64).sqrt();
        for p in 0..nf {
            for (v, &e) in g[p * nm..(p + 1) * nm].iter_mut().zip(&phi) {
                *v *= Complex64::from_polar(1.0, -e);
            }
        }
        for (t, e) in total.iter_mut().zip(&phi) {
            *t += e;
        }
        report.iterations = it + 1;
        report.rms = rms;
        if rms < opts.tol_rad {
            report.converged = true;
            break;
        }
    }
    detrend(&mut total);
    let corr: Vec<Complex64> = total.iter().map(|&e| Complex64::from_polar(1.0, -e)).collect();
    for row in ph.data.chunks_exact_mut(nm) {
        for (v, c) in row.iter_mut().zip(&corr) {
            *v *= c;
        }
    }
    report.phase_error = total;
    Ok(report)
}
