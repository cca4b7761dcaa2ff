//! `host_gen::mesh::stl::parse` on arbitrary bytes, then `normalize` on whatever
//! parses (default options and y-up / z-forward, cm): no panics, only `MeshError`s.
#![no_main]

use host_gen::mesh::normalize::{Forward, NormalizeOptions, Units, UpAxis, normalize};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mesh) = host_gen::mesh::stl::parse(data, "fuzz.stl") {
        let _ = normalize(mesh.clone(), &NormalizeOptions::default(), "fuzz");
        let opts = NormalizeOptions {
            units: Units::Cm,
            up: UpAxis::Y,
            forward: Forward::Z,
        };
        let _ = normalize(mesh, &opts, "fuzz");
    }
});
