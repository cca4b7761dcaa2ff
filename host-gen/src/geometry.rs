//! Frames, look directions and the slant-plane image grid (`DESIGN.md` section 2).
//!
//! Target frame: metres, x forward (nose), y left, z up, origin at the centre of the
//! footprint, z = 0 at the lowest vertex. A look is an azimuth `phi` (ground plane,
//! from +x counter-clockwise; 0 looks at the nose) and an elevation `theta`.

use glam::DVec3;

/// A sensor look: azimuth and elevation in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Look {
    /// Azimuth phi in degrees, from +x counter-clockwise.
    pub az_deg: f64,
    /// Elevation theta in degrees above the ground plane.
    pub el_deg: f64,
}

impl Look {
    /// A look at `az_deg`, `el_deg`.
    pub fn new(az_deg: f64, el_deg: f64) -> Self {
        Self { az_deg, el_deg }
    }

    /// Unit vector from the scene centre to the sensor:
    /// `s = (cos th cos ph, cos th sin ph, sin th)`.
    pub fn s(&self) -> DVec3 {
        let (sp, cp) = self.az_deg.to_radians().sin_cos();
        let (st, ct) = self.el_deg.to_radians().sin_cos();
        DVec3::new(ct * cp, ct * sp, st)
    }

    /// Cross-range unit vector `v = (-sin ph, cos ph, 0)`.
    pub fn v(&self) -> DVec3 {
        let (sp, cp) = self.az_deg.to_radians().sin_cos();
        DVec3::new(-sp, cp, 0.0)
    }

    /// Slant-plane normal `n = s x v`.
    pub fn n(&self) -> DVec3 {
        self.s().cross(self.v())
    }

    /// Slant-plane image coordinates `(r, c)` of a 3-D point: range `r = -P.s`
    /// (positive = farther from the sensor), cross-range `c = P.v`.
    pub fn slant(&self, p: DVec3) -> (f64, f64) {
        (-p.dot(self.s()), p.dot(self.v()))
    }

    /// The study's ground-plane projection (Section 4.2.2), no layover:
    /// `r = -(x cos ph + y sin ph)`, `c = P.v`.
    pub fn ground(&self, p: DVec3) -> (f64, f64) {
        let (sp, cp) = self.az_deg.to_radians().sin_cos();
        (-(p.x * cp + p.y * sp), p.dot(self.v()))
    }
}

/// Which image plane a point is projected into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Plane {
    /// The slant plane spanned by `s` and `v` (layover included). The default.
    #[default]
    Slant,
    /// The study's first, top-down ground plane.
    Ground,
}

impl Look {
    /// Image coordinates of `p` in `plane`.
    pub fn project(&self, p: DVec3, plane: Plane) -> (f64, f64) {
        match plane {
            Plane::Slant => self.slant(p),
            Plane::Ground => self.ground(p),
        }
    }
}

/// The image grid: `rows x cols` pixels of `pitch` metres. Pixel `(i, j)` is centred
/// on `r = (i - ic) pitch`, `c = (j - jc) pitch` with `ic = (rows - 1) / 2`; row 0 is
/// the nearest range, column 0 the most negative cross-range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageGrid {
    /// Rows (range samples).
    pub rows: usize,
    /// Columns (cross-range samples).
    pub cols: usize,
    /// Pixel pitch in metres (= the resolution by default).
    pub pitch: f64,
}

impl Default for ImageGrid {
    fn default() -> Self {
        Self {
            rows: 51,
            cols: 51,
            pitch: 0.2,
        }
    }
}

impl ImageGrid {
    /// Centre row index.
    pub fn ic(&self) -> f64 {
        ((self.rows - 1) / 2) as f64
    }
    /// Centre column index.
    pub fn jc(&self) -> f64 {
        ((self.cols - 1) / 2) as f64
    }
    /// Range of the centre of row `i`.
    pub fn row_r(&self, i: usize) -> f64 {
        (i as f64 - self.ic()) * self.pitch
    }
    /// Cross-range of the centre of column `j`.
    pub fn col_c(&self, j: usize) -> f64 {
        (j as f64 - self.jc()) * self.pitch
    }
    /// Half the scene extent in range: points with `|r|` at or beyond it alias.
    pub fn half_extent_r(&self) -> f64 {
        self.rows as f64 * self.pitch / 2.0
    }
    /// Half the scene extent in cross-range.
    pub fn half_extent_c(&self) -> f64 {
        self.cols as f64 * self.pitch / 2.0
    }
    /// The pixel whose cell contains `(r, c)`, or `None` outside the scene.
    pub fn pixel_of(&self, r: f64, c: f64) -> Option<(usize, usize)> {
        let fi = (r / self.pitch + self.ic()).round();
        let fj = (c / self.pitch + self.jc()).round();
        if fi >= 0.0 && fj >= 0.0 && (fi as usize) < self.rows && (fj as usize) < self.cols {
            Some((fi as usize, fj as usize))
        } else {
            None
        }
    }
    /// Whether `(r, c)` lies inside the unambiguous scene `|r| < half_r, |c| < half_c`.
    pub fn contains(&self, r: f64, c: f64) -> bool {
        r.abs() < self.half_extent_r() && c.abs() < self.half_extent_c()
    }
}

/// What to do when part of a target falls outside the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ExtentPolicy {
    /// Outside points are an error (the default).
    #[default]
    Error,
    /// Outside points are dropped and counted; the caller warns.
    Warn,
}

/// The outcome of the shared scene-extent check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtentReport {
    /// Points checked.
    pub checked: usize,
    /// Points outside the scene (always 0 under [`ExtentPolicy::Error`]).
    pub outside: usize,
    /// Largest `|r|` seen, metres.
    pub max_abs_r: f64,
    /// Largest `|c|` seen, metres.
    pub max_abs_c: f64,
}

/// A target that does not fit in the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtentError {
    /// The look that failed.
    pub look: Look,
    /// The first offending point's image coordinates.
    pub r: f64,
    /// Cross-range of the first offending point.
    pub c: f64,
    /// The scene half extents.
    pub half_r: f64,
    /// Scene half extent in cross-range.
    pub half_c: f64,
}

impl std::fmt::Display for ExtentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "target does not fit in the scene at az {} el {}: a point projects to r = {:.3} m, c = {:.3} m, \
             outside |r| < {:.2} m, |c| < {:.2} m (it would wrap in an FFT image; use a larger scene)",
            self.look.az_deg, self.look.el_deg, self.r, self.c, self.half_r, self.half_c
        )
    }
}

impl std::error::Error for ExtentError {}

/// The one scene-extent check shared by IG and SAL/SAR simulation (`DESIGN.md`
/// section 2): every projected point must satisfy `|r| < rows pitch / 2` and
/// `|c| < cols pitch / 2`.
pub fn check_extent(
    look: Look,
    grid: &ImageGrid,
    points: impl IntoIterator<Item = (f64, f64)>,
    policy: ExtentPolicy,
) -> Result<ExtentReport, ExtentError> {
    let mut rep = ExtentReport {
        checked: 0,
        outside: 0,
        max_abs_r: 0.0,
        max_abs_c: 0.0,
    };
    for (r, c) in points {
        rep.checked += 1;
        rep.max_abs_r = rep.max_abs_r.max(r.abs());
        rep.max_abs_c = rep.max_abs_c.max(c.abs());
        if !grid.contains(r, c) {
            if policy == ExtentPolicy::Error {
                return Err(ExtentError {
                    look,
                    r,
                    c,
                    half_r: grid.half_extent_r(),
                    half_c: grid.half_extent_c(),
                });
            }
            rep.outside += 1;
        }
    }
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_n_points_up() {
        for az in [0.0, 37.0, 90.0, 211.0] {
            let l = Look::new(az, 17.0);
            let (s, v, n) = (l.s(), l.v(), l.n());
            assert!((s.length() - 1.0).abs() < 1e-12 && (v.length() - 1.0).abs() < 1e-12);
            assert!(s.dot(v).abs() < 1e-12 && n.dot(s).abs() < 1e-12 && n.dot(v).abs() < 1e-12);
            assert!(n.z > 0.9);
        }
    }

    #[test]
    fn layover_moves_a_high_point_nearer_by_h_sin_theta() {
        let l = Look::new(30.0, 17.0);
        let (r0, c0) = l.slant(DVec3::new(1.0, 0.5, 0.0));
        let (r1, c1) = l.slant(DVec3::new(1.0, 0.5, 2.0));
        assert!((r0 - r1 - 2.0 * 17f64.to_radians().sin()).abs() < 1e-12);
        assert!((c0 - c1).abs() < 1e-12);
    }

    #[test]
    fn az_zero_maps_nose_to_near_range_and_left_to_positive_cross_range() {
        let l = Look::new(0.0, 0.0);
        assert_eq!(l.slant(DVec3::new(2.0, 0.0, 0.0)), (-2.0, 0.0));
        let (_, c) = l.slant(DVec3::new(0.0, 1.0, 0.0));
        assert!((c - 1.0).abs() < 1e-12);
        // az 90 looks at the left side: +y is nearest, +x is at negative cross-range.
        let l = Look::new(90.0, 0.0);
        let (r, _) = l.slant(DVec3::new(0.0, 1.0, 0.0));
        assert!((r + 1.0).abs() < 1e-12);
        let (_, c) = l.slant(DVec3::new(1.0, 0.0, 0.0));
        assert!((c + 1.0).abs() < 1e-12);
    }

    #[test]
    fn point_at_plus2_plus1_lands_on_predicted_pixel() {
        let g = ImageGrid::default();
        assert_eq!(g.pixel_of(2.0, 1.0), Some((35, 30)));
        assert_eq!(g.pixel_of(-5.0, 5.0), Some((0, 50)));
        assert_eq!(g.pixel_of(5.2, 0.0), None);
    }

    #[test]
    fn extent_check_errors_or_counts() {
        let g = ImageGrid::default();
        let l = Look::new(45.0, 17.0);
        let pts = [(0.0, 0.0), (5.0, 0.0), (5.2, 0.0), (0.0, -5.3)];
        let e = check_extent(l, &g, pts, ExtentPolicy::Error).unwrap_err();
        assert_eq!(e.r, 5.2);
        assert!(e.to_string().contains("does not fit"));
        let rep = check_extent(l, &g, pts, ExtentPolicy::Warn).unwrap();
        assert_eq!((rep.checked, rep.outside), (4, 2));
    }
}
