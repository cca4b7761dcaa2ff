//! Writes the fuzz workspace's generated seeds and the small packs its `classify`
//! target embeds, so that every pack-derived byte in `fuzz/` is reproducible from
//! the current pack writer (a pack format change regenerates them):
//!
//! ```text
//! cargo run -p host-gen --example fuzz_seeds -- fuzz
//! ```
//!
//! Writes `fuzz/packs/{tiny,wide}.atrpack` and, under `fuzz/seeds/<target>/`, files
//! named `gen_*` (every earlier `gen_*` file there is removed first; hand-made seeds
//! such as the Kenney OBJ slices are left alone):
//!
//! - `pack_from_bytes`: small packs (4 x 4 to 12 x 12 images, 1 to 4 classes, 1 to 4
//!   bins, nQ 2, 4, 8 and 16, QMSE only, MPM only, both, 1- and 2-byte MPM indices) so
//!   that one validates in microseconds, a truncated one and two packs back to back.
//! - `classify`: inputs in the target's layout for each of its four packs (the two
//!   above, golden `nq8_15x15` and the probe's), both algorithms, shift radii 0 to 3,
//!   several poses, with and without byte patches to the pack.
//! - `load_obj`, `load_stl`, `load_facet`: slices of the built-in `tacoma` (several
//!   groups, a few hundred triangles) in each format and its dialects (OBJ with
//!   normals, texture coordinates, negative indices, quads and materials; ASCII and
//!   binary STL, binary with a "solid" header; facet files with several parts,
//!   quads, the "npoints 0 0" variant and a units title).
//!
//! Everything is seeded arithmetic: the same bytes on every run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use atr_model::pack_write::{PackMeta, write_pack};
use atr_model::templates::TrainConfig;
use atr_model::train::{DEFAULT_HEDGE, FrontEnd, Trainer};
use host_gen::mesh::Mesh;

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// SplitMix64: a small seeded generator (no dependency, stable output).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// One generated pack.
struct PackCase {
    name: &'static str,
    rows: usize,
    cols: usize,
    classes: usize,
    nq: u8,
    bin_deg: f64,
    az_step: f64,
    dups: usize,
    qmse: bool,
    mpm: bool,
    /// The writer must choose 2-byte MPM indices (more than 256 palette rows).
    wide: bool,
}

const PACKS: &[PackCase] = &[
    PackCase {
        name: "tiny",
        rows: 6,
        cols: 6,
        classes: 3,
        nq: 4,
        bin_deg: 120.0,
        az_step: 20.0,
        dups: 1,
        qmse: true,
        mpm: true,
        wide: false,
    },
    PackCase {
        name: "wide",
        rows: 10,
        cols: 10,
        classes: 2,
        nq: 4,
        bin_deg: 180.0,
        az_step: 10.0,
        dups: 2,
        qmse: true,
        mpm: true,
        wide: true,
    },
    PackCase {
        name: "nq2_4x4_1bin",
        rows: 4,
        cols: 4,
        classes: 2,
        nq: 2,
        bin_deg: 360.0,
        az_step: 45.0,
        dups: 1,
        qmse: true,
        mpm: true,
        wide: false,
    },
    PackCase {
        name: "nq16_5x7_qmse",
        rows: 5,
        cols: 7,
        classes: 4,
        nq: 16,
        bin_deg: 90.0,
        az_step: 30.0,
        dups: 1,
        qmse: true,
        mpm: false,
        wide: false,
    },
    PackCase {
        name: "nq8_8x8_mpm",
        rows: 8,
        cols: 8,
        classes: 2,
        nq: 8,
        bin_deg: 120.0,
        az_step: 40.0,
        dups: 1,
        qmse: false,
        mpm: true,
        wide: false,
    },
    PackCase {
        name: "nq4_12x3_1class",
        rows: 12,
        cols: 3,
        classes: 1,
        nq: 4,
        bin_deg: 100.0,
        az_step: 25.0,
        dups: 1,
        qmse: true,
        mpm: true,
        wide: false,
    },
];

/// A synthetic image of class `k` at azimuth `az`: a class-dependent ramp pattern
/// that turns with the azimuth, plus seeded noise and a few dark pixels.
fn image(rows: usize, cols: usize, k: usize, az: f64, rng: &mut Rng) -> Vec<u16> {
    let turn = (az / 30.0) as usize;
    (0..rows * cols)
        .map(|p| {
            let (r, c) = (p / cols, p % cols);
            let pattern = (r * (k + 1) + c * (k + 2) + turn) % 7;
            let base = 2_000 + 8_000 * pattern as u64;
            let v = base + rng.below(6_000);
            if rng.below(9) == 0 {
                0
            } else {
                v.min(u64::from(u16::MAX)) as u16
            }
        })
        .collect()
}

fn build_pack(case: &PackCase, seed: u64) -> Result<Vec<u8>> {
    let cfg = TrainConfig {
        rows: case.rows,
        cols: case.cols,
        n_levels: case.nq,
        tau_db: 20.0,
        bin_deg: case.bin_deg,
        hedge: DEFAULT_HEDGE,
        class_names: (0..case.classes).map(|k| format!("c{k}")).collect(),
    };
    let mut trainer = Trainer::new(cfg, FrontEnd::Fixed)?;
    let mut rng = Rng(seed);
    for k in 0..case.classes {
        let mut az = 0.0;
        while az < 360.0 {
            for _ in 0..case.dups {
                trainer.add(k, az, &image(case.rows, case.cols, k, az, &mut rng))?;
            }
            az += case.az_step;
        }
    }
    let templates = trainer.finish()?;
    let meta = PackMeta {
        pitch_m: 0.2,
        train_el_deg: 17.0,
        az_step_deg: case.az_step,
        n_dups: case.dups as u16,
        source: "fuzz".into(),
        qmse: case.qmse,
        mpm: case.mpm,
        ..PackMeta::default()
    };
    let (bytes, report) = write_pack(&templates, &meta)?;
    if case.wide != (report.index_width == 2) {
        return Err(format!(
            "pack {}: {} palette rows give index width {}, wanted {}",
            case.name,
            report.palette_rows,
            report.index_width,
            if case.wide { 2 } else { 1 }
        )
        .into());
    }
    atr_core::Pack::from_bytes(&bytes).map_err(|e| format!("pack {}: {e}", case.name))?;
    Ok(bytes)
}

/// Removes the `gen_*` files of `dir` (creating it) so stale seeds do not linger.
fn fresh_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("gen_"))
        {
            std::fs::remove_file(p)?;
        }
    }
    Ok(())
}

fn write(path: PathBuf, bytes: &[u8]) -> Result<()> {
    std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

/// One `classify` input: mode, shift, pose (millidegrees), optional patches, image.
fn classify_input(mode: u8, shift: u8, pose_mdeg: i64, patches: Option<&[(u32, u8)]>, image: &[u16]) -> Vec<u8> {
    let mut v = vec![mode, shift];
    v.extend_from_slice(&pose_mdeg.to_le_bytes());
    if let Some(p) = patches {
        v.push(p.len() as u8);
        for &(at, x) in p {
            v.extend_from_slice(&at.to_le_bytes());
            v.push(x);
        }
    }
    for px in image {
        v.extend_from_slice(&px.to_le_bytes());
    }
    v
}

/// A connected slice of a built-in target: the first `per_group` triangles of each
/// group, re-indexed onto the vertices they use.
fn slice(name: &str, per_group: usize) -> Result<Mesh> {
    let m = host_gen::targets::builtin(name)?;
    let mut out = Mesh {
        name: format!("{name}_slice"),
        groups: m.groups.clone(),
        ..Default::default()
    };
    let mut remap = std::collections::HashMap::new();
    let mut taken = vec![0usize; m.groups.len().max(1)];
    for (t, tri) in m.triangles.iter().enumerate() {
        let g = m.tri_group.get(t).copied().unwrap_or(0);
        let Some(n) = taken.get_mut(g as usize) else { continue };
        if *n >= per_group {
            continue;
        }
        *n += 1;
        let mut ids = [0u32; 3];
        for (k, &v) in tri.iter().enumerate() {
            ids[k] = *remap.entry(v).or_insert_with(|| {
                out.vertices.push(m.vertices[v as usize]);
                (out.vertices.len() - 1) as u32
            });
        }
        out.triangles.push(ids);
        out.tri_group.push(g);
    }
    Ok(out)
}

/// Coordinates with few digits (seeds stay small; the parsers see the same syntax).
fn f(x: f64) -> String {
    format!("{:.4}", x)
}

/// OBJ in the dialects tobj and the prescan handle: per group `g` and `usemtl`,
/// `vn`/`vt` with `v/vt/vn`, `v//vn` and negative references, quads (two triangles
/// that share an edge merged), vertex colours on some lines, comments, `s`, `o`, `l`.
fn obj_dialects(m: &Mesh) -> String {
    let mut s = String::from("# fuzz seed: tacoma slice\nmtllib fuzz.mtl\no tacoma\n");
    for (i, v) in m.vertices.iter().enumerate() {
        if i % 5 == 0 {
            let _ = writeln!(s, "v {} {} {} 0.5 0.5 0.5", f(v.x), f(v.y), f(v.z));
        } else {
            let _ = writeln!(s, "v {} {} {}", f(v.x), f(v.y), f(v.z));
        }
    }
    let _ = writeln!(s, "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nvn 1 0 0\ns off");
    let nv = m.vertices.len() as i64;
    let mut current = None;
    for (t, tri) in m.triangles.iter().enumerate() {
        let g = m.tri_group.get(t).copied().unwrap_or(0);
        if current != Some(g) {
            let name = m.groups.get(g as usize).map_or("default", String::as_str);
            let _ = writeln!(s, "g {name}\nusemtl {name}_paint");
            current = Some(g);
        }
        let [a, b, c] = tri.map(|i| i64::from(i) + 1);
        match t % 4 {
            0 => _ = writeln!(s, "f {a} {b} {c}"),
            1 => _ = writeln!(s, "f {a}/1/1 {b}/2/1 {c}/3/2"),
            2 => _ = writeln!(s, "f {}//1 {}//2 {}//1", a - nv - 1, b - nv - 1, c - nv - 1),
            _ => _ = writeln!(s, "f {a}/1 {b}/2 {c}/3 {a}/1 # degenerate quad"),
        }
    }
    s.push_str("l 1 2\n");
    s
}

fn stl_ascii(m: &Mesh, name: &str) -> String {
    let mut s = format!("solid {name}\n");
    for tri in m.triangles.iter() {
        let n = (m.vertices[tri[1] as usize] - m.vertices[tri[0] as usize])
            .cross(m.vertices[tri[2] as usize] - m.vertices[tri[0] as usize])
            .normalize_or_zero();
        let _ = writeln!(s, "  facet normal {} {} {}\n    outer loop", f(n.x), f(n.y), f(n.z));
        for &v in tri {
            let p = m.vertices[v as usize];
            let _ = writeln!(s, "      vertex {} {} {}", f(p.x), f(p.y), f(p.z));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

fn stl_binary(m: &Mesh, header: &[u8]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..header.len().min(80)].copy_from_slice(&header[..header.len().min(80)]);
    b.extend_from_slice(&(m.triangles.len() as u32).to_le_bytes());
    for tri in &m.triangles {
        b.extend_from_slice(&[0u8; 12]);
        for &v in tri {
            let p = m.vertices[v as usize];
            for x in [p.x, p.y, p.z] {
                b.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

/// A facet file with one part per group (indices local to the part), sub-parts of
/// triangles and of quads (adjacent triangle pairs as fans), extra integers.
fn facet(m: &Mesh, title: &str, zero_pair: bool) -> String {
    let mut s = format!("{title}\n");
    let groups: Vec<u32> = (0..m.groups.len().max(1) as u32)
        .filter(|g| m.tri_group.contains(g))
        .collect();
    let _ = writeln!(s, "{}", groups.len());
    for &g in &groups {
        let tris: Vec<[u32; 3]> = m
            .triangles
            .iter()
            .zip(&m.tri_group)
            .filter(|&(_, &tg)| tg == g)
            .map(|(t, _)| *t)
            .collect();
        let mut local = std::collections::BTreeMap::new();
        for t in &tris {
            for &v in t {
                let next = local.len() + 1;
                local.entry(v).or_insert(next);
            }
        }
        let mut order: Vec<(u32, usize)> = local.iter().map(|(&v, &i)| (v, i)).collect();
        order.sort_by_key(|&(_, i)| i);
        let name = m.groups.get(g as usize).map_or("part", String::as_str);
        let _ = writeln!(s, "{name}\n0");
        if zero_pair {
            let _ = writeln!(s, "{} 0 0", order.len());
        } else {
            let _ = writeln!(s, "{}", order.len());
        }
        for &(v, _) in &order {
            let p = m.vertices[v as usize];
            let _ = writeln!(s, "{} {} {}", f(p.x), f(p.y), f(p.z));
        }
        let (quads, rest) = tris.split_at(tris.len() / 2 / 2 * 2);
        let _ = writeln!(s, "2\n{name}_quads\n{} 4", quads.len() / 2);
        for q in quads.chunks_exact(2) {
            let [a, b, c] = q[0].map(|v| local[&v]);
            let d = local[&q[1][2]];
            let _ = writeln!(s, "{a} {b} {c} {d} 1 0");
        }
        let _ = writeln!(s, "\n{name}_tris\n{} 3", rest.len());
        for t in rest {
            let [a, b, c] = t.map(|v| local[&v]);
            let _ = writeln!(s, "{a} {b} {c} 2 0 7");
        }
    }
    s
}

fn main() -> Result<()> {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: fuzz_seeds FUZZ_DIR (the fuzz/ directory)")?,
    );
    if !root.join("fuzz_targets").is_dir() {
        return Err(format!("{}: not the fuzz directory (no fuzz_targets/)", root.display()).into());
    }
    let seeds = root.join("seeds");
    let packs_dir = root.join("packs");
    std::fs::create_dir_all(&packs_dir)?;

    // pack_from_bytes: every generated pack, a truncated one, two back to back.
    let dir = seeds.join("pack_from_bytes");
    fresh_dir(&dir)?;
    let mut built = Vec::new();
    for (i, case) in PACKS.iter().enumerate() {
        let bytes = build_pack(case, 100 + i as u64)?;
        write(dir.join(format!("gen_{}.atrpack", case.name)), &bytes)?;
        built.push(bytes);
    }
    write(packs_dir.join("tiny.atrpack"), &built[0])?;
    write(packs_dir.join("wide.atrpack"), &built[1])?;
    write(dir.join("gen_tiny_truncated"), &built[0][..built[0].len() / 2])?;
    let mut two = built[0].clone();
    two.extend_from_slice(&built[2]);
    write(dir.join("gen_tiny_then_nq2"), &two)?;

    // classify: the target picks its pack by bits 3-4 of the mode byte.
    let dir = seeds.join("classify");
    fresh_dir(&dir)?;
    let golden = std::fs::read(root.join("../tests/golden/nq8_15x15.atrpack"))?;
    let probe = std::fs::read(root.join("../probe/data/probe.atrpack"))?;
    let targets: [(&str, &[u8]); 4] = [
        ("tiny", &built[0]),
        ("wide", &built[1]),
        ("nq8", &golden),
        ("probe", &probe),
    ];
    let mut rng = Rng(7);
    for (sel, (name, bytes)) in targets.iter().enumerate() {
        let pack = atr_core::Pack::from_bytes(bytes).map_err(|e| format!("{name}: {e}"))?;
        let (rows, cols) = (pack.rows(), pack.cols());
        // Short images are repeated to the pack's size: the seeds stay small.
        let px = (rows * cols).min(64);
        for (j, &(algo, shift, pose)) in [(0u8, 0u8, 0i64), (2, 1, 127_500), (0, 3, -232_500), (2, 2, 487_500)]
            .iter()
            .enumerate()
        {
            let mut img = image(rows, cols, j % pack.n_classes().max(1), pose as f64 / 1000.0, &mut rng);
            img.truncate(px);
            let mode = (sel as u8) << 3 | algo;
            write(
                dir.join(format!("gen_{name}_m{mode}_s{shift}_p{pose}")),
                &classify_input(mode, shift, pose, None, &img),
            )?;
        }
        // Mutated packs: patches in the header and anywhere.
        let mut img = image(rows, cols, 0, 40.0, &mut rng);
        img.truncate(px);
        let header_patches: Vec<(u32, u8)> = (0..4).map(|i| (14 + 3 * i, 1 << i)).collect();
        let anywhere: Vec<(u32, u8)> = (0..6).map(|_| (rng.next() as u32, rng.next() as u8 | 1)).collect();
        let mode = (sel as u8) << 3 | 1;
        write(
            dir.join(format!("gen_{name}_mutate_header")),
            &classify_input(mode, 1, 90_000, Some(&header_patches), &img),
        )?;
        write(
            dir.join(format!("gen_{name}_mutate_any")),
            &classify_input(mode | 2, 0, 300_000, Some(&anywhere), &img),
        )?;
        // Raw length (bit 2): a wrong-sized image takes the error path.
        write(
            dir.join(format!("gen_{name}_rawlen")),
            &classify_input((sel as u8) << 3 | 4, 0, 0, None, &img[..px.min(5)]),
        )?;
    }

    // Meshes: a tacoma slice with every group.
    let small = slice("tacoma", 12)?;
    let large = slice("tacoma", 60)?;
    let dir = seeds.join("load_obj");
    fresh_dir(&dir)?;
    write(dir.join("gen_tacoma_dialects.obj"), obj_dialects(&small).as_bytes())?;
    write(
        dir.join("gen_tacoma_large.obj"),
        host_gen::mesh::obj::to_obj_string(&large).as_bytes(),
    )?;
    let dir = seeds.join("load_stl");
    fresh_dir(&dir)?;
    write(dir.join("gen_tacoma_ascii.stl"), stl_ascii(&small, "tacoma").as_bytes())?;
    write(
        dir.join("gen_tacoma_binary.stl"),
        &stl_binary(&large, b"fuzz seed binary STL"),
    )?;
    write(
        dir.join("gen_tacoma_binary_solid_header.stl"),
        &stl_binary(&small, b"solid but binary"),
    )?;
    let dir = seeds.join("load_facet");
    fresh_dir(&dir)?;
    write(
        dir.join("gen_tacoma_mm.facet"),
        facet(&small, "tacoma slice (Units mm)", false).as_bytes(),
    )?;
    write(
        dir.join("gen_tacoma_large.facet"),
        facet(&large, "tacoma slice, units in", true).as_bytes(),
    )?;

    for t in ["pack_from_bytes", "classify", "load_obj", "load_stl", "load_facet"] {
        let d = seeds.join(t);
        let (mut n, mut max) = (0, 0);
        for e in std::fs::read_dir(&d)? {
            let len = e?.metadata()?.len();
            n += 1;
            max = max.max(len);
        }
        eprintln!("{}: {n} seeds, largest {max} bytes", d.display());
    }
    Ok(())
}
