//! Mesh SPECs and class manifests: which file a class's mesh is read from and how its
//! coordinates are read (`DESIGN.md` section 8). One grammar for every command that
//! takes a mesh (`host-gen ig/sal/pack`, `firmware-sim eval/study`):
//!
//! ```text
//! NAME=FILE[,units=m|cm|mm|in][,up=z|y][,forward=x|y|z|-x|-y|-z][,scale=S]
//! ```
//!
//! A key left out takes the command's `--units` / `--up` / `--forward` flag, and
//! those default to m, z, x; `scale` (default 1) multiplies the coordinates after the
//! units. So the precedence is: SPEC key, then the command's flag, then the default
//! (and, as with `--units`, a facet file whose title names its units wins over
//! both). `FILE` may not contain a comma (a manifest can name any file). A command
//! that images one mesh (`ig`, `sal`) also takes the SPEC without `NAME=`.
//!
//! A class manifest (`--classes F.toml`) lists the same keys as one TOML table per
//! class, in class order; a relative `file` is relative to the manifest's folder:
//!
//! ```toml
//! [van]
//! file = "kenney_van.obj"
//! up = "y"
//! forward = "z"
//! ```
//!
//! ```
//! use host_gen::mesh::spec::MeshSpec;
//! use host_gen::mesh::{Forward, UpAxis};
//! let s: MeshSpec = "van=meshes/van.obj,up=y,forward=-z".parse().unwrap();
//! assert_eq!((s.name.as_str(), s.path.to_str()), ("van", Some("meshes/van.obj")));
//! assert_eq!((s.up, s.forward, s.units), (Some(UpAxis::Y), Some(Forward::NegZ), None));
//! assert_eq!(
//!     "van.obj".parse::<MeshSpec>().unwrap_err().to_string(),
//!     "--mesh van.obj: expected NAME=FILE[,key=value..]"
//! );
//! ```

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use clap::ValueEnum;

use super::{Forward, Mesh, MeshError, NormalizeOptions, NormalizeReport, Units, UpAxis};

/// The keys a SPEC or a manifest table may set besides the file.
pub const KEYS: [&str; 4] = ["units", "up", "forward", "scale"];

/// A class name, its mesh file and how to read the file's coordinates. `None`
/// fields take the command's defaults ([`MeshSpec::options`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSpec {
    /// Class name (non-empty).
    pub name: String,
    /// Mesh file (non-empty).
    pub path: PathBuf,
    /// `units=`.
    pub units: Option<Units>,
    /// `up=`.
    pub up: Option<UpAxis>,
    /// `forward=`.
    pub forward: Option<Forward>,
    /// `scale=`: a factor (finite, > 0) applied after the units.
    pub scale: Option<f64>,
    /// Whether the spec is a class manifest's table (`--classes F.toml`), not a SPEC,
    /// so that what a key caused (a size warning) names where it was given.
    pub from_manifest: bool,
}

/// A malformed SPEC or manifest: `origin` names the argument or the manifest file and
/// class, `problem` what was wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshSpecError {
    /// `--mesh ARG` or `F.toml: class NAME` (or just `F.toml`).
    pub origin: String,
    /// What was wrong, naming the key.
    pub problem: String,
}

impl fmt::Display for MeshSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.origin, self.problem)
    }
}

impl std::error::Error for MeshSpecError {}

fn value_of<T: ValueEnum>(key: &str, value: &str, expected: &str) -> Result<T, String> {
    T::from_str(value, true).map_err(|_| format!("{key}={value}: expected {key}={expected}"))
}

impl MeshSpec {
    /// A spec of `path` for class `name` with every key left to the defaults.
    pub fn new(name: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        MeshSpec {
            name: name.into(),
            path: path.into(),
            units: None,
            up: None,
            forward: None,
            scale: None,
            from_manifest: false,
        }
    }

    /// Sets `key` (one of [`KEYS`]) from its text; the error names the key.
    fn set(&mut self, key: &str, value: &str) -> Result<(), String> {
        match key {
            "units" => self.units = Some(value_of(key, value, "m|cm|mm|in")?),
            "up" => self.up = Some(value_of(key, value, "z|y")?),
            "forward" => self.forward = Some(value_of(key, value, "x|y|z|-x|-y|-z")?),
            "scale" => {
                let s: f64 = value
                    .parse()
                    .map_err(|_| format!("scale={value}: expected a number > 0"))?;
                self.set_scale(s)?;
            }
            _ => return Err(format!("unknown key {key:?} (expected {})", KEYS.join(", "))),
        }
        Ok(())
    }

    fn set_scale(&mut self, s: f64) -> Result<(), String> {
        if !(s.is_finite() && s > 0.0) {
            return Err(format!("scale={s}: expected a finite number > 0"));
        }
        self.scale = Some(s);
        Ok(())
    }

    /// Fails when `up` and `forward` are both given and name the same axis.
    fn check_axes(&self) -> Result<(), String> {
        if let (Some(up), Some(fw)) = (self.up, self.forward)
            && fw.name().trim_start_matches('-') == up.name()
        {
            return Err(format!(
                "up={} and forward={}: the nose must point along a horizontal axis, not up",
                up.name(),
                fw.name()
            ));
        }
        Ok(())
    }

    /// The units and axes to read the file with: this spec's keys, else `defaults`
    /// (the command's `--units`, `--up`, `--forward`).
    pub fn options(&self, defaults: &NormalizeOptions) -> NormalizeOptions {
        NormalizeOptions {
            units: self.units.unwrap_or(defaults.units),
            up: self.up.unwrap_or(defaults.up),
            forward: self.forward.unwrap_or(defaults.forward),
        }
    }

    /// The scale factor (1 unless `scale=` was given).
    pub fn scale_factor(&self) -> f64 {
        self.scale.unwrap_or(1.0)
    }

    /// Where the units [`MeshSpec::options`] gives came from, as the report and its
    /// warnings name it: this spec's `units=` key (of a SPEC or a manifest table), or
    /// the command's `--units` flag (or its default).
    pub fn units_source(&self) -> &'static str {
        match (self.units, self.from_manifest) {
            (None, _) => "--units",
            (Some(_), false) => "the mesh SPEC's units=",
            (Some(_), true) => "the class manifest's units",
        }
    }

    /// Loads the mesh in the target frame (`defaults` for the keys not given), named
    /// after the file, and applies the scale factor.
    pub fn load(&self, defaults: &NormalizeOptions) -> Result<(Mesh, NormalizeReport), MeshError> {
        let s = self.scale_factor();
        let opts = self.options(defaults);
        let (mut mesh, mut report) = super::load_file_scaled(&self.path, &opts, self.units_source(), s)?;
        if s != 1.0 {
            // The frame's origin (footprint centre, floor) is fixed by a uniform scale.
            for v in &mut mesh.vertices {
                *v *= s;
            }
            report.extents *= s;
            report.scale *= s;
        }
        Ok((mesh, report))
    }

    /// The spec as text, every key given written out (parses back to itself).
    pub fn to_spec_string(&self) -> String {
        let mut s = format!("{}={}", self.name, self.path.display());
        if let Some(u) = self.units {
            s.push_str(&format!(",units={}", u.name()));
        }
        if let Some(u) = self.up {
            s.push_str(&format!(",up={}", u.name()));
        }
        if let Some(f) = self.forward {
            s.push_str(&format!(",forward={}", f.name()));
        }
        if let Some(k) = self.scale {
            s.push_str(&format!(",scale={k}"));
        }
        s
    }
}

/// Checks a class name before it goes into a pack, a CSV file, a report's markdown
/// tables or a plot label: not empty, no spaces at either end, no control characters
/// (line breaks, tabs, ...) and no `|` (it would end a markdown table cell). `Err`
/// says why, naming the name. Class SPECs and manifests are checked with it;
/// `firmware-sim` checks the classes of every run with it too.
///
/// ```
/// use host_gen::mesh::spec::check_class_name;
/// assert!(check_class_name("Avalon, 2004 \"XLE\"").is_ok());
/// assert!(check_class_name(" avalon").unwrap_err().contains("space"));
/// assert!(check_class_name("a|b").unwrap_err().contains("'|'"));
/// assert!(check_class_name("a\nb").is_err() && check_class_name("").is_err());
/// ```
pub fn check_class_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("class name is empty".into());
    }
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return Err(format!("class name {name:?} holds the control character {c:?}"));
    }
    if name.trim() != name {
        return Err(format!("class name {name:?} starts or ends with a space"));
    }
    if name.contains('|') {
        return Err(format!(
            "class name {name:?} holds '|', which would break the reports' markdown tables"
        ));
    }
    Ok(())
}

fn parse_inner(spec: &str, name_optional: bool) -> Result<MeshSpec, MeshSpecError> {
    let err = |problem: String| MeshSpecError {
        origin: format!("--mesh {spec}"),
        problem,
    };
    let mut parts = spec.split(',');
    let head = parts.next().unwrap_or("");
    let (name, file) = match head.split_once('=') {
        Some((n, f)) if !n.is_empty() && !f.is_empty() => (n.to_string(), f),
        None if name_optional && !head.is_empty() => {
            let stem = Path::new(head)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            (stem, head)
        }
        _ => return Err(err("expected NAME=FILE[,key=value..]".into())),
    };
    // A single mesh's file stem names no class.
    if !name_optional {
        check_class_name(&name).map_err(err)?;
    }
    let mut out = MeshSpec::new(name, file);
    let mut seen: Vec<&str> = Vec::new();
    for part in parts {
        let (k, v) = part
            .split_once('=')
            .ok_or_else(|| err(format!("{part:?}: expected key=value (keys {})", KEYS.join(", "))))?;
        if seen.contains(&k) {
            return Err(err(format!("key {k} is given twice")));
        }
        out.set(k, v).map_err(err)?;
        seen.push(k);
    }
    out.check_axes().map_err(err)?;
    Ok(out)
}

/// Parses a class SPEC `NAME=FILE[,key=value..]` (keys [`KEYS`]); the name and the
/// file must be non-empty and `FILE` ends at the first comma.
pub fn parse(spec: &str) -> Result<MeshSpec, MeshSpecError> {
    parse_inner(spec, false)
}

/// [`parse`] for a command that images one mesh: `NAME=` may be left out, and the
/// name is then the file's stem.
pub fn parse_file(spec: &str) -> Result<MeshSpec, MeshSpecError> {
    parse_inner(spec, true)
}

impl FromStr for MeshSpec {
    type Err = MeshSpecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse(s)
    }
}

/// Parses a class manifest's text (`path` names it in errors and anchors relative
/// `file`s): one table per class, in class order, with the key `file` and any of
/// [`KEYS`].
pub fn parse_manifest(text: &str, path: &Path) -> Result<Vec<MeshSpec>, MeshSpecError> {
    let file = path.display().to_string();
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        // The line (and the key's text) the parser stopped at, as an editor counts it.
        let at = e.span().map_or(String::new(), |span| {
            let start = span.start.min(text.len());
            let line = text.as_bytes()[..start].iter().filter(|&&b| b == b'\n').count() + 1;
            let what = text.get(span).map(str::trim).filter(|w| !w.is_empty() && w.len() <= 40);
            match what {
                Some(w) => format!("line {line} ({w}): "),
                None => format!("line {line}: "),
            }
        });
        MeshSpecError {
            origin: file.clone(),
            problem: format!("{at}not TOML: {}", e.message().trim()),
        }
    })?;
    let base = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for (name, value) in &table {
        check_class_name(name).map_err(|problem| MeshSpecError {
            origin: file.clone(),
            problem,
        })?;
        let err = |problem: String| MeshSpecError {
            origin: format!("{file}: class {name}"),
            problem,
        };
        let toml::Value::Table(t) = value else {
            return Err(err(format!(
                "expected a table [{name}] with file = \"...\" (got a {})",
                value.type_str()
            )));
        };
        let mesh = match t.get("file") {
            Some(toml::Value::String(f)) if !f.is_empty() => base.join(f),
            Some(v) => {
                return Err(err(format!(
                    "file: expected a non-empty string (got a {})",
                    v.type_str()
                )));
            }
            None => return Err(err("missing key file".into())),
        };
        let mut spec = MeshSpec {
            from_manifest: true,
            ..MeshSpec::new(name.clone(), mesh)
        };
        for (k, v) in t {
            match (k.as_str(), v) {
                ("file", _) => {}
                ("scale", toml::Value::Float(s)) => spec.set_scale(*s).map_err(err)?,
                ("scale", toml::Value::Integer(s)) => spec.set_scale(*s as f64).map_err(err)?,
                ("scale", v) => return Err(err(format!("scale: expected a number (got a {})", v.type_str()))),
                (k, toml::Value::String(s)) if KEYS.contains(&k) => spec.set(k, s).map_err(err)?,
                (k, v) if KEYS.contains(&k) => {
                    return Err(err(format!("{k}: expected a string (got a {})", v.type_str())));
                }
                (k, _) => {
                    return Err(err(format!("unknown key {k:?} (expected file, {})", KEYS.join(", "))));
                }
            }
        }
        spec.check_axes().map_err(err)?;
        out.push(spec);
    }
    if out.is_empty() {
        return Err(MeshSpecError {
            origin: file,
            problem: "no classes (expected one [NAME] table per class)".into(),
        });
    }
    Ok(out)
}

/// Reads and parses a class manifest ([`parse_manifest`]).
pub fn read_manifest(path: &Path) -> Result<Vec<MeshSpec>, MeshSpecError> {
    let text = std::fs::read_to_string(path).map_err(|e| MeshSpecError {
        origin: path.display().to_string(),
        problem: format!("cannot read: {e}"),
    })?;
    let specs = parse_manifest(&text, path)?;
    // A missing mesh is the manifest's fault: say so here, with the class, rather than
    // later as a bare path that does not say where it came from.
    for s in &specs {
        if let Err(e) = std::fs::metadata(&s.path) {
            return Err(MeshSpecError {
                origin: format!("{}: class {}", path.display(), s.name),
                problem: format!("file {}: {e}", s.path.display()),
            });
        }
    }
    Ok(specs)
}

/// The classes of a command: the `--mesh` SPECs, then the `--classes` manifests'
/// classes, in that order.
pub fn collect(specs: &[String], manifests: &[PathBuf]) -> Result<Vec<MeshSpec>, MeshSpecError> {
    let mut out = specs.iter().map(|s| parse(s)).collect::<Result<Vec<_>, _>>()?;
    for m in manifests {
        out.extend(read_manifest(m)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_sides_must_be_present() {
        assert_eq!(parse("a=b=c").unwrap(), MeshSpec::new("a", "b=c"));
        for bad in ["", "=", "a=", "=b", "ab", ",up=y", "=b,up=y"] {
            let e = parse(bad).unwrap_err();
            assert_eq!(e.origin, format!("--mesh {bad}"));
            assert!(e.problem.contains("NAME=FILE"), "{e}");
        }
        let s = parse_file("dir/car.obj,units=cm").unwrap();
        assert_eq!((s.name.as_str(), s.units), ("car", Some(Units::Cm)));
        assert!(parse_file(",units=cm").is_err());
    }

    #[test]
    fn keys_parse_and_print_back() {
        let s = parse("van=v.obj,units=in,up=y,forward=-z,scale=0.5").unwrap();
        assert_eq!(
            (s.units, s.up, s.forward, s.scale),
            (Some(Units::In), Some(UpAxis::Y), Some(Forward::NegZ), Some(0.5))
        );
        assert_eq!(parse(&s.to_spec_string()).unwrap(), s);
        let d = NormalizeOptions {
            units: Units::Cm,
            up: UpAxis::Z,
            forward: Forward::NegY,
        };
        let o = parse("van=v.obj,up=y").unwrap().options(&d);
        assert_eq!((o.units, o.up, o.forward), (Units::Cm, UpAxis::Y, Forward::NegY));
    }

    #[test]
    fn bad_keys_are_named() {
        for (spec, must) in [
            ("v=a.obj,upp=y", "unknown key \"upp\""),
            ("v=a.obj,up=x", "up=x: expected up=z|y"),
            ("v=a.obj,forward=w", "forward=w: expected forward=x|y|z|-x|-y|-z"),
            ("v=a.obj,units=ft", "units=ft"),
            ("v=a.obj,scale=0", "scale=0"),
            ("v=a.obj,scale=abc", "scale=abc"),
            ("v=a.obj,up", "\"up\": expected key=value"),
            ("v=a.obj,up=y,up=z", "up is given twice"),
            ("v=a.obj,up=y,forward=-y", "up=y and forward=-y"),
            ("v=a.obj,forward=z", ""),
            ("a|b=a.obj", "class name \"a|b\" holds '|'"),
            (" v=a.obj", "starts or ends with a space"),
            ("v\t=a.obj", "control character"),
        ] {
            match parse(spec) {
                Ok(_) => assert!(must.is_empty(), "{spec} parsed"),
                Err(e) => {
                    let t = e.to_string();
                    assert!(!must.is_empty() && t.contains(must), "{spec}: {t}");
                    assert!(t.starts_with(&format!("--mesh {spec}: ")) && !t.contains('\n'), "{t}");
                }
            }
        }
    }

    #[test]
    fn manifests_keep_class_order_and_name_file_and_key() {
        let p = Path::new("/m/classes.toml");
        let text = "[van]\nfile = \"v.obj\"\nup = \"y\"\nforward = \"z\"\n\n[car]\nfile = \"/abs/c.stl\"\nunits = \"cm\"\nscale = 2\n";
        let v = parse_manifest(text, p).unwrap();
        assert_eq!(v.len(), 2);
        assert_eq!(
            (v[0].name.as_str(), v[0].path.as_path()),
            ("van", Path::new("/m/v.obj"))
        );
        assert_eq!((v[0].up, v[0].forward), (Some(UpAxis::Y), Some(Forward::Z)));
        assert_eq!(
            (v[1].name.as_str(), v[1].path.as_path()),
            ("car", Path::new("/abs/c.stl"))
        );
        assert_eq!((v[1].units, v[1].scale), (Some(Units::Cm), Some(2.0)));
        for (text, must) in [
            ("[van]\nup = \"y\"\n", "/m/classes.toml: class van: missing key file"),
            (
                "[van]\nfile = \"v.obj\"\nupp = \"y\"\n",
                "class van: unknown key \"upp\"",
            ),
            (
                "[van]\nfile = \"v.obj\"\nup = \"x\"\n",
                "class van: up=x: expected up=z|y",
            ),
            ("[van]\nfile = \"v.obj\"\nup = 1\n", "class van: up: expected a string"),
            ("[van]\nfile = \"v.obj\"\nscale = -1.0\n", "class van: scale=-1"),
            ("[van]\nfile = 3\n", "class van: file: expected a non-empty string"),
            (
                "[van]\nfile = \"v.obj\"\nup = \"y\"\nforward = \"y\"\n",
                "class van: up=y and forward=y",
            ),
            ("van = 3\n", "class van: expected a table [van]"),
            (
                "[\"van|2\"]\nfile = \"v.obj\"\n",
                "/m/classes.toml: class name \"van|2\" holds '|'",
            ),
            (
                "[\"van\\n\"]\nfile = \"v.obj\"\n",
                "/m/classes.toml: class name \"van\\n\" holds the control",
            ),
            ("", "/m/classes.toml: no classes"),
            ("[van\n", "/m/classes.toml: line 1"),
            (
                "[van]\nfile = \"v.obj\"\n\n[van]\nfile = \"w.obj\"\n",
                "/m/classes.toml: line 4 (van): not TOML: duplicate key",
            ),
        ] {
            let e = parse_manifest(text, p).unwrap_err().to_string();
            assert!(e.contains(must) && !e.contains('\n'), "{text:?}: {e}");
        }
        let e = read_manifest(Path::new("/nonexistent/c.toml")).unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/c.toml: cannot read"), "{e}");
        // A manifest naming a mesh that is not there says which class, in which file.
        let d = std::env::temp_dir().join(format!("salatr-manifest-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let m = d.join("c.toml");
        std::fs::write(&m, "[van]\nfile = \"sub/nope.obj\"\n").unwrap();
        let e = read_manifest(&m).unwrap_err().to_string();
        let want = format!(
            "{}: class van: file {}: ",
            m.display(),
            d.join("sub/nope.obj").display()
        );
        assert!(e.starts_with(&want) && !e.contains('\n'), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
