//! SAR mode: specular physical optics per visible facet (the study's Appendix B,
//! Eqs B.1-B.4), single bounce, no speckle.
//!
//! A flat facet of unit normal `N` seen monostatically along `s` at two-way wavenumber
//! `k_n` (`w = k_n s`) returns `a(n, m) = (k / sqrt(pi)) |N.s| I(w)`, `k = k_n / 2`, with
//! the PO integral `I(w) = int_A exp(j w.r) dA` (so `|a|^2` is the PO RCS, `4 pi A^2 /
//! lambda^2` at normal incidence). For a polygon, Eq B.3 (Gordon's edge formula):
//!
//! `I = -j / |w_t|^2 sum_e (w . (a_e x N)) exp(j w.r_e) sinc(w.a_e / 2)`,
//!
//! `a_e` the edge vectors counter-clockwise about `N`, `r_e` their midpoints, `w_t` the
//! part of `w` in the facet plane, `sinc x = sin x / x`. At (near) specular incidence
//! (`|w_t| L < 1e-3`) the edge sum cancels and `I = A exp(j w.r_centroid)` is used.
//! So the edge midpoints are the phase centres: off specular a large plate images as
//! its edges, at specular it flashes.
//!
//! Visibility comes from the same ray grid as SAL: a facet is lit in proportion to the
//! rays that hit it first, `min(1, hits A_ray / (A |cos gamma|))` (partial shadowing
//! scales the whole facet's return; the study's RaiderTracer does the same per facet).
//! Materials (`f_m`) are a diffuse notion and are not applied; `one_sided` drops back
//! faces as in SAL. Amplitudes are `sqrt(RCS)` in metres, not on the IG scale.
//!
//! The history is synthesised exactly over the 4.3 degree aperture, in parallel over
//! slow time (each column is independent: the same bits whatever the thread count),
//! and imaged by backprojection.

use glam::DVec3;
use rayon::prelude::*;
use rustfft::num_complex::{Complex, Complex64};

use super::backprojection::backproject_grid;
use super::phase_history::{PhaseHistory, Waveform, cis};
use super::{Image, SalParams, SimError};
use crate::geometry::{Look, check_extent};
use crate::mesh::Mesh;
use crate::raycast::Scene;

/// A lit facet: its corners (counter-clockwise about `normal`), unit normal and the
/// lit fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Facet {
    /// Corners, counter-clockwise about `normal`.
    pub v: [DVec3; 3],
    /// Unit normal `(v1 - v0) x (v2 - v0)`, normalised.
    pub normal: DVec3,
    /// Lit fraction in [0, 1].
    pub lit: f64,
}

impl Facet {
    /// A fully lit facet of the triangle `v` (`None` if degenerate).
    pub fn new(v: [DVec3; 3]) -> Option<Self> {
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        let len = n.length();
        (len > 0.0 && len.is_finite()).then(|| Self {
            v,
            normal: n / len,
            lit: 1.0,
        })
    }

    /// Area, square metres.
    pub fn area(&self) -> f64 {
        0.5 * (self.v[1] - self.v[0]).cross(self.v[2] - self.v[0]).length()
    }

    /// The PO return `a(n)` for `n = 0..N_f` at slow-time direction `s`, added to
    /// `out[n]` (stride `stride`).
    fn add_return(&self, wf: &Waveform, s: DVec3, out: &mut [Complex64], stride: usize) {
        let cos_g = self.normal.dot(s);
        let st = s - cos_g * self.normal;
        let st2 = st.length_squared();
        let diam = (self.v[1] - self.v[0])
            .length()
            .max((self.v[2] - self.v[1]).length())
            .max((self.v[0] - self.v[2]).length());
        let (k_first, dk) = (wf.k(0), wf.dk());
        let k_max = wf.k(wf.n_freq.saturating_sub(1));
        // a(n) = (k_n / (2 sqrt pi)) |cos g| lit I(k_n s).
        let pre = cos_g.abs() * self.lit / (2.0 * std::f64::consts::PI.sqrt());
        if k_max * st2.sqrt() * diam < 1e-3 {
            let rc = (self.v[0] + self.v[1] + self.v[2]) / 3.0;
            let x = s.dot(rc);
            let mut e = cis(k_first * x);
            let step = cis(dk * x);
            let amp = pre * self.area();
            for n in 0..wf.n_freq {
                out[n * stride] += e * (amp * (k_first + n as f64 * dk));
                e *= step;
            }
            return;
        }
        // With w = k_n s: I = -j / k_n sum_e g_e exp(j k_n s.r_e) sinc(k_n s.a_e / 2),
        // g_e = s.(a_e x N) / |s_t|^2; times k_n / (2 sqrt pi) the k_n cancels.
        for e in 0..3 {
            let a = self.v[(e + 1) % 3] - self.v[e];
            let r = 0.5 * (self.v[(e + 1) % 3] + self.v[e]);
            let g = s.dot(a.cross(self.normal)) / st2;
            if g == 0.0 {
                continue;
            }
            let x = s.dot(r);
            let h = 0.5 * s.dot(a);
            let mut ph = cis(k_first * x);
            let step = cis(dk * x);
            let mut sn = cis(k_first * h);
            let sstep = cis(dk * h);
            // -j pre g
            let coef = Complex::new(0.0, -pre * g);
            for n in 0..wf.n_freq {
                let arg = (k_first + n as f64 * dk) * h;
                let sinc = if arg.abs() < 1e-8 { 1.0 } else { sn.im / arg };
                out[n * stride] += coef * ph * sinc;
                ph *= step;
                sn *= sstep;
            }
        }
    }
}

/// The exact PO phase history of `facets` (QPE included).
pub fn synth_facets(facets: &[Facet], wf: &Waveform) -> PhaseHistory {
    let (nf, nm) = (wf.n_freq, wf.n_slow);
    let cols: Vec<Vec<Complex64>> = (0..nm)
        .into_par_iter()
        .map(|m| {
            let s = wf.s(m);
            let mut col = vec![Complex::new(0.0, 0.0); nf];
            for f in facets {
                f.add_return(wf, s, &mut col, 1);
            }
            col
        })
        .collect();
    let mut ph = PhaseHistory::zeros(nf, nm);
    for (m, col) in cols.iter().enumerate() {
        for (n, x) in col.iter().enumerate() {
            ph.data[n * nm + m] = *x;
        }
    }
    ph.apply_qpe(wf);
    ph
}

/// The lit facets of `mesh` seen from `look`, from the first hits of the ray grid
/// of `p`. Hits and the corners of lit facets pass the shared extent check.
pub fn lit_facets(scene: &Scene, mesh: &Mesh, look: Look, p: &SalParams) -> Result<Vec<Facet>, SimError> {
    let rg = scene.cast_grid(look, &p.grid_spec());
    check_extent(look, &p.grid, rg.hits.iter().map(|h| look.slant(h.point)), p.extent)?;
    let mut count = vec![0u32; mesh.triangles.len()];
    for h in &rg.hits {
        let t = h.tri as usize;
        let Some(c) = count.get_mut(t) else {
            return Err(SimError::Params(format!(
                "mesh {}: hit triangle {t} is not in the mesh ({} triangles): the scene was built from another mesh",
                mesh.name,
                mesh.triangles.len()
            )));
        };
        if !(p.one_sided && h.cos_gamma < 0.0) {
            *c += 1;
        }
    }
    let s = look.s();
    let mut facets = Vec::new();
    for (t, &c) in count.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let idx = mesh.triangles[t];
        let v = idx.map(|i| mesh.vertices.get(i as usize).copied());
        let [Some(a), Some(b), Some(cc)] = v else {
            continue;
        };
        let Some(mut f) = Facet::new([a, b, cc]) else {
            continue;
        };
        let proj = f.area() * f.normal.dot(s).abs();
        f.lit = if proj > 0.0 {
            (c as f64 * rg.a_ray / proj).min(1.0)
        } else {
            0.0
        };
        facets.push(f);
    }
    check_extent(
        look,
        &p.grid,
        facets.iter().flat_map(|f| f.v.map(|x| look.slant(x))),
        p.extent,
    )?;
    Ok(facets)
}

/// The SAR image of `mesh` from `look`: PO facets, exact synthesis, backprojection.
pub fn sar_image(scene: &Scene, mesh: &Mesh, look: Look, p: &SalParams) -> Result<Image, SimError> {
    p.validate(look)?;
    let facets = lit_facets(scene, mesh, look, p)?;
    let wf = p.waveform(look);
    let ph = synth_facets(&facets, &wf);
    let z = backproject_grid(&ph, &wf, &p.grid);
    Ok(Image {
        rows: p.grid.rows,
        cols: p.grid.cols,
        data: z.iter().map(|c| c.norm()).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force `int_A exp(j w.r) dA` over a triangle by a fine barycentric grid.
    fn numeric(f: &Facet, w: DVec3) -> Complex64 {
        let n = 1500;
        let mut acc = Complex::new(0.0, 0.0);
        let (e1, e2) = (f.v[1] - f.v[0], f.v[2] - f.v[0]);
        let da = f.area() / (n * n) as f64;
        for i in 0..n {
            for j in 0..n - i {
                // Two sub-triangles per cell except on the diagonal; use centroids.
                let (u, v) = ((i as f64 + 1.0 / 3.0) / n as f64, (j as f64 + 1.0 / 3.0) / n as f64);
                acc += cis(w.dot(f.v[0] + u * e1 + v * e2)) * da;
                if i + j + 1 < n {
                    let (u, v) = ((i as f64 + 2.0 / 3.0) / n as f64, (j as f64 + 2.0 / 3.0) / n as f64);
                    acc += cis(w.dot(f.v[0] + u * e1 + v * e2)) * da;
                }
            }
        }
        acc
    }

    #[test]
    fn edge_formula_matches_the_surface_integral() {
        let f = Facet::new([
            DVec3::new(0.1, -0.2, 0.3),
            DVec3::new(0.5, 0.1, 0.2),
            DVec3::new(0.0, 0.3, 0.6),
        ])
        .unwrap();
        let look = Look::new(30.0, 17.0);
        let wf = Waveform::new(look, 0.03, 0.2, 51, 51, 0.0);
        for m in [0, 25, 50] {
            let s = wf.s(m);
            let mut out = vec![Complex::new(0.0, 0.0); 51];
            f.add_return(&wf, s, &mut out, 1);
            for n in [0, 30] {
                let k = wf.k(n);
                let want = numeric(&f, k * s) * (0.5 * k / std::f64::consts::PI.sqrt()) * f.normal.dot(s).abs();
                let err = (out[n] - want).norm() / want.norm().max(1e-3);
                assert!(err < 2e-3, "m {m} n {n}: {} vs {want} ({err})", out[n]);
            }
        }
    }

    #[test]
    fn normal_incidence_gives_the_plate_rcs() {
        // A 0.3 m right triangle facing s: |a|^2 = 4 pi A^2 / lambda^2.
        let look = Look::new(0.0, 17.0);
        let (s, v, n) = (look.s(), look.v(), look.n());
        let f = Facet::new([DVec3::ZERO, 0.3 * v, 0.3 * n]).unwrap();
        assert!(f.normal.dot(s).abs() > 0.999);
        let wf = Waveform::new(look, 0.03, 0.2, 51, 51, 0.0);
        let mut out = vec![Complex::new(0.0, 0.0); 51];
        f.add_return(&wf, s, &mut out, 1);
        let lambda = 0.03;
        let want = (4.0 * std::f64::consts::PI).sqrt() * f.area() / lambda;
        assert!(
            (out[25].norm() / want - 1.0).abs() < 1e-3,
            "{} vs {want}",
            out[25].norm()
        );
    }
}
