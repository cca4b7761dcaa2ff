//! `firmware-sim`: atr-core run on the host exactly as the sensor runs it, against
//! simulated SAL images, and the study's experiments as reports.

use clap::{Parser, Subcommand};
use firmware_sim::cli;

#[derive(Parser, Debug)]
#[command(
    name = "firmware-sim",
    version,
    about = "Run the fixed-point ATR core on simulated SAL images and reproduce the study"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// Plots: F1 and Pearson axes span the whole 0-1 range instead of fitting the data.
    /// Recorded in job.json: merge and report draw a run's plots as it was drawn.
    #[arg(long, global = true)]
    y01: bool,
}

// `allow_negative_numbers`: a negative value (`--gain -1`, `--pose-error -5`) reaches
// the option's own check and its message, not clap's "unexpected argument '-1'".
#[derive(Subcommand, Debug)]
enum Cmd {
    /// Classify one image with a pack.
    #[command(allow_negative_numbers = true)]
    Classify(cli::classify::Args),
    /// The study's evaluation protocol on one pack.
    #[command(allow_negative_numbers = true)]
    Eval(cli::eval::Args),
    /// Run one of the study's experiments as a report.
    #[command(allow_negative_numbers = true)]
    Study(cli::study::Args),
    /// Merge the shards of an eval or study.
    Merge(cli::merge::Args),
    /// Rewrite a finished run's report from its results.csv and job.json.
    Report(cli::merge::ReportArgs),
    /// The main job: IG templates of the built-in targets against simulated SAL images.
    #[command(allow_negative_numbers = true)]
    Demo(cli::demo::Args),
}

fn main() {
    let cli = Cli::parse();
    firmware_sim::plot::set_unit_axes_full(cli.y01);
    let result = match &cli.cmd {
        Cmd::Classify(a) => cli::classify::run(a),
        Cmd::Eval(a) => cli::eval::run(a),
        Cmd::Study(a) => cli::study::run(a),
        Cmd::Merge(a) => cli::merge::run(a, cli.y01),
        Cmd::Demo(a) => cli::demo::run(a),
        Cmd::Report(a) => cli::merge::report(a, cli.y01),
    };
    if let Err(e) = result {
        // A reader that closed the pipe (`| head -1`) wanted no more: no message, but
        // not success either (128 + SIGPIPE, as a process killed by it).
        if e.is_broken_pipe() {
            std::process::exit(141);
        }
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
