//! SAL and SAR image simulation (`DESIGN.md` section 5).
//!
//! Pipeline for SAL (diffuse, speckled):
//! 1. scatterers ([`scatterers`]): the first hits of the IG ray grid refined
//!    `refine` x in each direction, amplitude `a_i = fc sqrt(A_ray)` with the IG's own
//!    `fc` ([`crate::ig::fc`]), so `E[SAL^2]` equals the IG amplitude squared;
//! 2. per speckle look `k`: weights `a_i A_i`, `A_i ~ CN(0, 1)` from stream `k` of the
//!    image seed ([`speckle`]), and the phase history: for ray-grid scatterers, which
//!    share cross-range columns, the grouped form [`phase_history::Columns`] (no
//!    approximation beyond 1e-8 rad); for scattered point sets the separable product
//!    `S = R^T diag(w) Z` ([`phase_history::Separable`], cross term below 1.5e-4 rad);
//!    QPE folded into the slow-time factor;
//! 3. with [`Autofocus::Pga`], phase-gradient autofocus ([`pga`]) of each look's
//!    history (after the QPE); with [`Autofocus::PgaJoint`] or
//!    [`Autofocus::PgaQuadratic`], one PGA estimate from all looks' histories
//!    together (they share the QPE), applied to each;
//! 4. image formation by 2-D DFT ([`pfa`]), intensity accumulated over the `sa`
//!    looks in look order; the stored image is `sqrt(mean intensity)`.
//!
//! The geometry factors depend on the look only, so they are built once and reused by
//! every speckle look ([`PreparedLook`]); a 51 x 51 look of a ~5000-scatterer car
//! costs about half a millisecond.
//!
//! SAR ([`Mode::Sar`]): specular physical optics per visible facet (the study's
//! Appendix B, Eq B.3; [`sar`]), single bounce, no speckle (a coherent PO return has no
//! random phase of its own; `sa`, `seed` are ignored), exact synthesis over the
//! 4.3 degree aperture and backprojection ([`backprojection`]).
//!
//! FFT determinism: rustfft's default `FftPlanner` picks AVX, SSE4.1 or scalar code at
//! run time, and they round differently (measured on an AVX2 machine: the golden SAL
//! images formed with the AVX planner differ from the scalar planner's in about 2300
//! of 2601 pixels, in the last bits; see `pfa::tests` and
//! `tests/tests/golden_images.rs`). Every FFT here (image formation [`pfa`], PGA
//! [`pga`], the correlated speckle model [`ig_speckle`]) is therefore planned by
//! `FftPlannerScalar` ([`pfa::FftKind::Scalar`]): images, packs and the golden hashes
//! are the same bits on every CPU. It costs nothing measurable (one 51 x 51 SAL look:
//! 0.90-0.96 ms scalar, 0.97-1.04 ms AVX, one thread): the FFTs are a small part of a
//! look. [`PreparedLook::with_fft`] plans another way, for those tests only.
//!
//! Amplitude scale: images are divided by `N_f N_m`, so a unit scatterer on a pixel
//! centre has amplitude 1 on that pixel. SAL amplitudes are then on the IG scale; SAR
//! amplitudes are `sqrt(RCS)` in metres.

pub mod backprojection;
pub mod ig_speckle;
pub mod pfa;
pub mod pga;
pub mod phase_history;
pub mod sar;
pub mod scatterers;
pub mod speckle;

use std::fmt;
use std::sync::{Arc, Mutex};

use glam::DVec3;
use rayon::prelude::*;
use rustfft::num_complex::{Complex, Complex32, Complex64};

use crate::geometry::{ExtentError, ExtentPolicy, ExtentReport, ImageGrid, Look, check_extent};
use crate::ig::MaterialTable;
pub use crate::image::Image;
use crate::mesh::Mesh;
use crate::raycast::{GridSpec, Scene};
use pfa::Pfa;
use phase_history::{Columns, PhaseHistory, Separable, Waveform};

/// SAL (diffuse, speckled) or SAR (specular physical optics).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Mode {
    /// Synthetic-aperture ladar, 1.5 um: diffuse facets with speckle.
    #[default]
    Sal,
    /// X-band SAR, 3 cm: specular PO facets, no speckle.
    Sar,
}

/// Autofocus applied to each SAL phase history before image formation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Autofocus {
    /// None: the image shows whatever phase error the history carries.
    #[default]
    None,
    /// Phase-gradient autofocus (Wahl 1994, `pga::pga` with the default options) of
    /// every speckle look's history on its own, after the QPE is applied.
    Pga,
    /// The same PGA, one estimate from all the image's speckle looks together (the
    /// first 64, `JOINT_LOOKS`; they share the QPE), applied to every look.
    PgaJoint,
    /// Joint PGA with a quadratic phase model (one parameter, the QPE's own form) and
    /// a sharpness guard that undoes a correction blurring the image
    /// (`pga::PgaOptions::quadratic`); the best on speckled targets.
    PgaQuadratic,
}

impl Autofocus {
    /// The PGA options of the mode (`None` for no autofocus).
    pub fn pga_options(self) -> Option<pga::PgaOptions> {
        match self {
            Autofocus::None => None,
            Autofocus::Pga | Autofocus::PgaJoint => Some(pga::PgaOptions::default()),
            Autofocus::PgaQuadratic => Some(pga::PgaOptions::quadratic()),
        }
    }

    /// Whether the mode estimates one correction over all speckle looks.
    pub fn is_joint(self) -> bool {
        matches!(self, Autofocus::PgaJoint | Autofocus::PgaQuadratic)
    }
}

/// The speckle looks a joint autofocus ([`Autofocus::PgaJoint`],
/// [`Autofocus::PgaQuadratic`]) estimates from, at most: the first this many looks
/// of an image (their histories are held together), the correction then applied to
/// all of them.
pub const JOINT_LOOKS: usize = 64;

/// Simulation parameters. [`SalParams::sal`] (= `Default`) and [`SalParams::sar`] are
/// the DESIGN defaults (Tables 4.1-4.3).
#[derive(Clone, Debug, PartialEq)]
pub struct SalParams {
    /// SAL or SAR.
    pub mode: Mode,
    /// Speckle looks averaged in intensity (SAL; at least 1).
    pub sa: usize,
    /// Peak quadratic phase error at the aperture edges, radians.
    pub qpe: f64,
    /// Speckle seed: the image is a function of (scene, look, parameters, seed).
    pub seed: u64,
    /// Scatterer grid refinement over the IG ray grid, per direction (2).
    pub refine: usize,
    /// IG ray spacing as a fraction of the pitch (0.7).
    pub grid_scale: f64,
    /// Wavelength, metres (1.5e-6 SAL, 0.03 SAR).
    pub lambda: f64,
    /// The image grid: `rows` frequency samples, `cols` slow-time samples and
    /// `pitch` = the resolution in both axes (bandwidth `c / (2 pitch)`, aperture
    /// `lambda / (2 pitch)`), 51 x 51 at 0.2 m.
    pub grid: ImageGrid,
    /// What a point outside the scene does (error by default).
    pub extent: ExtentPolicy,
    /// Back faces give nothing (they still occlude), as in IG.
    pub one_sided: bool,
    /// BRDF per mesh group, as in IG.
    pub materials: MaterialTable,
    /// Autofocus of each SAL speckle look's phase history (none by default; SAR
    /// ignores it).
    pub autofocus: Autofocus,
}

impl Default for SalParams {
    fn default() -> Self {
        Self::sal()
    }
}

impl SalParams {
    /// SAL defaults: 1.5 um, SA 1, no QPE, seed 0, refine 2.
    pub fn sal() -> Self {
        Self {
            mode: Mode::Sal,
            sa: 1,
            qpe: 0.0,
            seed: 0,
            refine: 2,
            grid_scale: 0.7,
            lambda: 1.5e-6,
            grid: ImageGrid::default(),
            extent: ExtentPolicy::Error,
            one_sided: false,
            materials: MaterialTable::default(),
            autofocus: Autofocus::None,
        }
    }

    /// SAR defaults: 3 cm (X band), otherwise as [`SalParams::sal`].
    pub fn sar() -> Self {
        Self {
            mode: Mode::Sar,
            lambda: 0.03,
            ..Self::sal()
        }
    }

    /// The defaults of `mode`.
    pub fn for_mode(mode: Mode) -> Self {
        match mode {
            Mode::Sal => Self::sal(),
            Mode::Sar => Self::sar(),
        }
    }

    /// The waveform of `look`.
    pub fn waveform(&self, look: Look) -> Waveform {
        Waveform::new(
            look,
            self.lambda,
            self.grid.pitch,
            self.grid.rows,
            self.grid.cols,
            self.qpe,
        )
    }

    /// The scatterer ray grid: the IG grid refined `refine` x.
    pub fn grid_spec(&self) -> GridSpec {
        GridSpec {
            pitch: self.grid.pitch,
            scale: self.grid_scale,
            refine: self.refine,
        }
    }

    /// Checks every parameter and the look.
    pub fn validate(&self, look: Look) -> Result<(), SimError> {
        let g = &self.grid;
        let bad = |s: String| Err(SimError::Params(s));
        if g.rows < 2 || g.cols < 2 || g.rows > 4096 || g.cols > 4096 || !(g.pitch.is_finite() && g.pitch > 0.0) {
            return bad(format!(
                "image grid {} x {} at pitch {} m: expected 2..4096 samples per axis and a positive pitch",
                g.rows, g.cols, g.pitch
            ));
        }
        if self.sa == 0 || self.sa > 100_000 {
            return bad(format!("sa {}: expected 1..100000 speckle looks", self.sa));
        }
        if !self.qpe.is_finite() {
            return bad(format!("qpe {}: expected a finite phase in radians", self.qpe));
        }
        // SAR images are formed without autofocus: asked for, it would be dropped silently.
        if self.mode == Mode::Sar && self.autofocus != Autofocus::None {
            return bad(format!(
                "autofocus {} applies to SAL only: SAR images are formed by backprojection, without autofocus",
                crate::provenance::value_name(&self.autofocus)
            ));
        }
        if self.autofocus != Autofocus::None && g.cols < 3 {
            return bad(format!(
                "autofocus {} on {} slow-time samples: expected at least 3",
                crate::provenance::value_name(&self.autofocus),
                g.cols
            ));
        }
        if self.refine == 0 || self.refine > 64 || !(self.grid_scale.is_finite() && self.grid_scale > 0.0) {
            return bad(format!(
                "refine {}, grid scale {}: expected refine 1..64 and a positive scale",
                self.refine, self.grid_scale
            ));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0 && self.lambda < g.pitch) {
            return bad(format!(
                "wavelength {} m: expected a positive wavelength below the resolution {} m",
                self.lambda, g.pitch
            ));
        }
        // Written positively so that a NaN elevation fails too.
        let el_ok = look.el_deg > 0.0 && look.el_deg < 90.0;
        if !look.az_deg.is_finite() || !el_ok {
            return bad(format!(
                "look az {} el {}: expected a finite azimuth and an elevation in (0, 90) degrees",
                look.az_deg, look.el_deg
            ));
        }
        Ok(())
    }
}

/// Why an image could not be simulated.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// Part of the target falls outside the scene (it would wrap).
    Extent(ExtentError),
    /// A parameter or look is out of range, or the mesh does not match the scene.
    Params(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Extent(e) => e.fmt(f),
            SimError::Params(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Extent(e) => Some(e),
            SimError::Params(_) => None,
        }
    }
}

impl From<ExtentError> for SimError {
    fn from(e: ExtentError) -> Self {
        SimError::Extent(e)
    }
}

/// A point scatterer: position in the target frame and real amplitude (speckle
/// multiplies it by `CN(0, 1)` per look).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scatterer {
    /// Position, metres, target frame.
    pub pos: DVec3,
    /// Amplitude (`fc sqrt(A_ray)` for mesh scatterers).
    pub amp: f64,
}

/// Speckle looks per parallel work unit. Fixed, so the summation order (within a
/// chunk in look order, then chunks in order) never depends on the thread count.
const LOOKS_PER_CHUNK: usize = 4;

/// The geometry of one SAL look, prepared once: separable factors of its scatterers
/// and the planned FFTs. [`PreparedLook::image`] then costs one complex product and
/// one FFT per speckle look, so many seeds of the same look (nDups, Monte Carlo) are
/// cheap.
#[derive(Debug, Clone)]
pub struct PreparedLook {
    sep: Synth,
    pfa: Arc<Pfa>,
    grid: ImageGrid,
    wf: Waveform,
    autofocus: Autofocus,
}

impl PreparedLook {
    /// Prepares `scatterers` (already extent-checked) for SAL imaging.
    pub fn new(scatterers: &[Scatterer], look: Look, p: &SalParams) -> Result<Self, SimError> {
        p.validate(look)?;
        let pfa = Arc::new(Pfa::new(p.grid.rows, p.grid.cols));
        Ok(Self::with_pfa(scatterers, look, p, pfa))
    }

    /// The same look with its transforms planned by `kind` instead of the default
    /// planner (`None`: this CPU lacks the instruction set `kind` asks for). For tests
    /// of the planners' agreement (this module's "FFT determinism").
    pub fn with_fft(self, kind: pfa::FftKind) -> Option<Self> {
        let pfa = Arc::new(Pfa::padded_with(
            self.grid.rows,
            self.grid.cols,
            self.grid.rows,
            self.grid.cols,
            kind,
        )?);
        Some(Self { pfa, ..self })
    }

    fn with_pfa(scatterers: &[Scatterer], look: Look, p: &SalParams, pfa: Arc<Pfa>) -> Self {
        let wf = p.waveform(look);
        let pos: Vec<DVec3> = scatterers.iter().map(|s| s.pos).collect();
        let amp: Vec<f64> = scatterers.iter().map(|s| s.amp).collect();
        // Ray-grid scatterers share cross-range columns (tens of hits each): the grouped
        // form is both cheaper and free of the separable cross term. Scattered point
        // sets (every point its own column) use the full separable product instead.
        let cols = Columns::new(&pos, &amp, &wf);
        let sep = if 2 * cols.n_cols() <= cols.n_scat() {
            Synth::Columns(cols)
        } else {
            Synth::Separable(Separable::new(&pos, &amp, &wf))
        };
        Self {
            sep,
            pfa,
            grid: p.grid,
            wf,
            autofocus: p.autofocus,
        }
    }

    /// Forms the image of one speckle look's synthesized history: corrected by
    /// `correction` (a joint estimate) when given, else autofocused on its own when
    /// the parameters ask for it.
    fn form(&self, mut ph: PhaseHistory, correction: Option<&[f64]>) -> Vec<Complex64> {
        if let Some(c) = correction {
            pga::apply_correction(&mut ph, c);
        } else if let Some(opts) = self.autofocus.pga_options() {
            // `validate` guarantees at least 3 slow-time samples, so PGA can refuse
            // only a non-finite history; its image is then non-finite with or without
            // the correction, and is formed uncorrected.
            let _ = pga::pga(&mut ph, &opts);
        }
        self.pfa.form(&ph)
    }

    /// The synthesized phase history of speckle look `look` of seed `seed` (unit
    /// weights when `speckle` is false), QPE applied, before any autofocus.
    pub fn history(&self, seed: u64, look: u64, speckle: bool) -> PhaseHistory {
        let w = self.weights(seed, look, speckle);
        self.sep.history(&w, &mut Vec::new(), &mut Vec::new(), &self.grid)
    }

    /// The scatterer weights of speckle look `look` of seed `seed` (unit weights when
    /// `speckle` is false).
    fn weights(&self, seed: u64, look: u64, speckle: bool) -> Vec<Complex32> {
        let mut w = Vec::new();
        if speckle {
            speckle::push_cn01(&mut speckle::look_rng(seed, look), self.sep.n_scat(), &mut w);
        } else {
            w.resize(self.sep.n_scat(), Complex::new(1.0f32, 0.0));
        }
        w
    }

    /// The joint autofocus correction of an image of `sa` looks of `seed`
    /// (estimated from the first [`JOINT_LOOKS`]), or `None` when the mode is not
    /// joint. A history PGA refuses (non-finite) gives no correction.
    pub fn joint_correction(&self, sa: usize, seed: u64) -> Option<Vec<f64>> {
        if !self.autofocus.is_joint() {
            return None;
        }
        let opts = self.autofocus.pga_options()?;
        let hs: Vec<PhaseHistory> = (0..sa.clamp(1, JOINT_LOOKS) as u64)
            .into_par_iter()
            .map(|k| self.history(seed, k, true))
            .collect();
        Some(match pga::pga_estimate(&hs, &opts) {
            Ok(rep) => rep.phase_error,
            Err(_) => vec![0.0; self.grid.cols],
        })
    }

    /// Scatterers in the look.
    pub fn scatterers(&self) -> usize {
        self.sep.n_scat()
    }

    /// The waveform of the look.
    pub fn waveform(&self) -> &Waveform {
        &self.wf
    }

    /// The complex image of speckle look `look` of seed `seed` (unit weights when
    /// `speckle` is false), row-major. Autofocus, joint modes included, uses this one
    /// look's history only.
    pub fn complex_look(&self, seed: u64, look: u64, speckle: bool) -> Vec<Complex64> {
        self.form(self.history(seed, look, speckle), None)
    }

    /// The SAL amplitude image: `sqrt` of the mean intensity of `sa` speckle looks
    /// (streams `0..sa` of `seed`). Looks run in parallel in fixed chunks and are
    /// summed in look order: the same bits whatever the thread count. A joint
    /// autofocus estimates its correction first ([`PreparedLook::joint_correction`]).
    ///
    /// A chunk's sum starts as its first look's intensities and the total as the first
    /// chunk's sum, not as zeros: `0.0 + x` is `x` for every intensity (a sum of
    /// squares is never `-0.0`; a NaN passes through), so the bits are those of
    /// summing from zero, without the zeroed buffers.
    pub fn image(&self, sa: usize, seed: u64) -> Image {
        let sa = sa.max(1);
        let correction = self.joint_correction(sa, seed);
        let chunks = sa.div_ceil(LOOKS_PER_CHUNK);
        let parts: Vec<Vec<f64>> = (0..chunks)
            .into_par_iter()
            .map(|ch| {
                let mut acc: Vec<f64> = Vec::new();
                let (mut w, mut s, mut scratch) = (Vec::new(), Vec::new(), Vec::new());
                let first = ch * LOOKS_PER_CHUNK;
                for k in first..(first + LOOKS_PER_CHUNK).min(sa) {
                    speckle::push_cn01(&mut speckle::look_rng(seed, k as u64), self.sep.n_scat(), &mut w);
                    let ph = self.sep.history(&w, &mut scratch, &mut s, &self.grid);
                    let img = self.form(ph, correction.as_deref());
                    if k == first {
                        acc = img.iter().map(|z| z.norm_sqr()).collect();
                    } else {
                        for (a, z) in acc.iter_mut().zip(&img) {
                            *a += z.norm_sqr();
                        }
                    }
                }
                acc
            })
            .collect();
        let mut parts = parts.into_iter();
        let mut total = parts.next().unwrap_or_default();
        for part in parts {
            for (t, x) in total.iter_mut().zip(&part) {
                *t += x;
            }
        }
        let inv = 1.0 / sa as f64;
        Image {
            rows: self.grid.rows,
            cols: self.grid.cols,
            data: total.iter().map(|&x| (x * inv).sqrt()).collect(),
        }
    }
}

/// The synthesis used by a [`PreparedLook`].
#[derive(Debug, Clone)]
enum Synth {
    Separable(Separable),
    Columns(Columns),
}

impl Synth {
    fn n_scat(&self) -> usize {
        match self {
            Synth::Separable(s) => s.n_scat,
            Synth::Columns(c) => c.n_scat(),
        }
    }

    /// The phase history of weights `w` (`f32` sums widened to `f64`); `scratch`
    /// and, for the separable product, `s` are reused between calls.
    fn history(
        &self,
        w: &[Complex32],
        scratch: &mut Vec<f32>,
        s: &mut Vec<Complex32>,
        grid: &ImageGrid,
    ) -> PhaseHistory {
        match self {
            Synth::Separable(sep) => {
                s.resize(grid.rows * grid.cols, Complex::new(0.0, 0.0));
                sep.synth_into(w, scratch, s);
                PhaseHistory {
                    n_freq: grid.rows,
                    n_slow: grid.cols,
                    data: s.iter().map(|c| Complex::new(c.re as f64, c.im as f64)).collect(),
                }
            }
            Synth::Columns(c) => c.synth_history(w, scratch),
        }
    }
}

/// Runs the shared extent check on scatterer positions and, under
/// [`ExtentPolicy::Warn`], drops the outside ones.
pub fn check_scatterers(
    scatterers: &[Scatterer],
    look: Look,
    p: &SalParams,
) -> Result<(Vec<Scatterer>, ExtentReport), SimError> {
    let rep = check_extent(look, &p.grid, scatterers.iter().map(|s| look.slant(s.pos)), p.extent)?;
    let kept = if rep.outside > 0 {
        scatterers
            .iter()
            .filter(|s| {
                let (r, c) = look.slant(s.pos);
                p.grid.contains(r, c)
            })
            .copied()
            .collect()
    } else {
        scatterers.to_vec()
    };
    Ok((kept, rep))
}

/// The image of explicit point scatterers seen from `look`: SAL with speckle (`sa`
/// looks of `seed`) by the separable synthesis and DFT, or SAR without speckle by
/// exact synthesis and backprojection. Scatterers pass the shared extent check.
pub fn image_from_scatterers(scatterers: &[Scatterer], look: Look, p: &SalParams) -> Result<Image, SimError> {
    p.validate(look)?;
    let (kept, _) = check_scatterers(scatterers, look, p)?;
    match p.mode {
        Mode::Sal => Ok(PreparedLook::new(&kept, look, p)?.image(p.sa, p.seed)),
        Mode::Sar => {
            let wf = p.waveform(look);
            let pts: Vec<(DVec3, Complex64)> = kept.iter().map(|s| (s.pos, Complex::new(s.amp, 0.0))).collect();
            let ph = phase_history::synth_exact(&pts, &wf);
            Ok(amplitude(&backprojection::backproject_grid(&ph, &wf, &p.grid), &p.grid))
        }
    }
}

fn amplitude(z: &[Complex64], grid: &ImageGrid) -> Image {
    Image {
        rows: grid.rows,
        cols: grid.cols,
        data: z.iter().map(|c| c.norm()).collect(),
    }
}

/// One simulated image of `mesh` (whose [`Scene`] is `scene`) from `look`.
pub fn sal_image(scene: &Scene, mesh: &Mesh, look: Look, p: &SalParams) -> Result<Image, SimError> {
    p.validate(look)?;
    match p.mode {
        Mode::Sal => {
            let (scat, _) = scatterers::from_scene(scene, mesh, look, p)?;
            Ok(PreparedLook::new(&scat, look, p)?.image(p.sa, p.seed))
        }
        Mode::Sar => sar::sar_image(scene, mesh, look, p),
    }
}

/// A simulator prepared for one mesh: its BVH (built once) and cached FFT plans.
/// Thread-safe; call [`Simulator::image`] from many threads at once.
pub struct Simulator {
    mesh: Mesh,
    scene: Scene,
    plans: Mutex<Vec<Arc<Pfa>>>,
}

impl fmt::Debug for Simulator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Simulator")
            .field("mesh", &self.mesh.name)
            .field("scene", &self.scene)
            .finish()
    }
}

impl Simulator {
    /// Builds the BVH of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        Self {
            mesh: mesh.clone(),
            scene: Scene::new(mesh),
            plans: Mutex::new(Vec::new()),
        }
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The ray-casting scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    fn pfa(&self, grid: &ImageGrid) -> Arc<Pfa> {
        let mut plans = self.plans.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = plans.iter().find(|p| p.shape() == (grid.rows, grid.cols)) {
            return p.clone();
        }
        let p = Arc::new(Pfa::new(grid.rows, grid.cols));
        plans.push(p.clone());
        p
    }

    /// The SAL scatterers of `look` with their extent report.
    pub fn scatterers(&self, look: Look, p: &SalParams) -> Result<(Vec<Scatterer>, ExtentReport), SimError> {
        p.validate(look)?;
        scatterers::from_scene(&self.scene, &self.mesh, look, p)
    }

    /// Prepares the SAL geometry of `look` for many speckle realisations.
    pub fn prepare(&self, look: Look, p: &SalParams) -> Result<PreparedLook, SimError> {
        let (scat, _) = self.scatterers(look, p)?;
        Ok(PreparedLook::with_pfa(&scat, look, p, self.pfa(&p.grid)))
    }

    /// One image of `look` (SAL or SAR by `p.mode`).
    pub fn image(&self, look: Look, p: &SalParams) -> Result<Image, SimError> {
        match p.mode {
            Mode::Sal => Ok(self.prepare(look, p)?.image(p.sa, p.seed)),
            Mode::Sar => {
                p.validate(look)?;
                sar::sar_image(&self.scene, &self.mesh, look, p)
            }
        }
    }

    /// Images at elevation `el` for each of `azimuths`, in parallel over looks, the
    /// speckle seed of look `k` being [`speckle::derive_seed`]`(p.seed, k)`. The same
    /// bits whatever the thread count; the first failing look (in list order) is the
    /// error.
    pub fn sweep(&self, el: f64, azimuths: &[f64], p: &SalParams) -> Result<Vec<Image>, SimError> {
        azimuths
            .par_iter()
            .enumerate()
            .map(|(k, &az)| {
                let pk = SalParams {
                    seed: speckle::derive_seed(p.seed, k as u64),
                    ..p.clone()
                };
                self.image(Look::new(az, el), &pk)
            })
            .collect::<Vec<_>>()
            .into_iter()
            .collect()
    }
}
