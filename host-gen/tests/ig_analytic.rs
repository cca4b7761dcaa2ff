//! IG images against answers derived by hand from simple geometry (boxes, plates).

use glam::DVec3;
use host_gen::geometry::{ExtentPolicy, ImageGrid, Look, Plane};
use host_gen::ig::{IgError, IgParams, Point, Value, ig_image, ig_image_report, ig_sweep};
use host_gen::mesh::Mesh;
use host_gen::raycast::{GridSpec, Scene};

/// Appends an axis-aligned box with outward-facing triangles, as its own group.
fn add_box(m: &mut Mesh, lo: DVec3, hi: DVec3) {
    let base = m.vertices.len() as u32;
    for k in 0..8 {
        m.vertices.push(DVec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        ));
    }
    // Quads as corner bit patterns, counter-clockwise seen from outside.
    let quads = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let g = m.groups.len() as u32;
    m.groups.push(format!("box{g}"));
    for q in quads {
        m.triangles.push([base + q[0], base + q[1], base + q[2]]);
        m.triangles.push([base + q[0], base + q[2], base + q[3]]);
        m.tri_group.extend([g, g]);
    }
}

/// Appends a horizontal rectangle at height `z`, normal up (or down if `down`).
fn add_plate(m: &mut Mesh, x: [f64; 2], y: [f64; 2], z: f64, down: bool) {
    let b = m.vertices.len() as u32;
    m.vertices.extend([
        DVec3::new(x[0], y[0], z),
        DVec3::new(x[1], y[0], z),
        DVec3::new(x[1], y[1], z),
        DVec3::new(x[0], y[1], z),
    ]);
    let g = m.groups.len() as u32;
    m.groups.push(format!("plate{g}"));
    if down {
        m.triangles.extend([[b, b + 2, b + 1], [b, b + 3, b + 2]]);
    } else {
        m.triangles.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
    }
    m.tri_group.extend([g, g]);
}

/// Appends a vertical wall in the plane x = `x`, facing +x.
fn add_wall_x(m: &mut Mesh, x: f64, y: [f64; 2], z: [f64; 2]) {
    let b = m.vertices.len() as u32;
    m.vertices.extend([
        DVec3::new(x, y[0], z[0]),
        DVec3::new(x, y[1], z[0]),
        DVec3::new(x, y[1], z[1]),
        DVec3::new(x, y[0], z[1]),
    ]);
    let g = m.groups.len() as u32;
    m.groups.push(format!("wall{g}"));
    m.triangles.extend([[b, b + 1, b + 2], [b, b + 2, b + 3]]);
    m.tri_group.extend([g, g]);
}

fn mesh() -> Mesh {
    Mesh {
        name: "test".into(),
        ..Mesh::default()
    }
}

fn sum_params() -> IgParams {
    IgParams {
        value: Value::Sum,
        ..IgParams::default()
    }
}

fn rel(got: f64, want: f64) -> f64 {
    (got / want - 1.0).abs()
}

const EL: f64 = 17.0;

#[test]
fn box_at_az0_lights_its_footprint_and_totals_match_face_areas() {
    let (lo, hi) = (DVec3::new(-1.5, -1.13, 0.0), DVec3::new(1.5, 1.07, 1.2));
    let mut m = mesh();
    add_box(&mut m, lo, hi);
    let sc = Scene::new(&m);
    let look = Look::new(0.0, EL);
    let (st, ct) = EL.to_radians().sin_cos();

    // Cells: the footprint in (r, c) is the union of the top (z = hi.z) and the front
    // (x = hi.x) faces: r in [-(hi.x ct + hi.z st), -(lo.x ct + hi.z st)], c in [lo.y, hi.y].
    let img = ig_image(&sc, &m, look, &sum_params()).unwrap();
    let (r0, r1) = (-(hi.x * ct + hi.z * st), -(lo.x * ct + hi.z * st));
    let g = ImageGrid::default();
    let (mut inside, mut outside) = (0, 0);
    for i in 0..g.rows {
        for j in 0..g.cols {
            let (r, c, h) = (g.row_r(i), g.col_c(j), g.pitch / 2.0);
            let v = img.get(i, j).unwrap();
            if r - h >= r0 && r + h <= r1 && c - h >= lo.y && c + h <= hi.y {
                assert!(v > 0.0, "cell ({i}, {j}) inside the footprint is dark");
                inside += 1;
            } else if r + h < r0 || r - h > r1 || c + h < lo.y || c - h > hi.y {
                assert_eq!(v, 0.0, "cell ({i}, {j}) outside the footprint is lit");
                outside += 1;
            }
        }
    }
    assert!(inside > 50 && outside > 2000, "{inside} {outside}");

    // Totals: a face of area A is crossed by A cos(gamma) / A_ray rays, each worth fc =
    // cos(gamma); visible faces at az 0: top (cos gamma = sin th), front (cos th).
    // A finer ray grid keeps the lattice's edge quantisation well under 2 %.
    let spec = GridSpec {
        refine: 4,
        ..GridSpec::ig()
    };
    let (a_top, a_front) = ((hi.x - lo.x) * (hi.y - lo.y), (hi.y - lo.y) * (hi.z - lo.z));
    let out = ig_image_report(&sc, &m, look, &IgParams { spec, ..sum_params() }).unwrap();
    let want_sum = (a_top * st * st + a_front * ct * ct) / out.a_ray;
    assert!(
        rel(out.image.sum(), want_sum) < 0.02,
        "sum {} vs {want_sum}",
        out.image.sum()
    );
    // Amplitude: the periodic Dirichlet |h|^2 sums to 1, so the image power is
    // sum fc^2 A_ray = sum_faces A cos^3(gamma).
    let amp = ig_image(
        &sc,
        &m,
        look,
        &IgParams {
            spec,
            ..IgParams::default()
        },
    )
    .unwrap();
    let want_pow = a_top * st.powi(3) + a_front * ct.powi(3);
    assert!(rel(amp.power(), want_pow) < 0.02, "power {} vs {want_pow}", amp.power());
    // Power and sum come from the same hits: power = A_ray sum fc^2 exactly; for the
    // default grid too.
    let amp1 = ig_image_report(&sc, &m, look, &IgParams::default()).unwrap();
    assert!(rel(amp1.image.power(), want_pow) < 0.05);
}

#[test]
fn amplitude_power_equals_sum_of_hit_powers() {
    let mut m = mesh();
    add_box(&mut m, DVec3::new(-1.0, -0.7, 0.0), DVec3::new(0.8, 0.9, 1.1));
    add_box(&mut m, DVec3::new(-0.3, -0.2, 1.1), DVec3::new(0.4, 0.3, 1.6));
    let sc = Scene::new(&m);
    let look = Look::new(33.0, EL);
    let grid = sc.cast_grid(look, &GridSpec::ig());
    let s = look.s();
    let want: f64 = grid.hits.iter().map(|h| h.normal.dot(s).powi(2) * grid.a_ray).sum();
    let img = ig_image(&sc, &m, look, &IgParams::default()).unwrap();
    assert!(rel(img.power(), want) < 1e-10, "{} vs {want}", img.power());
}

#[test]
fn occluder_removes_what_it_shadows() {
    let mut ground = mesh();
    add_plate(&mut ground, [-2.0, 2.0], [-1.0, 1.0], 0.0, false);
    let mut walled = ground.clone();
    let (wx, wh) = (2.5, 0.5);
    add_wall_x(&mut walled, wx, [-1.5, 1.5], [0.0, wh]);
    let look = Look::new(0.0, EL);
    let (st, ct) = EL.to_radians().sin_cos();
    let p = IgParams {
        spec: GridSpec {
            refine: 4,
            ..GridSpec::ig()
        },
        ..sum_params()
    };
    let open = ig_image_report(&Scene::new(&ground), &ground, look, &p).unwrap();
    let shut = ig_image_report(&Scene::new(&walled), &walled, look, &p).unwrap();
    // The wall's top shadows the plate from x = wx - wh / tan(th) to its far edge.
    let x_shadow = wx - wh / EL.to_radians().tan();
    let lit_area = (x_shadow + 2.0) * 2.0;
    let want = (lit_area * st * st + 3.0 * wh * ct * ct) / shut.a_ray;
    assert!(rel(shut.image.sum(), want) < 0.02, "{} vs {want}", shut.image.sum());
    assert!(rel(open.image.sum(), 8.0 * st * st / open.a_ray) < 0.02);
    // A shadowed plate point (x = 1.5, y = 0) is lit without the wall, dark with it.
    let g = ImageGrid::default();
    let (i, j) = g.pixel_of(-1.5 * ct, 0.0).unwrap();
    assert!(open.image.get(i, j).unwrap() > 0.0);
    assert_eq!(shut.image.get(i, j).unwrap(), 0.0);
    // A lit point (x = 0) is the same with and without.
    let (i, j) = g.pixel_of(0.0, 0.0).unwrap();
    assert_eq!(open.image.get(i, j), shut.image.get(i, j));
}

#[test]
fn raised_plate_moves_nearer_by_h_sin_theta() {
    let look = Look::new(0.0, EL);
    let h = 0.4 / EL.to_radians().sin(); // exactly two pixels of layover
    let lit = |img: &host_gen::ig::Image| -> Vec<(usize, usize)> {
        (0..img.rows)
            .flat_map(|i| (0..img.cols).map(move |j| (i, j)))
            .filter(|&(i, j)| img.get(i, j).unwrap() > 0.0)
            .collect()
    };
    let mut totals = Vec::new();
    for (z, want) in [(0.0, (25, 25)), (h, (23, 25))] {
        let mut m = mesh();
        add_plate(&mut m, [-0.09, 0.09], [-0.08, 0.09], z, false);
        let sc = Scene::new(&m);
        let p = IgParams {
            spec: GridSpec {
                refine: 8,
                ..GridSpec::ig()
            },
            ..sum_params()
        };
        let img = ig_image(&sc, &m, look, &p).unwrap();
        assert_eq!(lit(&img), vec![want], "plate at z = {z}");
        totals.push(img.sum());
        // The amplitude image peaks on the same pixel.
        let amp = ig_image(
            &sc,
            &m,
            look,
            &IgParams {
                spec: p.spec,
                ..IgParams::default()
            },
        )
        .unwrap();
        let k = amp.data.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        assert_eq!((k / 51, k % 51), want);
        // The ground plane has no layover.
        let gp = IgParams {
            plane: Plane::Ground,
            ..p.clone()
        };
        assert_eq!(lit(&ig_image(&sc, &m, look, &gp).unwrap()), vec![(25, 25)]);
    }
    // Both totals ~ area sin^2(th) / A_ray (a small plate: lattice quantisation ~10 %).
    for t in &totals {
        let g_v: f64 = 0.7 * 0.2 / 8.0; // A_ray = g_v^2 sin(th)
        let want = 0.18 * 0.17 * EL.to_radians().sin() / (g_v * g_v);
        assert!(rel(*t, want) < 0.15, "{totals:?} vs {want}");
    }
}

#[test]
fn az90_rotates_the_footprint_as_design_section_2_says() {
    // A box entirely at positive x (towards the nose).
    let mut m = mesh();
    add_box(&mut m, DVec3::new(0.5, -0.25, 0.0), DVec3::new(2.5, 0.25, 0.3));
    let sc = Scene::new(&m);
    let span = |az: f64| {
        let img = ig_image(&sc, &m, Look::new(az, EL), &sum_params()).unwrap();
        let (mut rows, mut cols) = ((usize::MAX, 0), (usize::MAX, 0));
        for k in 0..img.data.len() {
            if img.data[k] > 0.0 {
                let (i, j) = (k / img.cols, k % img.cols);
                rows = (rows.0.min(i), rows.1.max(i));
                cols = (cols.0.min(j), cols.1.max(j));
            }
        }
        (rows, cols)
    };
    // az 0 looks at the nose: the box is near in range (rows < 25), centred in cross-range.
    let (rows, cols) = span(0.0);
    assert!(rows.1 < 25 && rows.1 - rows.0 >= 9, "{rows:?}");
    assert_eq!(cols, (24, 26));
    // az 90 looks at the left side: +x lands at negative cross-range (columns < 25),
    // the box spans ~2 m of cross-range and is centred in range.
    let (rows, cols) = span(90.0);
    assert!(cols.1 < 25 && cols.1 - cols.0 >= 9, "{cols:?}");
    assert!(rows.0 >= 23 && rows.1 <= 26, "{rows:?}");
}

#[test]
fn one_sided_back_faces_are_dark_but_still_occlude() {
    // A downward-facing plate above an upward-facing one, seen from above.
    let mut m = mesh();
    add_plate(&mut m, [-1.0, 1.0], [-1.0, 1.0], 0.0, false);
    // Wide enough that its shadow (shifted 1 / tan 60 = 0.58 m) covers the lower one.
    add_plate(&mut m, [-2.0, 2.0], [-2.0, 2.0], 1.0, true);
    let sc = Scene::new(&m);
    let look = Look::new(20.0, 60.0);
    let two = ig_image(&sc, &m, look, &sum_params()).unwrap();
    let one = ig_image(
        &sc,
        &m,
        look,
        &IgParams {
            one_sided: true,
            ..sum_params()
        },
    )
    .unwrap();
    assert!(two.sum() > 100.0);
    assert_eq!(
        one.sum(),
        0.0,
        "the back face must hide the lower plate, not let it through"
    );
    // Without the upper plate the lower one is seen one-sided too.
    let mut low = mesh();
    add_plate(&mut low, [-1.0, 1.0], [-1.0, 1.0], 0.0, false);
    let one_low = ig_image(
        &Scene::new(&low),
        &low,
        look,
        &IgParams {
            one_sided: true,
            ..sum_params()
        },
    )
    .unwrap();
    assert!(one_low.sum() > 100.0);
}

#[test]
fn too_large_target_is_an_error_or_a_counted_warning() {
    let mut m = mesh();
    add_plate(&mut m, [-6.0, 6.0], [-0.5, 0.5], 0.0, false);
    let sc = Scene::new(&m);
    let look = Look::new(0.0, EL);
    match ig_image(&sc, &m, look, &IgParams::default()) {
        Err(IgError::Extent(e)) => assert!(e.to_string().contains("does not fit"), "{e}"),
        other => panic!("expected an extent error, got {other:?}"),
    }
    let warn = IgParams {
        extent: ExtentPolicy::Warn,
        ..sum_params()
    };
    let out = ig_image_report(&sc, &m, look, &warn).unwrap();
    assert!(out.extent.outside > 0 && out.extent.outside < out.hits);
    // What is dropped is exactly the outside hits: the rest lands in the image.
    let in_sum = out.image.sum();
    let total = (out.hits as f64) * EL.to_radians().sin();
    let dropped = (out.extent.outside as f64) * EL.to_radians().sin();
    assert!((in_sum - (total - dropped)).abs() < 1e-9 * total);
    // Bad looks are parameter errors, not panics.
    assert!(matches!(
        ig_image(&sc, &m, Look::new(0.0, 0.0), &IgParams::default()),
        Err(IgError::Params(_))
    ));
    assert!(matches!(
        ig_image(&sc, &m, Look::new(f64::NAN, 17.0), &IgParams::default()),
        Err(IgError::Params(_))
    ));
}

#[test]
fn facet_centres_in_the_ground_plane_reproduce_the_first_ig() {
    // Study Section 4.2.2: each visible facet at its centroid, top-down, value sum.
    let mut m = mesh();
    add_plate(&mut m, [-1.0, 1.0], [-0.6, 0.6], 0.5, false);
    let sc = Scene::new(&m);
    let look = Look::new(0.0, EL);
    let p = IgParams {
        point: Point::Center,
        plane: Plane::Ground,
        ..sum_params()
    };
    let img = ig_image(&sc, &m, look, &p).unwrap();
    let g = ImageGrid::default();
    // Triangle centroids: (1/3, -0.2) and (-1/3, 0.2) in (x, y).
    let a = g.pixel_of(-1.0 / 3.0, -0.2).unwrap();
    let b = g.pixel_of(1.0 / 3.0, 0.2).unwrap();
    let lit: Vec<usize> = (0..img.data.len()).filter(|&k| img.data[k] > 0.0).collect();
    assert_eq!(lit, vec![a.0 * 51 + a.1, b.0 * 51 + b.1]);
    let hits = sc.cast_grid(look, &GridSpec::ig()).hits.len() as f64;
    assert!(rel(img.sum(), hits * EL.to_radians().sin()) < 1e-12);
}

#[test]
fn sweeps_are_identical_with_one_and_two_threads() {
    let mut m = mesh();
    add_box(&mut m, DVec3::new(-2.0, -0.9, 0.0), DVec3::new(2.0, 0.9, 0.8));
    add_box(&mut m, DVec3::new(-0.8, -0.7, 0.8), DVec3::new(0.9, 0.7, 1.4));
    add_plate(&mut m, [1.5, 2.3], [-1.2, 1.2], 1.0, false);
    let sc = Scene::new(&m);
    let az: Vec<f64> = (0..12).map(|k| k as f64 * 31.0).collect();
    let run = |threads: usize, value: Value| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            ig_sweep(
                &sc,
                &m,
                EL,
                &az,
                &IgParams {
                    value,
                    ..IgParams::default()
                },
                false,
            )
        })
        .unwrap()
    };
    for value in [Value::Amplitude, Value::Sum] {
        let (a, b) = (run(1, value), run(2, value));
        assert_eq!(a.len(), 12);
        for (x, y) in a.iter().zip(&b) {
            assert!(x.data.iter().zip(&y.data).all(|(p, q)| p.to_bits() == q.to_bits()));
            assert!(x.sum() > 0.0);
        }
        // And a sweep gives what the single images give.
        let one = ig_image(
            &sc,
            &m,
            Look::new(az[5], EL),
            &IgParams {
                value,
                ..IgParams::default()
            },
        )
        .unwrap();
        assert_eq!(one, a[5]);
    }
}
