//! Inputs the fuzz targets (`fuzz/`) found, replayed: each must fail with a
//! `MeshError` (or load), never panic.

use host_gen::mesh::MeshError;
use host_gen::mesh::obj;

/// Three vertices, one `vt` and one `vn` line, then `face`.
fn obj_with_face(face: &str) -> String {
    format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n{face}\n")
}

fn syntax_message(r: Result<host_gen::mesh::Mesh, MeshError>) -> (usize, String) {
    match r {
        Err(MeshError::Syntax { line, message, .. }) => (line, message),
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

/// `load_obj` (2026-12-16): a normal index near `isize::MAX` overflowed tobj's
/// `vn * 3 + 2` (a panic with overflow checks, a wrapped bounds check without).
#[test]
fn obj_normal_index_near_isize_max() {
    let text = obj_with_face("f 1//9223372036854775807 2//1 3//1");
    let (line, message) = syntax_message(obj::parse(text.as_bytes(), "vn.obj"));
    assert_eq!(line, 6);
    assert!(message.contains("normal index 9223372036854775807"), "{message}");
}

/// The same through a negative normal index far beyond the `vn` lines before it.
#[test]
fn obj_negative_normal_index() {
    let text = obj_with_face("f 1//-9223372036854775807 2//1 3//1");
    let (line, message) = syntax_message(obj::parse(text.as_bytes(), "vn.obj"));
    assert_eq!(line, 6);
    assert!(message.contains("1 `vn` lines before it"), "{message}");
}

/// A negative texture-coordinate index: tobj's `vt * 2 + 1` overflowed.
#[test]
fn obj_negative_texcoord_index() {
    let text = obj_with_face("f 1/-9223372036854775807 2/1 3/1");
    let (_, message) = syntax_message(obj::parse(text.as_bytes(), "vt.obj"));
    assert!(
        message.contains("texture-coordinate index -9223372036854775807"),
        "{message}"
    );
}

/// Index 0 and one past the last `vt` line are out of range too; in-range ones load.
#[test]
fn obj_texcoord_and_normal_index_bounds() {
    for face in [
        "f 1/0 2/1 3/1",
        "f 1/2 2/1 3/1",
        "f 1//2 2//1 3//1",
        "f 1/1/x 2/1/1 3/1/1",
    ] {
        let text = obj_with_face(face);
        assert!(obj::parse(text.as_bytes(), "t.obj").is_err(), "{face} should fail");
    }
    for face in ["f 1/1/1 2/1/1 3/-1/-1", "f 1//1 2//1 3//1", "f 1 2 3"] {
        let text = obj_with_face(face);
        let mesh = obj::parse(text.as_bytes(), "t.obj").unwrap_or_else(|e| panic!("{face}: {e}"));
        assert_eq!(mesh.triangles.len(), 1, "{face}");
    }
}

/// Without `vt` or `vn` lines tobj ignores those indices, and so does the prescan.
#[test]
fn obj_indices_without_vt_vn_lines_are_ignored() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/9223372036854775807/-9223372036854775807 2/5/5 3/0/0\n";
    let mesh = obj::parse(text.as_bytes(), "t.obj").expect("loads");
    assert_eq!(mesh.triangles.len(), 1);
}

/// The crash file itself (9 KB, written by libFuzzer) loads or fails, without a panic.
#[test]
fn obj_fuzz_crash_file() {
    let bytes = include_bytes!("data/fuzz/load_obj_vn_overflow.obj");
    let _ = obj::parse(bytes, "crash.obj");
}
