//! Helpers shared by the `sim_*` integration tests.
#![allow(dead_code)]

use glam::DVec3;
use host_gen::geometry::Look;

/// The 3-D point on the slant plane of `look` at image coordinates `(r, c)`.
pub fn slant_point(look: Look, r: f64, c: f64) -> DVec3 {
    -r * look.s() + c * look.v()
}

/// Impulse-response metrics of an amplitude profile sampled every `dx` metres whose
/// peak is the main lobe: (-3 dB width in metres between the outermost crossings of
/// the lobe around the maximum, first sidelobe level in dB relative to the peak).
pub fn ipr(profile: &[f64], dx: f64) -> (f64, f64) {
    let (ip, &peak) = profile
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("empty profile");
    let half = peak / 2f64.sqrt();
    // Walk out to the first sample below -3 dB on each side; interpolate linearly.
    let mut lo = ip;
    while lo > 0 && profile[lo - 1] >= half {
        lo -= 1;
    }
    let mut hi = ip;
    while hi + 1 < profile.len() && profile[hi + 1] >= half {
        hi += 1;
    }
    let left = if lo > 0 {
        let (a, b) = (profile[lo - 1], profile[lo]);
        (lo - 1) as f64 + (half - a) / (b - a)
    } else {
        0.0
    };
    let right = if hi + 1 < profile.len() {
        let (a, b) = (profile[hi], profile[hi + 1]);
        hi as f64 + (a - half) / (a - b)
    } else {
        hi as f64
    };
    // First nulls: walk down while decreasing.
    let mut l = ip;
    while l > 0 && profile[l - 1] <= profile[l] {
        l -= 1;
    }
    let mut h = ip;
    while h + 1 < profile.len() && profile[h + 1] <= profile[h] {
        h += 1;
    }
    let side = profile[..l]
        .iter()
        .chain(&profile[h + 1..])
        .fold(0.0f64, |m, &x| m.max(x));
    ((right - left) * dx, 20.0 * (side / peak).log10())
}

/// Pearson correlation of two equally long slices.
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    host_gen::image::pearson(a, b)
}

/// Index of the maximum as `(row, col)`.
pub fn argmax(data: &[f64], cols: usize) -> (usize, usize) {
    let k = data
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
        .unwrap_or(0);
    (k / cols, k % cols)
}

/// A square horizontal plate of half-size `h` at height `z` (two triangles).
pub fn plate(h: f64, z: f64) -> host_gen::mesh::Mesh {
    host_gen::mesh::Mesh {
        name: "plate".into(),
        vertices: vec![
            DVec3::new(-h, -h, z),
            DVec3::new(h, -h, z),
            DVec3::new(h, h, z),
            DVec3::new(-h, h, z),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        tri_group: vec![0, 0],
        groups: vec!["plate".into()],
    }
}

/// The built-in targets, then the four CC0 Kenney meshes (Y up, nose toward +z,
/// metres, as `mesh_kenney.rs` and the CLI's `--up y --forward z`) from
/// `shared/meshes` beside the checkout or the folder `SALATR_MESHES` names (a worktree
/// elsewhere); without that folder, the built-ins alone (and a line saying so).
pub fn builtin_and_kenney_meshes() -> Vec<host_gen::mesh::Mesh> {
    use host_gen::mesh::{self, Forward, NormalizeOptions, UpAxis};
    use std::path::PathBuf;
    let mut out: Vec<mesh::Mesh> = host_gen::targets::builtin_names()
        .iter()
        .map(|n| host_gen::targets::builtin(n).unwrap())
        .collect();
    let d = std::env::var_os("SALATR_MESHES")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/meshes")));
    if d.is_dir() {
        let opts = NormalizeOptions {
            units: mesh::Units::M,
            up: UpAxis::Y,
            forward: Forward::Z,
        };
        for f in [
            "kenney_sedan.obj",
            "kenney_truck.obj",
            "kenney_van.obj",
            "kenney_suv.obj",
        ] {
            out.push(mesh::load_file(&d.join(f), &opts).unwrap_or_else(|e| panic!("{e}")).0);
        }
    } else {
        eprintln!("skipped the Kenney meshes: {} does not exist", d.display());
    }
    out
}
