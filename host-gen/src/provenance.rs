//! What a pack records about how it was made: one JSON object, stored as the pack's
//! provenance text (`PACK_FORMAT.md`, blob `provenance`) and printed by
//! `host-gen inspect`. [`pack_provenance`] is the one place that builds it.

use crate::source::ImageSource;
use crate::train::{TrainSpec, source_params};

/// The provenance JSON of a pack trained from `source` with `spec` on `classes`
/// (class-index order), by the command line `command` (program name first, as
/// given): the tool and its version, the command, the source and its parameters,
/// the training grid and the classes.
pub fn pack_provenance(command: &[String], source: &ImageSource, spec: &TrainSpec, classes: &[String]) -> String {
    let (sa, qpe_rad, seed) = source_params(source, spec);
    let v = serde_json::json!({
        "tool": "host-gen",
        "version": env!("CARGO_PKG_VERSION"),
        "command": command,
        "source": {
            "name": source.name(),
            "sa": sa,
            "qpe_rad": qpe_rad,
            "seed": seed,
            "n_dups": spec.n_dups,
        },
        "training": {
            "el_deg": spec.el_deg,
            "az_step_deg": spec.az_step_deg,
            "nq": spec.n_levels,
            "bin_deg": spec.bin_deg,
            "tau_db": spec.tau_db,
            "hedge": spec.hedge,
            "pitch_m": source.grid().pitch,
        },
        "classes": classes.iter().map(|name| serde_json::json!({ "name": name })).collect::<Vec<_>>(),
    });
    v.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ig::IgParams;

    #[test]
    fn provenance_is_json_with_the_source_and_command() {
        let cmd: Vec<String> = ["host-gen", "pack", "--source", "ig"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let text = pack_provenance(
            &cmd,
            &ImageSource::Ig(IgParams::default()),
            &TrainSpec::default(),
            &["a".to_string(), "b".to_string()],
        );
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["tool"], "host-gen");
        assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(v["command"][2], "--source");
        assert_eq!(v["source"]["name"], "ig");
        assert_eq!(v["source"]["sa"], 0);
        assert_eq!(v["classes"][1]["name"], "b");
    }
}
