//! `hillfit design` and `hillfit fit` refinement figures: predicted SEs, the chosen
//! trials' force, information per added trial, and profile likelihoods.

use std::path::Path;

use hillfit_inverse::design::{Candidate, DesignPlan, Step};
use hillfit_inverse::plan::GroupOut;

use hillfit_plot::{Bars, Chart, PALETTE, Result, Series, Style, bars, write};

/// `se` (predicted SE per parameter, % of the prior, chosen against baseline), `traces`
/// (force of the chosen trials at the prior) and `information` (log det after each
/// added trial) in `dir`.
pub fn design(
    dir: &Path,
    plan: &DesignPlan,
    chosen: &[Candidate],
    steps: &[Step],
    (chosen_se, base_se): (&[Option<f64>], &[Option<f64>]),
) -> Result<()> {
    let rel = |se: &[Option<f64>]| -> Vec<Option<f64>> {
        se.iter().enumerate().map(|(i, s)| s.map(|v| 100.0 * v / plan.free[i].get(&plan.prior))).collect()
    };
    let names: Vec<String> = plan.free.iter().map(|q| q.name().to_owned()).collect();
    let mut groups = vec![("chosen design".to_owned(), PALETTE[0], rel(chosen_se))];
    if base_se.iter().any(Option::is_some) {
        groups.push(("baseline".to_owned(), PALETTE[1], rel(base_se)));
    }
    bars(
        &dir.join("se"),
        &Bars {
            title: "Predicted SE per parameter".into(),
            x_label: "Parameter".into(),
            y_label: "SE (% of the prior value)".into(),
            categories: names,
            groups,
        },
    )?;
    let mut traces = Vec::new();
    for (k, c) in chosen.iter().enumerate() {
        if let Some((t, f)) = plan.force(c) {
            traces.push(Series {
                name: c.label(),
                points: t.into_iter().zip(f).collect(),
                style: Style::Line,
                color: PALETTE[k % (PALETTE.len() - 1)],
            });
        }
    }
    write(
        &dir.join("traces"),
        &Chart {
            title: "Force of the chosen trials at the prior".into(),
            x_label: "Time (s)".into(),
            y_label: "Force (P0)".into(),
            series: traces,
        },
    )?;
    let info: Vec<(f64, f64)> = steps
        .iter()
        .enumerate()
        .filter(|(_, s)| s.log_det.is_finite())
        .map(|(k, s)| ((k + 1) as f64, s.log_det))
        .collect();
    write(
        &dir.join("information"),
        &Chart {
            title: "Information after each added trial".into(),
            x_label: "Trials".into(),
            y_label: "log det I (log-parameter space)".into(),
            series: vec![Series {
                name: "chosen, in order of choice".into(),
                points: info,
                style: Style::Line,
                color: PALETTE[0],
            }],
        },
    )
}

/// `fit` with `[fit] profile`: SSE along each profiled parameter with its 95 % threshold
/// and the Gauss–Newton ±1.96 SE interval, as `dir/profile_<group>_<parameter>`.
pub fn profiles(dir: &Path, outputs: &[GroupOut]) -> Result<()> {
    for o in outputs {
        for pr in &o.refinement.profile {
            let v = o.values.get_named(&pr.parameter).copied().unwrap_or(f64::NAN);
            let se = o.se.get_named(&pr.parameter).copied().flatten();
            let finite: Vec<(f64, f64)> = pr.points.iter().copied().filter(|p| p.1.is_finite()).collect();
            let (lo, hi) = finite.iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
            let mut series = vec![
                Series { name: "profile SSE".into(), points: finite, style: Style::Line, color: PALETTE[0] },
                Series {
                    name: "95 % threshold".into(),
                    points: vec![(lo, pr.threshold), (hi, pr.threshold)],
                    style: Style::Line,
                    color: PALETTE[1],
                },
            ];
            if let Some(s) = se {
                series.push(Series {
                    name: "Gauss–Newton ±1.96 SE".into(),
                    points: vec![(v - 1.96 * s, pr.threshold), (v + 1.96 * s, pr.threshold)],
                    style: Style::Points,
                    color: PALETTE[2],
                });
            }
            write(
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
    Ok(())
}
