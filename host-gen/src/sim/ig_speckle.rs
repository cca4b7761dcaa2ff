//! CAD (IG) images that carry the SAL sensor's statistics (`DESIGN.md` section 5a).
//!
//! An IG amplitude image is the expectation of a SAL image: `IG^2 = E[SAL^2]` pixel by
//! pixel (same scatterers, same `fc`, same Dirichlet point-spread function) when the
//! IG is formed on the SAL scatterer grid, which is what the `ig-speckle` source does
//! ([`IgSpeckleParams::default`], [`crate::ig::ig_image_by_columns`]). The IG ray
//! grid itself (refine 1, 4x sparser) is not the SAL mean: measured over the
//! built-in targets (examples/sal_gap.rs, 15 looks at el 17, the mean of 200 single
//! SAL looks) its dB Pearson against `E[SAL^2]` is 0.991 against 0.9985 for the SAL
//! grid, and at SA 80 it puts 0.947 of the 20 dB support above the quantization
//! floor where SAL puts 0.963 (SAL grid: 0.963); its nQ-4 mean-level map differs
//! from SAL's by 0.046 per pixel (SAL grid: 0.013, the noise of 100 copies). That
//! mean-image error, not the speckle statistics, was what kept ig-speckle templates
//! below SAL-trained ones at every SA. Given the right mean, a pixel's marginal is
//! exact in every model here (a SAL pixel is a sum of complex Gaussians: exponential
//! per look, Gamma(SA) over SA looks), and templates (per-pixel level means and
//! probabilities) depend on the joint statistics only through the image peak that
//! sets the floor: the first-order model's peak is 1.7% higher in intensity than
//! SAL's at SA 1 (2.52 against 2.47 times the mean peak) and within 0.1-1% at SA
//! 5-80. The models add the sensor's randomness without a phase history:
//!
//! - [`first_order`]: `I = IG^2 G`, `G ~ Gamma(SA, 1/SA)` independently per pixel
//!   ([`gamma_variate`], ChaCha8 stream 0 of the copy's seed); the image is `sqrt(I)`.
//! - [`Correlated`]: per look a circular complex Gaussian field shaped by the PSF. The
//!   IG intensity is deconvolved (Richardson-Lucy, non-negative) onto scatterer
//!   densities on the half-pixel lattice (the SAL simulator's scatterers are sub-pixel
//!   too), each lattice site gets `CN(0, 1)` per look, the field is imaged through the
//!   51-sample Dirichlet PSF (QPE included, exactly as a phase history would be), and a
//!   deterministic per-pixel gain makes the mean intensity exactly the target
//!   ([`qpe_blur`] of `IG^2`). Looks are averaged in intensity. Measured against SAL
//!   (tests/sim_ig_speckle.rs, examples/speckle_models.rs) it reproduces the mean and
//!   contrast exactly but only part of SAL's neighbour intensity correlation (0.03 of
//!   0.10 cross-range, 0.04-0.06 of 0.14-0.35 in range): SAL's correlation comes
//!   largely from its scatterer sampling, which the IG image does not record (the
//!   ray grid is 0.35 pixel across the line of sight, which on a horizontal surface
//!   at el 15 is 0.35 cot 15 = 1.3 pixels in range: sparse, hence correlated,
//!   sub-pixel structure). The deconvolution is underdetermined (four lattice sites
//!   per pixel), so Richardson-Lucy converges to an exact fit near its start within
//!   about 30 iterations; more change nothing measurable.
//! - [`qpe_blur`] / [`qpe_intensity_psf`]: the expected intensity under a quadratic
//!   phase error, `IG^2` convolved in cross-range with the QPE's own unit-sum
//!   intensity PSF.
//! - [`level_probabilities`]: the analytic per-pixel quantization level probabilities
//!   of the first-order model, the floor conditioned on the random image peak
//!   (exactly, through the product of the other pixels' CDFs).
//!
//! Everything random is a function of the seed only: copy `k` of a family seeded `s`
//! uses [`derive_seed`]`(s, k)`, look `l` of an image reads ChaCha8 stream `l`.

use std::fmt;

use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rustfft::num_complex::{Complex, Complex32, Complex64};
use rustfft::{Fft, FftPlannerScalar};

use super::speckle::{derive_seed, fill_cn01, look_rng};
use crate::ig::{IgParams, dirichlet_power};
use crate::image::Image;
use crate::raycast::GridSpec;

/// Which speckle model the `ig-speckle` source applies to the IG image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeckleModel {
    /// Independent per-pixel Gamma(SA) intensity ([`first_order`]).
    #[default]
    FirstOrder,
    /// A complex Gaussian field shaped by the point-spread function ([`Correlated`]).
    Correlated,
}

/// The `ig-speckle` source (`DESIGN.md` section 5a): an IG amplitude image, blurred
/// by the QPE's intensity PSF when `qpe != 0`, then speckled by `model` with `sa`
/// looks. Seeded per image; the IG itself is deterministic.
#[derive(Clone, Debug, PartialEq)]
pub struct IgSpeckleParams {
    /// The IG image the speckle is applied to (its grid is the source's grid).
    pub ig: IgParams,
    /// Speckle looks averaged in intensity (1..=100000).
    pub sa: usize,
    /// Quadratic phase error the expected intensity is blurred by, radians.
    pub qpe: f64,
    /// The speckle model.
    pub model: SpeckleModel,
}

impl Default for IgSpeckleParams {
    /// SA 1, no QPE, first-order speckle, and the IG formed on the SAL scatterer grid
    /// ([`GridSpec::sal`]): its intensity is then `E[SAL^2]` of the same look exactly
    /// (the IG ray grid, 4x sparser, misses faint pixels: see the module notes).
    fn default() -> Self {
        Self {
            ig: IgParams {
                spec: GridSpec::sal(),
                ..IgParams::default()
            },
            sa: 1,
            qpe: 0.0,
            model: SpeckleModel::FirstOrder,
        }
    }
}

impl IgSpeckleParams {
    /// Checks `sa` and `qpe` (the IG parameters are checked when the IG is formed).
    pub fn validate(&self) -> Result<(), IgSpeckleError> {
        check_sa(self.sa)?;
        if !self.qpe.is_finite() {
            return bad(format!("qpe {}: expected a finite phase in radians", self.qpe));
        }
        Ok(())
    }
}

/// One IG image prepared for many speckle draws under [`IgSpeckleParams`]: the
/// QPE-blurred expected amplitude (first-order) or the deconvolved field model
/// (correlated), built once; [`PreparedIgSpeckle::image`] then draws one copy.
#[derive(Debug)]
pub struct PreparedIgSpeckle {
    sa: usize,
    model: Prepared,
}

#[derive(Debug)]
enum Prepared {
    FirstOrder(Image),
    Correlated(Box<Correlated>),
}

impl PreparedIgSpeckle {
    /// Prepares the IG amplitude image `ig` under `p` (`p.ig` is not used here: `ig`
    /// is already formed).
    pub fn new(ig: &Image, p: &IgSpeckleParams) -> Result<Self, IgSpeckleError> {
        p.validate()?;
        let model = match p.model {
            SpeckleModel::FirstOrder => Prepared::FirstOrder(if p.qpe == 0.0 {
                check_image(ig)?;
                ig.clone()
            } else {
                qpe_blur(ig, p.qpe)?
            }),
            SpeckleModel::Correlated => Prepared::Correlated(Box::new(Correlated::new(
                ig,
                &CorrelatedOptions {
                    qpe: p.qpe,
                    ..CorrelatedOptions::default()
                },
            )?)),
        };
        Ok(Self { sa: p.sa, model })
    }

    /// The expected intensity every copy has on average (`qpe_blur(IG)^2`), row-major.
    pub fn expected_intensity(&self) -> Vec<f64> {
        match &self.model {
            Prepared::FirstOrder(e) => e.data.iter().map(|a| a * a).collect(),
            Prepared::Correlated(c) => c.expected_intensity().to_vec(),
        }
    }

    /// Speckle looks SA.
    pub fn sa(&self) -> usize {
        self.sa
    }

    /// The first-order model's expected amplitude image (the QPE-blurred IG whose
    /// square every copy's intensity has as mean), `None` for the correlated model.
    pub fn first_order_amplitude(&self) -> Option<&Image> {
        match &self.model {
            Prepared::FirstOrder(e) => Some(e),
            Prepared::Correlated(_) => None,
        }
    }

    /// The speckled copy of seed `seed` (a function of the seed only).
    pub fn image(&self, seed: u64) -> Result<Image, IgSpeckleError> {
        match &self.model {
            Prepared::FirstOrder(e) => first_order(e, self.sa, seed),
            Prepared::Correlated(c) => c.image(self.sa, seed),
        }
    }
}

/// One `ig-speckle` image of the IG amplitude image `ig`:
/// [`PreparedIgSpeckle::new`] then [`PreparedIgSpeckle::image`].
pub fn ig_speckle(ig: &Image, p: &IgSpeckleParams, seed: u64) -> Result<Image, IgSpeckleError> {
    PreparedIgSpeckle::new(ig, p)?.image(seed)
}

/// Why a speckle model could not be built or evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum IgSpeckleError {
    /// A parameter is out of range (the message names it).
    Params(String),
}

impl fmt::Display for IgSpeckleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IgSpeckleError::Params(s) => write!(f, "ig-speckle: {s}"),
        }
    }
}

impl std::error::Error for IgSpeckleError {}

fn bad<T>(s: String) -> Result<T, IgSpeckleError> {
    Err(IgSpeckleError::Params(s))
}

fn check_image(ig: &Image) -> Result<(), IgSpeckleError> {
    if ig.rows == 0 || ig.cols == 0 || ig.data.len() != ig.rows * ig.cols {
        return bad(format!(
            "image {} x {} with {} pixels: expected a non-empty row-major image",
            ig.rows,
            ig.cols,
            ig.data.len()
        ));
    }
    if ig.data.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
        return bad("image has a negative or non-finite amplitude".into());
    }
    Ok(())
}

fn check_sa(sa: usize) -> Result<(), IgSpeckleError> {
    if sa == 0 || sa > 100_000 {
        return bad(format!("sa {sa}: expected 1..100000 speckle looks"));
    }
    Ok(())
}

// ---------------------------------------------------------------- random variates

fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    // 53 bits in (0, 1): never 0, so ln is finite.
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / 9_007_199_254_740_992.0)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller, one of the pair (simple and portable; the stream is specified).
    let u1 = uniform(rng);
    let u2 = uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Integer shapes up to this are drawn as a sum of exponentials ([`gamma_variate`]).
pub const EXP_SUM_MAX_SHAPE: f64 = 16.0;

/// One `Gamma(shape, 1)` variate, `shape >= 1`: for an integer shape up to
/// [`EXP_SUM_MAX_SHAPE`] the sum of `shape` unit exponentials, `-ln(U_1 ... U_shape)`
/// (one logarithm, exact in distribution, several times cheaper at the SA of a
/// single-look sensor); otherwise Marsaglia and Tsang (2000).
pub fn gamma_variate(rng: &mut ChaCha8Rng, shape: f64) -> f64 {
    if shape.fract() == 0.0 && (1.0..=EXP_SUM_MAX_SHAPE).contains(&shape) {
        // Each uniform is at least 2^-54, so 16 of them stay far above the smallest
        // normal f64 (2^-1022).
        let mut p = 1.0;
        for _ in 0..shape as usize {
            p *= uniform(rng);
        }
        return -p.ln();
    }
    let d = shape.max(1.0) - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = normal(rng);
        let t = 1.0 + c * x;
        if t <= 0.0 {
            continue;
        }
        let v = t * t * t;
        let u = uniform(rng);
        let x2 = x * x;
        if u < 1.0 - 0.0331 * x2 * x2 || u.ln() < 0.5 * x2 + d * (1.0 - v + v.ln()) {
            return d * v;
        }
    }
}

// ---------------------------------------------------------------- first-order model

/// The first-order model: `sqrt(IG^2 G)`, `G ~ Gamma(sa, 1/sa)` (unit mean, contrast
/// `1/sqrt(sa)`) independently per pixel, drawn in row-major order from ChaCha8
/// stream 0 of `seed`.
pub fn first_order(ig: &Image, sa: usize, seed: u64) -> Result<Image, IgSpeckleError> {
    check_image(ig)?;
    check_sa(sa)?;
    let mut rng = look_rng(seed, 0);
    let inv = 1.0 / sa as f64;
    let data = ig
        .data
        .iter()
        .map(|&a| {
            // Draw for every pixel, zero or not, so a pixel's draw never depends on others.
            let g = gamma_variate(&mut rng, sa as f64) * inv;
            a * g.sqrt()
        })
        .collect();
    Ok(Image {
        rows: ig.rows,
        cols: ig.cols,
        data,
    })
}

/// `k` first-order copies, copy `i` seeded [`derive_seed`]`(seed, i)`; in parallel,
/// the same bits whatever the thread count.
pub fn first_order_copies(ig: &Image, sa: usize, k: usize, seed: u64) -> Result<Vec<Image>, IgSpeckleError> {
    (0..k)
        .into_par_iter()
        .map(|i| first_order(ig, sa, derive_seed(seed, i as u64)))
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

// ---------------------------------------------------------------- QPE blur

/// The unit-sum cross-range intensity PSF of a quadratic phase error `qpe` on an
/// `n`-sample aperture (`n` odd): `k(d) = |h_QPE(d)|^2 / sum`, `h_QPE(d) = (1/n)
/// sum_m exp(j qpe ((m - mc)/mc)^2) exp(j 2 pi (m - mc) d / n)`, for integer pixel
/// offsets `d`, stored circularly (`out[d mod n]`). `qpe = 0` gives the unit impulse.
pub fn qpe_intensity_psf(qpe: f64, n: usize) -> Vec<f64> {
    let n = n.max(1);
    let mc = (n - 1) / 2;
    let nf = n as f64;
    let mut out = vec![0.0; n];
    for (d, o) in out.iter_mut().enumerate() {
        let mut z = Complex64::new(0.0, 0.0);
        for m in 0..n {
            let t = m as f64 - mc as f64;
            let q = if mc == 0 { 0.0 } else { qpe * (t / mc as f64).powi(2) };
            z += Complex64::from_polar(1.0, q + std::f64::consts::TAU * t * d as f64 / nf);
        }
        *o = (z / nf).norm_sqr();
    }
    let s: f64 = out.iter().sum();
    if s > 0.0 {
        out.iter_mut().for_each(|x| *x /= s);
    }
    out
}

/// The QPE-aware expected intensity `IG^2 (*) k_QPE` (circular convolution along
/// columns, [`qpe_intensity_psf`]), returned as an amplitude image (`sqrt`). Power is
/// preserved.
pub fn qpe_blur(ig: &Image, qpe: f64) -> Result<Image, IgSpeckleError> {
    check_image(ig)?;
    if !qpe.is_finite() {
        return bad(format!("qpe {qpe}: expected a finite phase in radians"));
    }
    let int = blur_intensity(
        &ig.data.iter().map(|a| a * a).collect::<Vec<_>>(),
        ig.rows,
        ig.cols,
        qpe,
    );
    Ok(Image {
        rows: ig.rows,
        cols: ig.cols,
        data: int.iter().map(|x| x.max(0.0).sqrt()).collect(),
    })
}

fn blur_intensity(int: &[f64], rows: usize, cols: usize, qpe: f64) -> Vec<f64> {
    if qpe == 0.0 {
        return int.to_vec();
    }
    let k = qpe_intensity_psf(qpe, cols);
    let mut out = vec![0.0; rows * cols];
    for i in 0..rows {
        let row = &int[i * cols..(i + 1) * cols];
        for q in 0..cols {
            let mut s = 0.0;
            for (d, kd) in k.iter().enumerate() {
                s += kd * row[(q + cols - d) % cols];
            }
            out[i * cols + q] = s;
        }
    }
    out
}

// ---------------------------------------------------------------- correlated model

/// Options of the [`Correlated`] model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrelatedOptions {
    /// Quadratic phase error of the imaged field (radians, section 5 convention).
    pub qpe: f64,
    /// Richardson-Lucy iterations of the half-pixel deconvolution (0: the scatterer
    /// density is the IG intensity spread evenly over each pixel's four lattice sites).
    pub rl_iterations: usize,
}

impl Default for CorrelatedOptions {
    fn default() -> Self {
        Self {
            qpe: 0.0,
            rl_iterations: DEFAULT_RL_ITERATIONS,
        }
    }
}

/// Default Richardson-Lucy iterations: 30, 150 and 600 give the same neighbour
/// correlation to 1e-3 (the fit is exact by then), 30 is the cheapest (0.05-0.15 s).
pub const DEFAULT_RL_ITERATIONS: usize = 30;

/// The correlated speckle model of one IG image, prepared once (deconvolution,
/// FFT plans, gains); [`Correlated::image`] then costs one FFT per look.
pub struct Correlated {
    rows: usize,
    cols: usize,
    /// `sqrt` of the scatterer density on the `2 rows x 2 cols` half-pixel lattice.
    amp: Vec<f64>,
    /// Per-pixel gain making the mean intensity exactly `target`.
    gain: Vec<f64>,
    /// The expected intensity the model reproduces (`qpe_blur(IG)^2`).
    target: Vec<f64>,
    /// QPE factor per cross-range frequency (circular index).
    qpe_fac: Vec<Complex64>,
    fwd_r: std::sync::Arc<dyn Fft<f64>>,
    fwd_c: std::sync::Arc<dyn Fft<f64>>,
    inv_r: std::sync::Arc<dyn Fft<f64>>,
    inv_c: std::sync::Arc<dyn Fft<f64>>,
}

impl fmt::Debug for Correlated {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Correlated")
            .field("rows", &self.rows)
            .field("cols", &self.cols)
            .finish()
    }
}

/// `|h(k - u/2)|^2` for `k` in `0..n`, `u` in `0..2n`: the row of the half-pixel
/// intensity kernel, `[u * n + k]`.
fn half_kernel(n: usize) -> Vec<f64> {
    let mut k = vec![0.0; 2 * n * n];
    for u in 0..2 * n {
        for p in 0..n {
            k[u * n + p] = dirichlet_power(p as f64 - 0.5 * u as f64, n);
        }
    }
    k
}

/// `out[p, q] = sum_{u,v} kr[u, p] kc[v, q] s[u, v]`, `s` on the `2r x 2c` lattice.
fn forward(s: &[f64], kr: &[f64], kc: &[f64], r: usize, c: usize) -> Vec<f64> {
    // Columns first: t[u, q] = sum_v s[u, v] kc[v, q].
    let mut t = vec![0.0; 2 * r * c];
    for u in 0..2 * r {
        let srow = &s[u * 2 * c..(u + 1) * 2 * c];
        let trow = &mut t[u * c..(u + 1) * c];
        for (v, &x) in srow.iter().enumerate() {
            if x == 0.0 {
                continue;
            }
            for (o, k) in trow.iter_mut().zip(&kc[v * c..(v + 1) * c]) {
                *o += x * k;
            }
        }
    }
    let mut out = vec![0.0; r * c];
    for u in 0..2 * r {
        for p in 0..r {
            let w = kr[u * r + p];
            if w < 1e-300 {
                continue;
            }
            let (orow, trow) = (&mut out[p * c..(p + 1) * c], &t[u * c..(u + 1) * c]);
            for (o, x) in orow.iter_mut().zip(trow) {
                *o += w * x;
            }
        }
    }
    out
}

/// The adjoint of [`forward`]: `out[u, v] = sum_{p,q} kr[u, p] kc[v, q] e[p, q]`.
fn adjoint(e: &[f64], kr: &[f64], kc: &[f64], r: usize, c: usize) -> Vec<f64> {
    // t[p, v] = sum_q e[p, q] kc[v, q].
    let mut t = vec![0.0; r * 2 * c];
    for p in 0..r {
        let erow = &e[p * c..(p + 1) * c];
        for v in 0..2 * c {
            t[p * 2 * c + v] = erow.iter().zip(&kc[v * c..(v + 1) * c]).map(|(a, b)| a * b).sum();
        }
    }
    let mut out = vec![0.0; 4 * r * c];
    for u in 0..2 * r {
        let orow = &mut out[u * 2 * c..(u + 1) * 2 * c];
        for p in 0..r {
            let w = kr[u * r + p];
            if w < 1e-300 {
                continue;
            }
            for (o, x) in orow.iter_mut().zip(&t[p * 2 * c..(p + 1) * 2 * c]) {
                *o += w * x;
            }
        }
    }
    out
}

impl Correlated {
    /// Prepares the model of `ig` (odd rows and columns, as the 51 x 51 SAL grid).
    pub fn new(ig: &Image, opts: &CorrelatedOptions) -> Result<Self, IgSpeckleError> {
        check_image(ig)?;
        let (r, c) = (ig.rows, ig.cols);
        if r % 2 == 0 || c % 2 == 0 {
            return bad(format!("image {r} x {c}: the Dirichlet PSF model needs odd sizes"));
        }
        if !opts.qpe.is_finite() {
            return bad(format!("qpe {}: expected a finite phase in radians", opts.qpe));
        }
        if opts.rl_iterations > 10_000 {
            return bad(format!(
                "{} Richardson-Lucy iterations: expected at most 10000",
                opts.rl_iterations
            ));
        }
        let int: Vec<f64> = ig.data.iter().map(|a| a * a).collect();
        let (kr, kc) = (half_kernel(r), half_kernel(c));
        // Start: each pixel's intensity spread evenly over its four lattice sites.
        let mut s = vec![0.0; 4 * r * c];
        for u in 0..2 * r {
            for v in 0..2 * c {
                s[u * 2 * c + v] = 0.25 * int[(u / 2) * c + v / 2];
            }
        }
        let tiny = 1e-300;
        for _ in 0..opts.rl_iterations {
            let e = forward(&s, &kr, &kc, r, c);
            let ratio: Vec<f64> = int
                .iter()
                .zip(&e)
                .map(|(&y, &x)| if x > tiny { y / x } else { 0.0 })
                .collect();
            // The kernel rows sum to one over pixels, so the RL normaliser is 1.
            let corr = adjoint(&ratio, &kr, &kc, r, c);
            for (x, k) in s.iter_mut().zip(&corr) {
                *x *= k;
            }
        }
        let amp: Vec<f64> = s.iter().map(|x| x.max(0.0).sqrt()).collect();
        // The model's own expected intensity under QPE, and the gains to the target.
        let kq = qpe_half_kernel(c, opts.qpe);
        let e = forward(&s, &kr, &kq, r, c);
        let target = blur_intensity(&int, r, c, opts.qpe);
        let gain = target
            .iter()
            .zip(&e)
            .map(|(&t, &x)| if x > tiny && t > 0.0 { (t / x).sqrt() } else { 0.0 })
            .collect();
        let lc = ((c - 1) / 2) as f64;
        let qpe_fac = (0..c)
            .map(|k| {
                let lam = if k <= (c - 1) / 2 {
                    k as f64
                } else {
                    k as f64 - c as f64
                };
                let t = if lc > 0.0 { lam / lc } else { 0.0 };
                Complex64::from_polar(1.0, opts.qpe * t * t)
            })
            .collect();
        // The scalar planner: the same bits on every CPU (`crate::sim`, "FFT determinism").
        let mut planner = FftPlannerScalar::new();
        Ok(Self {
            rows: r,
            cols: c,
            amp,
            gain,
            target,
            qpe_fac,
            fwd_r: planner.plan_fft_forward(2 * r),
            fwd_c: planner.plan_fft_forward(2 * c),
            inv_r: planner.plan_fft_inverse(r),
            inv_c: planner.plan_fft_inverse(c),
        })
    }

    /// The expected intensity the model reproduces exactly (`qpe_blur(IG)^2`), row-major.
    pub fn expected_intensity(&self) -> &[f64] {
        &self.target
    }

    /// The complex field of look `look` of seed `seed` (row-major, mean intensity
    /// [`Correlated::expected_intensity`]).
    pub fn complex_look(&self, seed: u64, look: u64) -> Vec<Complex64> {
        let (r, c) = (self.rows, self.cols);
        let (r2, c2) = (2 * r, 2 * c);
        let mut w = vec![Complex32::new(0.0, 0.0); r2 * c2];
        fill_cn01(&mut look_rng(seed, look), &mut w);
        let mut f: Vec<Complex64> = w
            .iter()
            .zip(&self.amp)
            .map(|(z, &a)| Complex::new(z.re as f64 * a, z.im as f64 * a))
            .collect();
        let zero = Complex64::new(0.0, 0.0);
        let mut scratch = vec![
            zero;
            self.fwd_c
                .get_inplace_scratch_len()
                .max(self.fwd_r.get_inplace_scratch_len())
        ];
        // Forward 2r x 2c DFT, keeping the centred r x c frequencies only.
        for row in f.chunks_exact_mut(c2) {
            self.fwd_c.process_with_scratch(row, &mut scratch);
        }
        let (hr, hc) = ((r - 1) / 2, (c - 1) / 2);
        let idx = |k: usize, n: usize, h: usize, n2: usize| if k <= h { k } else { n2 + k - n };
        let mut g = vec![zero; r * c];
        let mut col = vec![zero; r2];
        for l in 0..c {
            let lv = idx(l, c, hc, c2);
            for u in 0..r2 {
                col[u] = f[u * c2 + lv];
            }
            self.fwd_r.process_with_scratch(&mut col, &mut scratch);
            for k in 0..r {
                g[k * c + l] = col[idx(k, r, hr, r2)] * self.qpe_fac[l];
            }
        }
        // Inverse r x c DFT, unnormalised, then 1/(r c).
        let mut scratch2 = vec![
            zero;
            self.inv_c
                .get_inplace_scratch_len()
                .max(self.inv_r.get_inplace_scratch_len())
        ];
        for row in g.chunks_exact_mut(c) {
            self.inv_c.process_with_scratch(row, &mut scratch2);
        }
        let mut colr = vec![zero; r];
        let norm = 1.0 / (r * c) as f64;
        for q in 0..c {
            for p in 0..r {
                colr[p] = g[p * c + q];
            }
            self.inv_r.process_with_scratch(&mut colr, &mut scratch2);
            for p in 0..r {
                g[p * c + q] = colr[p] * norm * self.gain[p * c + q];
            }
        }
        g
    }

    /// The amplitude image: `sqrt` of the mean intensity of `sa` looks (streams
    /// `0..sa` of `seed`), summed in look order.
    pub fn image(&self, sa: usize, seed: u64) -> Result<Image, IgSpeckleError> {
        check_sa(sa)?;
        let mut acc = vec![0.0; self.rows * self.cols];
        for l in 0..sa {
            for (a, z) in acc.iter_mut().zip(self.complex_look(seed, l as u64)) {
                *a += z.norm_sqr();
            }
        }
        let inv = 1.0 / sa as f64;
        Ok(Image {
            rows: self.rows,
            cols: self.cols,
            data: acc.iter().map(|x| (x * inv).sqrt()).collect(),
        })
    }

    /// `k` copies, copy `i` seeded [`derive_seed`]`(seed, i)`, in parallel (the same
    /// bits whatever the thread count).
    pub fn copies(&self, sa: usize, k: usize, seed: u64) -> Result<Vec<Image>, IgSpeckleError> {
        (0..k)
            .into_par_iter()
            .map(|i| self.image(sa, derive_seed(seed, i as u64)))
            .collect::<Vec<_>>()
            .into_iter()
            .collect()
    }
}

/// `|h_QPE(k - v/2)|^2` for the cross-range axis, `[v * n + k]`.
fn qpe_half_kernel(n: usize, qpe: f64) -> Vec<f64> {
    if qpe == 0.0 {
        return half_kernel(n);
    }
    let mc = (n - 1) / 2;
    let nf = n as f64;
    let mut out = vec![0.0; 2 * n * n];
    for v in 0..2 * n {
        for p in 0..n {
            let d = p as f64 - 0.5 * v as f64;
            let mut z = Complex64::new(0.0, 0.0);
            for m in 0..n {
                let t = m as f64 - mc as f64;
                let q = qpe * (t / mc as f64).powi(2);
                z += Complex64::from_polar(1.0, q + std::f64::consts::TAU * t * d / nf);
            }
            out[v * n + p] = (z / nf).norm_sqr();
        }
    }
    out
}

// ---------------------------------------------------------------- level probabilities

/// `ln a!` for integer `a` (exact sum of logs).
fn ln_factorial(k: usize) -> f64 {
    (2..=k).map(|i| (i as f64).ln()).sum()
}

/// The regularized lower incomplete gamma `P(a, x)` and its complement `Q(a, x)`
/// for an integer shape `a >= 1`, both to full relative precision.
pub fn gamma_p_q(a: usize, x: f64) -> (f64, f64) {
    gamma_p_q_with(a.max(1), ln_factorial(a.max(1)), x)
}

/// [`gamma_p_q`] with `ln a!` given.
fn gamma_p_q_with(a: usize, ln_fact: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    if !x.is_finite() {
        return (1.0, 0.0);
    }
    let af = a as f64;
    // ln of the leading term x^a e^-x / a!.
    let lead = af * x.ln() - x - ln_fact;
    if x < af + 1.0 {
        // P = x^a e^-x / a! * sum_{k>=0} x^k / ((a+1)..(a+k)).
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..10_000 {
            term *= x / (af + k as f64);
            sum += term;
            if term < sum * 1e-17 {
                break;
            }
        }
        let p = (lead + sum.ln()).exp().min(1.0);
        (p, 1.0 - p)
    } else {
        // Q = e^-x sum_{k<a} x^k / k! = x^(a-1) e^-x/(a-1)! sum_{j<a} (a-1)(a-2)../x^j.
        let lead_q = lead + (af / x).ln();
        let (mut term, mut sum) = (1.0, 1.0);
        for j in 1..a {
            term *= (a - j) as f64 / x;
            sum += term;
            if term < sum * 1e-17 {
                break;
            }
        }
        let q = (lead_q + sum.ln()).exp().min(1.0);
        (1.0 - q, q)
    }
}

/// The per-pixel probabilities of the quantization levels of first-order speckled
/// copies of an image ([`level_probabilities`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LevelProbabilities {
    /// Image rows.
    pub rows: usize,
    /// Image columns.
    pub cols: usize,
    /// Levels nQ.
    pub n_levels: usize,
    /// `p[k * n_levels + (q - 1)]`: probability that pixel `k` (row-major) takes level
    /// `q` in `1..=n_levels`; each pixel's row sums to 1.
    pub p: Vec<f64>,
}

impl LevelProbabilities {
    /// Probability that pixel `(i, j)` takes level `q` (1-based); 0 outside.
    pub fn get(&self, i: usize, j: usize, q: usize) -> f64 {
        if i >= self.rows || j >= self.cols || q == 0 || q > self.n_levels {
            return 0.0;
        }
        self.p[(i * self.cols + j) * self.n_levels + q - 1]
    }
}

/// Analytic level probabilities of the first-order model (intensity `IG^2 G`,
/// `G ~ Gamma(sa, 1/sa)` independent per pixel) under the section 6 quantizer (nQ
/// levels, floor `tau_db` below the image maximum, boundaries `linspace(floor, max,
/// nQ)`, a boundary value takes the level above; continuous amplitudes).
///
/// The maximum is random. For pixel `p` let `M'` be the maximum of the others,
/// independent of `p` with CDF `prod_{k != p} F_k`; when `p` is below `M'` its level
/// is set by the ratio `A_p / M'` against `beta_q = r + (q - 1)(1 - r)/(nQ - 1)`
/// (`r = 10^(-tau/20)`), when it is the maximum it takes nQ. So
/// `P(level_p <= q) = E_{M'}[F_p(beta_q M')]` for `q < nQ`, exactly; the expectation
/// is a sum over a fine grid of `M'` (in amplitude) where the CDF of the maximum
/// rises from 1e-12 to 1 - 1e-12. Pixels of zero amplitude are level 1.
pub fn level_probabilities(
    ig: &Image,
    sa: usize,
    n_levels: u8,
    tau_db: f64,
) -> Result<LevelProbabilities, IgSpeckleError> {
    check_image(ig)?;
    check_sa(sa)?;
    if !(2..=16).contains(&n_levels) {
        return bad(format!("{n_levels} levels: expected 2..16"));
    }
    if !tau_db.is_finite() {
        return bad(format!("tau {tau_db} dB: expected a finite floor"));
    }
    let nq = n_levels as usize;
    let ratio = 10f64.powf(-tau_db.max(0.0) / 20.0);
    let beta: Vec<f64> = (1..nq)
        .map(|q| ratio + (q - 1) as f64 * (1.0 - ratio) / (nq - 1) as f64)
        .collect();
    let npix = ig.data.len();
    let saf = sa as f64;
    let ln_fact = ln_factorial(sa);
    // Amplitude CDF of pixel k: F_k(m) = P(G < m^2 / IG_k^2) = P(sa, sa m^2 / IG_k^2).
    let cdf = |a: f64, m: f64| -> (f64, f64) {
        if a <= 0.0 {
            return (1.0, 0.0);
        }
        gamma_p_q_with(sa, ln_fact, saf * m * m / (a * a))
    };
    let ln_f = |a: f64, m: f64| -> f64 {
        let (p, q) = cdf(a, m);
        if q < 0.5 { (-q).ln_1p() } else { p.ln() }
    };
    let ln_all = |m: f64| -> f64 { ig.data.iter().map(|&a| ln_f(a, m)).sum() };
    let peak = ig.max();
    let mut out = vec![0.0; npix * nq];
    if peak <= 0.0 {
        for k in 0..npix {
            out[k * nq] = 1.0;
        }
        return Ok(LevelProbabilities {
            rows: ig.rows,
            cols: ig.cols,
            n_levels: nq,
            p: out,
        });
    }
    // Bracket the maximum: ln F_all from ln(1e-12) to ln(1 - 1e-12), by bisection.
    let find = |target: f64| -> f64 {
        let (mut lo, mut hi) = (0.0f64, peak);
        while ln_all(hi) < target {
            hi *= 2.0;
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if ln_all(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let m_lo = find((1e-12f64).ln());
    let m_hi = find((-1e-12f64).ln_1p());
    const GRID: usize = 600;
    let edges: Vec<f64> = (0..=GRID)
        .map(|i| m_lo + (m_hi - m_lo) * i as f64 / GRID as f64)
        .collect();
    let lnf_all: Vec<f64> = edges.iter().map(|&m| ln_all(m)).collect();
    let mids: Vec<f64> = edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    let rows: Vec<Vec<f64>> = ig
        .data
        .par_iter()
        .map(|&a| {
            let mut p = vec![0.0; nq];
            // Zero, or so faint that even the lowest floor is above it with
            // probability 1 - 1e-15: level 1.
            if a <= 0.0 || cdf(a, beta[0] * edges[0]).1 < 1e-15 {
                p[0] = 1.0;
                return p;
            }
            // dF_{-p} on each grid interval, F_{-p} = F_all / F_p.
            let fm: Vec<f64> = edges
                .iter()
                .zip(&lnf_all)
                .map(|(&m, &l)| (l - ln_f(a, m)).exp())
                .collect();
            let mut below = vec![0.0; nq - 1]; // P(level <= q), q = 1..nQ-1
            let mut mass = fm[0];
            for (b, bl) in beta.iter().zip(below.iter_mut()) {
                // Mass below the grid: the maximum is there with probability fm[0].
                *bl += fm[0] * cdf(a, b * edges[0]).0;
            }
            for (i, &m) in mids.iter().enumerate() {
                let d = fm[i + 1] - fm[i];
                if d <= 0.0 {
                    continue;
                }
                mass += d;
                for (b, bl) in beta.iter().zip(below.iter_mut()) {
                    *bl += d * cdf(a, b * m).0;
                }
            }
            // Mass above the grid (probability 1 - fm[GRID], under 1e-12 of the total).
            let rest = (1.0 - mass).max(0.0);
            for (b, bl) in beta.iter().zip(below.iter_mut()) {
                *bl += rest * cdf(a, b * edges[GRID]).0;
            }
            let mut prev = 0.0;
            for q in 0..nq - 1 {
                let c = below[q].clamp(prev, 1.0);
                p[q] = c - prev;
                prev = c;
            }
            p[nq - 1] = 1.0 - prev;
            p
        })
        .collect();
    for (k, row) in rows.iter().enumerate() {
        out[k * nq..(k + 1) * nq].copy_from_slice(row);
    }
    Ok(LevelProbabilities {
        rows: ig.rows,
        cols: ig.cols,
        n_levels: nq,
        p: out,
    })
}

/// Quantizes a real amplitude image by the section 6 rule (continuous values): level
/// `1 + #{q : a >= b_q}`, `b_q = linspace(max 10^(-tau/20), max, nQ)[q - 1]` for
/// `q < nQ`; the maximum takes nQ; an all-zero image is all level 1. The float
/// reference of atr-core's integer quantizer, for Monte Carlo checks of
/// [`level_probabilities`].
pub fn quantize_f64(img: &Image, n_levels: u8, tau_db: f64) -> Vec<u8> {
    let nq = n_levels.clamp(2, 16) as usize;
    let mx = img.max();
    if mx <= 0.0 {
        return vec![1; img.data.len()];
    }
    let r = 10f64.powf(-tau_db.max(0.0) / 20.0);
    let b: Vec<f64> = (1..nq)
        .map(|q| mx * (r + (q - 1) as f64 * (1.0 - r) / (nq - 1) as f64))
        .collect();
    img.data
        .iter()
        .map(|&a| 1 + b.iter().filter(|&&t| a >= t).count() as u8)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_p_q_matches_closed_forms() {
        // a = 1: P = 1 - e^-x.
        for x in [1e-6, 0.1, 1.0, 5.0, 40.0] {
            let (p, q) = gamma_p_q(1, x);
            assert!((p - (-(-x).exp_m1())).abs() < 1e-14 * (1.0 + p), "{x}");
            assert!((q - (-x).exp()).abs() < 1e-14 * q.max(1e-300) + 1e-300, "{x}");
        }
        // a = 3: Q = e^-x (1 + x + x^2/2).
        for x in [0.5, 3.0, 4.5, 30.0] {
            let (_, q) = gamma_p_q(3, x);
            let want = (-x).exp() * (1.0 + x + x * x / 2.0);
            assert!((q / want - 1.0).abs() < 1e-12, "{x}: {q} vs {want}");
        }
        // Median of Gamma(80) is close to 80 - 1/3.
        let (p, _) = gamma_p_q(80, 80.0 - 1.0 / 3.0);
        assert!((p - 0.5).abs() < 2e-3, "{p}");
    }

    #[test]
    fn gamma_variates_have_the_right_moments() {
        let mut rng = look_rng(3, 0);
        // Sums of exponentials (1, 5, 16) and Marsaglia-Tsang (17, 80).
        for a in [1.0, 5.0, 16.0, 17.0, 80.0] {
            let v: Vec<f64> = (0..100_000).map(|_| gamma_variate(&mut rng, a)).collect();
            let n = v.len() as f64;
            let m = v.iter().sum::<f64>() / n;
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
            assert!((m / a - 1.0).abs() < 0.01, "shape {a}: mean {m}");
            assert!((var / a - 1.0).abs() < 0.03, "shape {a}: var {var}");
        }
    }

    #[test]
    fn qpe_psf_is_an_impulse_at_zero_and_widens() {
        let k0 = qpe_intensity_psf(0.0, 51);
        assert!((k0[0] - 1.0).abs() < 1e-12 && k0[1..].iter().all(|&x| x < 1e-20));
        let k = qpe_intensity_psf(std::f64::consts::PI, 51);
        assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(k[0] < 0.9 && k[1] > 0.01 && (k[1] - k[50]).abs() < 1e-12);
    }
}
