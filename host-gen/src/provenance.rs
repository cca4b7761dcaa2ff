//! Provenance: what a template pack (or a run) was made from, so that every number
//! can be re-derived and a mismatch between training and test meshes is an error.
//!
//! A [`Provenance`] records the build ([`Build`]: tool, version, git commit and dirty
//! flag from `build.rs`, falling back to the crate version when git or `.git` is
//! absent), the command line, the training source and its parameters
//! ([`SourceParams`]), and per class where its mesh came from ([`ClassRecord`]: a
//! mesh file's SHA-256 with the units, axes and scale it was read with, or a built-in
//! target's name and [`crate::targets::GENERATOR_VERSION`]). It is UTF-8 JSON
//! ([`Provenance::to_json`], [`Provenance::from_json`]).
//!
//! ```
//! use host_gen::provenance::{Build, ClassRecord, Provenance, SourceParams};
//! let p = Provenance {
//!     build: Build::current("host-gen", env!("CARGO_PKG_VERSION")),
//!     command_line: vec!["host-gen".into(), "pack".into()],
//!     source: SourceParams::default(),
//!     classes: vec![ClassRecord::builtin("camry")],
//! };
//! assert_eq!(Provenance::from_json(&p.to_json()).unwrap(), p);
//! ```

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::mesh::NormalizeReport;
use crate::mesh::spec::MeshSpec;
use crate::source::ImageSource;
use crate::train::TrainSpec;

/// `git rev-parse --short HEAD` of the build ("" when it was built outside git).
pub const GIT_COMMIT: &str = env!("SALATR_GIT_COMMIT");
/// "1" when the build's work tree had uncommitted changes, "0" when clean, "" unknown.
pub const GIT_DIRTY: &str = env!("SALATR_GIT_DIRTY");
/// The version of the provenance JSON layout.
pub const PROVENANCE_VERSION: u32 = 1;

/// Which program built something, from which source.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// "host-gen" or "firmware-sim".
    pub tool: String,
    /// The crate version.
    pub version: String,
    /// The git commit of the build (short hash), `None` when built outside git.
    pub git_commit: Option<String>,
    /// Whether the work tree had uncommitted changes (`None` when unknown).
    pub git_dirty: Option<bool>,
}

impl Build {
    /// This build of `tool` at crate version `version` (pass
    /// `env!("CARGO_PKG_VERSION")` of the binary's crate).
    pub fn current(tool: &str, version: &str) -> Build {
        Build {
            tool: tool.to_string(),
            version: version.to_string(),
            git_commit: (!GIT_COMMIT.is_empty()).then(|| GIT_COMMIT.to_string()),
            git_dirty: match GIT_DIRTY {
                "1" => Some(true),
                "0" => Some(false),
                _ => None,
            },
        }
    }

    /// "host-gen 0.1.0 (git 1a2b3c4, dirty)", or "(no git commit)" for a build
    /// outside git.
    pub fn describe(&self) -> String {
        let git = match (&self.git_commit, self.git_dirty) {
            (Some(c), Some(true)) => format!("git {c}, dirty"),
            (Some(c), _) => format!("git {c}"),
            (None, _) => "no git commit: crate version only".to_string(),
        };
        format!("{} {} ({git})", self.tool, self.version)
    }
}

/// The training (or test) source and its parameters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceParams {
    /// "ig", "ig-speckle", "sal" or "sar".
    pub source: String,
    /// Speckle looks (SAL, ig-speckle), `None` for deterministic sources.
    pub sa: Option<usize>,
    /// Quadratic phase error, radians (SAL, SAR, ig-speckle).
    pub qpe: Option<f64>,
    /// Autofocus of SAL/SAR images ("none", "pga").
    pub autofocus: Option<String>,
    /// Speckle model of ig-speckle images.
    pub speckle_model: Option<String>,
    /// Copies per training aspect.
    pub ndups: usize,
    /// Base seed.
    pub seed: u64,
    /// Training elevation, degrees.
    pub elevation_deg: f64,
    /// Training azimuth step, degrees.
    pub az_step_deg: f64,
    /// Quantization levels.
    pub nq: u8,
    /// Pose-bin size, degrees.
    pub bin_deg: f64,
    /// Quantization floor, dB.
    pub tau_db: f64,
    /// Trained from the analytic expected level counts (`host-gen pack
    /// --expected-levels`, first-order ig-speckle) instead of `ndups` Monte Carlo
    /// draws; no seed entered then. False in provenance written before it was recorded.
    #[serde(default)]
    pub expected_levels: bool,
}

impl SourceParams {
    /// The parameters of training `source` under `spec` from Monte Carlo draws (set
    /// [`SourceParams::expected_levels`] for expected-level training).
    pub fn of(source: &ImageSource, spec: &TrainSpec) -> SourceParams {
        let (sa, qpe, autofocus, speckle_model) = match source {
            ImageSource::Ig(_) => (None, None, None, None),
            ImageSource::IgSpeckle(p) => (Some(p.sa), Some(p.qpe), None, Some(value_name(&p.model))),
            ImageSource::Simulated(p) => (Some(p.sa), Some(p.qpe), Some(value_name(&p.autofocus)), None),
        };
        SourceParams {
            source: source.name().to_string(),
            sa,
            qpe,
            autofocus,
            speckle_model,
            ndups: spec.n_dups,
            seed: spec.seed,
            elevation_deg: spec.el_deg,
            az_step_deg: spec.az_step_deg,
            nq: spec.n_levels,
            bin_deg: spec.bin_deg,
            tau_db: spec.tau_db,
            expected_levels: false,
        }
    }
}

/// Where a class's mesh came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "origin", rename_all = "kebab-case")]
pub enum MeshOrigin {
    /// A built-in procedural target.
    Builtin {
        /// The target's name.
        target: String,
        /// [`crate::targets::GENERATOR_VERSION`] of the build that generated it.
        generator_version: u32,
    },
    /// A mesh file.
    File {
        /// The file as given (for people; the hash is what is compared).
        file: String,
        /// SHA-256 of the file's bytes, lowercase hex.
        sha256: String,
        /// Units it was read with ("m", "cm", "mm", "in").
        units: String,
        /// Its up axis ("z", "y").
        up: String,
        /// Its forward axis ("x", ..., "-z").
        forward: String,
        /// The scale factor applied after the units.
        scale: f64,
    },
}

/// A class: its name and where its mesh came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassRecord {
    /// Class name.
    pub name: String,
    /// The mesh's origin.
    #[serde(flatten)]
    pub mesh: MeshOrigin,
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of the file at `path`, lowercase hex.
pub fn sha256_file(path: &Path) -> Result<String, crate::Error> {
    let bytes = std::fs::read(path).map_err(|source| crate::Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(sha256_hex(&bytes))
}

impl ClassRecord {
    /// A class that is the built-in target of the same name.
    pub fn builtin(name: &str) -> ClassRecord {
        ClassRecord {
            name: name.to_string(),
            mesh: MeshOrigin::Builtin {
                target: name.to_string(),
                generator_version: crate::targets::GENERATOR_VERSION,
            },
        }
    }

    /// A class loaded from `spec`'s file, with the units and axes `report` says it
    /// was read with (so a facet title's units are recorded as used), and the hash of
    /// the bytes the report says were parsed (the file is hashed again only for a
    /// report that carries none).
    pub fn from_spec(spec: &MeshSpec, report: &NormalizeReport) -> Result<ClassRecord, crate::Error> {
        let sha256 = match &report.sha256 {
            Some(h) => h.clone(),
            None => sha256_file(&spec.path)?,
        };
        Ok(ClassRecord {
            name: spec.name.clone(),
            mesh: MeshOrigin::File {
                file: spec.path.display().to_string(),
                sha256,
                units: report.units.name().to_string(),
                up: report.up.name().to_string(),
                forward: report.forward.name().to_string(),
                scale: spec.scale_factor(),
            },
        })
    }

    /// What differs between this (a pack's record) and `test` (the mesh a test would
    /// use for the same class), in words; empty when they are the same mesh read the
    /// same way. The file name is not compared, only the bytes and orientation.
    pub fn differences(&self, test: &ClassRecord) -> Vec<String> {
        match (&self.mesh, &test.mesh) {
            (
                MeshOrigin::Builtin {
                    target: a,
                    generator_version: va,
                },
                MeshOrigin::Builtin {
                    target: b,
                    generator_version: vb,
                },
            ) => {
                let mut d = Vec::new();
                if a != b {
                    d.push(format!("built-in target {a} in the pack, {b} in the test"));
                }
                if va != vb {
                    d.push(format!("generator version {va} in the pack, {vb} in this build"));
                }
                d
            }
            (
                MeshOrigin::File {
                    sha256: ha,
                    units: ua,
                    up: pa,
                    forward: fa,
                    scale: sa,
                    ..
                },
                MeshOrigin::File {
                    sha256: hb,
                    units: ub,
                    up: pb,
                    forward: fb,
                    scale: sb,
                    file,
                },
            ) => {
                let mut d = Vec::new();
                if ha != hb {
                    d.push(format!(
                        "mesh SHA-256 {}.. in the pack, {}.. for {file}",
                        &ha[..ha.len().min(12)],
                        &hb[..hb.len().min(12)]
                    ));
                }
                for (key, a, b) in [("units", ua, ub), ("up", pa, pb), ("forward", fa, fb)] {
                    if a != b {
                        d.push(format!("{key}={a} in the pack, {key}={b} in the test"));
                    }
                }
                if sa != sb {
                    d.push(format!("scale={sa} in the pack, scale={sb} in the test"));
                }
                d
            }
            (MeshOrigin::Builtin { target, .. }, MeshOrigin::File { file, .. }) => {
                vec![format!(
                    "built-in target {target} in the pack, mesh file {file} in the test"
                )]
            }
            (MeshOrigin::File { file, .. }, MeshOrigin::Builtin { target, .. }) => {
                vec![format!(
                    "mesh file {file} in the pack, built-in target {target} in the test"
                )]
            }
        }
    }
}

/// Everything a pack was made from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The program that wrote it.
    pub build: Build,
    /// The command line, argument by argument.
    pub command_line: Vec<String>,
    /// The training source and its parameters.
    pub source: SourceParams,
    /// Per class, in class order.
    pub classes: Vec<ClassRecord>,
}

/// The JSON layout as written: [`Provenance`] with its layout version.
#[derive(Serialize, Deserialize)]
struct Versioned<T> {
    provenance_version: u32,
    #[serde(flatten)]
    inner: T,
}

/// A provenance blob that is not this layout's JSON.
#[derive(Debug)]
pub struct ProvenanceError(pub String);

impl fmt::Display for ProvenanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "provenance: {}", self.0)
    }
}

impl std::error::Error for ProvenanceError {}

impl Provenance {
    /// The JSON text (one object, keys in a fixed order).
    pub fn to_json(&self) -> String {
        let v = Versioned {
            provenance_version: PROVENANCE_VERSION,
            inner: self,
        };
        // Only strings, numbers, options and vectors: serialisation cannot fail.
        serde_json::to_string(&v).unwrap_or_default()
    }

    /// Parses [`Provenance::to_json`]'s text back.
    pub fn from_json(text: &str) -> Result<Provenance, ProvenanceError> {
        let v: Versioned<Provenance> = serde_json::from_str(text).map_err(|e| ProvenanceError(e.to_string()))?;
        if v.provenance_version != PROVENANCE_VERSION {
            return Err(ProvenanceError(format!(
                "layout version {} (this build reads {PROVENANCE_VERSION})",
                v.provenance_version
            )));
        }
        Ok(v.inner)
    }

    /// The record of class `name`.
    pub fn class(&self, name: &str) -> Option<&ClassRecord> {
        self.classes.iter().find(|c| c.name == name)
    }
}

/// The provenance text of a pack trained from `source` with `spec` by the command
/// line `command` (program name first), on `classes` (class-index order): a
/// [`Provenance`] of this build as JSON. It is stored in the pack (format v2's
/// provenance blob) and printed by `host-gen inspect`; `firmware-sim eval` checks its
/// test meshes against it.
pub fn pack_provenance(command: &[String], source: &ImageSource, spec: &TrainSpec, classes: &[ClassRecord]) -> String {
    Provenance {
        build: Build::current("host-gen", env!("CARGO_PKG_VERSION")),
        command_line: command.to_vec(),
        source: SourceParams::of(source, spec),
        classes: classes.to_vec(),
    }
    .to_json()
}

/// The command-line name of a clap value ("first-order", "pga").
pub fn value_name<T: clap::ValueEnum>(v: &T) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

/// The process's command line, as recorded.
pub fn command_line() -> Vec<String> {
    std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(sha: &str, up: &str, forward: &str) -> ClassRecord {
        ClassRecord {
            name: "van".into(),
            mesh: MeshOrigin::File {
                file: "v.obj".into(),
                sha256: sha.into(),
                units: "m".into(),
                up: up.into(),
                forward: forward.into(),
                scale: 1.0,
            },
        }
    }

    #[test]
    fn json_round_trips_and_names_its_layout() {
        let p = Provenance {
            build: Build::current("host-gen", "0.1.0"),
            command_line: vec![
                "host-gen".into(),
                "pack".into(),
                "--mesh".into(),
                "van=v.obj,up=y".into(),
            ],
            source: SourceParams {
                source: "sal".into(),
                sa: Some(5),
                qpe: Some(0.5),
                ndups: 2,
                seed: 9,
                elevation_deg: 17.0,
                az_step_deg: 2.0,
                ..SourceParams::default()
            },
            classes: vec![ClassRecord::builtin("camry"), file("ab12", "y", "z")],
        };
        let j = p.to_json();
        assert!(j.starts_with(r#"{"provenance_version":1,"build":"#), "{j}");
        assert!(j.contains(r#""origin":"builtin","target":"camry""#), "{j}");
        assert!(j.contains(r#""origin":"file","file":"v.obj","sha256":"ab12""#), "{j}");
        assert_eq!(Provenance::from_json(&j).unwrap(), p);
        let e = Provenance::from_json(&j.replace(r#""provenance_version":1"#, r#""provenance_version":9"#))
            .unwrap_err()
            .to_string();
        assert!(e.contains("layout version 9"), "{e}");
        assert!(Provenance::from_json("{").is_err());
        assert_eq!(p.class("van"), Some(&p.classes[1]));
        // Expected-level training is recorded; a provenance written before the key
        // existed reads as Monte Carlo training.
        let e = Provenance {
            source: SourceParams {
                expected_levels: true,
                ..p.source.clone()
            },
            ..p.clone()
        };
        let je = e.to_json();
        assert!(je.contains(r#""expected_levels":true"#), "{je}");
        assert_eq!(Provenance::from_json(&je).unwrap(), e);
        let old = j.replace(r#","expected_levels":false"#, "");
        assert!(!old.contains("expected_levels") && old.len() < j.len(), "{old}");
        assert_eq!(Provenance::from_json(&old).unwrap(), p);
    }

    #[test]
    fn differences_name_what_differs() {
        let a = file("ab12", "y", "z");
        assert!(a.differences(&a).is_empty());
        let d = a.differences(&file("ab12", "z", "x"));
        assert_eq!(
            d,
            [
                "up=y in the pack, up=z in the test",
                "forward=z in the pack, forward=x in the test"
            ]
        );
        let d = a.differences(&file("cd34", "y", "z"));
        assert!(d.len() == 1 && d[0].contains("SHA-256 ab12.."), "{d:?}");
        let d = a.differences(&ClassRecord::builtin("van"));
        assert!(d[0].contains("built-in target van in the test"), "{d:?}");
        assert!(
            ClassRecord::builtin("van")
                .differences(&ClassRecord::builtin("van"))
                .is_empty()
        );
    }

    #[test]
    fn hashes_are_sha256() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let b = Build::current("x", "1.0");
        assert!(b.describe().starts_with("x 1.0 ("), "{}", b.describe());
    }
}
