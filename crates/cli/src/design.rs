//! `hillfit design DESIGN.toml`: which trials to record (MODEL.md §10). The plan, the
//! sensitivities and the selection are [`hillfit_inverse::design`]; this evaluates the
//! candidates with a progress bar, and writes `design.csv`, `compare.csv`,
//! `correlations.csv`, `design.toml` (a FIT.toml skeleton), plots and, with `--verify R`,
//! `verify.csv`.

use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use hillfit_data::outdir::Staging;
use hillfit_inverse::design::{
    self, Candidate, DesignError, DesignPlan, Kind, MAX_CANDIDATES, VerifyOptions, VerifyRow, select, steps, total,
};
use hillfit_inverse::sensitivity::SensOptions;
use hillfit_plot::{self as plot, Chart, Series, Style};
use indicatif::{ProgressBar, ProgressStyle};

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

fn design_error(src: &str, e: DesignError) -> anyhow::Error {
    bad_input(format!("{src}: {e}"))
}

fn bar(global: &Global, len: u64, what: &str) -> ProgressBar {
    if global.quiet || global.nested {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what} [{{elapsed}} < {{eta}}]"))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

fn num(v: f64) -> String {
    if v.is_finite() { format!("{v}") } else { String::new() }
}

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x}"))
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let path = &args.config;
    let src = path.display().to_string();
    let text = crate::input::read_text(path)?;
    let plan = DesignPlan::parse(&text).map_err(|e| design_error(&src, e))?;
    if let Some(r) = args.verify
        && !(2..=MAX_REPLICATES).contains(&r)
    {
        return Err(bad_input(format!("--verify {r}: must be in 2..={MAX_REPLICATES}")));
    }
    let n = plan.n_candidates();
    if n > MAX_CANDIDATES {
        return Err(bad_input(format!("{src}: {n} candidates, more than {MAX_CANDIDATES}")));
    }
    let stage = Staging::new(&global.out_dir("design"), global.force, std::slice::from_ref(path))?;
    let cands: Vec<Candidate> = (0..n).map(|i| plan.candidate(i)).collect();
    let opts = SensOptions::default();
    let t0 = Instant::now();
    let pb = bar(global, n, "candidates");
    let infos = design::evaluate(&plan, &cands, &opts, &|| pb.inc(1)).map_err(|e| design_error(&src, e))?;
    pb.finish_and_clear();
    let t_eval = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let sel = select(&infos, plan.n_trials, plan.criterion).map_err(|e| design_error(&src, e))?;
    let t_select = t1.elapsed().as_secs_f64();
    let p = plan.free.len();
    let chosen_steps = steps(&plan, &infos, &sel.chosen);
    let chosen_info = total(&sel.chosen.iter().map(|&i| infos[i].clone()).collect::<Vec<_>>(), p);
    let (chosen_se, chosen_corr) = plan.predict(&chosen_info);
    let base_infos = design::evaluate(&plan, &plan.baseline, &opts, &|| {}).map_err(|e| design_error(&src, e))?;
    let (base_se, base_corr) =
        if plan.baseline.is_empty() { (vec![None; p], None) } else { plan.predict(&total(&base_infos, p)) };
    let names: Vec<&str> = plan.free.iter().map(|q| q.name()).collect();

    // design.csv
    let mut csv = String::from("step,candidate,kind,frequency,duty,phase,stim_frequency,log_det,info_gain");
    for q in &names {
        write!(csv, ",{q}_se")?;
    }
    csv.push('\n');
    let mut prev = f64::NAN;
    for (k, s) in chosen_steps.iter().enumerate() {
        let c = &cands[s.candidate];
        let gain = if k == 0 || s.score.rank < p { f64::NAN } else { s.log_det - prev };
        write!(
            csv,
            "{},{},{},{},{},{},{},{},{}",
            k + 1,
            s.candidate,
            c.kind.name(),
            num(c.frequency),
            num(c.duty),
            num(c.phase),
            num(c.stim_frequency),
            num(s.log_det),
            num(gain)
        )?;
        for se in &s.se {
            write!(csv, ",{}", opt(*se))?;
        }
        csv.push('\n');
        prev = s.log_det;
    }
    fs::write(stage.path("design.csv"), csv).context("writing design.csv")?;

    // compare.csv
    let mut cmp = String::from("parameter,chosen_se,baseline_se\n");
    for (i, q) in names.iter().enumerate() {
        writeln!(cmp, "{q},{},{}", opt(chosen_se[i]), opt(base_se[i]))?;
    }
    fs::write(stage.path("compare.csv"), cmp).context("writing compare.csv")?;

    // correlations.csv
    let mut corr = format!("design,parameter,{}\n", names.join(","));
    for (which, m) in [("chosen", &chosen_corr), ("baseline", &base_corr)] {
        if let Some(m) = m {
            for (i, q) in names.iter().enumerate() {
                let row: Vec<String> = m[i].iter().map(|v| format!("{v}")).collect();
                writeln!(corr, "{which},{q},{}", row.join(","))?;
            }
        }
    }
    fs::write(stage.path("correlations.csv"), corr).context("writing correlations.csv")?;

    fs::write(
        stage.path("design.toml"),
        fit_skeleton(&plan, &sel.chosen.iter().map(|&i| cands[i]).collect::<Vec<_>>()),
    )
    .context("writing design.toml")?;
    plots(&stage, &plan, &cands, &sel.chosen, &chosen_steps, &chosen_se, &base_se)?;

    // --verify
    let mut verify_rows: Vec<VerifyRow> = Vec::new();
    let mut t_verify = 0.0;
    if let Some(r) = args.verify {
        let t2 = Instant::now();
        type Named<'a> = (&'a str, Vec<Candidate>, &'a Vec<Option<f64>>);
        let designs: Vec<Named> = {
            let mut d: Vec<Named> = vec![("chosen", sel.chosen.iter().map(|&i| cands[i]).collect(), &chosen_se)];
            if !plan.baseline.is_empty() {
                d.push(("baseline", plan.baseline.clone(), &base_se));
            }
            d
        };
        let pb = bar(global, (r * designs.len()) as u64, "replicate fits");
        let vo = VerifyOptions { replicates: r, seed: args.seed, spread: 0.2, max_iters: 4000 };
        for (name, d, se) in &designs {
            let rows = design::verify(&plan, name, d, se, &vo, &|| pb.inc(1)).map_err(|e| design_error(&src, e))?;
            verify_rows.extend(rows);
        }
        pb.finish_and_clear();
        let mut v = String::from("design,parameter,predicted_se,empirical_sd,coverage,sd_ratio,bias,replicates\n");
        for row in &verify_rows {
            let ratio = row.predicted_se.map(|s| row.empirical_sd / s);
            writeln!(
                v,
                "{},{},{},{},{},{},{},{}",
                row.design,
                row.parameter,
                opt(row.predicted_se),
                row.empirical_sd,
                row.coverage,
                opt(ratio),
                row.bias,
                row.replicates
            )?;
        }
        fs::write(stage.path("verify.csv"), v).context("writing verify.csv")?;
        t_verify = t2.elapsed().as_secs_f64();
    }
    stage.commit()?;
    if global.nested {
        return Ok(());
    }
    say!(
        "{n} candidates evaluated in {t_eval:.2} s ({} free parameters, {} threads); selection {t_select:.3} s, {} exchange(s)",
        p,
        rayon::current_num_threads(),
        sel.swaps
    )?;
    say!("chosen ({} criterion):", if plan.criterion == design::Criterion::D { "D" } else { "A" })?;
    for &i in &sel.chosen {
        say!("  {}", cands[i].label())?;
    }
    say!("{:<12} {:>12} {:>12} {:>12}", "parameter", "prior", "chosen_se", "baseline_se")?;
    for (i, q) in plan.free.iter().enumerate() {
        say!(
            "{:<12} {:>12.5} {:>12} {:>12}",
            q.name(),
            q.get(&plan.prior),
            chosen_se[i].map_or("-".into(), |v| format!("{v:.3e}")),
            base_se[i].map_or("-".into(), |v| format!("{v:.3e}"))
        )?;
    }
    if !verify_rows.is_empty() {
        say!("verify ({} replicates, {t_verify:.1} s):", args.verify.unwrap_or(0))?;
        for r in &verify_rows {
            let ratio = r.predicted_se.map_or("-".into(), |s| format!("{:.2}", r.empirical_sd / s));
            let warn = match r.predicted_se {
                Some(s) if !(0.6..=1.6).contains(&(r.empirical_sd / s)) => "  <- linear prediction fails",
                _ => "",
            };
            say!(
                "  {:<8} {:<10} predicted {:>10} empirical {:>10.3e} ratio {ratio:>5} coverage {:.2}{warn}",
                r.design,
                r.parameter,
                opt(r.predicted_se.map(|v| (v * 1e6).round() / 1e6)),
                r.empirical_sd,
                r.coverage
            )?;
        }
    }
    say!(
        "SEs are predicted at the prior values, for one parameter set across every frequency of the grid: only as \
         good as the prior (check with --verify); a lab that fits K and n per frequency should design at one frequency."
    )?;
    Ok(())
}

/// A FIT.toml skeleton for the chosen trials: the prior as starting values, the free
/// parameters, one `[[trial]]` per chosen condition with a placeholder data path.
fn fit_skeleton(plan: &DesignPlan, chosen: &[Candidate]) -> String {
    let m = &plan.prior.muscle;
    let a = &plan.prior.activation;
    let mut s = String::new();
    let _ = writeln!(s, "# FIT.toml skeleton from hillfit design: record these trials, put each file's path");
    let _ = writeln!(s, "# in `data`, then run `hillfit fit` on this file. Starting values: the design's prior.");
    let _ = writeln!(
        s,
        "[muscle]\nname = {:?}\np0 = {}\nl0 = {}\nvmax = {}\ng = {}\ns_l = {}\ns_h = {}\nx0 = {}\n",
        m.name, m.p0, m.l0, m.vmax, m.g, m.s_l, m.s_h, m.x0
    );
    let _ = writeln!(
        s,
        "[activation]\nmodel = \"twitch\"\ntau1 = {}\ntau2 = {}\nk = {}\nn = {}\n",
        a.tau1, a.tau2, a.k, a.n
    );
    let free: Vec<String> = plan.free.iter().map(|q| format!("{:?}", q.name())).collect();
    let _ = writeln!(s, "[fit]\nfree = [{}]\nloss = \"sse\"\nmode = \"joint\"\nstarts = 4\n", free.join(", "));
    for (i, c) in chosen.iter().enumerate() {
        let what = match c.kind {
            Kind::WorkLoop => format!(
                "work loop: frequency {} Hz, duty {}, phase {} %, stimulus {} Hz, amplitude {} L0, {} cycle(s)",
                c.frequency, c.duty, c.phase, c.stim_frequency, plan.protocol.amplitude_pp, plan.protocol.cycles
            ),
            Kind::Twitch => "isometric twitch: one pulse".to_owned(),
            Kind::Tetanus => format!("isometric tetanus: {} s at {} Hz", plan.tetanus_duration, c.stim_frequency),
        };
        let _ = writeln!(
            s,
            "# {what}\n[[trial]]\ndata = \"trial{}_{}.csv\"\nfrequency = {}\ngroup = \"design\"\nname = \"trial{}_{}\"\n",
            i + 1,
            c.kind.name(),
            c.frequency,
            i + 1,
            c.kind.name()
        );
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn plots(
    stage: &Staging,
    plan: &DesignPlan,
    cands: &[Candidate],
    chosen: &[usize],
    chosen_steps: &[design::Step],
    chosen_se: &[Option<f64>],
    base_se: &[Option<f64>],
) -> Result<()> {
    let rel = |se: &[Option<f64>]| -> Vec<(f64, f64)> {
        se.iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|v| ((i + 1) as f64, 100.0 * v / plan.free[i].get(&plan.prior))))
            .collect()
    };
    let names: Vec<&str> = plan.free.iter().map(|q| q.name()).collect();
    plot::write(
        &stage.path("se"),
        &Chart {
            title: format!("Predicted SE per parameter ({})", names.join(", ")),
            x_label: format!(
                "Parameter ({})",
                names.iter().enumerate().map(|(i, n)| format!("{} = {n}", i + 1)).collect::<Vec<_>>().join(", ")
            ),
            y_label: "SE (% of prior)".into(),
            series: vec![
                Series { name: "chosen".into(), points: rel(chosen_se), style: Style::Points, color: plot::PALETTE[0] },
                Series { name: "baseline".into(), points: rel(base_se), style: Style::Points, color: plot::PALETTE[1] },
            ],
        },
    )?;
    let mut traces = Vec::new();
    for (k, &i) in chosen.iter().enumerate() {
        if let Some((t, f)) = plan.force(&cands[i]) {
            traces.push(Series {
                name: cands[i].label(),
                points: t.into_iter().zip(f).collect(),
                style: Style::Line,
                color: plot::PALETTE[k % (plot::PALETTE.len() - 1)],
            });
        }
    }
    plot::write(
        &stage.path("traces"),
        &Chart {
            title: "Force of the chosen trials at the prior".into(),
            x_label: "Time (s)".into(),
            y_label: "Force (P0)".into(),
            series: traces,
        },
    )?;
    plot::write(
        &stage.path("information"),
        &Chart {
            title: "Information after each added trial".into(),
            x_label: "Trials".into(),
            y_label: "log det I (log-parameter space)".into(),
            series: vec![Series {
                name: "chosen, in order of choice".into(),
                points: chosen_steps
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.log_det.is_finite())
                    .map(|(k, s)| ((k + 1) as f64, s.log_det))
                    .collect(),
                style: Style::Line,
                color: plot::PALETTE[0],
            }],
        },
    )?;
    Ok(())
}

/// `[fit] profile` outputs of `hillfit fit`: `profile.csv` (the profile-likelihood 95 %
/// interval beside the Gauss–Newton ±1.96 SE interval, per group and parameter), and a
/// plot of SSE along each profiled parameter (`profile_<group>_<parameter>`); `[fit]
/// polish` records go to `polish.csv`. Nothing is written when neither is asked for.
pub fn write_refinements(dir: &std::path::Path, outputs: &[hillfit_inverse::plan::GroupOut]) -> Result<()> {
    let mut prof =
        String::from("group,parameter,value,gn_se,gn_lower,gn_upper,profile_lower,profile_upper,threshold,rule\n");
    let mut pol = String::from("group,start_cost,cost,iterations,solves,converged,nelder_mead_evaluations\n");
    let (mut any_prof, mut any_pol) = (false, false);
    for o in outputs {
        if let Some(p) = &o.refinement.polish {
            any_pol = true;
            writeln!(
                pol,
                "{},{},{},{},{},{},{}",
                o.group, p.start_cost, p.cost, p.iterations, p.solves, p.converged, o.evaluations
            )?;
        }
        for pr in &o.refinement.profile {
            any_prof = true;
            let v = o.values.get(&pr.parameter).copied().unwrap_or(f64::NAN);
            let se = o.se.get(&pr.parameter).copied().flatten();
            writeln!(
                prof,
                "{},{},{v},{},{},{},{},{},{},{}",
                o.group,
                pr.parameter,
                opt(se),
                opt(se.map(|s| v - 1.96 * s)),
                opt(se.map(|s| v + 1.96 * s)),
                opt(pr.lower),
                opt(pr.upper),
                pr.threshold,
                pr.rule
            )?;
            let finite: Vec<(f64, f64)> = pr.points.iter().copied().filter(|p| p.1.is_finite()).collect();
            let (lo, hi) = finite.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
            let mut series = vec![
                Series { name: "profile SSE".into(), points: finite, style: Style::Line, color: plot::PALETTE[0] },
                Series {
                    name: "95 % threshold".into(),
                    points: vec![(lo, pr.threshold), (hi, pr.threshold)],
                    style: Style::Line,
                    color: plot::PALETTE[1],
                },
            ];
            if let Some(s) = se {
                let y = pr.threshold;
                series.push(Series {
                    name: "Gauss–Newton ±1.96 SE".into(),
                    points: vec![(v - 1.96 * s, y), (v + 1.96 * s, y)],
                    style: Style::Points,
                    color: plot::PALETTE[2],
                });
            }
            plot::write(
                &dir.join(format!("profile_{}_{}", o.group, pr.parameter)),
                &Chart {
                    title: format!("Profile of {} (group {})", pr.parameter, o.group),
                    x_label: pr.parameter.clone(),
                    y_label: "SSE, others re-optimised (P0²)".into(),
                    series,
                },
            )?;
        }
    }
    if any_prof {
        fs::write(dir.join("profile.csv"), prof).context("writing profile.csv")?;
    }
    if any_pol {
        fs::write(dir.join("polish.csv"), pol).context("writing polish.csv")?;
    }
    Ok(())
}
