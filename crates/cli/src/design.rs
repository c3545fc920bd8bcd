//! `hillfit design DESIGN.toml`: which trials to record (MODEL.md §10). The plan, the
//! sensitivities, the selection and the output tables are [`hillfit_inverse::design`]
//! and [`hillfit_inverse::outputs`]; this runs them with a progress bar, and writes
//! `design.csv`, `compare.csv`, `correlations.csv`, `design.toml` (a FIT.toml skeleton),
//! plots and, with `--verify R`, `verify.csv`.

use std::fs;
use std::path::PathBuf;
use std::time::Instant;

use crate::figures;
use crate::outdir::Staging;
use anyhow::{Context, Result};
use hillfit_inverse::design::{self, DesignError, DesignPlan, VerifyOptions, VerifyRow};
use hillfit_inverse::outputs::{self, DesignOutcome};
use hillfit_inverse::sensitivity::SensOptions;

use crate::{Global, bad_input};

/// Most `--verify` replicates (each is a full Nelder–Mead fit of both designs).
pub const MAX_REPLICATES: usize = 10_000;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The design file: `[muscle]`, `[activation]` (prior), `[protocol]`, `[design]`.
    config: PathBuf,
    /// Check the prediction: R synthetic replicates of the chosen and the baseline
    /// design, fitted from perturbed starts; writes verify.csv.
    #[arg(long, value_name = "R")]
    verify: Option<usize>,
    /// Seed of the `--verify` noise and starts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn bar(global: &Global, len: u64, what: &str) -> indicatif::ProgressBar {
    let template = format!("{{bar:40}} {{pos}}/{{len}} {what} [{{elapsed}} < {{eta}}]");
    crate::term::bar(global.quiet || global.nested, len, &template)
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let src = path.display().to_string();
    let err = |e: DesignError| bad_input(format!("{src}: {e}"));
    let plan = DesignPlan::parse(&crate::input::read_text(path)?).map_err(err)?;
    if let Some(r) = args.verify
        && !(2..=MAX_REPLICATES).contains(&r)
    {
        return Err(bad_input(format!("--verify {r}: must be in 2..={MAX_REPLICATES}")));
    }
    let stage = Staging::new(&global.out_dir("design"), global.force, std::slice::from_ref(path))?;
    let pb = bar(global, plan.n_candidates(), "candidates");
    let out = outputs::design(&plan, &SensOptions::default(), &|| pb.inc(1), &|| false).map_err(err)?;
    pb.finish_and_clear();
    let chosen = out.chosen();
    for (name, text) in [
        ("design.csv", out.design_csv(&plan)),
        ("compare.csv", out.compare_csv(&plan)),
        ("correlations.csv", out.correlations_csv(&plan)),
        ("design.toml", outputs::fit_skeleton(&plan, &chosen)),
    ] {
        fs::write(stage.path(name), text).with_context(|| format!("writing {name}"))?;
    }
    figures::design::design(stage.dir(), &plan, &chosen, &out.steps, (&out.chosen_se, &out.baseline_se))?;
    let verified = match args.verify {
        Some(r) => Some(verify(global, &plan, &out, r, args.seed).map_err(err)?),
        None => None,
    };
    if let Some((rows, _)) = &verified {
        fs::write(stage.path("verify.csv"), outputs::verify_csv(rows)).context("writing verify.csv")?;
    }
    stage.commit()?;
    if !global.nested {
        let verified = verified.as_ref().map(|(rows, secs)| (rows.as_slice(), *secs, args.verify.unwrap_or(0)));
        let threads = rayon::current_num_threads();
        say!("{}", out.summary_text(&plan, threads, verified).trim_end())?;
    }
    Ok(())
}

/// `--verify R`: replicate fits of the chosen design and the baseline; the rows and
/// the seconds they took.
fn verify(
    global: &Global,
    plan: &DesignPlan,
    out: &DesignOutcome,
    r: usize,
    seed: u64,
) -> Result<(Vec<VerifyRow>, f64), DesignError> {
    let t = Instant::now();
    let mut designs = vec![("chosen", out.chosen(), &out.chosen_se)];
    if !plan.baseline.is_empty() {
        designs.push(("baseline", plan.baseline.clone(), &out.baseline_se));
    }
    let pb = bar(global, (r * designs.len()) as u64, "replicate fits");
    let vo = VerifyOptions { replicates: r, seed, spread: 0.2, max_iters: 4000 };
    let mut rows = Vec::new();
    for (name, d, se) in &designs {
        rows.extend(design::verify(plan, name, d, se, &vo, &|| pb.inc(1))?);
    }
    pb.finish_and_clear();
    Ok((rows, t.elapsed().as_secs_f64()))
}
