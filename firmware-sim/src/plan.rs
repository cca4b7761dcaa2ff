//! What the studies build their eval jobs from: image sources, template packs
//! trained on the fly, test sets, the cells crossing them, and the targets. Each
//! study composes these into its [`Plan`]; this module knows
//! nothing of any particular study.

use std::path::{Path, PathBuf};

use atr_core::Algorithm;
use host_gen::cli::mesh_source::{ClassMeshes, load_class};
use host_gen::geometry::Plane;
use host_gen::ig::{IgParams, Point, Value};
use host_gen::provenance::ClassRecord;
use host_gen::sim::{Autofocus, Mode, SalParams};
use host_gen::source::{IgSpeckleParams, ImageSource, SpeckleModel, TargetModel};
use host_gen::train::{TrainImage, TrainSpec, pack_templates, train_from_set, training_set, zero_images};

use crate::error::{Error, Result};
use crate::eval::{Cell, PackEntry, TestSet};
use crate::factors::{Factors, num};

/// Options every study takes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The study's full factorial and 10 runs instead of the default size.
    pub full: bool,
    /// Override the number of runs.
    pub runs: Option<usize>,
    /// Base seed.
    pub seed: u64,
    /// Speckle looks of the SAL test images, for a study with one SA level (demo).
    pub sa: Option<usize>,
    /// Show progress bars.
    pub progress: bool,
    /// Read packs trained on the fly from this folder, and write those it lacks
    /// (`--pack-cache DIR`; [`build_packs_step`]).
    pub pack_cache: Option<PathBuf>,
}

impl StudyOptions {
    /// The runs: `--runs`, else 10 with `--full`, else `default`.
    pub fn runs(&self, default: usize) -> usize {
        self.runs.unwrap_or(if self.full { 10 } else { default }).max(1)
    }
}

/// An eval plan: packs, test sets, cells, runs and a description of the size.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    /// Template packs.
    pub packs: Vec<PackEntry>,
    /// Test sets.
    pub tests: Vec<TestSet>,
    /// Cells.
    pub cells: Vec<Cell>,
    /// Runs.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// The size that ran, for the report.
    pub size: String,
    /// Write every pack to `OUT/LABEL.atrpack` beside the results.
    pub save_packs: bool,
}

/// Both algorithms, in the order the studies cross them.
pub const ALGOS: [Algorithm; 2] = [Algorithm::Qmse, Algorithm::Mpm];

impl Plan {
    /// An empty plan of `runs` runs seeded `seed`.
    pub fn empty(runs: usize, seed: u64) -> Self {
        Plan {
            runs,
            seed,
            ..Plan::default()
        }
    }

    /// Adds packs and returns their index range.
    pub fn add_packs(&mut self, packs: Vec<PackEntry>) -> std::ops::Range<usize> {
        let first = self.packs.len();
        self.packs.extend(packs);
        first..self.packs.len()
    }

    /// Adds a test set and the cells crossing it with `packs`, both algorithms and
    /// the pose-error bounds `errs`.
    pub fn add_test(&mut self, set: TestSet, packs: std::ops::Range<usize>, errs: &[f64]) {
        self.tests.push(set);
        let ti = self.tests.len() - 1;
        self.cells
            .extend(cross_cells(&self.packs, packs, &self.tests, ti, &ALGOS, errs, 0));
    }
}

/// A SAL (or SAR) source with `sa` looks and `qpe` radians, no autofocus.
pub fn sal_source(mode: Mode, sa: usize, qpe: f64) -> ImageSource {
    sal_source_af(mode, sa, qpe, Autofocus::None)
}

/// [`sal_source`] with `autofocus` applied to every SAL speckle look's phase history.
pub fn sal_source_af(mode: Mode, sa: usize, qpe: f64, autofocus: Autofocus) -> ImageSource {
    ImageSource::Simulated(SalParams {
        sa: sa.max(1),
        qpe,
        autofocus,
        ..SalParams::for_mode(mode)
    })
}

/// The ig-speckle source (DESIGN 5a): the IG on the SAL scatterer grid (its
/// intensity is `E[SAL^2]`, [`IgSpeckleParams::default`]), blurred by the PSF of `qpe`
/// radians, speckled by the first-order model with `sa` looks.
pub fn ig_speckle_source(sa: usize, qpe: f64) -> ImageSource {
    ig_speckle_source_model(sa, qpe, SpeckleModel::FirstOrder)
}

/// [`ig_speckle_source`] with the speckle model `model`.
pub fn ig_speckle_source_model(sa: usize, qpe: f64, model: SpeckleModel) -> ImageSource {
    ImageSource::IgSpeckle(IgSpeckleParams {
        sa: sa.max(1),
        qpe,
        model,
        ..IgSpeckleParams::default()
    })
}

/// The IG source (DESIGN defaults: amplitude, slant plane, hit point).
pub fn ig_source() -> ImageSource {
    ImageSource::Ig(IgParams::default())
}

/// The study's first IG (sum of fc of facet centres, ground plane).
pub fn ig_study_first() -> ImageSource {
    ImageSource::Ig(IgParams {
        value: Value::Sum,
        plane: Plane::Ground,
        point: Point::Center,
        ..IgParams::default()
    })
}

/// The study's slant-plane IG (sum of fc at hit points, slant plane).
pub fn ig_study_slant() -> ImageSource {
    ImageSource::Ig(IgParams {
        value: Value::Sum,
        ..IgParams::default()
    })
}

/// Trains one pack per (nQ, bin) from a single training set of `source`
/// (azimuths 0:2:358), read from and written to the pack cache `cache` if given
/// ([`build_packs_step`]).
#[allow(clippy::too_many_arguments)]
pub fn build_packs(
    targets: &[TargetModel],
    source: &ImageSource,
    label: &str,
    nqs: &[u8],
    bins: &[f64],
    ndups: usize,
    seed: u64,
    progress: bool,
    cache: Option<&Path>,
) -> Result<Vec<PackEntry>> {
    build_packs_step(targets, source, label, nqs, bins, ndups, seed, 2.0, progress, cache)
}

/// [`build_packs`] with training azimuths `0:az_step:360`.
///
/// With a pack cache (`firmware-sim study --pack-cache DIR`), the packs are read from
/// `DIR` when all of them are there and valid, and otherwise trained and written
/// there (atomically), so the shards of a job after the first train nothing; tasks
/// that want the same packs at once take turns on a lock file beside them, so one
/// trains them while the others wait, then read them. A cached pack's file name
/// holds its label and a digest of everything its bytes depend on: this executable's
/// SHA-256, the recorded command ([`pack_command`]), the source, the training
/// parameters and the targets' meshes; a changed build, command or mesh misses. A
/// cached file that does not validate is reported and trained again. What training a
/// pack warned of (all-zero training images, saturated MPM penalties) is kept in a
/// `.warnings` file beside it and said again by every run that reads it.
#[allow(clippy::too_many_arguments)]
pub fn build_packs_step(
    targets: &[TargetModel],
    source: &ImageSource,
    label: &str,
    nqs: &[u8],
    bins: &[f64],
    ndups: usize,
    seed: u64,
    az_step: f64,
    progress: bool,
    cache: Option<&Path>,
) -> Result<Vec<PackEntry>> {
    let mut say = |line: String| eprintln!("{line}");
    build_packs_saying(
        targets, source, label, nqs, bins, ndups, seed, az_step, progress, cache, &mut say,
    )
}

/// [`build_packs_step`], its stderr lines (warnings and the pack cache's notes, but
/// the lock's wait and the progress bars) handed to `say`.
#[allow(clippy::too_many_arguments)]
fn build_packs_saying(
    targets: &[TargetModel],
    source: &ImageSource,
    label: &str,
    nqs: &[u8],
    bins: &[f64],
    ndups: usize,
    seed: u64,
    az_step: f64,
    progress: bool,
    cache: Option<&Path>,
    say: &mut dyn FnMut(String),
) -> Result<Vec<PackEntry>> {
    let base = TrainSpec {
        n_dups: ndups,
        seed,
        az_step_deg: az_step,
        ..TrainSpec::default()
    };
    let names: Vec<String> = targets.iter().map(|t| t.name.clone()).collect();
    let command = pack_command(&host_gen::provenance::command_line());
    let entry = |nq: u8, bin: f64, bytes: Vec<u8>| PackEntry {
        label: format!("{label}-nq{nq}-bin{}", num(bin)),
        factors: Factors {
            train: Some(label.to_string()),
            nq: Some(nq),
            bin: Some(bin),
            ndups: Some(ndups),
            ..Factors::default()
        },
        bytes,
        thresholds: None,
        no_reject: false,
    };
    let grid: Vec<(u8, f64)> = nqs.iter().flat_map(|&nq| bins.iter().map(move |&b| (nq, b))).collect();
    // The cache folder and each pack's file in it, when a cache is given and usable.
    let cached: Option<(&Path, Vec<PathBuf>)> = cache.and_then(|dir| {
        let exe = exe_digest()?;
        let meshes: Vec<String> = targets
            .iter()
            .map(|t| format!("{} {}", t.name, mesh_digest(t.mesh())))
            .collect();
        let paths = grid
            .iter()
            .map(|&(nq, bin)| {
                let key = format!(
                    "salatr pack cache 2\nexe {exe}\ncommand {command:?}\nlabel {label}\nnq {nq}\nbin {bin:?}\n\
                     ndups {ndups}\nseed {seed}\naz_step {az_step:?}\nsource {source:?}\nmeshes {meshes:?}\n"
                );
                let digest = host_gen::provenance::sha256_hex(key.as_bytes());
                dir.join(format!("{label}-nq{nq}-bin{}-{}.atrpack", num(bin), &digest[..16]))
            })
            .collect();
        Some((dir, paths))
    });
    // A cache that cannot be written costs time, not results.
    let cached = cached.filter(|(dir, _)| match std::fs::create_dir_all(dir) {
        Ok(()) => true,
        Err(e) => {
            say(format!(
                "warning: pack cache {}: {e}; packs {label} are trained but not cached",
                dir.display()
            ));
            false
        }
    });
    // One task at a time reads or trains this set of packs: a task that finds them
    // missing trains them while the others wait, then they read them.
    let lock = cached.as_ref().map(|(dir, paths)| lock_set(dir, label, paths));
    if let Some((dir, paths)) = &cached {
        // Every file read (each bad one named) before any is missed.
        let read: Vec<Option<(Vec<u8>, Vec<String>)>> = paths.iter().map(|p| read_cached(p, say)).collect();
        if let Some(read) = read.into_iter().collect::<Option<Vec<_>>>() {
            say(format!(
                "  packs {label}: {} read from the pack cache {}",
                paths.len(),
                dir.display()
            ));
            // What training them said, said again.
            for w in read.iter().flat_map(|(_, w)| w) {
                say(format!("warning: {w}"));
            }
            return Ok(grid
                .iter()
                .zip(read)
                .map(|(&(nq, bin), (b, _))| entry(nq, bin, b))
                .collect());
        }
    }
    if let Some(Err(why)) = &lock {
        say(format!("warning: {why}; packs {label} are trained without it"));
    }
    let set = training_set(targets, source, &base, progress)?;
    // Built-in classes are recorded; a study's mesh classes are recorded in its
    // job.json (their packs here name no mesh, so eval does not check them).
    let records: Vec<ClassRecord> = names
        .iter()
        .filter(|n| host_gen::targets::builtin_names().contains(&n.as_str()))
        .map(|n| ClassRecord::builtin(n))
        .collect();
    let (mut out, mut written) = (Vec::new(), 0);
    for (k, &(nq, bin)) in grid.iter().enumerate() {
        let spec = TrainSpec {
            n_levels: nq,
            bin_deg: bin,
            ..base.clone()
        };
        let t = train_from_set(&set, &names, &source.grid(), &spec)?;
        let mut warnings = zero_image_warnings(&set, &names, source, &spec, &format!("pack {label} nQ {nq} bin {bin}"));
        let provenance = host_gen::provenance::pack_provenance(&command, source, &spec, &records);
        let (bytes, rep) = pack_templates(&t, source, &spec, true, true, &provenance)?;
        if rep.saturated > 0 {
            warnings.push(format!(
                "pack {label} nQ {nq} bin {bin}: {} MPM penalties saturated",
                rep.saturated
            ));
        }
        for w in &warnings {
            say(format!("warning: {w}"));
        }
        if let Some(path) = cached.as_ref().and_then(|(_, paths)| paths.get(k)) {
            match write_cached(path, &bytes, &warnings) {
                Ok(()) => written += 1,
                Err(e) => say(format!("warning: pack cache: {e}; the pack is used but not cached")),
            }
        }
        out.push(entry(nq, bin, bytes));
    }
    if let (Some((dir, _)), true) = (&cached, written > 0) {
        say(format!(
            "  packs {label}: {written} trained into the pack cache {}",
            dir.display()
        ));
    }
    Ok(out)
}

/// The file beside cached pack `path` that holds what training it warned of, one
/// warning a line (without `warning: `; empty when it warned of nothing), so that a
/// run reading the pack says it again.
fn warnings_path(path: &Path) -> PathBuf {
    path.with_extension("warnings")
}

/// Writes a pack into the cache: its warnings first, then its bytes, each atomically,
/// so a cached pack always has its warnings beside it.
fn write_cached(path: &Path, bytes: &[u8], warnings: &[String]) -> Result<(), host_gen::io::atomic::AtomicWriteError> {
    let text: String = warnings.iter().map(|w| format!("{w}\n")).collect();
    host_gen::io::atomic::write_atomic(&warnings_path(path), text.as_bytes())?;
    host_gen::io::atomic::write_atomic(path, bytes)
}

/// The warnings (without `warning: `) for the classes of `names` with all-zero
/// training images in `set` when it trains a pack with `spec`, one per class, each
/// `host-gen pack`'s line ([`zero_images`], [`host_gen::train::ZeroImages::warning`])
/// after `pack` (which pack, as `pack LABEL nQ N bin D`). An all-zero image trains a
/// blank template; a class trained from them is most likely a mesh in the wrong
/// units or orientation. Empty when every image has a lit pixel.
fn zero_image_warnings(
    set: &[TrainImage],
    names: &[String],
    source: &ImageSource,
    spec: &TrainSpec,
    pack: &str,
) -> Vec<String> {
    zero_images(set, names.len(), spec)
        .iter()
        .map(|z| {
            let name = names.get(z.class).map_or("?", String::as_str);
            format!("{pack}: {}", z.warning(name, source))
        })
        .collect()
}

/// A cached pack's bytes and the warnings its training gave ([`write_cached`]) if the
/// pack is there and validates and its warnings file is there too; a pack that is
/// there but unreadable or invalid, or without its warnings file, is reported to `say`
/// (and trained again).
fn read_cached(path: &Path, say: &mut dyn FnMut(String)) -> Option<(Vec<u8>, Vec<String>)> {
    use atr_model::pack_file::PackFileError;
    let why = match atr_model::pack_file::read(path) {
        Ok(bytes) => {
            let warnings = warnings_path(path);
            match std::fs::read_to_string(&warnings) {
                Ok(text) => return Some((bytes, text.lines().map(str::to_string).collect())),
                Err(e) => format!("its warnings file {}: {e}", warnings.display()),
            }
        }
        Err(PackFileError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(PackFileError::Io(e)) => e.to_string(),
        Err(PackFileError::Pack(e)) => e.to_string(),
    };
    say(format!(
        "warning: pack cache: {}: {why}; training it again",
        path.display()
    ));
    None
}

/// The pack cache's lock on one set of packs (`paths`, of `label`): an exclusive
/// `flock` on `DIR/LABEL-<16 hex>.lock` (a digest of the packs' file names), taken
/// before the packs are read and held until they are trained and written, so that of
/// the tasks that want a set at once one trains it and the others wait, then read.
/// The system drops the lock when its holder exits however it ends, so no lock goes
/// stale; the lock files stay (removing one could let two holders in). An error
/// (a read-only cache, a file system without locks) says why there is no lock: the
/// task then reads, or trains with a warning, without it, as tasks did before.
fn lock_set(dir: &Path, label: &str, paths: &[PathBuf]) -> std::result::Result<std::fs::File, String> {
    let names: Vec<String> = paths
        .iter()
        .map(|p| {
            p.file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned())
        })
        .collect();
    let digest = host_gen::provenance::sha256_hex(names.join("\n").as_bytes());
    let path = dir.join(format!("{label}-{}.lock", &digest[..16]));
    let why = |e: std::io::Error| format!("pack cache lock {}: {e}", path.display());
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(why)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            eprintln!(
                "  packs {label}: waiting for another task's lock on the pack cache ({})",
                path.display()
            );
            file.lock().map_err(why)?;
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(why(e)),
    }
    Ok(file)
}

/// SHA-256 of the running executable (once per process), `None` when it cannot be
/// read: the pack cache is then not used (with a warning), since nothing else
/// tells two builds' packs apart.
fn exe_digest() -> Option<String> {
    static DIGEST: std::sync::OnceLock<Option<String>> = std::sync::OnceLock::new();
    DIGEST
        .get_or_init(|| {
            let exe = match std::env::current_exe() {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("warning: pack cache not used: the executable's path: {e}");
                    return None;
                }
            };
            match host_gen::provenance::sha256_file(&exe) {
                Ok(d) => Some(d),
                Err(e) => {
                    eprintln!("warning: pack cache not used: {e}");
                    None
                }
            }
        })
        .clone()
}

/// SHA-256 of a mesh's name, geometry and groups, for the pack cache's key.
fn mesh_digest(m: &host_gen::mesh::Mesh) -> String {
    let mut b = Vec::with_capacity(m.vertices.len() * 24 + m.triangles.len() * 16 + 64);
    b.extend_from_slice(m.name.as_bytes());
    b.push(0);
    for v in &m.vertices {
        for x in [v.x, v.y, v.z] {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    for (t, g) in m
        .triangles
        .iter()
        .zip(m.tri_group.iter().chain(std::iter::repeat(&u32::MAX)))
    {
        for i in t {
            b.extend_from_slice(&i.to_le_bytes());
        }
        b.extend_from_slice(&g.to_le_bytes());
    }
    for g in &m.groups {
        b.extend_from_slice(g.as_bytes());
        b.push(0);
    }
    host_gen::provenance::sha256_hex(&b)
}

/// The command line a pack trained on the fly records in its provenance: the
/// process's `argv` without what says only where and how a run writes, not what it
/// trains: `--out DIR`, `--shard i/N`, `--pack-cache DIR` (each either as two
/// arguments or `--flag=value`), `--json` and `--force`, and the program's directory
/// (its file name stays). Every
/// shard of one job, and the unsharded run, then train byte-identical packs, so the
/// packs' digests in `job.json` agree and `firmware-sim merge` takes the shards as one
/// job (with the whole `argv` recorded, each shard's packs differed and merge refused
/// them). `job.json` keeps each run's own command line in full.
pub fn pack_command(argv: &[String]) -> Vec<String> {
    let mut out = Vec::with_capacity(argv.len());
    let mut args = argv.iter();
    if let Some(program) = args.next() {
        let name = Path::new(program)
            .file_name()
            .map_or_else(|| program.clone(), |n| n.to_string_lossy().into_owned());
        out.push(name);
    }
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" | "--shard" | "--pack-cache" => {
                args.next();
            }
            "--json" | "--force" => {}
            _ if ["--out=", "--shard=", "--pack-cache="].iter().any(|f| a.starts_with(f)) => {}
            _ => out.push(a.clone()),
        }
    }
    out
}

/// A test set at elevation 15 degrees, azimuths 0:2:358; `factors` are the test
/// set's own (sa, qpe, modality), `test` is set to `label`.
pub fn test_set(label: &str, source: ImageSource, factors: Factors) -> TestSet {
    TestSet {
        label: label.to_string(),
        source,
        el_deg: 15.0,
        az_step_deg: 2.0,
        factors: Factors {
            test: Some(label.to_string()),
            ..factors
        },
    }
}

/// Cells for every pack of `packs` (indices `pack_range`) x test `test` x algorithm x
/// pose error.
pub fn cross_cells(
    packs: &[PackEntry],
    pack_range: std::ops::Range<usize>,
    tests: &[TestSet],
    test: usize,
    algorithms: &[Algorithm],
    pose_errors: &[f64],
    max_shift: u8,
) -> Vec<Cell> {
    let mut cells = Vec::new();
    for p in pack_range {
        for &a in algorithms {
            for &e in pose_errors {
                let factors = packs[p].factors.clone().with(&tests[test].factors).with(&Factors {
                    algorithm: Some(a),
                    pose_error: Some(e),
                    shift: Some(max_shift),
                    ..Factors::default()
                });
                cells.push(Cell {
                    pack: p,
                    test,
                    algorithm: a,
                    max_shift,
                    pose_error: e,
                    pose_source: crate::eval::PoseSource::Given,
                    factors,
                    thresholds: None,
                });
            }
        }
    }
    cells
}

/// Loads the classes `names` as built-in targets, or from `meshes` (mesh SPECs,
/// `NAME=FILE[,units=..][,up=..][,forward=..][,scale=S]`, defaults m, z, x) where given.
pub fn load_targets(names: &[String], meshes: &[String]) -> Result<Vec<TargetModel>> {
    let m = ClassMeshes {
        mesh: meshes.to_vec(),
        ..ClassMeshes::default()
    };
    Ok(load_classes(names, &m)?.0)
}

/// Loads the classes `names` as built-in targets, or from the `--mesh` SPECs and
/// `--classes` manifests of `meshes` where they name the class (with its
/// `--units/--up/--forward` as defaults), each with its provenance record. A mesh
/// class that is not in `names` is an error.
pub fn load_classes(names: &[String], meshes: &ClassMeshes) -> Result<(Vec<TargetModel>, Vec<ClassRecord>)> {
    let specs = meshes.specs().map_err(host_gen::Error::from)?;
    if let Some((_, s)) = specs
        .iter()
        .enumerate()
        .find(|(i, s)| specs[..*i].iter().any(|p| p.name == s.name))
    {
        return Err(Error::Usage(format!(
            "--mesh/--classes: class {} is given twice",
            s.name
        )));
    }
    if let Some(s) = specs.iter().find(|s| !names.contains(&s.name)) {
        return Err(Error::Usage(format!(
            "--mesh {}: class {} is not one of {names:?}",
            s.path.display(),
            s.name
        )));
    }
    let defaults = meshes.defaults();
    let mut targets = Vec::new();
    let mut records = Vec::new();
    for n in names {
        let (mesh, record) = match specs.iter().find(|s| &s.name == n) {
            Some(spec) => load_class(spec, &defaults)?,
            None => (
                host_gen::targets::builtin(n).map_err(|e| Error::UnknownTarget {
                    name: n.clone(),
                    source: e.into(),
                })?,
                ClassRecord::builtin(n),
            ),
        };
        targets.push(TargetModel::new(n, &mesh));
        records.push(record);
    }
    Ok((targets, records))
}

/// The classes `names` of a finished run, for a report that images them again: a
/// class the run recorded as a mesh file (`job.json` key `run`) is read from that
/// file with the recorded units, axes and scale, after checking that the file still
/// has the recorded SHA-256; the others are built-in targets.
pub fn report_targets(fin: &crate::job::Finished, names: &[String]) -> Result<Vec<TargetModel>> {
    let recorded = fin.meta.run.as_ref().map(|r| r.classes.as_slice()).unwrap_or(&[]);
    let mut specs = Vec::new();
    for c in recorded {
        if let host_gen::provenance::MeshOrigin::File {
            file,
            sha256,
            units,
            up,
            forward,
            scale,
        } = &c.mesh
        {
            let now = host_gen::provenance::sha256_file(std::path::Path::new(file))?;
            if &now != sha256 {
                return Err(Error::MeshMismatch {
                    pack: fin.dir.join("job.json").display().to_string(),
                    class: c.name.clone(),
                    differences: vec![format!(
                        "{file} has changed since the run (SHA-256 {now}, recorded {sha256})"
                    )],
                });
            }
            specs.push(format!(
                "{}={file},units={units},up={up},forward={forward},scale={scale}",
                c.name
            ));
        }
    }
    let meshes = ClassMeshes {
        mesh: specs,
        ..ClassMeshes::default()
    };
    Ok(load_classes(names, &meshes)?.0)
}

/// Checks each test class's mesh record against the pack's record of that class
/// (`trained`, from the pack's provenance): the same built-in target and generator,
/// or the same file bytes (SHA-256) read with the same units, axes and scale. The
/// error names the pack, the class and what differs. A class the pack has no record
/// of is not checked.
pub fn check_test_meshes(pack: &str, trained: &[ClassRecord], tests: &[ClassRecord]) -> Result<()> {
    for t in tests {
        let Some(p) = trained.iter().find(|p| p.name == t.name) else {
            continue;
        };
        let differences = p.differences(t);
        if !differences.is_empty() {
            return Err(Error::MeshMismatch {
                pack: pack.to_string(),
                class: t.name.clone(),
                differences,
            });
        }
    }
    Ok(())
}

/// The built-in targets in the study's class order.
pub fn builtin_targets() -> Result<Vec<TargetModel>> {
    let names: Vec<String> = host_gen::targets::builtin_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    load_targets(&names, &[])
}

#[cfg(test)]
mod tests {
    use super::*;
    use host_gen::provenance::MeshOrigin;

    fn van(sha: &str, up: &str, forward: &str) -> ClassRecord {
        ClassRecord {
            name: "van".into(),
            mesh: MeshOrigin::File {
                file: "kenney_van.obj".into(),
                sha256: sha.into(),
                units: "m".into(),
                up: up.into(),
                forward: forward.into(),
                scale: 1.0,
            },
        }
    }

    #[test]
    fn packs_trained_from_all_zero_images_warn_as_host_gen_pack_does() {
        // Class "dark" all zero; class "lit" lit at every look; 45-degree looks.
        let set: Vec<TrainImage> = (0..2)
            .flat_map(|class| {
                (0..8).map(move |k| TrainImage {
                    class,
                    az_deg: 45.0 * f64::from(k),
                    pixels: vec![u16::from(class == 1); 4],
                })
            })
            .collect();
        let names = vec!["dark".to_string(), "lit".to_string()];
        let source = ig_source();
        let spec = TrainSpec {
            bin_deg: 90.0,
            az_step_deg: 45.0,
            ..TrainSpec::default()
        };
        let w = zero_image_warnings(&set, &names, &source, &spec, "pack ig nQ 4 bin 90");
        assert_eq!(
            w,
            vec![
                "pack ig nQ 4 bin 90: class dark: every training image is all zero (no ray hit the mesh): \
                 is the mesh in the right units?"
                    .to_string()
            ]
        );
        // The line is host-gen pack's, word for word, after the pack.
        let z = zero_images(&set, 2, &spec);
        assert_eq!(w[0], format!("pack ig nQ 4 bin 90: {}", z[0].warning("dark", &source)));
        // Nothing to say of a lit set.
        assert!(zero_image_warnings(&set[8..], &names, &source, &spec, "pack ig nQ 4 bin 90").is_empty());
    }

    #[test]
    fn a_cached_pack_says_its_training_warnings_again() {
        // A vertical plate in the x-z plane, edge-on to the looks at 0 and 180 degrees:
        // two of its eight training images are all zero.
        let obj = "v -1 0 0\nv 1 0 0\nv 1 0 1\nv -1 0 1\nf 1 2 3\nf 1 3 4\n";
        let (plate, _) = host_gen::mesh::load_raw_bytes(obj.as_bytes(), Path::new("plate.obj")).unwrap();
        let camry = host_gen::targets::builtin("camry").unwrap();
        let targets = [TargetModel::new("plate", &plate), TargetModel::new("camry", &camry)];
        let d = std::env::temp_dir().join(format!("fs-plan-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let run = |cache: Option<&Path>| {
            let mut lines = Vec::new();
            let packs = build_packs_saying(
                &targets,
                &ig_source(),
                "ig",
                &[4],
                &[90.0],
                1,
                0,
                45.0,
                false,
                cache,
                &mut |l| lines.push(l),
            )
            .unwrap();
            let bytes: Vec<Vec<u8>> = packs.into_iter().map(|p| p.bytes).collect();
            (bytes, lines)
        };
        let warnings = |lines: &[String]| -> Vec<String> {
            lines.iter().filter(|l| l.starts_with("warning: ")).cloned().collect()
        };
        let said = |lines: &[String], what: &str| lines.iter().any(|l| l.contains(what));
        let (packs, lines) = run(None);
        let expected = vec![
            "warning: pack ig nQ 4 bin 90: class plate: 2 of 8 training images are all zero \
                             (no ray hit the mesh)"
                .to_string(),
        ];
        assert_eq!(warnings(&lines), expected, "{lines:?}");
        // Trained into the cache, then read from it: the same packs and the same warnings.
        let cache = d.join("packs");
        let (trained, lines) = run(Some(&cache));
        assert!(said(&lines, "1 trained into the pack cache"), "{lines:?}");
        assert!(trained == packs, "the cache changed the packs");
        assert_eq!(warnings(&lines), expected);
        let (read, lines) = run(Some(&cache));
        assert!(said(&lines, "1 read from the pack cache"), "{lines:?}");
        assert!(read == packs, "the packs read from the cache differ");
        assert_eq!(warnings(&lines), expected, "{lines:?}");
        // A cached pack without its warnings file is named and trained again.
        let gone: Vec<PathBuf> = std::fs::read_dir(&cache)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "warnings"))
            .collect();
        assert_eq!(gone.len(), 1, "{gone:?}");
        std::fs::remove_file(&gone[0]).unwrap();
        let (again, lines) = run(Some(&cache));
        let w = warnings(&lines);
        assert!(
            w.len() == 2
                && w[0].contains("its warnings file")
                && w[0].ends_with("training it again")
                && w[1] == expected[0],
            "{lines:?}"
        );
        assert!(
            said(&lines, "1 trained into the pack cache") && gone[0].exists(),
            "{lines:?}"
        );
        assert!(again == packs, "the packs trained again differ");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn shards_and_the_whole_run_record_one_pack_command() {
        let argv = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let whole = pack_command(&argv(
            "/opt/salatr/bin/firmware-sim study anova --out res --runs 2 --mesh van=v.obj",
        ));
        assert_eq!(whole, argv("firmware-sim study anova --runs 2 --mesh van=v.obj"));
        // The way scripts/slurm-study.sbatch runs a shard, and the other spellings.
        for shard in [
            "target/release/firmware-sim study anova --out res/shard-3 --shard 3/8 --runs 2 --mesh van=v.obj",
            "firmware-sim study anova --runs 2 --shard=0/8 --out=elsewhere --mesh van=v.obj --json --force",
        ] {
            assert_eq!(pack_command(&argv(shard)), whole, "{shard}");
        }
        // What the packs depend on stays, in order: a different run is a different command.
        assert_ne!(
            pack_command(&argv("firmware-sim study anova --out res --runs 2 --mesh van=w.obj")),
            whole
        );
        assert_eq!(pack_command(&[]), Vec::<String>::new());
    }

    #[test]
    fn test_meshes_must_be_the_packs() {
        let trained = vec![ClassRecord::builtin("camry"), van("ab", "y", "z")];
        let same = vec![ClassRecord::builtin("camry"), van("ab", "y", "z")];
        check_test_meshes("p.atrpack", &trained, &same).unwrap();
        let e = check_test_meshes("p.atrpack", &trained, &[van("ab", "z", "x")])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.atrpack: class van: ")
                && e.contains("up=y in the pack, up=z in the test")
                && e.contains("forward=z in the pack, forward=x in the test")
                && e.contains("--allow-mesh-mismatch"),
            "{e}"
        );
        let e = check_test_meshes("p.atrpack", &trained, &[van("cd", "y", "z")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("class van") && e.contains("SHA-256"), "{e}");
        // A class the pack has no record of is not checked.
        check_test_meshes("p.atrpack", &trained, &[ClassRecord::builtin("mpv")]).unwrap();
    }

    #[test]
    fn reports_read_recorded_meshes_again_and_notice_a_changed_file() {
        let d = std::env::temp_dir().join(format!("fs-plan-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let obj = d.join("box.obj");
        // A 4 x 2 x 1 box, y up, nose along +z in the file.
        let mut text = String::new();
        for (x, y, z) in [
            (0, 0, 0),
            (2, 0, 0),
            (2, 1, 0),
            (0, 1, 0),
            (0, 0, 4),
            (2, 0, 4),
            (2, 1, 4),
            (0, 1, 4),
        ] {
            text.push_str(&format!("v {x} {y} {z}\n"));
        }
        text.push_str("f 1 2 3\nf 1 3 4\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 3 7\nf 4 7 8\n");
        std::fs::write(&obj, &text).unwrap();
        let m = ClassMeshes {
            mesh: vec![format!("box={},up=y,forward=z", obj.display())],
            ..ClassMeshes::default()
        };
        let names = vec!["camry".to_string(), "box".to_string()];
        let (targets, records) = load_classes(&names, &m).unwrap();
        assert_eq!(records[0], ClassRecord::builtin("camry"));
        let e = targets[1].mesh().extents();
        assert!((e.x - 4.0).abs() < 1e-9 && (e.z - 1.0).abs() < 1e-9, "{e}");
        let mut meta =
            crate::job::JobMeta::new::<crate::eval::EvalRecord>(crate::job::Kind::Eval, 1, serde_json::Value::Null);
        meta.run = Some(crate::job::RunInfo::new(serde_json::Map::new(), &[], records, false));
        let fin = crate::job::Finished {
            meta,
            csv: String::new(),
            dir: d.clone(),
        };
        let again = report_targets(&fin, &names).unwrap();
        assert_eq!(again[1].mesh().vertices, targets[1].mesh().vertices);
        std::fs::write(&obj, text.replace("v 0 0 4", "v 0 0 5")).unwrap();
        let e = report_targets(&fin, &names).err().unwrap().to_string();
        assert!(
            e.contains("class box") && e.contains("has changed since the run"),
            "{e}"
        );
        // A class given twice, or one the job does not have, is refused.
        let twice = ClassMeshes {
            mesh: vec![m.mesh[0].clone(), m.mesh[0].clone()],
            ..ClassMeshes::default()
        };
        assert!(
            load_classes(&names, &twice)
                .err()
                .unwrap()
                .to_string()
                .contains("twice")
        );
        let e = load_classes(&names[..1], &m).err().unwrap().to_string();
        assert!(e.contains("class box is not one of"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}
