//! `host-gen inspect F.atrpack [--json]`: validate a pack with atr-core's own
//! checks and print its header on stdout (a table, or one JSON object).

use std::path::PathBuf;

use atr_core::Pack;

use super::CliError;
use crate::Error;

/// Arguments of `host-gen inspect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The pack.
    #[arg(value_name = "F.atrpack")]
    pub pack: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Reads and validates a pack file; errors name the file.
pub fn read_pack(path: &std::path::Path) -> Result<Vec<u8>, Error> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(bytes)
}

/// The header as JSON.
pub fn header_json(view: &atr_core::PackView<'_>) -> serde_json::Value {
    let h = view.header();
    let algorithms: Vec<&str> = [(view.has_qmse(), "qmse"), (view.has_mpm(), "mpm")]
        .iter()
        .filter(|a| a.0)
        .map(|a| a.1)
        .collect();
    serde_json::json!({
        "format_version": atr_core::FORMAT_VERSION,
        "bytes": view.as_bytes().len(),
        "rows": h.rows,
        "cols": h.cols,
        "pitch_m": f64::from(h.pitch_um) / 1e6,
        "train_el_deg": f64::from(h.train_el_mdeg) / 1000.0,
        "az_step_deg": f64::from(h.az_step_mdeg) / 1000.0,
        "n_dups": h.n_dups,
        "nq": h.n_levels,
        "tau_db": f64::from(h.tau_cdb) / 100.0,
        "floor_q32": h.floor_q32,
        "bin_deg": f64::from(h.bin_mdeg) / 1000.0,
        "bins": h.n_bins,
        "classes": h.class_names.iter().collect::<Vec<_>>(),
        "algorithms": algorithms,
        "qmse_format": format!("U{}.{}", 16 - h.qmse_frac_bits, h.qmse_frac_bits),
        "mpm_format": format!("Q{}.{}", 15 - h.mpm_frac_bits, h.mpm_frac_bits),
        "mpm_index_width": h.mpm_index_width,
        "mpm_palette_rows": h.mpm_palette_rows,
        "mpm_hedge": f64::from(h.mpm_hedge_e6) / 1e6,
        "source": h.source,
    })
}

/// Runs the command.
pub fn run(args: &Args) -> Result<(), CliError> {
    let bytes = read_pack(&args.pack)?;
    let view = Pack::from_bytes(&bytes).map_err(|source| Error::Pack {
        path: args.pack.clone(),
        source,
    })?;
    let j = header_json(&view);
    if args.json {
        println!("{j}");
    } else if let Some(obj) = j.as_object() {
        // The result goes to stdout (it is what the command is for); errors go to stderr.
        println!("{}: valid template pack (CRC-32 checked)", args.pack.display());
        for (k, v) in obj {
            println!("  {k:<16} {v}");
        }
    }
    Ok(())
}
