//! Built-in procedural vehicles, modelled on the study's five target classes with
//! their real overall dimensions (length x width x height, metres).
//!
//! | name | class | L x W x H |
//! | --- | --- | --- |
//! | `avalon` | large sedan | 4.96 x 1.85 x 1.47 |
//! | `sentra` | compact sedan | 4.57 x 1.79 x 1.51 |
//! | `camry` | mid-size sedan | 4.80 x 1.82 x 1.47 |
//! | `tacoma` | pickup, double cab, open bed | 5.29 x 1.83 x 1.69 |
//! | `mpv` | minivan | 4.81 x 1.83 x 1.75 |
//!
//! The AFRL CAD models the study used are not public, so these stand in for them.
//! What matters to a SAL template is the geometry a sensor sees: a body lofted over
//! many stations from a side profile (the top line: bumper, hood, raked windshield,
//! roof, backlight, trunk deck), a belt line, a plan-view width with rounded ends and
//! a tumblehome cross-section (the greenhouse narrower than the body, the roof
//! crowned); wheel arches cut into the body's underside; closed, revolved wheels with
//! a tyre profile; mirrors; and for the pickup an open bed (floor, inner walls, front
//! wall, tailgate) whose inside corners are the dihedrals and trihedrals of a real
//! bed. The sedans differ in profile, hood and deck length, roof crown and
//! greenhouse taper, not only in scale.
//!
//! Every piece is a closed surface with outward normals (checked by signed volume).
//! The assembled mesh is scaled per axis to the exact overall dimensions and
//! normalised into the target frame (`DESIGN.md` section 2). Generation is pure
//! arithmetic: the same triangles on every call and platform, in about a millisecond.

use glam::DVec3;

use crate::mesh::{Mesh, MeshError, NormalizeOptions};

/// The version of the built-in targets' generator, recorded in packs' provenance:
/// bump it whenever a change here changes any target's triangles.
pub const GENERATOR_VERSION: u32 = 1;

/// Names of the built-in targets.
pub fn builtin_names() -> &'static [&'static str] {
    &["avalon", "sentra", "camry", "tacoma", "mpv"]
}

/// The built-in target `name`, in the target frame; an unknown name is an error
/// listing the valid ones.
///
/// ```
/// let m = host_gen::targets::builtin("tacoma").unwrap();
/// let e = m.extents();
/// assert!((e.x - 5.29).abs() < 0.01 && m.triangles.len() >= 5000);
/// ```
pub fn builtin(name: &str) -> Result<Mesh, MeshError> {
    let spec = spec(name).ok_or_else(|| MeshError::UnknownTarget {
        name: name.to_string(),
        valid: builtin_names().iter().map(|s| s.to_string()).collect(),
    })?;
    build(name, &spec)
}

/// The real overall dimensions (length, width, height) of a built-in target, metres.
pub fn builtin_dims(name: &str) -> Option<DVec3> {
    spec(name).map(|s| DVec3::new(s.length, s.width, s.height))
}

/// Group names the built-in targets draw from (for a material table); each target's
/// `groups` lists the ones it uses.
pub const GROUPS: [&str; 6] = ["body", "glass", "wheel", "mirror", "bed", "tailgate"];
const BODY: u32 = 0;
const GLASS: u32 = 1;
const WHEEL: u32 = 2;
const MIRROR: u32 = 3;
const BED: u32 = 4;
const TAILGATE: u32 = 5;

/// An open pickup bed at the rear of the vehicle.
struct Bed {
    /// Bed length from the rear, m (the cab starts `gap` in front of it).
    length: f64,
    /// Gap between the bed's front wall and the cab, m.
    gap: f64,
    /// Top of the bed walls, m.
    rim: f64,
    /// Bed floor (inside), m.
    floor: f64,
    /// Underside of the bed sides, m (raised over the rear wheels).
    bottom: f64,
    /// Wall thickness, m.
    wall: f64,
}

/// Everything that shapes one vehicle. Profiles are `(x / length from the rear, z in
/// metres)` control points, interpolated by monotone cubics (no overshoot).
struct Spec {
    length: f64,
    width: f64,
    height: f64,
    wheel_radius: f64,
    wheel_width: f64,
    /// Front axle, m behind the nose.
    front_axle: f64,
    /// Rear axle, m ahead of the tail.
    rear_axle: f64,
    /// Ground clearance between the axles, m.
    clearance: f64,
    /// Top line of the side profile (bumper, deck, backlight, roof, windshield, hood).
    top: &'static [(f64, f64)],
    /// Belt line: where the greenhouse (glass) meets the body sides.
    belt: &'static [(f64, f64)],
    /// Roof half-width over body half-width (greenhouse taper).
    roof_taper: f64,
    /// Roof crown (centre above roof edge), m.
    roof_crown: f64,
    /// Hood / deck crown, m.
    hood_crown: f64,
    /// Radii of the plan-view rounding at the nose and tail, m.
    nose_round: f64,
    tail_round: f64,
    bed: Option<Bed>,
}

fn spec(name: &str) -> Option<Spec> {
    Some(match name {
        // Large sedan: long hood, well-raked windshield, long low roof flowing into a
        // sloping backlight, short high deck; strong greenhouse taper.
        "avalon" => Spec {
            length: 4.96,
            width: 1.85,
            height: 1.47,
            wheel_radius: 0.345,
            wheel_width: 0.235,
            front_axle: 0.98,
            rear_axle: 1.11,
            clearance: 0.15,
            top: &[
                (0.0, 0.62),
                (0.015, 0.90),
                (0.05, 1.00),
                (0.16, 1.04),
                (0.21, 1.08),
                (0.38, 1.43),
                (0.50, 1.47),
                (0.58, 1.45),
                (0.64, 1.36),
                (0.73, 1.01),
                (0.80, 0.96),
                (0.93, 0.86),
                (0.985, 0.76),
                (1.0, 0.55),
            ],
            belt: &[
                (0.0, 0.62),
                (0.02, 0.88),
                (0.10, 0.97),
                (0.35, 0.99),
                (0.70, 0.96),
                (0.93, 0.84),
                (0.985, 0.74),
                (1.0, 0.55),
            ],
            roof_taper: 0.76,
            roof_crown: 0.06,
            hood_crown: 0.035,
            nose_round: 0.45,
            tail_round: 0.35,
            bed: None,
        },
        // Compact sedan: short hood and deck, tall cabin with its peak forward, upright
        // windshield, bulbous roof (large crown), little taper.
        "sentra" => Spec {
            length: 4.57,
            width: 1.79,
            height: 1.51,
            wheel_radius: 0.315,
            wheel_width: 0.205,
            front_axle: 0.92,
            rear_axle: 0.94,
            clearance: 0.15,
            top: &[
                (0.0, 0.66),
                (0.02, 0.96),
                (0.06, 1.06),
                (0.13, 1.09),
                (0.17, 1.12),
                (0.32, 1.46),
                (0.45, 1.51),
                (0.54, 1.49),
                (0.60, 1.39),
                (0.68, 1.05),
                (0.75, 1.00),
                (0.92, 0.89),
                (0.985, 0.79),
                (1.0, 0.58),
            ],
            belt: &[
                (0.0, 0.66),
                (0.02, 0.94),
                (0.10, 1.03),
                (0.40, 1.02),
                (0.68, 1.00),
                (0.92, 0.87),
                (0.985, 0.77),
                (1.0, 0.58),
            ],
            roof_taper: 0.82,
            roof_crown: 0.085,
            hood_crown: 0.04,
            nose_round: 0.40,
            tail_round: 0.30,
            bed: None,
        },
        // Mid-size sedan: low nose and long sloping hood, fast windshield, roof peak
        // well forward and a long fastback slope to a short, low deck; flat roof.
        "camry" => Spec {
            length: 4.80,
            width: 1.82,
            height: 1.47,
            wheel_radius: 0.335,
            wheel_width: 0.215,
            front_axle: 0.97,
            rear_axle: 1.005,
            clearance: 0.14,
            top: &[
                (0.0, 0.60),
                (0.015, 0.90),
                (0.05, 0.99),
                (0.12, 1.01),
                (0.16, 1.04),
                (0.42, 1.42),
                (0.55, 1.47),
                (0.60, 1.455),
                (0.645, 1.38),
                (0.755, 0.98),
                (0.82, 0.91),
                (0.94, 0.79),
                (0.985, 0.69),
                (1.0, 0.52),
            ],
            belt: &[
                (0.0, 0.60),
                (0.02, 0.86),
                (0.10, 0.95),
                (0.40, 0.97),
                (0.72, 0.93),
                (0.94, 0.77),
                (0.985, 0.67),
                (1.0, 0.52),
            ],
            roof_taper: 0.72,
            roof_crown: 0.045,
            hood_crown: 0.03,
            nose_round: 0.50,
            tail_round: 0.40,
            bed: None,
        },
        // Pickup: tall square nose and long flat hood, double cab with a vertical back
        // wall, then an open bed with a tailgate.
        "tacoma" => Spec {
            length: 5.29,
            width: 1.83,
            height: 1.69,
            wheel_radius: 0.385,
            wheel_width: 0.245,
            front_axle: 0.89,
            rear_axle: 1.16,
            clearance: 0.24,
            top: &[
                (0.300, 1.60),
                (0.310, 1.66),
                (0.34, 1.685),
                (0.50, 1.69),
                (0.575, 1.675),
                (0.61, 1.60),
                (0.695, 1.21),
                (0.76, 1.17),
                (0.92, 1.12),
                (0.985, 1.02),
                (1.0, 0.78),
            ],
            belt: &[
                (0.300, 1.16),
                (0.60, 1.17),
                (0.70, 1.15),
                (0.92, 1.09),
                (0.985, 0.99),
                (1.0, 0.78),
            ],
            roof_taper: 0.84,
            roof_crown: 0.04,
            hood_crown: 0.03,
            nose_round: 0.30,
            tail_round: 0.15,
            bed: Some(Bed {
                length: 1.545,
                gap: 0.042,
                rim: 1.21,
                floor: 0.86,
                bottom: 0.50,
                wall: 0.05,
            }),
        },
        // Minivan: one-box shape, short low nose, long steep windshield, tall flat roof
        // to a near-vertical hatch; little taper.
        "mpv" => Spec {
            length: 4.81,
            width: 1.83,
            height: 1.75,
            wheel_radius: 0.345,
            wheel_width: 0.225,
            front_axle: 0.98,
            rear_axle: 0.80,
            clearance: 0.16,
            top: &[
                (0.0, 0.62),
                (0.01, 0.98),
                (0.03, 1.56),
                (0.06, 1.70),
                (0.15, 1.75),
                (0.55, 1.75),
                (0.66, 1.67),
                (0.80, 1.13),
                (0.86, 1.06),
                (0.95, 0.93),
                (0.99, 0.77),
                (1.0, 0.56),
            ],
            belt: &[
                (0.0, 0.62),
                (0.02, 0.96),
                (0.10, 1.03),
                (0.60, 1.01),
                (0.80, 1.00),
                (0.95, 0.90),
                (0.99, 0.75),
                (1.0, 0.56),
            ],
            roof_taper: 0.86,
            roof_crown: 0.05,
            hood_crown: 0.03,
            nose_round: 0.45,
            tail_round: 0.30,
            bed: None,
        },
        _ => return None,
    })
}

/// Monotone cubic (Fritsch-Carlson) interpolation through `pts` (x ascending), with
/// x given in metres against control points in fractions of `length`.
fn pchip(pts: &[(f64, f64)], length: f64, x: f64) -> f64 {
    let n = pts.len();
    let xs = |i: usize| pts[i].0 * length;
    if x <= xs(0) {
        return pts[0].1;
    }
    if x >= xs(n - 1) {
        return pts[n - 1].1;
    }
    let k = (0..n - 1).find(|&i| x <= xs(i + 1)).unwrap_or(n - 2);
    let slope = |i: usize| (pts[i + 1].1 - pts[i].1) / (xs(i + 1) - xs(i));
    let tangent = |i: usize| {
        if i == 0 {
            slope(0)
        } else if i == n - 1 {
            slope(n - 2)
        } else {
            let (a, b) = (slope(i - 1), slope(i));
            if a * b <= 0.0 { 0.0 } else { 2.0 * a * b / (a + b) }
        }
    };
    let h = xs(k + 1) - xs(k);
    let t = (x - xs(k)) / h;
    let (y0, y1) = (pts[k].1, pts[k + 1].1);
    let (m0, m1) = (tangent(k) * h, tangent(k + 1) * h);
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + t) * m0 + (-2.0 * t3 + 3.0 * t2) * y1 + (t3 - t2) * m1
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// One closed surface under construction.
#[derive(Default)]
struct Piece {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    groups: Vec<u32>,
}

impl Piece {
    fn vertex(&mut self, p: DVec3) -> u32 {
        self.vertices.push(p);
        (self.vertices.len() - 1) as u32
    }

    fn tri(&mut self, a: u32, b: u32, c: u32, g: u32) {
        self.triangles.push([a, b, c]);
        self.groups.push(g);
    }

    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32, g: u32) {
        self.tri(a, b, c, g);
        self.tri(a, c, d, g);
    }

    /// Quads between consecutive rings of equal length (each ring a closed loop);
    /// `group(i, k)` names the quad from ring i, segment k.
    fn loft(&mut self, rings: &[Vec<u32>], group: impl Fn(usize, usize) -> u32) {
        for i in 0..rings.len().saturating_sub(1) {
            let (r0, r1) = (&rings[i], &rings[i + 1]);
            let m = r0.len();
            for k in 0..m {
                let k1 = (k + 1) % m;
                self.quad(r0[k], r1[k], r1[k1], r0[k1], group(i, k));
            }
        }
    }

    /// Closes a star-shaped ring with a fan around `centre`.
    fn fan(&mut self, ring: &[u32], centre: DVec3, g: u32) {
        let c = self.vertex(centre);
        let m = ring.len();
        for k in 0..m {
            self.tri(c, ring[(k + 1) % m], ring[k], g);
        }
    }

    /// Six times the signed volume: positive when the normals point outwards.
    fn signed_volume6(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(b.cross(c))
            })
            .sum()
    }

    /// Flips the winding if the surface turned out inside-out.
    fn orient_outwards(&mut self) {
        if self.signed_volume6() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
    }
}

/// A closed axis-aligned box.
fn cuboid(lo: DVec3, hi: DVec3, g: u32) -> Piece {
    let mut p = Piece::default();
    let v: Vec<u32> = (0..8)
        .map(|i| {
            p.vertex(DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            ))
        })
        .collect();
    for &[a, b, c, d] in &[
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ] {
        p.quad(v[a], v[b], v[c], v[d], g);
    }
    p.orient_outwards();
    p
}

/// A closed wheel: a tyre-and-rim profile revolved about an axis parallel to y.
fn wheel(centre: DVec3, radius: f64, width: f64) -> Piece {
    const SEGMENTS: usize = 32;
    let hw = 0.5 * width;
    let r = radius;
    // (radius, y offset) from the hub on the outer face, round the tread, to the hub
    // on the inner face. The rim face is recessed from the sidewall.
    let half: [(f64, f64); 6] = [
        (0.58 * r, hw - 0.025),
        (0.66 * r, hw - 0.004),
        (0.86 * r, hw),
        (r - 0.035, hw - 0.008),
        (r - 0.008, hw - 0.035),
        (r, hw - 0.07),
    ];
    let mut profile: Vec<(f64, f64)> = half.to_vec();
    profile.extend(half.iter().rev().map(|&(pr, py)| (pr, -py)));
    let mut p = Piece::default();
    let hub_out = p.vertex(centre + DVec3::new(0.0, hw - 0.03, 0.0));
    let hub_in = p.vertex(centre + DVec3::new(0.0, -(hw - 0.03), 0.0));
    let rings: Vec<Vec<u32>> = profile
        .iter()
        .map(|&(pr, py)| {
            (0..SEGMENTS)
                .map(|j| {
                    let a = std::f64::consts::TAU * j as f64 / SEGMENTS as f64;
                    p.vertex(centre + DVec3::new(pr * a.cos(), py, pr * a.sin()))
                })
                .collect()
        })
        .collect();
    for i in 0..rings.len() - 1 {
        for j in 0..SEGMENTS {
            let j1 = (j + 1) % SEGMENTS;
            p.quad(rings[i][j], rings[i][j1], rings[i + 1][j1], rings[i + 1][j], WHEEL);
        }
    }
    let (first, last) = (&rings[0], &rings[rings.len() - 1]);
    for j in 0..SEGMENTS {
        let j1 = (j + 1) % SEGMENTS;
        p.tri(hub_out, first[j1], first[j], WHEEL);
        p.tri(hub_in, last[j], last[j1], WHEEL);
    }
    p.orient_outwards();
    p
}

/// Height of the underside over the wheels: an arch of radius `ra` about each axle.
fn arch(x: f64, axles: &[f64], wheel_radius: f64) -> f64 {
    let ra = wheel_radius + 0.05;
    axles
        .iter()
        .map(|&xa| {
            let d = x - xa;
            if d.abs() < ra {
                wheel_radius + (ra * ra - d * d).sqrt()
            } else {
                f64::NEG_INFINITY
            }
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Plan-view half-width with rounded nose and tail.
fn half_width(s: &Spec, x: f64) -> f64 {
    let w = 0.5 * s.width;
    let round = |d: f64, r: f64| {
        if d >= r {
            1.0
        } else {
            let u = 1.0 - d / r;
            0.80 + 0.20 * (1.0 - u * u).sqrt()
        }
    };
    w * round(s.length - x, s.nose_round) * round(x - x_start(s), s.tail_round)
}

/// Where the lofted body starts (behind the bed for a pickup).
fn x_start(s: &Spec) -> f64 {
    s.bed.as_ref().map(|b| b.length + b.gap).unwrap_or(0.0)
}

/// Number of points on one side of a body cross-section, bottom centre to top centre.
const HALF: usize = 18;
/// Section point indices bounding the greenhouse side (glass when the cabin is there).
const GLASS_SIDE: std::ops::Range<usize> = 8..12;

/// The left half of the body cross-section at `x` (y >= 0), and how much of a cabin
/// there is there (0 over the hood and deck, 1 under the roof).
fn section(s: &Spec, axles: &[f64], x: f64) -> ([(f64, f64); HALF], f64) {
    const H_MIN: f64 = 0.06;
    let zt = pchip(s.top, s.length, x);
    let belt_raw = pchip(s.belt, s.length, x).min(zt);
    let zbelt = belt_raw.min(zt - H_MIN);
    let cabin = smoothstep((zt - belt_raw - H_MIN) / 0.25);
    // Underside: clearance, rising toward the bumpers, arched over the wheels, and
    // always some sheet metal below the belt.
    let from_end = (x - x_start(s)).min(s.length - x);
    let rise = 0.18 * (1.0 - from_end / 0.3).max(0.0);
    let zb = (s.clearance + rise)
        .max(arch(x, axles, s.wheel_radius))
        .min(zbelt - 0.08);

    let wb = half_width(s, x);
    let rb = (0.07f64).min((zbelt - zb) / 3.0);
    let r_sh = (0.05f64).min((zbelt - zb) / 4.0);
    let wsh = wb - 0.6 * r_sh;
    let w_roof = wsh + (wb * s.roof_taper - wsh) * cabin;
    let crown = (s.hood_crown + (s.roof_crown - s.hood_crown) * cabin).min(0.5 * (zt - zbelt));
    let z_edge = zt - crown;
    let mut p = [(0.0, 0.0); HALF];
    p[0] = (0.0, zb);
    p[1] = (0.5 * (wb - rb), zb);
    p[2] = (wb - rb, zb);
    for (k, a) in [(3, 30f64), (4, 60f64)] {
        let a = a.to_radians();
        p[k] = (wb - rb + rb * a.sin(), zb + rb - rb * a.cos());
    }
    p[5] = (wb, zb + rb);
    p[6] = (wb, 0.5 * (zb + rb + zbelt - r_sh));
    p[7] = (wb * 0.997, zbelt - r_sh);
    p[8] = (wsh, zbelt);
    // Greenhouse side, slightly convex.
    for (k, t) in [(9, 0.25), (10, 0.5), (11, 0.75)] {
        let y = wsh + (w_roof - wsh) * t + 0.012 * cabin * (std::f64::consts::PI * t).sin();
        p[k] = (y, zbelt + (z_edge - zbelt) * t);
    }
    p[12] = (w_roof, z_edge);
    for (k, p_k) in p.iter_mut().enumerate().take(HALF - 1).skip(13) {
        let y = w_roof * (1.0 - (k - 12) as f64 / 5.0);
        *p_k = (y, zt - crown * (y / w_roof).powi(2));
    }
    p[HALF - 1] = (0.0, zt);
    (p, cabin)
}

/// The lofted body: rings of sections from the tail (or the cab's back wall) to the
/// nose, capped at both ends.
fn body(s: &Spec, axles: &[f64]) -> Piece {
    const STATIONS: usize = 220;
    let x0 = x_start(s);
    let mut p = Piece::default();
    let mut rings = Vec::with_capacity(STATIONS);
    let mut cabins = Vec::with_capacity(STATIONS);
    let mut steep = Vec::with_capacity(STATIONS);
    for i in 0..STATIONS {
        // Stations cluster toward the ends, where the profile turns fastest.
        let u = i as f64 / (STATIONS - 1) as f64;
        let u = 0.5 - 0.5 * (std::f64::consts::PI * u).cos();
        let x = x0 + (s.length - x0) * (0.15 * u + 0.85 * (i as f64 / (STATIONS - 1) as f64));
        let (half, cabin) = section(s, axles, x);
        let dz = (pchip(s.top, s.length, x + 0.01) - pchip(s.top, s.length, x - 0.01)) / 0.02;
        cabins.push(cabin);
        steep.push(dz.abs() > 0.9 && cabin > 0.3);
        let mut ring: Vec<u32> = half.iter().map(|&(y, z)| p.vertex(DVec3::new(x, y, z))).collect();
        // The right side, mirrored, without repeating the centre points.
        for &(y, z) in half[1..HALF - 1].iter().rev() {
            ring.push(p.vertex(DVec3::new(x, -y, z)));
        }
        rings.push(ring);
    }
    let m = rings[0].len();
    p.loft(&rings, |i, k| {
        // Segment k of the left half, or its mirror on the right.
        let side_k = if k < HALF - 1 { k } else { m - k - 1 };
        let glass_side = GLASS_SIDE.contains(&side_k) && cabins[i] > 0.5 && cabins[i + 1] > 0.5;
        let glass_roof = side_k >= 12 && steep[i] && steep[i + 1];
        if glass_side || glass_roof { GLASS } else { BODY }
    });
    for (ring, flip) in [(&rings[0], true), (&rings[STATIONS - 1], false)] {
        let pts: Vec<DVec3> = ring.iter().map(|&v| p.vertices[v as usize]).collect();
        let zlo = pts.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        let zhi = pts.iter().map(|v| v.z).fold(f64::NEG_INFINITY, f64::max);
        // Centre inside the lower body so the section is star-shaped around it.
        let zc = zlo + 0.3 * (zhi - zlo).min(0.5);
        let centre = DVec3::new(pts[0].x, 0.0, zc);
        if flip {
            let rev: Vec<u32> = ring.iter().rev().copied().collect();
            p.fan(&rev, centre, BODY);
        } else {
            p.fan(ring, centre, BODY);
        }
    }
    p.orient_outwards();
    p
}

/// The pickup bed's sides and floor: a U-shaped section lofted from the tail to the
/// front wall (outer skin arched over the rear wheel, rim on top, inner walls and
/// floor inside), plus the front wall and tailgate as boxes.
fn bed(s: &Spec, b: &Bed, axles: &[f64]) -> Vec<Piece> {
    const STATIONS: usize = 72;
    let w = 0.5 * s.width * 0.995;
    let t = b.wall;
    let mut p = Piece::default();
    let mut rings = Vec::with_capacity(STATIONS);
    for i in 0..STATIONS {
        let x = b.length * i as f64 / (STATIONS - 1) as f64;
        let zb = b.bottom.max(arch(x, axles, s.wheel_radius)).min(b.floor - 0.03);
        let zm = 0.5 * (zb + b.rim);
        let c = 0.03;
        let outer = [(w, b.rim), (w, zm), (w, zb + c), (w - c, zb), (0.0, zb)];
        let inner = [
            (w - t, b.rim),
            (w - t, 0.5 * (b.floor + b.rim)),
            (w - t, b.floor + c),
            (w - t - c, b.floor),
            (0.0, b.floor),
        ];
        let mut ring = Vec::with_capacity(18);
        let half_loop = |side: &[(f64, f64)], p: &mut Piece, ring: &mut Vec<u32>, reverse: bool| {
            // Left rim down to the centre, then up the right side (mirror).
            let mut pts: Vec<(f64, f64)> = side.to_vec();
            pts.extend(side[..side.len() - 1].iter().rev().map(|&(y, z)| (-y, z)));
            if reverse {
                pts.reverse();
            }
            for (y, z) in pts {
                ring.push(p.vertex(DVec3::new(x, y, z)));
            }
        };
        half_loop(&outer, &mut p, &mut ring, false);
        half_loop(&inner, &mut p, &mut ring, true);
        rings.push(ring);
    }
    p.loft(&rings, |_, _| BED);
    // End caps: quads between the outer and inner polylines.
    let n = rings[0].len() / 2;
    for (ring, flip) in [(&rings[0], true), (&rings[STATIONS - 1], false)] {
        for k in 0..n - 1 {
            let (o0, o1) = (ring[k], ring[k + 1]);
            let (i0, i1) = (ring[2 * n - 1 - k], ring[2 * n - 2 - k]);
            // Wound against the loft's quads on the shared edges.
            if flip {
                p.quad(o0, o1, i1, i0, BED);
            } else {
                p.quad(o0, i0, i1, o1, BED);
            }
        }
    }
    p.orient_outwards();
    // The walls reach 1 cm into the side walls and 2 cm into the floor, so that no
    // face is coplanar with another and no gap shows.
    let yi = w - t + 0.01;
    let front = cuboid(
        DVec3::new(b.length - t, -yi, b.floor - 0.02),
        DVec3::new(b.length, yi, b.rim),
        BED,
    );
    let tailgate = cuboid(DVec3::new(0.0, -yi, b.floor - 0.02), DVec3::new(t, yi, b.rim), TAILGATE);
    vec![p, front, tailgate]
}

fn build(name: &str, s: &Spec) -> Result<Mesh, MeshError> {
    let axles = [s.rear_axle, s.length - s.front_axle];
    let mut pieces = vec![body(s, &axles)];
    if let Some(b) = &s.bed {
        pieces.extend(bed(s, b, &axles));
    }
    let yw = 0.5 * s.width - 0.035 - 0.5 * s.wheel_width;
    for &xa in &axles {
        for side in [1.0, -1.0] {
            pieces.push(wheel(
                DVec3::new(xa, side * yw, s.wheel_radius),
                s.wheel_radius,
                s.wheel_width,
            ));
        }
    }
    // Mirrors: on the doors just behind the windshield base, inside the body width.
    let cowl = (0..400)
        .map(|i| x_start(s) + (s.length - x_start(s)) * i as f64 / 399.0)
        .filter(|&x| {
            let (_, cabin) = section(s, &axles, x);
            cabin > 0.5
        })
        .fold(f64::NEG_INFINITY, f64::max);
    if cowl.is_finite() {
        let zbelt = pchip(s.belt, s.length, cowl);
        let wb = half_width(s, cowl);
        for side in [1.0f64, -1.0] {
            let (y0, y1) = (wb * 0.90, wb * 0.995);
            let (ylo, yhi) = if side > 0.0 { (y0, y1) } else { (-y1, -y0) };
            pieces.push(cuboid(
                DVec3::new(cowl - 0.14, ylo, zbelt + 0.04),
                DVec3::new(cowl - 0.02, yhi, zbelt + 0.16),
                MIRROR,
            ));
        }
    }

    let mut mesh = Mesh {
        name: String::new(),
        groups: GROUPS.iter().map(|g| g.to_string()).collect(),
        ..Default::default()
    };
    for piece in pieces {
        let base = mesh.vertices.len() as u32;
        mesh.vertices.extend(piece.vertices);
        mesh.triangles
            .extend(piece.triangles.iter().map(|t| t.map(|i| i + base)));
        mesh.tri_group.extend(piece.groups);
    }
    // Exact overall dimensions: the pieces are built to them already, to within the
    // rounding of profiles and wheel placement; scale each axis the last bit.
    let (lo, hi) = mesh.bounds().unwrap_or((DVec3::ZERO, DVec3::ONE));
    let target = DVec3::new(s.length, s.width, s.height);
    let k = target / (hi - lo);
    for v in &mut mesh.vertices {
        *v = (*v - lo) * k;
    }
    mesh.name = name.to_string();
    // Only the groups this vehicle uses (a sedan has no bed), in GROUPS order.
    let used: Vec<u32> = (0..GROUPS.len() as u32)
        .filter(|g| mesh.tri_group.contains(g))
        .collect();
    mesh.groups = used.iter().map(|&g| GROUPS[g as usize].to_string()).collect();
    for g in &mut mesh.tri_group {
        *g = used.iter().position(|u| u == g).unwrap_or(0) as u32;
    }
    let (mesh, _report) = crate::mesh::normalize(mesh, &NormalizeOptions::default(), "built-in")?;
    Ok(mesh)
}
