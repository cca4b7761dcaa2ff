//! `host_gen::mesh::facet::parse` on arbitrary bytes, then `normalize` on whatever
//! parses (in the units its title names, else metres; and y-up / z-forward): no
//! panics, only `MeshError`s.
#![no_main]

use host_gen::mesh::normalize::{Forward, NormalizeOptions, UpAxis, normalize};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = host_gen::mesh::facet::parse(data, "fuzz.facet") {
        let units = f.units.unwrap_or_default();
        let opts = NormalizeOptions {
            units,
            ..NormalizeOptions::default()
        };
        let _ = normalize(f.mesh.clone(), &opts, "fuzz");
        let opts = NormalizeOptions {
            units,
            up: UpAxis::Y,
            forward: Forward::Z,
        };
        let _ = normalize(f.mesh, &opts, "fuzz");
    }
});
