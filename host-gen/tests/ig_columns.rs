//! The amplitude IG formed column by column ([`ig_image`], which uses
//! [`amplitude_by_columns`] for amplitude images in the slant plane of hit points)
//! against the hit-by-hit image ([`image_from_hits`]) of the same hits, on the built-in
//! targets and the CC0 Kenney meshes (when `shared/meshes` exists, or `SALATR_MESHES`
//! names the folder), at the IG and the SAL scatterer grids.
//!
//! Every pixel is a sum of non-negative terms, so the two may differ only by the order
//! and grouping of the additions and by the column's shared cross-range (the first hit's
//! `c`, against each hit's own, which differ by rounding): the test asserts a relative
//! difference per pixel of at most 1e-12 (rounding level: ~5e3 additions of 1.1e-16 each)
//! and prints the largest. The other pixel values, planes and imaged points go through
//! the hit-by-hit path unchanged: bit-identical.

mod sim_common;
use sim_common::builtin_and_kenney_meshes as meshes;

use host_gen::geometry::{Look, Plane};
use host_gen::ig::{IgParams, Point, Value, amplitude_by_columns, ig_image, image_from_hits};
use host_gen::raycast::{GridSpec, Scene};

/// Largest `|a - b| / a` over pixels with `a > 0` and largest `|a - b| / peak(a)`.
fn differences(a: &[f64], b: &[f64]) -> (f64, f64) {
    let peak = a.iter().copied().fold(0.0, f64::max);
    let (mut rel, mut of_peak) = (0.0f64, 0.0f64);
    for (&x, &y) in a.iter().zip(b) {
        let d = (x - y).abs();
        if x > 0.0 {
            rel = rel.max(d / x);
        } else {
            assert_eq!(y, 0.0);
        }
        of_peak = of_peak.max(d / peak);
    }
    (rel, of_peak)
}

#[test]
fn column_ig_is_the_hit_by_hit_ig_to_rounding() {
    let (mut worst_rel, mut worst_peak, mut images, mut identical) = (0.0f64, 0.0f64, 0, 0);
    for m in meshes() {
        let sc = Scene::new(&m);
        let (mut mrel, mut mpeak) = (0.0f64, 0.0f64);
        for (spec, azimuths) in [
            (GridSpec::ig(), &[0.0, 37.0, 90.0, 151.0, 212.5, 300.0][..]),
            (GridSpec::sal(), &[30.0, 212.5][..]),
        ] {
            let p = IgParams {
                spec,
                ..IgParams::default()
            };
            for &az in azimuths {
                let look = Look::new(az, 17.0);
                let g = sc.cast_grid(look, &p.spec);
                let (hits, _) = image_from_hits(&g.hits, g.a_ray, &m, look, &p).unwrap();
                let cols = ig_image(&sc, &m, look, &p).unwrap();
                assert_eq!(
                    cols,
                    amplitude_by_columns(&g.hits, g.a_ray, &m, look, &p).unwrap().0,
                    "{}",
                    m.name
                );
                let (rel, of_peak) = differences(&hits.data, &cols.data);
                (mrel, mpeak) = (mrel.max(rel), mpeak.max(of_peak));
                images += 1;
                identical += usize::from(hits == cols);
            }
        }
        eprintln!("{:<14} max |cols - hits| / hits {mrel:.2e}, / peak {mpeak:.2e}", m.name);
        (worst_rel, worst_peak) = (worst_rel.max(mrel), worst_peak.max(mpeak));
    }
    eprintln!(
        "{images} images ({identical} bit-identical): max relative difference per pixel {worst_rel:.2e}, of the peak {worst_peak:.2e}"
    );
    assert!(worst_rel <= 1e-12, "{worst_rel}");
    // Rounding does move bits: were every image identical, the test would not be
    // comparing two different sums.
    assert!(identical < images);
}

#[test]
fn other_values_planes_and_points_stay_hit_by_hit() {
    let m = host_gen::targets::builtin("camry").unwrap();
    let sc = Scene::new(&m);
    let look = Look::new(40.0, 17.0);
    for p in [
        IgParams {
            value: Value::Sum,
            ..IgParams::default()
        },
        IgParams {
            plane: Plane::Ground,
            ..IgParams::default()
        },
        IgParams {
            point: Point::Center,
            ..IgParams::default()
        },
    ] {
        let g = sc.cast_grid(look, &p.spec);
        let (hits, _) = image_from_hits(&g.hits, g.a_ray, &m, look, &p).unwrap();
        assert_eq!(ig_image(&sc, &m, look, &p).unwrap(), hits, "{p:?}");
    }
}
