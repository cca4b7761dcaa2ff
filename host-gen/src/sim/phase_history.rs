//! Stepped-frequency spotlight phase histories (`DESIGN.md` section 5).
//!
//! `S(n, m) = sum_i a_i exp(-j k_n dR_i(phi_m))` with `k_n = 4 pi f_n / c`,
//! `dR_i = -H_i . s(phi_m)`, `f_n = f0 + (n - nc) B / N_f`,
//! `phi_m = phi + (m - mc) dphi / N_m`, `dphi = lambda / (2 res cos theta)`.
//!
//! SAL phases reach ~6e7 rad, where `f32` values are 4 rad apart: every phase here
//! is formed in `f64` and reduced modulo 2 pi before it is rounded to `f32`.
//!
//! Two synthesis paths:
//! - [`synth_exact`]: the exact far-field sum, any wavelength (SAR, tests).
//! - [`Separable`]: for SAL the exponent splits into a range factor `R_i(n)` and an
//!   azimuth factor `Z_i(m)` (the neglected cross term `(k_n - k_c) H.(s_m - s_c)` is
//!   below 1.5e-4 rad), so `S = R^T diag(w) Z` is one complex matrix product per
//!   speckle look, with `R` and `Z` computed once per look geometry.

use glam::DVec3;
use rustfft::num_complex::{Complex, Complex32, Complex64};

use crate::geometry::Look;
use crate::num::{SIN_COS_NEAR_REL, SIN_COS_NEAR_TINY, f32_within, round, sin_cos_near};
use crate::wide::{is_wide, wide};

/// Speed of light, m/s.
pub const C: f64 = 299_792_458.0;

const TAU: f64 = std::f64::consts::TAU;

/// The sampling of one phase history: frequencies, slow-time azimuths and QPE.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waveform {
    /// Centre frequency `f0 = c / lambda`, Hz.
    pub f0: f64,
    /// Frequency step `B / N_f`, Hz.
    pub df: f64,
    /// Frequency samples `N_f`.
    pub n_freq: usize,
    /// Slow-time samples `N_m`.
    pub n_slow: usize,
    /// Centre azimuth, radians.
    pub az0: f64,
    /// Elevation (fixed over the aperture), radians.
    pub el: f64,
    /// Slow-time azimuth step `dphi / N_m`, radians.
    pub daz: f64,
    /// Peak quadratic phase error at the aperture edges, radians.
    pub qpe: f64,
}

impl Waveform {
    /// The waveform for `look` with wavelength `lambda`, resolution `res` (range and
    /// cross-range), `n_freq x n_slow` samples and quadratic phase error `qpe`.
    pub fn new(look: Look, lambda: f64, res: f64, n_freq: usize, n_slow: usize, qpe: f64) -> Self {
        let el = look.el_deg.to_radians();
        let bandwidth = C / (2.0 * res);
        let dphi = lambda / (2.0 * res * el.cos());
        Self {
            f0: C / lambda,
            df: bandwidth / n_freq as f64,
            n_freq,
            n_slow,
            az0: look.az_deg.to_radians(),
            el,
            daz: dphi / n_slow as f64,
            qpe,
        }
    }

    /// Centre frequency index `nc = (N_f - 1) / 2` (25 for 51 samples).
    pub fn nc(&self) -> usize {
        self.n_freq.saturating_sub(1) / 2
    }

    /// Centre slow-time index `mc = (N_m - 1) / 2`.
    pub fn mc(&self) -> usize {
        self.n_slow.saturating_sub(1) / 2
    }

    /// Two-way wavenumber `k_n = 4 pi f_n / c`, rad/m.
    pub fn k(&self, n: usize) -> f64 {
        4.0 * std::f64::consts::PI * (self.f0 + (n as f64 - self.nc() as f64) * self.df) / C
    }

    /// Two-way wavenumber step `4 pi df / c` (= 2 pi / (N_f res)).
    pub fn dk(&self) -> f64 {
        4.0 * std::f64::consts::PI * self.df / C
    }

    /// Azimuth offset of slow-time sample `m` from the centre, radians.
    pub fn mu(&self, m: usize) -> f64 {
        (m as f64 - self.mc() as f64) * self.daz
    }

    /// Unit vector to the sensor at slow-time sample `m`.
    pub fn s(&self, m: usize) -> DVec3 {
        let (sp, cp) = (self.az0 + self.mu(m)).sin_cos();
        let (st, ct) = self.el.sin_cos();
        DVec3::new(ct * cp, ct * sp, st)
    }

    /// `s(phi_m) - s(phi_c)`, formed with difference identities so that the
    /// micro-radian SAL offsets keep full relative precision.
    pub fn ds(&self, m: usize) -> DVec3 {
        let mu = self.mu(m);
        let h = 0.5 * mu;
        let s2 = h.sin();
        let (sm, cm) = (self.az0 + h).sin_cos();
        let ct = self.el.cos();
        // cos(a + mu) - cos a = -2 sin(mu/2) sin(a + mu/2); sin(a + mu) - sin a = 2 sin(mu/2) cos(a + mu/2).
        DVec3::new(-2.0 * s2 * sm * ct, 2.0 * s2 * cm * ct, 0.0)
    }

    /// QPE phase of slow-time sample `m`: `QPE ((m - mc) / mc)^2`.
    pub fn qpe_phase(&self, m: usize) -> f64 {
        let mc = self.mc();
        if mc == 0 {
            return 0.0;
        }
        let t = (m as f64 - mc as f64) / mc as f64;
        self.qpe * t * t
    }
}

/// `exp(j x)` with `x` reduced to [-pi, pi] in `f64` first.
pub fn cis(x: f64) -> Complex64 {
    // x - 2 pi round(x / 2 pi) is as exact as x itself (its error is one ulp of x,
    // 7.5e-9 rad at the largest SAL phases) and much cheaper than fmod.
    let (s, c) = (x - TAU * round(x / TAU)).sin_cos();
    Complex::new(c, s)
}

/// `(cis(x), cis(-x))`, bit for bit, from one `sin_cos`: `round` and the IEEE
/// operations of the reduction are odd, so the reduced phase of `-x` is the negated
/// reduced phase `a` of `x`, except when `a` is 0 (`-x + 2 pi r` is then +0, not -0) or
/// not finite; and `sin_cos` is odd (glibc computes on `|x|` and restores the sign;
/// `num`'s `inline_round_is_f64_round` and `odd_cis` here check both).
pub fn cis_pm(x: f64) -> (Complex64, Complex64) {
    let a = x - TAU * round(x / TAU);
    let (s, c) = a.sin_cos();
    if a != 0.0 && a.is_finite() {
        (Complex::new(c, s), Complex::new(c, -s))
    } else {
        (Complex::new(c, s), cis(-x))
    }
}

/// Twice (for the roundings of the products and sums, each within an ulp, and of
/// `v +- tol`) the gap [`sin_cos_near`]'s bound propagates into a sum `v` of
/// products `t1 + t2` of its values with exact factors, `REL (|t1| + |t2|) + TINY w`,
/// `w` the factors' sum of magnitudes.
#[inline(always)]
fn near_tol(t1: f64, t2: f64, w: f64) -> f64 {
    2.0 * SIN_COS_NEAR_REL * (t1.abs() + t2.abs()) + 2.0 * SIN_COS_NEAR_TINY * w
}

/// `c32(cis(k x[i]) * amp[i])` (`amp[i]` taken as 1 with `UNIT`, `amp` then unread)
/// into `re[i]`, `im[i]` for every `i` (as far as the shortest slice goes) from
/// [`sin_cos_near`], with `ok[i]` whether [`f32_within`] vouches that both are the
/// library's bits. The phase `k x[i]` is formed here, so that callers keep one slice of
/// `x` for several wavenumbers. No branch: two (SSE2) or four (AVX2) lanes to a
/// register ([`crate::wide`]).
fn scaled_lanes<const UNIT: bool>(k: f64, x: &[f64], amp: &[f64], re: &mut [f32], im: &mut [f32], ok: &mut [bool]) {
    wide(
        #[inline(always)]
        || {
            let n = x.len().min(re.len()).min(im.len()).min(ok.len());
            let n = if UNIT { n } else { n.min(amp.len()) };
            let amp = if UNIT { &[][..] } else { &amp[..n] };
            let (x, re, im, ok) = (&x[..n], &mut re[..n], &mut im[..n], &mut ok[..n]);
            for i in 0..n {
                let (s, c) = sin_cos_near::<true>(k * x[i]);
                let a = if UNIT { 1.0 } else { amp[i] };
                let (vr, vi) = (c * a, s * a);
                let (fr, ok_r) = f32_within(vr, near_tol(vr, 0.0, a.abs()));
                let (fi, ok_i) = f32_within(vi, near_tol(vi, 0.0, a.abs()));
                (re[i], im[i], ok[i]) = (fr, fi, ok_r & ok_i);
            }
        },
    );
}

/// `c32(cis(x[i]) * p[i])` into `a[i]` and `c32(cis(-x[i]) * q[i])` into `b[i]`
/// (products formed as `Complex64 * Complex64` forms them; `cis_pm` takes `cis(-x)`
/// from the same `sin_cos` by its oddness) for every `i`, from [`sin_cos_near`],
/// with `ok` whether [`f32_within`] vouches that each pair is the library's bits. The
/// complex values as `(re, im)` pairs of slices. No branch: two (SSE2) or four (AVX2)
/// lanes to a register.
#[allow(clippy::type_complexity)]
fn mirrored_lanes(
    x: &[f64],
    (p_re, p_im): (&[f64], &[f64]),
    (q_re, q_im): (&[f64], &[f64]),
    (a_re, a_im): (&mut [f32], &mut [f32]),
    (b_re, b_im): (&mut [f32], &mut [f32]),
    (ok_a, ok_b): (&mut [bool], &mut [bool]),
) {
    wide(
        #[inline(always)]
        || {
            let n = [p_re.len(), p_im.len(), q_re.len(), q_im.len(), a_re.len(), a_im.len()]
                .into_iter()
                .chain([b_re.len(), b_im.len(), ok_a.len(), ok_b.len()])
                .fold(x.len(), usize::min);
            let (x, p_re, p_im, q_re, q_im) = (&x[..n], &p_re[..n], &p_im[..n], &q_re[..n], &q_im[..n]);
            let (a_re, a_im, b_re, b_im) = (&mut a_re[..n], &mut a_im[..n], &mut b_re[..n], &mut b_im[..n]);
            let (ok_a, ok_b) = (&mut ok_a[..n], &mut ok_b[..n]);
            for i in 0..n {
                let (s, c) = sin_cos_near::<true>(x[i]);
                let factor = |zi: f64, wr: f64, wi: f64| {
                    let (t1, t2, t3, t4) = (c * wr, zi * wi, c * wi, zi * wr);
                    let w = wr.abs() + wi.abs();
                    let (re, ok_re) = f32_within(t1 - t2, near_tol(t1, t2, w));
                    let (im, ok_im) = f32_within(t3 + t4, near_tol(t3, t4, w));
                    (re, im, ok_re & ok_im)
                };
                (a_re[i], a_im[i], ok_a[i]) = factor(s, p_re[i], p_im[i]);
                (b_re[i], b_im[i], ok_b[i]) = factor(-s, q_re[i], q_im[i]);
            }
        },
    );
}

/// A phase history, row-major: `data[n * n_slow + m]` is frequency `n`, slow time `m`.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseHistory {
    /// Frequency samples.
    pub n_freq: usize,
    /// Slow-time samples.
    pub n_slow: usize,
    /// Samples, row-major by frequency.
    pub data: Vec<Complex64>,
}

impl PhaseHistory {
    /// An all-zero history.
    pub fn zeros(n_freq: usize, n_slow: usize) -> Self {
        Self {
            n_freq,
            n_slow,
            data: vec![Complex::new(0.0, 0.0); n_freq * n_slow],
        }
    }

    /// Multiplies slow-time sample `m` by `exp(j QPE ((m - mc)/mc)^2)`.
    pub fn apply_qpe(&mut self, wf: &Waveform) {
        if wf.qpe == 0.0 {
            return;
        }
        let q: Vec<Complex64> = (0..self.n_slow).map(|m| cis(wf.qpe_phase(m))).collect();
        for row in self.data.chunks_exact_mut(self.n_slow) {
            for (x, qm) in row.iter_mut().zip(&q) {
                *x *= qm;
            }
        }
    }
}

/// The exact far-field phase history of point scatterers `(H_i, a_i)` (complex
/// amplitudes), QPE included: `S(n, m) = sum_i a_i exp(j k_n H_i . s_m)`.
///
/// The phase steps along frequency by the exact increment `dk H.s_m` (complex
/// recursion from an `f64` base, 51 steps: error ~1e-14 rad).
pub fn synth_exact(points: &[(DVec3, Complex64)], wf: &Waveform) -> PhaseHistory {
    let mut ph = PhaseHistory::zeros(wf.n_freq, wf.n_slow);
    let k_first = wf.k(0);
    let dk = wf.dk();
    for m in 0..wf.n_slow {
        let s = wf.s(m);
        for &(h, a) in points {
            let x = h.dot(s);
            let mut e = a * cis(k_first * x);
            let step = cis(dk * x);
            for n in 0..wf.n_freq {
                ph.data[n * wf.n_slow + m] += e;
                e *= step;
            }
        }
    }
    ph.apply_qpe(wf);
    ph
}

/// The separable SAL synthesis factors of a scatterer set for one look, QPE folded
/// into the azimuth factor. Stored transposed (`[n][i]`, `[m][i]`, real and imaginary
/// parts apart) so that the per-look product runs over contiguous memory.
#[derive(Clone, Debug)]
pub struct Separable {
    /// Scatterers, padded up to a multiple of [`LANES`] with zero amplitude.
    pub n_pad: usize,
    /// Scatterers actually present.
    pub n_scat: usize,
    /// `R_i(n) = a_i exp(j k_n H_i.s_c)`, real parts, `[n * n_pad + i]`.
    r_re: Vec<f32>,
    r_im: Vec<f32>,
    /// `Z_i(m) = exp(j k_c H_i.(s_m - s_c) + j qpe_m)`, `[m * n_pad + i]`.
    z_re: Vec<f32>,
    z_im: Vec<f32>,
    n_freq: usize,
    n_slow: usize,
}

/// Lane count of the product kernel (scatterers are padded to a multiple of it).
pub const LANES: usize = 8;

impl Separable {
    /// Factors for scatterers at `pos` with real amplitudes `amp`.
    pub fn new(pos: &[DVec3], amp: &[f64], wf: &Waveform) -> Self {
        let n_scat = pos.len().min(amp.len());
        let n_pad = n_scat.div_ceil(LANES) * LANES;
        let (nf, nm) = (wf.n_freq, wf.n_slow);
        let mut r_re = vec![0f32; nf * n_pad];
        let mut r_im = vec![0f32; nf * n_pad];
        let mut z_re = vec![0f32; nm * n_pad];
        let mut z_im = vec![0f32; nm * n_pad];
        let s_c = DVec3::new(wf.el.cos() * wf.az0.cos(), wf.el.cos() * wf.az0.sin(), wf.el.sin());
        let k_first = wf.k(0);
        let k_c = wf.k(wf.nc());
        let dk = wf.dk();
        let (s_az, c_az) = wf.az0.sin_cos();
        let kc_ct = k_c * wf.el.cos();
        let mc = wf.mc() as f64;
        let q: Vec<Complex64> = (0..nm).map(|m| cis(wf.qpe_phase(m))).collect();
        for i in 0..n_scat {
            let (h, a) = (pos[i], amp[i]);
            let x = h.dot(s_c);
            let mut e = cis(k_first * x) * a;
            let step = cis(dk * x);
            for n in 0..nf {
                r_re[n * n_pad + i] = e.re as f32;
                r_im[n * n_pad + i] = e.im as f32;
                e *= step;
            }
            // k_c H.(s_m - s_c) = k_c cos(th) (c sin(mu) + b (cos(mu) - 1)) with c = H.v and
            // b = H.(cos ph, sin ph, 0), exactly. For SAL mu < 2e-6 rad, so
            // alpha t + beta t^2 (t = m - mc) is exact to 1e-9 rad and a second-order
            // complex recursion replaces 51 sincos per scatterer.
            let c = -h.x * s_az + h.y * c_az;
            let b = h.x * c_az + h.y * s_az;
            let alpha = kc_ct * c * wf.daz;
            let beta = -0.5 * kc_ct * b * wf.daz * wf.daz;
            let t0 = -mc;
            let mut z = cis(alpha * t0 + beta * t0 * t0);
            let mut d = cis(alpha + beta * (2.0 * t0 + 1.0));
            let dd = cis(2.0 * beta);
            for m in 0..nm {
                let zq = z * q[m];
                z_re[m * n_pad + i] = zq.re as f32;
                z_im[m * n_pad + i] = zq.im as f32;
                z *= d;
                d *= dd;
            }
        }
        Self {
            n_pad,
            n_scat,
            r_re,
            r_im,
            z_re,
            z_im,
            n_freq: nf,
            n_slow: nm,
        }
    }

    /// The phase history for per-scatterer complex weights `w` (speckle; missing
    /// weights count as 0), written into `out` (`n_freq * n_slow`, row-major).
    /// `scratch` holds `w_i R_i(n)` and is resized as needed.
    pub fn synth_into(&self, w: &[Complex32], scratch: &mut Vec<f32>, out: &mut [Complex32]) {
        let np = self.n_pad;
        scratch.clear();
        scratch.resize(2 * self.n_freq * np, 0.0);
        let (a_re, a_im) = scratch.split_at_mut(self.n_freq * np);
        let nw = w.len().min(self.n_scat);
        for n in 0..self.n_freq {
            let rr = &self.r_re[n * np..n * np + nw];
            let ri = &self.r_im[n * np..n * np + nw];
            let ar = &mut a_re[n * np..n * np + nw];
            let ai = &mut a_im[n * np..n * np + nw];
            for i in 0..nw {
                ar[i] = w[i].re * rr[i] - w[i].im * ri[i];
                ai[i] = w[i].re * ri[i] + w[i].im * rr[i];
            }
        }
        cgemm_nt(a_re, a_im, self.n_freq, &self.z_re, &self.z_im, self.n_slow, np, out);
    }

    /// The phase history with unit weights (no speckle).
    pub fn synth_unit(&self) -> PhaseHistory {
        let w = vec![Complex::new(1.0f32, 0.0); self.n_scat];
        let mut out = vec![Complex::new(0.0f32, 0.0); self.n_freq * self.n_slow];
        self.synth_into(&w, &mut Vec::new(), &mut out);
        PhaseHistory {
            n_freq: self.n_freq,
            n_slow: self.n_slow,
            data: out.iter().map(|c| Complex::new(c.re as f64, c.im as f64)).collect(),
        }
    }
}

/// `out[n * rows_z + m] = sum_i A[n][i] Z[m][i]` for complex `A` (`rows_a x k`) and
/// `Z` (`rows_z x k`), split into real and imaginary planes; `k` is a multiple of
/// [`LANES`]. Blocks of 2 x 2 outputs reuse every loaded operand twice; lane
/// accumulators are summed in a fixed order, so the result does not depend on
/// anything but the inputs.
#[allow(clippy::too_many_arguments)]
fn cgemm_nt(
    a_re: &[f32],
    a_im: &[f32],
    rows_a: usize,
    z_re: &[f32],
    z_im: &[f32],
    rows_z: usize,
    k: usize,
    out: &mut [Complex32],
) {
    for n0 in (0..rows_a).step_by(2) {
        let n1 = (n0 + 1).min(rows_a - 1);
        for m0 in (0..rows_z).step_by(2) {
            let m1 = (m0 + 1).min(rows_z - 1);
            let s = block2x2(
                [row(a_re, n0, k), row(a_im, n0, k), row(a_re, n1, k), row(a_im, n1, k)],
                [row(z_re, m0, k), row(z_im, m0, k), row(z_re, m1, k), row(z_im, m1, k)],
            );
            out[n0 * rows_z + m0] = s[0];
            out[n0 * rows_z + m1] = s[1];
            out[n1 * rows_z + m0] = s[2];
            out[n1 * rows_z + m1] = s[3];
        }
    }
}

fn row(p: &[f32], r: usize, k: usize) -> &[f32] {
    &p[r * k..(r + 1) * k]
}

#[inline(always)]
fn block2x2(a: [&[f32]; 4], z: [&[f32]; 4]) -> [Complex32; 4] {
    let mut acc = [[0f32; LANES]; 8];
    let chunks = a[0].len() / LANES;
    for c in 0..chunks {
        let o = c * LANES;
        let a0r: &[f32; LANES] = a[0][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let a0i: &[f32; LANES] = a[1][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let a1r: &[f32; LANES] = a[2][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let a1i: &[f32; LANES] = a[3][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let z0r: &[f32; LANES] = z[0][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let z0i: &[f32; LANES] = z[1][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let z1r: &[f32; LANES] = z[2][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        let z1i: &[f32; LANES] = z[3][o..o + LANES].try_into().unwrap_or(&[0.0; LANES]);
        for l in 0..LANES {
            acc[0][l] += a0r[l] * z0r[l] - a0i[l] * z0i[l];
            acc[1][l] += a0r[l] * z0i[l] + a0i[l] * z0r[l];
            acc[2][l] += a0r[l] * z1r[l] - a0i[l] * z1i[l];
            acc[3][l] += a0r[l] * z1i[l] + a0i[l] * z1r[l];
            acc[4][l] += a1r[l] * z0r[l] - a1i[l] * z0i[l];
            acc[5][l] += a1r[l] * z0i[l] + a1i[l] * z0r[l];
            acc[6][l] += a1r[l] * z1r[l] - a1i[l] * z1i[l];
            acc[7][l] += a1r[l] * z1i[l] + a1i[l] * z1r[l];
        }
    }
    let sum = |v: &[f32; LANES]| v.iter().sum::<f32>();
    [
        Complex::new(sum(&acc[0]), sum(&acc[1])),
        Complex::new(sum(&acc[2]), sum(&acc[3])),
        Complex::new(sum(&acc[4]), sum(&acc[5])),
        Complex::new(sum(&acc[6]), sum(&acc[7])),
    ]
}

/// Grouped SAL synthesis for scatterers that share cross-range values, as the hits of
/// one ray-grid column do (a hit's `H.v` is its ray's lattice coordinate).
///
/// With `x_i = H_i.s_c`, `c_i = H_i.v_c`, `b_i = H_i.(cos ph, sin ph, 0)` and the
/// azimuth offset `mu_m`, exactly `H_i.s_m = x_i + cos(th) (c_i sin(mu_m) + b_i
/// (cos(mu_m) - 1))`. The last term is below 1e-4 rad for SAL (`mu < 2e-6`), so its
/// exponential is `1 + j k_n cos(th) b_i (cos(mu_m) - 1)` to 1e-8 rad, and
///
/// `S(n, m) = sum_col E_col(n, m) (U_col(n) + j G(n, m) V_col(n))`,
///
/// with `E_col = exp(j k_n cos(th) c_col sin(mu_m) + j qpe_m)`, `G = k_n cos(th)
/// (cos(mu_m) - 1)`, `U_col(n) = sum_{i in col} w_i a_i exp(j k_n x_i)` and `V_col` the
/// same sum weighted by `b_i`. Unlike [`Separable`] no range/azimuth cross term is
/// dropped. A look costs `N_f` multiply-adds per scatterer plus `N_f N_m` per column:
/// for a ray grid (~90 columns, ~5000 hits) about 25 x less than the full product.
#[derive(Clone, Debug)]
pub struct Columns {
    n_freq: usize,
    n_slow: usize,
    /// Original scatterer index, in column order.
    order: Vec<u32>,
    /// Scatterers `col_start[c]..col_start[c + 1]` (column order) form column `c`.
    col_start: Vec<usize>,
    /// `a_i exp(j k_0 x_i)` and the frequency step `exp(j dk x_i)`, column order,
    /// real and imaginary planes (as the preparation's vector passes write them).
    r0_re: Vec<f32>,
    r0_im: Vec<f32>,
    rs_re: Vec<f32>,
    rs_im: Vec<f32>,
    /// `b_i` in column order.
    b: Vec<f32>,
    /// `E_col(0, m)` and its frequency step, real and imaginary planes,
    /// `[col * nm_pad + m]` (`n_slow` rounded up to a multiple of [`M_LANES`]), zero
    /// past `n_slow`.
    e0_re: Vec<f32>,
    e0_im: Vec<f32>,
    es_re: Vec<f32>,
    es_im: Vec<f32>,
    /// `G(n, m)` in blocks of [`M_LANES`] (`L`) slow-time samples,
    /// `[((m / L) * n_freq + n) * L + m % L]`, zero past `n_slow`.
    g: Vec<f32>,
}

/// Slow-time samples advanced together in [`Columns::synth_into`] (one AVX register,
/// two SSE2 ones); the slow-time planes are padded to a multiple of it. Which samples
/// go together changes no sum: each sample adds the same terms in the same order.
const M_LANES: usize = 8;

/// [`M_LANES`] `f32`, 32-byte aligned: the arithmetic takes them straight from memory.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct FM([f32; M_LANES]);

/// Cross-range values closer than this (metres) share a column: it moves a phase by
/// at most `2 pi 25 / (51 res) 1e-9` = 2e-8 rad.
const COLUMN_TOL: f64 = 1e-9;

/// Scatterers advanced together (one lane each) in [`Columns::synth_into`].
const COL_LANES: usize = 8;

/// The scatterer indices in column order and the column starts (column `c` is
/// `col_start[c]..col_start[c + 1]`, the last entry `keys.len()`) of grouping by
/// `keys`: columns by ascending key, each column's scatterers by ascending index, exactly the order of sorting `(key, index)`
/// pairs. A hash of the distinct keys (a ray grid has about a hundred) and a counting
/// sort: linear in the scatterers, where the sort was the largest part of a look's
/// preparation.
fn group_by_key(keys: &[i64]) -> (Vec<u32>, Vec<usize>) {
    // Open addressing on a power-of-two table kept at most half full; a slot holds its
    // key beside the key's id (`EMPTY`: free), so a probe reads one place.
    const EMPTY: u32 = u32::MAX;
    let mut slots: Vec<(i64, u32)> = vec![(0, EMPTY); 256];
    let mut mask = slots.len() - 1;
    let mut distinct: Vec<i64> = Vec::new();
    // Keys of a ray grid's columns step by one spacing: a multiplicative hash alone
    // sent 60 of them at some spacings (0.07 m) into 16 slots, and the probing into
    // long, unpredictable chains. A full 64-bit mix (MurmurHash3's finaliser) first.
    let slot = |key: i64, mask: usize| {
        let mut h = key as u64;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^= h >> 33;
        h as usize & mask
    };
    // The id of each key (ids in order of first appearance); the table grows after an
    // insertion that leaves it more than half full, so a key already present (nearly
    // every one) costs its probe only.
    let mut col_of: Vec<u32> = keys
        .iter()
        .map(|&key| {
            let mut s = slot(key, mask);
            while slots[s].1 != EMPTY {
                if slots[s].0 == key {
                    return slots[s].1;
                }
                s = (s + 1) & mask;
            }
            let id = distinct.len() as u32;
            slots[s] = (key, id);
            distinct.push(key);
            if 2 * distinct.len() > slots.len() {
                mask = 2 * slots.len() - 1;
                slots = vec![(0, EMPTY); mask + 1];
                for (id, &k) in distinct.iter().enumerate() {
                    let mut s = slot(k, mask);
                    while slots[s].1 != EMPTY {
                        s = (s + 1) & mask;
                    }
                    slots[s] = (k, id as u32);
                }
            }
            id
        })
        .collect();
    // Rank of each distinct key, then each scatterer's column, the start of each
    // column and a stable scatter.
    let mut by_key: Vec<u32> = (0..distinct.len() as u32).collect();
    by_key.sort_unstable_by_key(|&id| distinct[id as usize]);
    let mut rank = vec![0u32; distinct.len()];
    for (r, &id) in by_key.iter().enumerate() {
        rank[id as usize] = r as u32;
    }
    let mut col_start = vec![0usize; distinct.len() + 1];
    for c in &mut col_of {
        *c = rank[*c as usize];
        col_start[*c as usize + 1] += 1;
    }
    for c in 0..distinct.len() {
        col_start[c + 1] += col_start[c];
    }
    let mut next = col_start.clone();
    let mut order = vec![0u32; keys.len()];
    for (i, &c) in col_of.iter().enumerate() {
        let at = &mut next[c as usize];
        order[*at] = i as u32;
        *at += 1;
    }
    (order, col_start)
}

impl Columns {
    /// Groups scatterers at `pos` with real amplitudes `amp` by cross-range.
    ///
    /// Only starting values and frequency steps are stored (phases formed in `f64`,
    /// reduced, then rounded): the 51 frequency samples are regenerated per look by an
    /// `f32` recursion (error < 51 x 6e-8 rad), which is cheaper than reading a
    /// precomputed table and keeps the preparation to two sincos per scatterer.
    pub fn new(pos: &[DVec3], amp: &[f64], wf: &Waveform) -> Self {
        let n_scat = pos.len().min(amp.len());
        let (nf, nm) = (wf.n_freq, wf.n_slow);
        let (s_az, c_az) = wf.az0.sin_cos();
        let s_c = DVec3::new(wf.el.cos() * c_az, wf.el.cos() * s_az, wf.el.sin());
        let cross = |h: DVec3| -h.x * s_az + h.y * c_az;
        let keys: Vec<i64> = pos[..n_scat]
            .iter()
            .map(|&h| round(cross(h) / COLUMN_TOL) as i64)
            .collect();
        let (order, col_start) = group_by_key(&keys);
        let col_c: Vec<f64> = col_start[..col_start.len() - 1]
            .iter()
            .map(|&k| cross(pos[order[k] as usize]))
            .collect();
        let (k_first, dk) = (wf.k(0), wf.dk());
        let c32 = |z: Complex64| Complex::new(z.re as f32, z.im as f32);
        // Each scatterer's starting factor (times its amplitude) and step, in column
        // order, in two branch-free passes (one wavenumber each, no interleaving)
        // straight into the stored planes; the library then replaces the few values
        // those cannot vouch for.
        let x: Vec<f64> = order.iter().map(|&i| pos[i as usize].dot(s_c)).collect();
        let a: Vec<f64> = order.iter().map(|&i| amp[i as usize]).collect();
        let b: Vec<f32> = order
            .iter()
            .map(|&i| {
                let h = pos[i as usize];
                (h.x * c_az + h.y * s_az) as f32
            })
            .collect();
        let planes = || (vec![0f32; n_scat], vec![0f32; n_scat], vec![false; n_scat]);
        let ((mut r0_re, mut r0_im, mut ok0), (mut rs_re, mut rs_im, mut ok_s)) = (planes(), planes());
        scaled_lanes::<false>(k_first, &x, &a, &mut r0_re, &mut r0_im, &mut ok0);
        scaled_lanes::<true>(dk, &x, &[], &mut rs_re, &mut rs_im, &mut ok_s);
        // Nearly every value is vouched for: blocks of 32 are checked without a branch
        // per value, and only a block with a miss is gone through.
        const SCAN: usize = 32;
        for k0 in (0..n_scat).step_by(SCAN) {
            let k1 = (k0 + SCAN).min(n_scat);
            let vouched = ok0[k0..k1]
                .iter()
                .zip(&ok_s[k0..k1])
                .fold(true, |all, (&p, &q)| all & p & q);
            if vouched {
                continue;
            }
            for k in k0..k1 {
                if !ok0[k] {
                    let z = c32(cis(k_first * x[k]) * a[k]);
                    (r0_re[k], r0_im[k]) = (z.re, z.im);
                }
                if !ok_s[k] {
                    let z = c32(cis(dk * x[k]));
                    (rs_re[k], rs_im[k]) = (z.re, z.im);
                }
            }
        }
        let ct = wf.el.cos();
        let sin_mu: Vec<f64> = (0..nm).map(|m| wf.mu(m).sin()).collect();
        // cos(mu) - 1 = -2 sin^2(mu / 2), without cancellation.
        let cos_mu1: Vec<f64> = (0..nm).map(|m| -2.0 * (0.5 * wf.mu(m)).sin().powi(2)).collect();
        let q: Vec<Complex64> = (0..nm).map(|m| cis(wf.qpe_phase(m))).collect();
        // Slow-time samples mirrored about the centre have opposite offsets, so the
        // column phases of `2 mc - m` are the negated phases of `m` (exactly, when
        // `sin_mu` is odd in the last bit, which is checked here): one `cis` pair per
        // mirrored pair of samples ([`cis_pm`]).
        let mc = wf.mc();
        let partner: Vec<Option<usize>> = (0..nm)
            .map(|m| {
                let mm = (2 * mc).checked_sub(m)?;
                (m > mc && sin_mu[mm].to_bits() == (-sin_mu[m]).to_bits()).then_some(mm)
            })
            .collect();
        let mut mirrored = vec![false; nm];
        for &mm in partner.iter().flatten() {
            mirrored[mm] = true;
        }
        let nm_pad = nm.div_ceil(M_LANES) * M_LANES;
        let mut e0_re = vec![0f32; col_c.len() * nm_pad];
        let mut e0_im = vec![0f32; col_c.len() * nm_pad];
        let mut es_re = vec![0f32; col_c.len() * nm_pad];
        let mut es_im = vec![0f32; col_c.len() * nm_pad];
        // Every column's factors at the samples not mirrored and at their mirror
        // images, in branch-free passes; the library only where they cannot vouch.
        // `E` takes `cis(k_first y) q[m]` and its mirror `cis(-k_first y) q[mm]`; the
        // step `cis(dk y)`'s mirror is its conjugate (in `f32` too: rounding is odd).
        let own: Vec<usize> = (0..nm).filter(|&m| !mirrored[m]).collect();
        let n_own = col_c.len() * own.len();
        let one = Complex::new(1.0, 0.0);
        let q_mirror: Vec<Complex64> = (0..nm).map(|m| partner[m].map_or(one, |mm| q[mm])).collect();
        let lane = || Vec::with_capacity(n_own);
        let (mut ys, mut ya, mut p_re, mut p_im, mut q_re, mut q_im) = (lane(), lane(), lane(), lane(), lane(), lane());
        for &c in &col_c {
            for &m in &own {
                let y = ct * c * sin_mu[m];
                ys.push(y);
                ya.push(k_first * y);
                p_re.push(q[m].re);
                p_im.push(q[m].im);
                q_re.push(q_mirror[m].re);
                q_im.push(q_mirror[m].im);
            }
        }
        let zeros = || vec![0f32; n_own];
        let (mut a_re, mut a_im, mut b_re, mut b_im) = (zeros(), zeros(), zeros(), zeros());
        let (mut ok_a, mut ok_b) = (vec![false; n_own], vec![false; n_own]);
        mirrored_lanes(
            &ya,
            (&p_re, &p_im),
            (&q_re, &q_im),
            (&mut a_re, &mut a_im),
            (&mut b_re, &mut b_im),
            (&mut ok_a, &mut ok_b),
        );
        let (mut d_re, mut d_im, mut ok_d) = (zeros(), zeros(), vec![false; n_own]);
        scaled_lanes::<true>(dk, &ys, &[], &mut d_re, &mut d_im, &mut ok_d);
        // Straight into each column's rows of the four planes (every sample is written
        // once: its own or its mirror's).
        let rows = e0_re
            .chunks_exact_mut(nm_pad)
            .zip(e0_im.chunks_exact_mut(nm_pad))
            .zip(es_re.chunks_exact_mut(nm_pad).zip(es_im.chunks_exact_mut(nm_pad)));
        for (ci, ((r_e0, i_e0), (r_es, i_es))) in rows.enumerate() {
            let mut put = |m: usize, (a, d): (Complex32, Complex32)| {
                (r_e0[m], i_e0[m], r_es[m], i_es[m]) = (a.re, a.im, d.re, d.im);
            };
            for (k, &m) in own.iter().enumerate() {
                let o = ci * own.len() + k;
                let (a, d) = (Complex::new(a_re[o], a_im[o]), Complex::new(d_re[o], d_im[o]));
                match partner[m] {
                    Some(mm) => {
                        let (own_m, mirror) = if ok_a[o] & ok_b[o] & ok_d[o] {
                            ((a, d), (Complex::new(b_re[o], b_im[o]), d.conj()))
                        } else {
                            let ((a, a_neg), (d, d_neg)) = (cis_pm(ya[o]), cis_pm(dk * ys[o]));
                            ((c32(a * q[m]), c32(d)), (c32(a_neg * q[mm]), c32(d_neg)))
                        };
                        put(m, own_m);
                        put(mm, mirror);
                    }
                    None => put(
                        m,
                        if ok_a[o] & ok_d[o] {
                            (a, d)
                        } else {
                            (c32(cis(ya[o]) * q[m]), c32(cis(dk * ys[o])))
                        },
                    ),
                }
            }
        }
        // In storage order, block by block: `k_n cos(th)` once per frequency.
        let kn_ct: Vec<f64> = (0..nf).map(|n| wf.k(n) * ct).collect();
        let mut g = vec![0f32; nf * nm_pad];
        for (cm, blk) in cos_mu1.chunks(M_LANES).zip(g.chunks_exact_mut(nf * M_LANES)) {
            for (&knc, lanes) in kn_ct.iter().zip(blk.chunks_exact_mut(M_LANES)) {
                for (v, &c) in lanes.iter_mut().zip(cm) {
                    *v = (knc * c) as f32;
                }
            }
        }
        Self {
            n_freq: nf,
            n_slow: nm,
            order,
            col_start,
            r0_re,
            r0_im,
            rs_re,
            rs_im,
            b,
            e0_re,
            e0_im,
            es_re,
            es_im,
            g,
        }
    }

    /// Scatterers.
    pub fn n_scat(&self) -> usize {
        self.order.len()
    }

    /// Distinct cross-range columns.
    pub fn n_cols(&self) -> usize {
        self.col_start.len().saturating_sub(1)
    }

    /// The phase history for per-scatterer complex weights `w` (indexed like the
    /// scatterers given to [`Columns::new`]; missing weights count as 0), written into
    /// `out` (`n_freq * n_slow`, row-major). `scratch` is reused between calls.
    pub fn synth_into(&self, w: &[Complex32], scratch: &mut Vec<f32>, out: &mut [Complex32]) {
        let (nf, nm) = (self.n_freq, self.n_slow);
        let (s_re, s_im) = self.sums(w, scratch);
        for (n, row) in out.chunks_exact_mut(nm).enumerate().take(nf) {
            for (m, o) in row.iter_mut().enumerate() {
                let (k, j) = ((m / M_LANES) * nf + n, m % M_LANES);
                *o = Complex::new(s_re[k][j], s_im[k][j]);
            }
        }
    }

    /// The same history as [`Columns::synth_into`], widened to `f64` straight from the
    /// sums (the values `f32` to `f64` of its samples, bit for bit): image formation
    /// reads `f64`, and this spares it a zeroed `f32` buffer and a second pass.
    pub fn synth_history(&self, w: &[Complex32], scratch: &mut Vec<f32>) -> PhaseHistory {
        let (nf, nm) = (self.n_freq, self.n_slow);
        let (s_re, s_im) = self.sums(w, scratch);
        let mut data = Vec::with_capacity(nf * nm);
        for n in 0..nf {
            // Row n is block n of every run of `n_freq` blocks, the last one partial.
            for (mq, m0) in (0..nm).step_by(M_LANES).enumerate() {
                let k = mq * nf + n;
                let len = (nm - m0).min(M_LANES);
                let (re, im) = (&s_re[k][..len], &s_im[k][..len]);
                data.extend(re.iter().zip(im).map(|(&r, &i)| Complex::new(r as f64, i as f64)));
            }
        }
        PhaseHistory {
            n_freq: nf,
            n_slow: nm,
            data,
        }
    }

    /// The history's samples `S(n, m)` in `scratch` (resized as needed), in blocks of
    /// [`M_LANES`] (`L`) slow-time samples, `[(m / L) * n_freq + n][m % L]`, real and
    /// imaginary planes.
    ///
    /// Every sum is formed in the same order as one column at a time, one group of
    /// `COL_LANES` (8) scatterers at a time would: per lane, groups in order; per sample
    /// of `S`, columns in order. Two groups and two columns go through the loops
    /// together only so that the accumulators are loaded and stored once for both.
    fn sums<'a>(&self, w: &[Complex32], scratch: &'a mut Vec<f32>) -> (&'a [[f32; M_LANES]], &'a [[f32; M_LANES]]) {
        let (nf, nm) = (self.n_freq, self.n_slow);
        let nm_pad = nm.div_ceil(M_LANES) * M_LANES;
        scratch.clear();
        scratch.resize(4 * nf * COL_LANES + 2 * nf * nm_pad, 0.0);
        let (lanes, s) = scratch.split_at_mut(4 * nf * COL_LANES);
        let (lanes, _) = lanes.as_chunks_mut::<{ 4 * COL_LANES }>();
        let (s_re, s_im) = s.split_at_mut(nf * nm_pad);
        let (s_re, _) = s_re.as_chunks_mut::<M_LANES>();
        let (s_im, _) = s_im.as_chunks_mut::<M_LANES>();
        let mut uv = vec![[[FM::default(); 4]; 2]; nf];
        // All eight lanes of a column in one pass with AVX2, four at a time with SSE2
        // (each lane adds the same terms in the same order either way).
        if is_wide() {
            wide(
                #[inline(always)]
                || self.sum_columns::<8>(w, lanes, &mut uv, s_re, s_im),
            );
        } else {
            self.sum_columns::<4>(w, lanes, &mut uv, s_re, s_im);
        }
        (s_re, s_im)
    }

    /// Every column's sums ([`Columns::column_sums`], `J` lanes at a time) added into
    /// `S` ([`Columns::accumulate`]), two columns at a time.
    #[inline(always)]
    fn sum_columns<const J: usize>(
        &self,
        w: &[Complex32],
        lanes: &mut [[f32; 4 * COL_LANES]],
        uv: &mut [[[FM; 4]; 2]],
        s_re: &mut [[f32; M_LANES]],
        s_im: &mut [[f32; M_LANES]],
    ) {
        let n_cols = self.n_cols();
        let mut c = 0;
        while c < n_cols {
            self.column_sums::<J>(c, w, lanes, uv, 0);
            if c + 1 < n_cols {
                self.column_sums::<J>(c + 1, w, lanes, uv, 1);
                self.accumulate([c, c + 1], uv, s_re, s_im);
                c += 2;
            } else {
                self.accumulate([c], uv, s_re, s_im);
                c += 1;
            }
        }
    }

    /// `U_col(n)`, `V_col(n)` of column `c` into `uv[n][slot]` (`[U.re, U.im, V.re, V.im]`,
    /// each splat over [`M_LANES`]): lanes of scatterers advance along frequency
    /// together, `J` (4 or 8) at a time, each lane accumulating on its own
    /// (vectorisable; `J` changes the instructions, not the sums); lanes are summed in
    /// a fixed order at the end of the column.
    #[inline(always)]
    fn column_sums<const J: usize>(
        &self,
        c: usize,
        w: &[Complex32],
        lanes: &mut [[f32; 4 * COL_LANES]],
        uv: &mut [[[FM; 4]; 2]],
        slot: usize,
    ) {
        const L: usize = COL_LANES;
        let (lo, hi) = (self.col_start[c], self.col_start[c + 1]);
        // `J` lanes at a time (all eight, one AVX2 register per plane, or each half of
        // four, one SSE2 register), two groups per pass: the accumulators are loaded and
        // stored once for both.
        for half in 0..L / J {
            // The first pass starts the accumulators from 0.0 itself (no separate fill).
            let l0 = half * J;
            let mut k0 = lo;
            while k0 < hi || k0 == lo {
                match (k0 == lo, k0 + L < hi) {
                    (true, true) => self.group_pass::<2, true, J>(k0, hi, l0, w, lanes),
                    (true, false) => self.group_pass::<1, true, J>(k0, hi, l0, w, lanes),
                    (false, true) => self.group_pass::<2, false, J>(k0, hi, l0, w, lanes),
                    (false, false) => self.group_pass::<1, false, J>(k0, hi, l0, w, lanes),
                }
                k0 += if k0 + L < hi { 2 * L } else { L };
            }
        }
        for (acc, x) in lanes.iter().zip(uv.iter_mut()) {
            let sum = |j: usize| FM([acc[j * L..(j + 1) * L].iter().sum(); M_LANES]);
            x[slot] = [sum(0), sum(1), sum(2), sum(3)];
        }
    }

    /// Adds lanes `l0..l0 + J` of `G` consecutive groups of [`COL_LANES`]
    /// scatterers from `k0` (those below `hi`; missing ones are zero) to the lane
    /// accumulators, group by group for every lane and frequency; with `INIT` the
    /// accumulators start from 0.0 (the column's first pass).
    #[inline(always)]
    fn group_pass<const G: usize, const INIT: bool, const J: usize>(
        &self,
        k0: usize,
        hi: usize,
        l0: usize,
        w: &[Complex32],
        lanes: &mut [[f32; 4 * COL_LANES]],
    ) {
        const L: usize = COL_LANES;
        let zero = Complex::new(0.0f32, 0.0);
        let mut tr = [[0f32; J]; G];
        let mut ti = [[0f32; J]; G];
        let mut sr = [[0f32; J]; G];
        let mut si = [[0f32; J]; G];
        let mut bl = [[0f32; J]; G];
        for g in 0..G {
            // The group's lanes as slices of one length: one bounds check per plane.
            let first = (k0 + g * L + l0).min(hi);
            let ks = first..(first + J).min(hi);
            let order = &self.order[ks.clone()];
            let (r_re, r_im) = (&self.r0_re[ks.clone()], &self.r0_im[ks.clone()]);
            let (s_re, s_im) = (&self.rs_re[ks.clone()], &self.rs_im[ks.clone()]);
            let b = &self.b[ks];
            for l in 0..order.len().min(J) {
                let wi = w.get(order[l] as usize).copied().unwrap_or(zero);
                let t = wi * Complex::new(r_re[l], r_im[l]);
                (tr[g][l], ti[g][l]) = (t.re, t.im);
                (sr[g][l], si[g][l]) = (s_re[l], s_im[l]);
                bl[g][l] = b[l];
            }
        }
        for acc in lanes.iter_mut() {
            if INIT {
                for plane in 0..4 {
                    acc[plane * L + l0..plane * L + l0 + J].fill(0.0);
                }
            }
            for g in 0..G {
                for l in 0..J {
                    acc[l0 + l] += tr[g][l];
                    acc[L + l0 + l] += ti[g][l];
                    acc[2 * L + l0 + l] += bl[g][l] * tr[g][l];
                    acc[3 * L + l0 + l] += bl[g][l] * ti[g][l];
                }
            }
            for g in 0..G {
                for l in 0..J {
                    let nr = tr[g][l] * sr[g][l] - ti[g][l] * si[g][l];
                    ti[g][l] = tr[g][l] * si[g][l] + ti[g][l] * sr[g][l];
                    tr[g][l] = nr;
                }
            }
        }
    }

    /// `S(n, m) += E_col(n, m) (U_col(n) + j G(n, m) V_col(n))` for the `C` columns
    /// `cols` in order (their sums in `uv[n][0..C]`), [`M_LANES`] slow-time samples at
    /// a time with their `E_col` recursions held in registers along frequency. `S` and
    /// `G` are in blocks of `M_LANES` samples, so each block runs over contiguous rows.
    #[inline(always)]
    fn accumulate<const C: usize>(
        &self,
        cols: [usize; C],
        uv: &[[[FM; 4]; 2]],
        s_re: &mut [[f32; M_LANES]],
        s_im: &mut [[f32; M_LANES]],
    ) {
        const J: usize = M_LANES;
        let nf = self.n_freq;
        let q = self.n_slow.div_ceil(J);
        let (g4, _) = self.g.as_chunks::<J>();
        let at = |v: &[f32], o: usize| v.as_chunks::<J>().0.get(o).copied().unwrap_or([0.0; J]);
        for (mq, ((g, sr), si)) in g4
            .chunks_exact(nf)
            .zip(s_re.chunks_exact_mut(nf))
            .zip(s_im.chunks_exact_mut(nf))
            .enumerate()
            .take(q)
        {
            let mut er = [[0f32; J]; C];
            let mut ei = [[0f32; J]; C];
            let mut esr = [[0f32; J]; C];
            let mut esi = [[0f32; J]; C];
            for (k, &c) in cols.iter().enumerate() {
                let o = c * q + mq;
                (er[k], ei[k]) = (at(&self.e0_re, o), at(&self.e0_im, o));
                (esr[k], esi[k]) = (at(&self.es_re, o), at(&self.es_im, o));
            }
            for (((&g, s_r), s_i), uvn) in g.iter().zip(sr.iter_mut()).zip(si.iter_mut()).zip(uv) {
                // Local copies: through the references the compiler no longer
                // vectorises the block of samples.
                let (mut sr, mut si) = (*s_r, *s_i);
                for k in 0..C {
                    let [FM(ur), FM(ui), FM(vr), FM(vi)] = uvn[k];
                    for j in 0..J {
                        let xr = ur[j] - g[j] * vi[j];
                        let xi = ui[j] + g[j] * vr[j];
                        let (a, b) = (er[k][j], ei[k][j]);
                        sr[j] += a * xr - b * xi;
                        si[j] += a * xi + b * xr;
                        er[k][j] = a * esr[k][j] - b * esi[k][j];
                        ei[k][j] = a * esi[k][j] + b * esr[k][j];
                    }
                }
                (*s_r, *s_i) = (sr, si);
            }
        }
    }

    /// The phase history with unit weights (no speckle).
    pub fn synth_unit(&self) -> PhaseHistory {
        let w = vec![Complex::new(1.0f32, 0.0); self.n_scat()];
        self.synth_history(&w, &mut Vec::new())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sal_waveform_numbers() {
        let wf = Waveform::new(Look::new(0.0, 17.0), 1.5e-6, 0.2, 51, 51, 0.0);
        assert!((wf.f0 - 199.86e12).abs() < 0.01e12);
        assert!((wf.df * 51.0 - 749.48e6).abs() < 0.01e6);
        assert!((wf.daz * 51.0 - 3.921e-6).abs() < 0.001e-6);
        assert!((wf.dk() - std::f64::consts::TAU / (51.0 * 0.2)).abs() < 1e-9);
    }

    /// `group_by_key` orders exactly as sorting `(key, index)` pairs did: ray-grid-like
    /// keys (few columns, rounding neighbours), all-distinct keys (table regrowth),
    /// extremes and the empty set.
    #[test]
    fn grouping_matches_the_sort() {
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut sets: Vec<Vec<i64>> = vec![Vec::new(), vec![i64::MIN, i64::MAX, 0, -1, i64::MAX, 0]];
        sets.push(
            (0..5000)
                .map(|_| (next() % 97) as i64 * 70_000_000 - 3_000_000_000)
                .collect(),
        );
        sets.push(
            (0..5000)
                .map(|_| (next() % 97) as i64 * 7 + (next() % 2) as i64)
                .collect(),
        );
        sets.push((0..3000).map(|_| next() as i64).collect());
        for keys in &sets {
            let mut pairs: Vec<(i64, u32)> = keys.iter().enumerate().map(|(i, &k)| (k, i as u32)).collect();
            pairs.sort_unstable();
            let (order, col_start) = group_by_key(keys);
            assert_eq!(order, pairs.iter().map(|p| p.1).collect::<Vec<_>>());
            let mut starts: Vec<usize> = (0..pairs.len())
                .filter(|&k| k == 0 || pairs[k].0 != pairs[k - 1].0)
                .collect();
            starts.push(keys.len());
            assert_eq!(col_start, starts);
        }
    }

    /// `cis_pm` is `(cis(x), cis(-x))` bit for bit (`Columns::new` relies on it for
    /// mirrored slow-time samples).
    #[test]
    fn odd_cis() {
        for y in crate::num::spread_values(200_000) {
            let (a, b) = cis_pm(y);
            let bits = |z: Complex64| (z.re.to_bits(), z.im.to_bits());
            assert_eq!((bits(a), bits(b)), (bits(cis(y)), bits(cis(-y))), "cis_pm({y:e})");
        }
        for y in [0.0, -0.0, TAU, -TAU, 1.4229499255407953e15] {
            let (a, b) = cis_pm(y);
            let bits = |z: Complex64| (z.re.to_bits(), z.im.to_bits());
            assert_eq!((bits(a), bits(b)), (bits(cis(y)), bits(cis(-y))), "cis_pm({y:e})");
        }
        // NaN signs are not specified; both are NaN.
        for y in [f64::INFINITY, f64::NAN] {
            let (a, b) = cis_pm(y);
            assert!(a.re.is_nan() && a.im.is_nan() && b.re.is_nan() && b.im.is_nan());
        }
    }

    /// The grouped factors and history as `Columns` formed them before the speed-up
    /// (sorted `(key, index)` pairs, `f64::round`, one `cis` pair per column and
    /// sample, one column and one group of lanes at a time), for the bit-for-bit
    /// comparison below.
    fn reference_columns(pos: &[DVec3], amp: &[f64], wf: &Waveform, w: &[Complex32]) -> (Vec<u32>, Vec<Complex32>) {
        let n_scat = pos.len().min(amp.len());
        let (nf, nm) = (wf.n_freq, wf.n_slow);
        let (s_az, c_az) = wf.az0.sin_cos();
        let s_c = DVec3::new(wf.el.cos() * c_az, wf.el.cos() * s_az, wf.el.sin());
        let cross = |h: DVec3| -h.x * s_az + h.y * c_az;
        let cis_old = |x: f64| {
            let (s, c) = (x - TAU * (x / TAU).round()).sin_cos();
            Complex::new(c, s)
        };
        let mut keyed: Vec<(i64, u32)> = (0..n_scat)
            .map(|i| ((cross(pos[i]) / COLUMN_TOL).round() as i64, i as u32))
            .collect();
        keyed.sort_unstable();
        let (mut order, mut col_start, mut col_c, mut last) = (Vec::new(), Vec::new(), Vec::new(), None);
        for (k, &(key, i)) in keyed.iter().enumerate() {
            if last != Some(key) {
                last = Some(key);
                col_c.push(cross(pos[i as usize]));
                col_start.push(k);
            }
            order.push(i);
        }
        col_start.push(n_scat);
        let (k_first, dk) = (wf.k(0), wf.dk());
        let c32 = |z: Complex64| Complex::new(z.re as f32, z.im as f32);
        let (mut r0, mut r_step, mut b) = (Vec::new(), Vec::new(), Vec::new());
        for &i in &order {
            let h = pos[i as usize];
            let x = h.dot(s_c);
            r0.push(c32(cis_old(k_first * x) * amp[i as usize]));
            r_step.push(c32(cis_old(dk * x)));
            b.push((h.x * c_az + h.y * s_az) as f32);
        }
        let ct = wf.el.cos();
        let sin_mu: Vec<f64> = (0..nm).map(|m| wf.mu(m).sin()).collect();
        let cos_mu1: Vec<f64> = (0..nm).map(|m| -2.0 * (0.5 * wf.mu(m)).sin().powi(2)).collect();
        let q: Vec<Complex64> = (0..nm).map(|m| cis_old(wf.qpe_phase(m))).collect();
        let (mut e0, mut e_step) = (Vec::new(), Vec::new());
        for &c in &col_c {
            for m in 0..nm {
                let y = ct * c * sin_mu[m];
                e0.push(c32(cis_old(k_first * y) * q[m]));
                e_step.push(c32(cis_old(dk * y)));
            }
        }
        let g: Vec<f32> = (0..nf * nm)
            .map(|o| (wf.k(o / nm) * ct * cos_mu1[o % nm]) as f32)
            .collect();
        const L: usize = COL_LANES;
        let zero = Complex::new(0.0f32, 0.0);
        let mut s = vec![zero; nf * nm];
        for c in 0..col_c.len() {
            let mut lanes = vec![[0f32; 4 * L]; nf];
            let (lo, hi) = (col_start[c], col_start[c + 1]);
            for k0 in (lo..hi).step_by(L) {
                let (mut tr, mut ti, mut sr, mut si, mut bl) = ([0f32; L], [0f32; L], [0f32; L], [0f32; L], [0f32; L]);
                for (l, k) in (k0..(k0 + L).min(hi)).enumerate() {
                    let t = w.get(order[k] as usize).copied().unwrap_or(zero) * r0[k];
                    (tr[l], ti[l], sr[l], si[l], bl[l]) = (t.re, t.im, r_step[k].re, r_step[k].im, b[k]);
                }
                for acc in lanes.iter_mut() {
                    for l in 0..L {
                        acc[l] += tr[l];
                        acc[L + l] += ti[l];
                        acc[2 * L + l] += bl[l] * tr[l];
                        acc[3 * L + l] += bl[l] * ti[l];
                        let nr = tr[l] * sr[l] - ti[l] * si[l];
                        ti[l] = tr[l] * si[l] + ti[l] * sr[l];
                        tr[l] = nr;
                    }
                }
            }
            let mut e: Vec<Complex32> = e0[c * nm..(c + 1) * nm].to_vec();
            for (n, acc) in lanes.iter().enumerate() {
                let sum = |j: usize| acc[j * L..(j + 1) * L].iter().sum::<f32>();
                let (ur, ui, vr, vi) = (sum(0), sum(1), sum(2), sum(3));
                for m in 0..nm {
                    let gm = g[n * nm + m];
                    let (xr, xi) = (ur - gm * vi, ui + gm * vr);
                    let (er, ei) = (e[m].re, e[m].im);
                    let d = e_step[c * nm + m];
                    s[n * nm + m].re += er * xr - ei * xi;
                    s[n * nm + m].im += er * xi + ei * xr;
                    e[m] = Complex::new(er * d.re - ei * d.im, er * d.im + ei * d.re);
                }
            }
        }
        (order, s)
    }

    /// `Columns` gives the same bits as the reference on odd and even history sizes
    /// (mirrored samples with and without a centre, slow time not a multiple of
    /// [`M_LANES`]), single-scatterer and partial-group columns, an odd and an even
    /// column count, and weights missing for some scatterers.
    #[test]
    fn columns_match_the_reference_bit_for_bit() {
        let mut x: u64 = 0x0123_4567_89ab_cdef;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        for (k, &(nf, nm, n_cols, qpe)) in [
            (51, 51, 59, 0.0),
            (2, 2, 1, 0.5),
            (7, 5, 4, 2.0),
            (64, 63, 12, 0.0),
            (33, 64, 7, 1.0),
        ]
        .iter()
        .enumerate()
        {
            let look = Look::new(17.0 + 40.0 * k as f64, 11.0 + 7.0 * k as f64);
            let wf = Waveform::new(look, 1.5e-6, 0.2, nf, nm, qpe);
            // In the first case, one more column at cross-range exactly 0 (points on
            // the z axis), one of them at the origin: phases of exactly 0, whose zero
            // sines are never vouched for (a column's pair falls back on its step), so
            // the library forms them.
            let extra = if k == 0 { 4 } else { 0 };
            let mut pos: Vec<DVec3> = (0..extra).map(|z| DVec3::new(0.0, 0.0, 0.3 * z as f64)).collect();
            for c in 0..n_cols {
                // Column sizes 1, 3, 8, 9, 16, 17, ... (partial groups, exact groups).
                let size = [1, 3, 8, 9, 16, 17, 40, 70][c % 8];
                let cc = (c as f64 - n_cols as f64 / 2.0) * 0.07;
                for _ in 0..size {
                    let p = DVec3::new(4.0 * next() - 2.0, 4.0 * next() - 2.0, 2.0 * next());
                    pos.push(p + (cc - p.dot(look.v())) * look.v());
                }
            }
            // Interleave the columns as a ray grid's row-major hits do.
            let n = pos.len();
            let perm: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
            let pos: Vec<DVec3> = if n.is_multiple_of(7919) {
                pos
            } else {
                perm.iter().map(|&i| pos[i]).collect()
            };
            let amp: Vec<f64> = (0..n).map(|_| 0.2 + next()).collect();
            let w: Vec<Complex32> = (0..n.saturating_sub(2))
                .map(|_| Complex::new(next() as f32 - 0.5, next() as f32 - 0.5))
                .collect();
            let cols = Columns::new(&pos, &amp, &wf);
            assert_eq!(cols.n_cols(), n_cols + usize::from(extra > 0), "{nf} x {nm}");
            let (order, want) = reference_columns(&pos, &amp, &wf, &w);
            assert_eq!(cols.order, order);
            let mut got = vec![Complex::new(0.0f32, 0.0); nf * nm];
            cols.synth_into(&w, &mut Vec::new(), &mut got);
            let bits = |v: &[Complex32]| v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{nf} x {nm}, {n_cols} columns");
            // The f64 history is the same samples widened (narrowing undoes widening
            // exactly, so equal bits after it are equal values before).
            let wide = cols.synth_history(&w, &mut Vec::new());
            assert_eq!((wide.n_freq, wide.n_slow), (nf, nm));
            let narrowed: Vec<Complex32> = wide
                .data
                .iter()
                .map(|z| Complex::new(z.re as f32, z.im as f32))
                .collect();
            assert_eq!(bits(&narrowed), bits(&got), "{nf} x {nm}, {n_cols} columns, f64");
        }
    }

    #[test]
    fn separable_matches_exact_for_sal() {
        let wf = Waveform::new(Look::new(33.0, 17.0), 1.5e-6, 0.2, 51, 51, 1.0);
        let pts: Vec<DVec3> = (0..37)
            .map(|i| {
                let t = i as f64;
                DVec3::new(
                    3.0 * (t * 0.37).sin(),
                    3.0 * (t * 0.71).cos(),
                    2.0 * (t * 0.13).sin().abs(),
                )
            })
            .collect();
        let amps: Vec<f64> = (0..37).map(|i| 0.5 + (i % 5) as f64 * 0.1).collect();
        let exact = synth_exact(
            &pts.iter()
                .zip(&amps)
                .map(|(&p, &a)| (p, Complex::new(a, 0.0)))
                .collect::<Vec<_>>(),
            &wf,
        );
        let sep = Separable::new(&pts, &amps, &wf).synth_unit();
        let scale: f64 = amps.iter().sum();
        let err = exact
            .data
            .iter()
            .zip(&sep.data)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(err / scale < 3e-4, "separable error {err} (scale {scale})");
        // Grouped by cross-range: no cross term dropped, so much closer to exact.
        let mut pos = pts.clone();
        let look = Look::new(33.0, 17.0);
        // Put several scatterers on each of a few cross-range columns, as a ray grid does.
        for (i, p) in pos.iter_mut().enumerate() {
            let c = (i % 4) as f64 * 1.3 - 2.0;
            *p += (c - p.dot(look.v())) * look.v();
        }
        let exact = synth_exact(
            &pos.iter()
                .zip(&amps)
                .map(|(&p, &a)| (p, Complex::new(a, 0.0)))
                .collect::<Vec<_>>(),
            &wf,
        );
        let cols = Columns::new(&pos, &amps, &wf);
        assert_eq!(cols.n_cols(), 4);
        let grouped = cols.synth_unit();
        let err = exact
            .data
            .iter()
            .zip(&grouped.data)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(err / scale < 2e-5, "grouped error {err} (scale {scale})");
    }
}
