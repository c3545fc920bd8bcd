//! `hillfit`: the command line of the hillfit toolkit (INTERFACE.md "Commands").

#[macro_use]
mod term;

mod analyze;
mod batch;
mod design;
mod estimate;
mod figures;
mod fit;
mod input;
mod interrupt;
mod isometric;
mod outdir;
mod reproduce;
mod simulate;
mod sweep;
mod synth;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Fit, simulate and map the Lichtwark & Wilson (2005) Hill muscle model.
#[derive(Debug, Parser)]
#[command(name = "hillfit", version, about)]
struct Cli {
    #[command(flatten)]
    global: Global,
    #[command(subcommand)]
    command: Command,
}

/// Flags shared by every command.
#[derive(Debug, Clone, clap::Args)]
pub struct Global {
    /// Output folder (default `./hillfit-out/<command>`).
    #[arg(long, global = true)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// No progress bars.
    #[arg(long, global = true)]
    quiet: bool,
    /// Overwrite an existing output folder.
    #[arg(long, global = true)]
    force: bool,
    /// Figure files, comma-separated: png (antialiased), svg, pdf (for papers). Default
    /// png,svg.
    #[arg(long, global = true, value_enum, value_delimiter = ',')]
    format: Vec<FigureFormat>,
    /// Set when a command runs inside `reproduce`: it then prints nothing.
    #[arg(skip)]
    nested: bool,
}

/// A figure file format (`--format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureFormat {
    Png,
    Svg,
    Pdf,
}

impl Global {
    /// The figure formats `--format` asks for (png and svg when it is not given).
    pub fn formats(&self) -> hillfit_plot::Formats {
        if self.format.is_empty() {
            return hillfit_plot::Formats::default();
        }
        let has = |f| self.format.contains(&f);
        hillfit_plot::Formats { png: has(FigureFormat::Png), svg: has(FigureFormat::Svg), pdf: has(FigureFormat::Pdf) }
    }

    /// The output folder of `command`.
    pub fn out_dir(&self, command: &str) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("hillfit-out").join(command))
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the forward model on a config: summary.json and trace.csv.
    Simulate(simulate::Args),
    /// Work-loop analysis of a measured trace (as workloopR): cycles.csv and a plot.
    Analyze(analyze::Args),
    /// Twitch and tetanus kinetics (as workloopR's isometric_timing): isometric.csv and plots.
    Isometric(isometric::Args),
    /// Activation and energy from a measured trace (MODEL.md §8).
    Estimate(estimate::Args),
    /// A synthetic measured trace from the forward model, with noise.
    Synth(synth::Args),
    /// Fit activation constants (or any named parameters) to measured force traces.
    Fit(fit::Args),
    /// Power and efficiency over a grid of frequency × duty × phase.
    Sweep(sweep::Args),
    /// Join `sweep --shard I/N` outputs into the unsharded result.
    Merge(sweep::MergeArgs),
    /// Every L&W analogue from the bundled configs, with report.md and report.html.
    Reproduce(reproduce::Args),
    /// Which trials to record: D- or A-optimal choice from a grid of candidate trials.
    Design(design::Args),
}

/// An error caused by the user's input (exit status 2), as opposed to an internal
/// failure (exit status 1).
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for BadInput {}

/// Shorthand for a [`BadInput`] error.
pub fn bad_input(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}

/// A study's error, naming `source` (the file it came from; empty when the message
/// names it): bad input unless the machine failed.
pub fn study_error(source: &str, e: hillfit_study::StudyError) -> anyhow::Error {
    let msg = if source.is_empty() { e.to_string() } else { format!("{source}: {e}") };
    if e.is_input() { bad_input(msg) } else { anyhow::Error::new(e) }
}

/// An error and its causes on one line, each cause once: a cause whose text an outer
/// message already carries (an OS error quoted by its context) is not repeated.
fn message(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || msg.contains(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to standard output; a closed pipe there is not an error.
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    interrupt::install();
    hillfit_plot::set_formats(cli.global.formats());
    // `--out` must normalise (`X/.` is `X`; no `..` above the root) before anything
    // reads or runs; the output folder then uses the normalised path.
    if let Some(Err(e)) = cli.global.out.as_deref().map(crate::outdir::normalise) {
        warn!("error: {e}");
        return ExitCode::from(2);
    }
    if let Some(n) = cli.global.threads {
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        if let Err(msg) = hillfit_data::text::check_threads("--threads", n, cores) {
            warn!("error: {msg}");
            return ExitCode::from(2);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n).build_global() {
            warn!("error: --threads {n}: {e}");
            return ExitCode::from(1);
        }
    }
    let result = match &cli.command {
        Command::Simulate(args) => simulate::run(args, &cli.global),
        Command::Analyze(args) => analyze::run(args, &cli.global),
        Command::Isometric(args) => isometric::run(args, &cli.global),
        Command::Estimate(args) => estimate::run(args, &cli.global),
        Command::Synth(args) => synth::run(args, &cli.global),
        Command::Fit(args) => fit::run(args, &cli.global),
        Command::Sweep(args) => sweep::run(args, &cli.global),
        Command::Merge(args) => sweep::merge(args, &cli.global),
        Command::Reproduce(args) => reproduce::run(args, &cli.global),
        Command::Design(args) => design::run(args, &cli.global),
    };
    let result = result.and_then(|()| term::flush().map_err(anyhow::Error::new));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(out) = e.chain().find_map(|c| c.downcast_ref::<term::StdoutError>()) {
                if out.is_broken_pipe() {
                    return ExitCode::SUCCESS;
                }
                warn!("error: {out}");
                return ExitCode::from(1);
            }
            if interrupt::interrupted() {
                // The run failed because the interrupt removed its folder under it.
                interrupt::exit();
            }
            warn!("error: {}", message(&e));
            // The exit status by the error's kind, for every command: the input at fault
            // 2, anything else (a failed solve, the machine) 1.
            let input = |c: &(dyn std::error::Error + 'static)| {
                c.is::<BadInput>()
                    || c.downcast_ref::<hillfit_inverse::plan::PlanError>().is_some_and(|p| p.is_input())
                    || c.downcast_ref::<hillfit_data::text::InputError>().is_some_and(|p| p.is_input())
                    || c.downcast_ref::<hillfit_plot::PlotError>().is_some_and(|p| p.is_input())
                    || matches!(c.downcast_ref(), Some(crate::outdir::OutError::Refused(_)))
            };
            if e.chain().any(input) { ExitCode::from(2) } else { ExitCode::from(1) }
        }
    }
}
