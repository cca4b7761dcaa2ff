//! `host-gen targets [--json]`: the built-in targets, their sizes and triangle counts,
//! printed on stdout (a table, or one JSON object).

use serde_json::json;

/// Arguments of `host-gen targets`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object on stdout instead of a table (also on stdout).
    #[arg(long)]
    pub json: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), super::CliError> {
    let mut rows = Vec::new();
    for &name in crate::targets::builtin_names() {
        let mesh = crate::targets::builtin(name)?;
        rows.push((name, mesh.extents(), mesh.triangles.len()));
    }
    if args.json {
        let targets: Vec<_> = rows
            .iter()
            .map(|(name, e, n)| {
                // Millimetres are the precision that means anything here.
                let mm = |v: f64| (v * 1000.0).round() / 1000.0;
                json!({"name": name, "length_m": mm(e.x), "width_m": mm(e.y), "height_m": mm(e.z), "triangles": n})
            })
            .collect();
        super::print_line(json!({ "targets": targets }))?;
    } else {
        super::print_line(format_args!(
            "{:<8} {:>8} {:>8} {:>8} {:>10}",
            "name", "length_m", "width_m", "height_m", "triangles"
        ))?;
        for (name, e, n) in &rows {
            super::print_line(format_args!("{name:<8} {:>8.3} {:>8.3} {:>8.3} {n:>10}", e.x, e.y, e.z))?;
        }
    }
    Ok(())
}
