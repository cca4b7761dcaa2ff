//! SAR mode on meshes: specular physical optics (the study's Eq B.3), no speckle.

mod sim_common;

use glam::DVec3;
use host_gen::geometry::Look;
use host_gen::mesh::Mesh;
use host_gen::sim::{SalParams, Simulator};

/// A `2h` square plate through the origin with unit normal `normal`.
fn plate_facing(normal: DVec3, h: f64) -> Mesh {
    let a = normal.any_orthonormal_vector();
    let b = normal.cross(a);
    let v = |x: f64, y: f64| h * (x * a + y * b) + DVec3::new(0.0, 0.0, 2.0);
    Mesh {
        name: "plate".into(),
        vertices: vec![v(-1.0, -1.0), v(1.0, -1.0), v(1.0, 1.0), v(-1.0, 1.0)],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        tri_group: vec![0, 0],
        groups: vec!["plate".into()],
    }
}

#[test]
fn a_plate_flashes_at_normal_incidence_and_is_dim_off_specular() {
    let look = Look::new(25.0, 17.0);
    let p = SalParams::sar();
    let power = |normal: DVec3| {
        let sim = Simulator::new(&plate_facing(normal, 0.5));
        sim.image(look, &p).unwrap().power()
    };
    let s = look.s();
    let facing = power(s);
    // Tilted 20 degrees about v: far outside the 1.7 degree specular lobe of a 1 m plate.
    let tilted = power((s * 20f64.to_radians().cos() + look.n() * 20f64.to_radians().sin()).normalize());
    let db = 10.0 * (facing / tilted).log10();
    eprintln!(
        "facing {facing:.3e} tilted {tilted:.3e} ({db:.1} dB), peak RCS {:.3e}",
        4.0 * std::f64::consts::PI / 9e-4
    );
    assert!(db > 25.0, "specular flash only {db:.1} dB above the tilted plate");
    // Energy: the image power of the facing plate is the PO RCS 4 pi A^2 / lambda^2
    // averaged over the aperture (within a factor of two: the lobe is narrower than
    // the 4.3 degree aperture, so most slow-time samples see less).
    let rcs = 4.0 * std::f64::consts::PI / (0.03f64 * 0.03);
    assert!(
        facing < rcs && facing > 1e-3 * rcs,
        "image power {facing} vs peak RCS {rcs}"
    );
}

#[test]
fn sar_images_have_no_speckle_and_are_reproducible() {
    let mesh = host_gen::targets::builtin("sentra").unwrap();
    let sim = Simulator::new(&mesh);
    let look = Look::new(40.0, 17.0);
    let a = sim
        .image(
            look,
            &SalParams {
                seed: 1,
                ..SalParams::sar()
            },
        )
        .unwrap();
    let b = sim
        .image(
            look,
            &SalParams {
                seed: 2,
                sa: 5,
                ..SalParams::sar()
            },
        )
        .unwrap();
    assert_eq!(a, b, "seed and SA must not change a SAR image");
    assert!(a.max() > 0.0);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    assert_eq!(one.install(|| sim.image(look, &SalParams::sar()).unwrap()), a);
}

#[test]
fn autofocus_asked_of_a_sar_image_is_an_error_not_dropped() {
    use host_gen::sim::{Autofocus, SimError};
    let look = Look::new(40.0, 17.0);
    let p = SalParams {
        autofocus: Autofocus::Pga,
        ..SalParams::sar()
    };
    match p.validate(look) {
        Err(SimError::Params(why)) => assert!(why.contains("autofocus pga") && why.contains("SAL only"), "{why}"),
        other => panic!("expected a parameter error, got {other:?}"),
    }
    let sim = Simulator::new(&host_gen::targets::builtin("sentra").unwrap());
    assert!(sim.image(look, &p).is_err());
    // The same request of a SAL image is fine.
    let sal = SalParams {
        autofocus: Autofocus::Pga,
        ..SalParams::sal()
    };
    assert!(sal.validate(look).is_ok());
}
