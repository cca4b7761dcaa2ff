//! IG images: a mesh's visible facets, lit by `cos(gamma)`, on the image grid
//! (`DESIGN.md` section 4, the study's Sections 4.2.1-4.2.5).
//!
//! One ray grid ([`crate::raycast::Scene::cast_grid`]) gives first hits `H` with facet
//! normal `N`; each hit carries `fc = |cos gamma| f_m(gamma)` (Eq 4.11; two-sided
//! facets by default, or `fc = 0` on back faces with [`IgParams::one_sided`], which
//! still occlude) and the beam area `A_ray` of its ray. Shadowed surfaces are never
//! hit; layover falls out of the slant-plane projection.
//!
//! Pixel values ([`Value`]):
//! - [`Value::Amplitude`] (default): `sqrt( sum_H fc^2 A_ray |h(r_pix - r_H)|^2
//!   |h(c_pix - c_H)|^2 )` with `h` the image's periodic Dirichlet point-spread
//!   function ([`dirichlet_power`]); the expected amplitude of a speckle-averaged SAL
//!   image of the same scatterers. Every hit reaches every pixel (periodically); the
//!   sum is separable, and in the slant plane the hits of one ray-grid column share
//!   their cross-range, so [`ig_image`] forms it as one `rows`-vector per hit and one
//!   outer product per column ([`amplitude_by_columns`]); [`image_from_hits`] is the
//!   hit-by-hit form (one outer product per hit), equal to rounding.
//! - [`Value::Sum`]: the study's IG, the sum of `fc` of the hits whose image
//!   coordinates fall in the pixel's cell (tracks intensity, not amplitude).
//!
//! Every projected point passes the shared scene-extent check
//! ([`crate::geometry::check_extent`]): an error by default, or counted and dropped
//! under [`ExtentPolicy::Warn`].

use std::collections::BTreeMap;
use std::fmt;

use glam::DVec3;
use rayon::prelude::*;

use crate::geometry::{ExtentError, ExtentPolicy, ExtentReport, ImageGrid, Look, Plane, check_extent};
pub use crate::image::Image;
use crate::mesh::Mesh;
use crate::num::{order_key, round_select, sin_cos_pi};
use crate::raycast::{GridSpec, Hit, Scene};

/// What a pixel holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Value {
    /// PSF-weighted amplitude, the SAL-equivalent IG (default).
    #[default]
    Amplitude,
    /// Sum of `fc` of the hits in the pixel cell (the study's IG).
    Sum,
}

/// Which point of a hit facet is imaged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Point {
    /// The ray's hit point (the study's improved IG, Section 4.2.5). Default.
    #[default]
    Hit,
    /// The centroid of the hit facet (the study's first IG, Eq 4.14).
    Center,
}

/// A diffuse material: its BRDF factor `f_m(gamma)` in `fc = |cos gamma| f_m(gamma)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Lambertian scale: `f_m(gamma) = lambert` for every angle (1 = the study's
    /// perfectly diffuse surface, Eq 4.12).
    pub lambert: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self { lambert: 1.0 }
    }
}

impl Material {
    /// `f_m(gamma)` at `cos_gamma` (unsigned). Lambertian: constant.
    pub fn f_m(&self, _cos_gamma: f64) -> f64 {
        self.lambert
    }
}

/// Materials by mesh group name; groups not listed get `default`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialTable {
    /// The material of unlisted groups (Lambertian 1 by default).
    pub default: Material,
    /// Group name -> material.
    pub by_group: BTreeMap<String, Material>,
}

impl MaterialTable {
    /// The material of group `name`.
    pub fn get(&self, name: &str) -> Material {
        self.by_group.get(name).copied().unwrap_or(self.default)
    }
}

/// IG parameters. `Default` is the DESIGN default: amplitude, slant plane, hit
/// point, two-sided, 51 x 51 at 0.2 m, grid scale 0.7, extent errors, Lambertian.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IgParams {
    /// Pixel value.
    pub value: Value,
    /// Image plane.
    pub plane: Plane,
    /// Imaged point of each hit.
    pub point: Point,
    /// Back faces get `fc = 0` (they still occlude).
    pub one_sided: bool,
    /// The image grid.
    pub grid: ImageGrid,
    /// The ray grid.
    pub spec: GridSpec,
    /// What a point outside the scene does.
    pub extent: ExtentPolicy,
    /// BRDF per mesh group.
    pub materials: MaterialTable,
}

/// Why an IG image could not be formed.
#[derive(Clone, Debug, PartialEq)]
pub enum IgError {
    /// Part of the target falls outside the scene.
    Extent(ExtentError),
    /// A parameter or look is out of range, or the mesh does not match the scene.
    Params(String),
}

impl fmt::Display for IgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IgError::Extent(e) => e.fmt(f),
            IgError::Params(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for IgError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IgError::Extent(e) => Some(e),
            IgError::Params(_) => None,
        }
    }
}

impl From<ExtentError> for IgError {
    fn from(e: ExtentError) -> Self {
        IgError::Extent(e)
    }
}

/// An IG image with its bookkeeping.
#[derive(Clone, Debug, PartialEq)]
pub struct IgOutput {
    /// The image.
    pub image: Image,
    /// The extent check of the imaged points (`outside` > 0 only under `Warn`).
    pub extent: ExtentReport,
    /// Rays cast.
    pub rays: usize,
    /// First hits (including back faces and points later dropped as outside).
    pub hits: usize,
    /// Beam area per ray, square metres.
    pub a_ray: f64,
}

/// `|h(x)|^2` of the periodic Dirichlet PSF of an `n`-sample image, with `x` in
/// pixels: `h(x) = sin(pi x) / (n sin(pi x / n))`, `h(0) = 1`. Over any `n`
/// consecutive integer-spaced samples it sums to 1 (Parseval), so an image's power
/// equals the sum of its scatterers' powers.
pub fn dirichlet_power(x: f64, n: usize) -> f64 {
    let n = n.max(1) as f64;
    // Reduce to the nearest period so the small-angle limit is found exactly.
    let d = x - n * (x / n).round();
    if d.abs() < 1e-9 {
        return 1.0;
    }
    let h = (std::f64::consts::PI * d).sin() / (n * (std::f64::consts::PI * d / n).sin());
    h * h
}

/// `(sin, cos)(pi k / n)` for `k = 0..n`, as two arrays written out twice (`k = 0..2n`
/// holds the value of `k mod n`), so that [`psf_row`]'s `n` pixels read one run of `n`
/// entries whatever their shift: one loop of fixed length, two or four lanes at a time.
/// The values are [`sin_cos_pi`]'s, the same bits on every CPU, of `k / n` folded on
/// the integers first (`min(k, n - k)`, then `(n - 2k) / 2n` past a quarter turn), so
/// the one rounding, of that quotient, stays relative to the value: within a few ulps
/// of the true sine and cosine, where `sin_cos_pi(k / n)` (or libm's `sin(PI * k / n)`)
/// loses relative precision near each component's zero.
struct Trig {
    n: usize,
    sin: Vec<f64>,
    cos: Vec<f64>,
}

impl Trig {
    fn new(n: usize) -> Trig {
        let (sin, cos): (Vec<f64>, Vec<f64>) = (0..n).map(|k| Self::sin_cos_of(k, n)).unzip();
        let twice = |v: Vec<f64>| v.iter().chain(&v).copied().collect();
        Trig {
            n,
            sin: twice(sin),
            cos: twice(cos),
        }
    }

    /// `(sin, cos)(pi k / n)` for `k <= n`, folded on the integers (see [`Trig`]).
    fn sin_cos_of(k: usize, n: usize) -> (f64, f64) {
        let kk = k.min(n - k);
        let (s, c) = if 4 * kk > n {
            // pi kk / n = pi / 2 - pi (n - 2 kk) / 2n.
            let (a, b) = sin_cos_pi((n - 2 * kk) as f64 / (2 * n) as f64);
            (b, a)
        } else {
            sin_cos_pi(kk as f64 / n as f64)
        };
        (s, if 2 * k > n { -c } else { c })
    }
}

/// The trigonometry of the point-spread row of a point at offset `u` (pixels) on an
/// axis of `nf` pixels: `[f, num2, sf, cf]` with `f = u - round(u)` in `[-1/2, 1/2]`,
/// `num2 = sin^2(pi f) / nf^2` and `(sf, cf) = (sin, cos)(pi f / nf)`, by
/// [`sin_cos_pi`]: IEEE operations only, so the same bits on every CPU and in every lane
/// (a library `sin` picks its code by the CPU, and its last bits with it). `f` is
/// exact, so `sin(pi f)` keeps its relative precision. Without a branch, so
/// [`amplitude_by_columns`] forms every hit's in one loop, four to an AVX2 register.
#[inline(always)]
fn psf_trig(u: f64, nf: f64) -> [f64; 4] {
    let f = u - round_select(u);
    let (num, _) = sin_cos_pi(f);
    let (sf, cf) = sin_cos_pi(f / nf);
    [f, num * num / (nf * nf), sf, cf]
}

/// Fills `out[k]` with `|h(k - u)|^2`, `k = 0..n` for an offset `u` in pixels from
/// pixel 0, using `table`'s `(sin, cos)(pi k / n)` so each call costs three
/// sines and cosines ([`psf_trig`]) instead of `n`.
#[inline(always)]
fn psf_row(u: f64, table: &Trig, out: &mut [f64]) {
    psf_row_with(u, psf_trig(u, table.n.min(out.len()) as f64), table, out, |o, p| *o = p);
}

/// `out[k] += w |h(k - u)|^2`, `k = 0..n`: the same additions as [`psf_row`] into a
/// buffer then `out[k] += w * buf[k]`, without the buffer; `trig` is
/// [`psf_trig`]`(u, table.n)`, formed beforehand.
#[inline(always)]
fn psf_row_add(u: f64, trig: [f64; 4], w: f64, table: &Trig, out: &mut [f64]) {
    psf_row_with(u, trig, table, out, |o, p| *o += w * p);
}

/// [`psf_row`]'s values `p_k` for offset `u`, whose [`psf_trig`] is `trig` (formed
/// for `n = min(table.n, out.len())` pixels; every caller passes `out` of `table.n`),
/// each handed to `put(&mut out[k], p_k)`.
#[inline(always)]
fn psf_row_with(u: f64, trig: [f64; 4], table: &Trig, out: &mut [f64], put: impl Fn(&mut f64, f64)) {
    debug_assert_eq!(out.len(), table.n, "a PSF row spans the table's axis");
    let n = table.n.min(out.len());
    let nf = n as f64;
    let [f, num2, sf, cf] = trig;
    // `round(u)` as `psf_trig` found it: `f = u - round(u)` is exact, so `u - f` gives
    // it back (but for the sign of a zero, which the shift ignores; and NaN where `u`
    // is infinite, which takes the same shift 0 below).
    let m = u - f;
    // Integer shift of pixel 0 relative to the nearest sample, mod n: `m` is an
    // integer, so below 2^53 the integer remainder is `m.rem_euclid(nf)` exactly.
    let shift = if m.abs() < 9_007_199_254_740_992.0 {
        (m as i64).rem_euclid(n.max(1) as i64) as usize
    } else {
        (m.rem_euclid(nf)) as usize % n.max(1)
    };
    let out = &mut out[..n];
    if f.abs() < 1e-9 {
        for (k, o) in out.iter_mut().enumerate() {
            put(o, if k == shift { 1.0 } else { 0.0 });
        }
        return;
    }
    // Distance from pixel k to the point, in samples, is (k - shift) - f; h has
    // period n in |h|^2, so pixel k reads the table at (k - shift) mod n: entry
    // `k + n - shift` of the doubled table.
    let (sk, ck) = (
        &table.sin[n - shift..2 * n - shift],
        &table.cos[n - shift..2 * n - shift],
    );
    for ((o, &sk), &ck) in out.iter_mut().zip(sk).zip(ck) {
        let den = sk * cf - ck * sf; // sin(pi (kk - f) / n)
        put(o, num2 / (den * den));
    }
}

/// Hits accumulated at once by [`accumulate`]: each image element is loaded and
/// stored once per block instead of once per hit.
const BLOCK: usize = 8;

/// `img[i][j] += wa_h[i] hc_h[j]` for the first `M` hits `h` of a block, in order, so
/// every element sees exactly the additions of a hit-by-hit loop. `wa` holds the
/// hits' weighted `rows`-vectors `w_h hr_h` every `stride` values, `hc` their
/// `cols`-vectors back to back.
#[inline(always)]
fn accumulate<const M: usize>(img: &mut [f64], cols: usize, stride: usize, wa: &[f64], hc: &[f64]) {
    let rows = img.len() / cols.max(1);
    let h: [&[f64]; M] = std::array::from_fn(|b| &hc[b * cols..(b + 1) * cols]);
    let a: [&[f64]; M] = std::array::from_fn(|b| &wa[b * stride..b * stride + rows]);
    for (i, row) in img.chunks_exact_mut(cols).enumerate() {
        let w: [f64; M] = std::array::from_fn(|b| a[b][i]);
        let row = &mut row[..cols];
        for (j, o) in row.iter_mut().enumerate() {
            let mut x = *o;
            for b in 0..M {
                x += w[b] * h[b][j];
            }
            *o = x;
        }
    }
}

/// The last, partial block of `n` (< [`BLOCK`]) entries of `wa` (row vectors of
/// `img.len() / cols` values) and `hc` (column vectors of `cols`), if any: its unused
/// slots set to zero and the block [`accumulate`]d whole, which is vectorised where a
/// one-wide tail is not. Adding `0 * 0` leaves a pixel as it is (pixels are sums of
/// non-negative terms, never `-0`).
#[inline(always)]
fn accumulate_partial(img: &mut [f64], cols: usize, n: usize, wa: &mut [f64], hc: &mut [f64]) {
    if n == 0 {
        return;
    }
    let rows = img.len() / cols.max(1);
    wa[n * rows..].iter_mut().for_each(|x| *x = 0.0);
    hc[n * cols..].iter_mut().for_each(|x| *x = 0.0);
    accumulate::<BLOCK>(img, cols, rows, wa, hc);
}

/// `fc` of a hit: `|cos gamma| f_m` (two-sided), or 0 on a back face when
/// `one_sided`.
pub fn fc(cos_gamma: f64, one_sided: bool, material: &Material) -> f64 {
    if one_sided && cos_gamma < 0.0 {
        0.0
    } else {
        let c = cos_gamma.abs().min(1.0);
        c * material.f_m(c)
    }
}

fn check_params(look: Look, p: &IgParams) -> Result<(), IgError> {
    let g = &p.grid;
    if g.rows == 0 || g.cols == 0 || !(g.pitch.is_finite() && g.pitch > 0.0) {
        return Err(IgError::Params(format!(
            "image grid {} x {} at pitch {} m: expected at least 1 x 1 and a positive pitch",
            g.rows, g.cols, g.pitch
        )));
    }
    let s = &p.spec;
    if s.refine == 0 || !(s.pitch.is_finite() && s.pitch > 0.0 && s.scale.is_finite() && s.scale > 0.0) {
        return Err(IgError::Params(format!(
            "ray grid pitch {} m, scale {}, refine {}: expected positive values",
            s.pitch, s.scale, s.refine
        )));
    }
    // Written so that NaN fails too.
    let el_ok = look.el_deg > 0.0 && look.el_deg <= 90.0;
    if !look.az_deg.is_finite() || !el_ok {
        return Err(IgError::Params(format!(
            "look az {} el {}: expected a finite azimuth and an elevation in (0, 90] degrees",
            look.az_deg, look.el_deg
        )));
    }
    Ok(())
}

/// The IG image of `mesh` (whose [`Scene`] is `scene`) seen from `look`: amplitude
/// images of hit points in the slant plane (the default) by [`amplitude_by_columns`],
/// all others hit by hit ([`image_from_hits`]).
pub fn ig_image(scene: &Scene, mesh: &Mesh, look: Look, p: &IgParams) -> Result<Image, IgError> {
    ig_image_report(scene, mesh, look, p).map(|o| o.image)
}

/// As [`ig_image`], with the extent report and ray counts.
pub fn ig_image_report(scene: &Scene, mesh: &Mesh, look: Look, p: &IgParams) -> Result<IgOutput, IgError> {
    check_params(look, p)?;
    let rg = scene.cast_grid(look, &p.spec);
    amplitude_by_columns(&rg.hits, rg.a_ray, mesh, look, p).map(|(image, extent)| IgOutput {
        image,
        extent,
        rays: rg.rays,
        hits: rg.hits.len(),
        a_ray: rg.a_ray,
    })
}

/// Forms the image of given hits, each of beam area `a_ray`, hit by hit (exposed so
/// other imagers can reuse the projection, `fc` and PSF rules): an amplitude image
/// costs one outer product per hit; [`amplitude_by_columns`] is the same image to
/// rounding at one per ray-grid column.
pub fn image_from_hits(
    hits: &[Hit],
    a_ray: f64,
    mesh: &Mesh,
    look: Look,
    p: &IgParams,
) -> Result<(Image, ExtentReport), IgError> {
    check_params(look, p)?;
    let g = &p.grid;
    let pts = project_hits(hits, mesh, look, p)?;
    let report = check_extent(look, g, pts.iter().map(|&(r, c, _)| (r, c)), p.extent)?;
    let inside = pts.iter().filter(|&&(r, c, _)| g.contains(r, c));
    let mut img = Image::zeros(g.rows, g.cols);
    match p.value {
        Value::Sum => {
            for &(r, c, w) in inside {
                if let Some((i, j)) = g.pixel_of(r, c) {
                    img.data[i * g.cols + j] += w;
                }
            }
        }
        Value::Amplitude => {
            let (trow, tcol) = (Trig::new(g.rows), Trig::new(g.cols));
            // Blocks of `BLOCK` hits: their weighted row vectors and column vectors
            // side by side.
            let mut n = 0;
            let (mut hr, mut hc) = (vec![0.0; BLOCK * g.rows], vec![0.0; BLOCK * g.cols]);
            for &(r, c, f) in inside {
                let w = f * f * a_ray;
                if w == 0.0 {
                    continue;
                }
                // Offsets from pixel 0 in pixels: pixel i sits at (i - ic) pitch.
                let wa = &mut hr[n * g.rows..(n + 1) * g.rows];
                psf_row(r / g.pitch + g.ic(), &trow, wa);
                wa.iter_mut().for_each(|a| *a *= w);
                psf_row(c / g.pitch + g.jc(), &tcol, &mut hc[n * g.cols..(n + 1) * g.cols]);
                n += 1;
                if n == BLOCK {
                    accumulate::<BLOCK>(&mut img.data, g.cols, g.rows, &hr, &hc);
                    n = 0;
                }
            }
            accumulate_partial(&mut img.data, g.cols, n, &mut hr, &mut hc);
            img.data.iter_mut().for_each(|x| *x = x.max(0.0).sqrt());
        }
    }
    Ok((img, report))
}

/// The same image as [`image_from_hits`] (to rounding) for [`Value::Amplitude`] in
/// the slant plane, formed column by column: the hits of one ray-grid column share
/// their cross-range coordinate `c = H.v` (rays run along `-s`, which is normal to
/// `v`), so `sum_H w_H |h(r - r_H)|^2 |h(c - c_H)|^2` is one `rows`-vector per hit and
/// one outer product per column, instead of one outer product per hit. That makes an
/// IG cheap ([`ig_image`] and the `ig-speckle` source's expected intensity are
/// formed this way). The column's cross-range is its first hit's (the others differ
/// by rounding), so pixels differ from [`image_from_hits`] at rounding level
/// (`tests/ig_columns.rs`: at most about 1e-13 relative). Other values and planes
/// (whose hits do not share columns) and facet centres go through
/// [`image_from_hits`].
pub fn amplitude_by_columns(
    hits: &[Hit],
    a_ray: f64,
    mesh: &Mesh,
    look: Look,
    p: &IgParams,
) -> Result<(Image, ExtentReport), IgError> {
    if p.value != Value::Amplitude || p.plane != Plane::Slant || p.point != Point::Hit {
        return image_from_hits(hits, a_ray, mesh, look, p);
    }
    check_params(look, p)?;
    let g = &p.grid;
    let pts = project_hits(hits, mesh, look, p)?;
    let report = check_extent(look, g, pts.iter().map(|&(r, c, _)| (r, c)), p.extent)?;
    // (c, r, w) in pixel offsets from pixel 0, sorted by column (stable: ties keep
    // hit order, so the sums run in a fixed order).
    // (Room for every hit at once: a filtered collect grows the vector step by step.)
    let mut v: Vec<(f64, f64, f64)> = Vec::with_capacity(pts.len());
    v.extend(
        pts.iter()
            .filter(|&&(r, c, _)| g.contains(r, c))
            .map(|&(r, c, f)| (c / g.pitch + g.jc(), r / g.pitch + g.ic(), f * f * a_ray))
            .filter(|&(_, _, w)| w != 0.0),
    );
    let v = sorted_by_column(&v, g.cols);
    let (trow, tcol) = (Trig::new(g.rows), Trig::new(g.cols));
    let mut img = Image::zeros(g.rows, g.cols);
    // Blocks of `BLOCK` columns: their summed row vectors and column vectors side by
    // side, accumulated as a column-by-column loop would (the same additions in the
    // same order per pixel).
    let (mut acc, mut hc) = (vec![0.0; BLOCK * g.rows], vec![0.0; BLOCK * g.cols]);
    let mut trig: Vec<[f64; 4]> = Vec::with_capacity(v.len());
    crate::wide::wide(
        #[inline(always)]
        || {
            // Every hit's row trigonometry first, in one loop that runs two or four
            // hits to a register (the column loop below is one hit at a time).
            let rows_f = trow.n as f64;
            trig.resize(v.len(), [0.0; 4]);
            for (t, &(_, r, _)) in trig.iter_mut().zip(&v) {
                *t = psf_trig(r, rows_f);
            }
            let (mut n, mut start) = (0, 0);
            while start < v.len() {
                // One column: hits within 1e-9 pixel of its first one.
                let c0 = v[start].0;
                let end = start + v[start..].iter().take_while(|x| x.0 - c0 < 1e-9).count();
                let a = &mut acc[n * g.rows..(n + 1) * g.rows];
                a.iter_mut().for_each(|a| *a = 0.0);
                for (&(_, r, w), &t) in v[start..end].iter().zip(&trig[start..end]) {
                    psf_row_add(r, t, w, &trow, a);
                }
                psf_row(c0, &tcol, &mut hc[n * g.cols..(n + 1) * g.cols]);
                n += 1;
                if n == BLOCK {
                    accumulate::<BLOCK>(&mut img.data, g.cols, g.rows, &acc, &hc);
                    n = 0;
                }
                start = end;
            }
            accumulate_partial(&mut img.data, g.cols, n, &mut acc, &mut hc);
            img.data.iter_mut().for_each(|x| *x = x.max(0.0).sqrt());
        },
    );
    Ok((img, report))
}

/// Buckets per pixel of [`sorted_by_column`]'s counting sort: an IG ray grid has
/// about two columns to a pixel, so a quarter pixel holds one ray-grid column's hits,
/// which come in order to rounding (4 gave fewer instructions than 2 or 8).
const FINE: usize = 4;

/// `v` in the order of a stable sort by `.0` ([`f64::total_cmp`]): a counting sort
/// into [`FINE`] buckets per pixel of `.0` (`FINE cols` of them and one past each
/// end, an order that agrees with `total_cmp`), then a stable insertion sort of each
/// bucket, whose entries come nearly in order (the hits of a ray-grid column, in row
/// order), with branches that are easy to predict. A bucket above 64 entries gets
/// the library's stable sort instead. Any stable sort gives the same order, so the
/// bucket width changes only the speed.
fn sorted_by_column(v: &[(f64, f64, f64)], cols: usize) -> Vec<(f64, f64, f64)> {
    let nb = FINE * cols + 2;
    let bucket = |c: f64| {
        if c >= 0.0 {
            // Truncation is `floor` here (of the exact `FINE c`); `+inf` saturates.
            ((FINE as f64 * c) as usize).saturating_add(1).min(nb - 1)
        } else if c.is_nan() && c.is_sign_positive() {
            nb - 1
        } else {
            0
        }
    };
    let mut start = vec![0usize; nb + 1];
    for x in v {
        start[bucket(x.0) + 1] += 1;
    }
    for b in 0..nb {
        start[b + 1] += start[b];
    }
    let mut next = start.clone();
    let mut out = vec![(0.0, 0.0, 0.0); v.len()];
    for &x in v {
        let b = bucket(x.0);
        out[next[b]] = x;
        next[b] += 1;
    }
    for b in 0..nb {
        let run = &mut out[start[b]..start[b + 1]];
        if run.len() > 64 {
            run.sort_by(|a, b| a.0.total_cmp(&b.0));
            continue;
        }
        for i in 1..run.len() {
            let x = run[i];
            let key = order_key(x.0);
            let mut j = i;
            while j > 0 && order_key(run[j - 1].0) > key {
                run[j] = run[j - 1];
                j -= 1;
            }
            run[j] = x;
        }
    }
    out
}

/// [`amplitude_by_columns`] of the hits of `p.spec`'s ray grid (the scene's first
/// hits seen from `look`): the expected amplitude of a SAL image of those scatterers.
pub fn ig_image_by_columns(scene: &Scene, mesh: &Mesh, look: Look, p: &IgParams) -> Result<Image, IgError> {
    check_params(look, p)?;
    let rg = scene.cast_grid(look, &p.spec);
    amplitude_by_columns(&rg.hits, rg.a_ray, mesh, look, p).map(|(image, _)| image)
}

/// The image coordinates `(r, c)` (metres) and `fc` of each hit under `p` (imaged
/// point, plane, materials, sidedness), in hit order.
fn project_hits(hits: &[Hit], mesh: &Mesh, look: Look, p: &IgParams) -> Result<Vec<(f64, f64, f64)>, IgError> {
    // Per group: its material factor (groups are few; looked up once per image).
    let group_mat: Vec<Material> = mesh.groups.iter().map(|name| p.materials.get(name)).collect();
    let mut pts: Vec<(f64, f64, f64)> = Vec::with_capacity(hits.len());
    for (j, h) in hits.iter().enumerate() {
        if let Some(next) = hits.get(j + crate::wide::PREFETCH_AHEAD) {
            mesh.prefetch_group(next.tri);
        }
        let t = h.tri as usize;
        let point = match p.point {
            Point::Hit => h.point,
            Point::Center => {
                let idx = mesh.triangles.get(t).ok_or_else(|| mismatch(mesh, h.tri))?;
                let vs = idx.map(|i| mesh.vertices.get(i as usize).copied());
                match vs {
                    [Some(a), Some(b), Some(c)] => (a + b + c) / 3.0,
                    _ => return Err(mismatch(mesh, h.tri)),
                }
            }
        };
        let mat = mesh
            .tri_group
            .get(t)
            .and_then(|&gi| group_mat.get(gi as usize))
            .copied()
            .unwrap_or(p.materials.default);
        let (r, c) = look.project(point, p.plane);
        pts.push((r, c, fc(h.cos_gamma, p.one_sided, &mat)));
    }
    Ok(pts)
}

fn mismatch(mesh: &Mesh, tri: u32) -> IgError {
    IgError::Params(format!(
        "mesh {}: hit triangle {tri} is not in the mesh ({} triangles, {} vertices): the scene was built from another mesh",
        mesh.name,
        mesh.triangles.len(),
        mesh.vertices.len()
    ))
}

/// IG images at elevation `el` for each of `azimuths`, in that order, in parallel
/// (rayon) with identical results whatever the thread count. With `progress`, an
/// indicatif bar is drawn on stderr. The first failing azimuth (in list order) is
/// the error.
pub fn ig_sweep(
    scene: &Scene,
    mesh: &Mesh,
    el: f64,
    azimuths: &[f64],
    p: &IgParams,
    progress: bool,
) -> Result<Vec<Image>, IgError> {
    let bar = if progress {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(azimuths.len() as u64),
            indicatif::ProgressDrawTarget::stderr(),
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template("IG {msg} [{bar:30}] {pos}/{len} looks ({elapsed})")
        {
            b.set_style(style.progress_chars("=> "));
        }
        b.set_message(mesh.name.clone());
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let results: Vec<Result<Image, IgError>> = azimuths
        .par_iter()
        .map(|&az| {
            let r = ig_image(scene, mesh, Look::new(az, el), p);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    results.into_iter().collect()
}

/// The image coordinates of a 3-D point in `plane` (re-exported for callers that
/// image points, e.g. markers on figures).
pub fn project(look: Look, p: DVec3, plane: Plane) -> (f64, f64) {
    look.project(p, plane)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dirichlet_is_one_at_zero_zero_at_integers_and_sums_to_one() {
        assert_eq!(dirichlet_power(0.0, 51), 1.0);
        assert_eq!(dirichlet_power(51.0, 51), 1.0);
        assert!(dirichlet_power(3.0, 51) < 1e-25);
        // Half-pixel offset: |h|^2 = (1 / (51 sin(pi / 102)))^2 ~ 0.405 (-3.92 dB).
        let db = 10.0 * dirichlet_power(0.5, 51).log10();
        assert!((db + 3.92).abs() < 0.01, "{db}");
        for u in [0.0, 0.3, 0.5, 17.77, -4.2] {
            let s: f64 = (0..51).map(|k| dirichlet_power(k as f64 - u, 51)).sum();
            assert!((s - 1.0).abs() < 1e-12, "{u}: {s}");
        }
    }

    #[test]
    fn psf_row_matches_dirichlet_power() {
        for n in [51usize, 7, 8] {
            let t = Trig::new(n);
            let mut out = vec![0.0; n];
            for u in [0.0, 0.25, 25.0, 24.6, 49.9, -0.3, 60.2, 1e-12] {
                psf_row(u, &t, &mut out);
                for (k, &o) in out.iter().enumerate() {
                    let want = dirichlet_power(k as f64 - u, n);
                    assert!((o - want).abs() < 1e-12, "n {n} u {u} k {k}: {o} vs {want}");
                }
            }
        }
    }

    /// The PSF table's `(sin, cos)(pi k / n)` keep their relative precision at every
    /// `k`, near each component's zero too: against libm's sine of the smallest angle
    /// that gives the value (`pi m / n` or `pi m / 2n` for an integer `m` within a
    /// quarter turn, where the phase's rounding is relative), within 8 ulps; exact at
    /// `k = 0` and, for even `n`, `k = n / 2`; signs as the quadrant's.
    #[test]
    fn psf_table_keeps_relative_precision() {
        let pi = std::f64::consts::PI;
        // sin(pi m / d) for 0 <= m / d <= 1/4, by libm at a small angle.
        let small = |m: usize, d: usize| (pi * m as f64 / d as f64).sin();
        for n in [1usize, 2, 3, 4, 7, 8, 15, 51, 64, 101, 256] {
            let t = Trig::new(n);
            assert_eq!(
                (t.sin[0].to_bits(), t.cos[0].to_bits()),
                (0f64.to_bits(), 1f64.to_bits()),
                "n {n}"
            );
            if n % 2 == 0 {
                assert_eq!((t.sin[n / 2], t.cos[n / 2]), (1.0, 0.0), "n {n}");
            }
            for k in 0..n {
                // sin(pi k / n) = sin(pi kk / n), kk = min(k, n - k); |cos(pi k / n)| =
                // sin(pi m / 2n), m = |n - 2k|; past a quarter turn, the cosine of the
                // rest.
                let kk = k.min(n - k);
                let want_s = if 4 * kk <= n {
                    small(kk, n)
                } else {
                    (pi * (n - 2 * kk) as f64 / (2 * n) as f64).cos()
                };
                let m = n.abs_diff(2 * k);
                let want_c = if 2 * m <= n {
                    small(m, 2 * n)
                } else {
                    (pi * (n - m) as f64 / (2 * n) as f64).cos()
                };
                let want_c = if 2 * k > n { -want_c } else { want_c };
                for (got, want) in [(t.sin[k], want_s), (t.cos[k], want_c)] {
                    assert!(
                        (got - want).abs() <= 8.0 * f64::EPSILON * want.abs(),
                        "n {n} k {k}: {got:e} vs {want:e}"
                    );
                    assert_eq!(got.is_sign_negative(), want.is_sign_negative(), "n {n} k {k}");
                }
                // The doubled table repeats the first run.
                assert_eq!((t.sin[n + k], t.cos[n + k]), (t.sin[k], t.cos[k]));
            }
        }
    }

    /// `sorted_by_column` is a stable sort by `total_cmp`, bucket edges, signed zeros,
    /// infinities, NaNs and crowded buckets included.
    #[test]
    fn column_sort_is_the_stable_total_order_sort() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let specials = [0.0, -0.0, 1.0, 2.0 - 1e-16, 50.999, 51.0, 52.5, -0.4, f64::INFINITY];
        for trial in 0..400 {
            let cols = [51, 1, 7][trial % 3];
            let n = rng.random_range(0..300);
            let mut v: Vec<(f64, f64, f64)> = (0..n)
                .map(|k| {
                    let c = match rng.random_range(0..10) {
                        0 => specials[rng.random_range(0..specials.len())],
                        1 => f64::NEG_INFINITY,
                        2 => f64::NAN.copysign(if rng.random() { 1.0 } else { -1.0 }),
                        // A ray-grid column: a few values equal to rounding.
                        3..=6 => {
                            (rng.random_range(0..8) as f64 * 0.7 + 3.0) * (1.0 + rng.random_range(-2..3) as f64 * 1e-15)
                        }
                        _ => rng.random_range(-2.0..cols as f64 + 2.0),
                    };
                    (c, k as f64, 0.0)
                })
                .collect();
            if trial % 50 == 0 {
                // One crowded bucket.
                v.extend((0..100).map(|k| (3.25 + (k % 7) as f64 * 1e-3, k as f64, 1.0)));
            }
            let mut want = v.clone();
            want.sort_by(|a, b| a.0.total_cmp(&b.0));
            let bits = |v: &[(f64, f64, f64)]| {
                v.iter()
                    .map(|x| (x.0.to_bits(), x.1.to_bits(), x.2.to_bits()))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&sorted_by_column(&v, cols)), bits(&want), "trial {trial}");
        }
    }

    #[test]
    fn fc_two_and_one_sided() {
        let m = Material { lambert: 0.5 };
        assert_eq!(fc(-0.8, false, &m), 0.4);
        assert_eq!(fc(-0.8, true, &m), 0.0);
        assert_eq!(fc(0.8, true, &m), 0.4);
    }
}
