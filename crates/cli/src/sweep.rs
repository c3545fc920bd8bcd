//! `hillfit sweep SWEEP.toml` and `hillfit merge`: power and efficiency over a grid of
//! frequency × duty × phase, in parallel, streamed to `sweep.csv` in grid order.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::{BufRead, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use hillfit_model::params::{Activation, Config, Energetics, Muscle, OutputOptions, Protocol, SolverOptions};
use hillfit_model::{Summary, simulate_summary};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Deserialize;

use crate::{Global, bad_input};
use hillfit_data::outdir::Staging;
use hillfit_plot::{self as plot, Chart, Series, Style};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The sweep file: a base config plus a `[sweep]` table.
    config: PathBuf,
    /// Run share I of N (0-based), e.g. `--shard 3/8`; `hillfit merge` joins the shares.
    #[arg(long)]
    shard: Option<String>,
    /// Refuse grids with more conditions than this (frequency × duty × phase).
    #[arg(long, default_value_t = MAX_CONDITIONS)]
    max_conditions: u64,
}

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folders of `hillfit sweep --shard I/N`, any order.
    shards: Vec<PathBuf>,
}

/// Default limit on the conditions of one sweep (`--max-conditions` raises it): at
/// ~0.2 ms per condition and core, 10⁸ conditions take days.
pub const MAX_CONDITIONS: u64 = 100_000_000;

/// A list of values, or `{ from, to, steps }` (`steps` values, both ends included). A
/// range is never expanded: its values are computed when needed, so a long axis costs
/// no memory.
#[derive(Debug, Clone)]
pub enum Axis {
    List(Vec<f64>),
    Range { from: f64, to: f64, steps: u64 },
}

impl<'de> Deserialize<'de> for Axis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Axis;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of numbers or a table { from = …, to = …, steps = … }")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Axis, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Axis::List(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Axis, A::Error> {
                use serde::de::Error;
                let (mut from, mut to, mut steps) = (None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "from" => from = Some(map.next_value::<f64>()?),
                        "to" => to = Some(map.next_value::<f64>()?),
                        "steps" => {
                            let n = map.next_value::<i64>().map_err(|_| {
                                A::Error::custom(
                                    "steps must be a whole number >= 1 (the count of values, both ends included)",
                                )
                            })?;
                            if n < 1 {
                                return Err(A::Error::custom(format!("steps = {n}: must be a whole number >= 1")));
                            }
                            steps = Some(n as u64);
                        }
                        other => {
                            return Err(A::Error::custom(format!(
                                "unknown key {other:?} in a range (expected from, to, steps)"
                            )));
                        }
                    }
                }
                match (from, to, steps) {
                    (Some(from), Some(to), Some(steps)) => Ok(Axis::Range { from, to, steps }),
                    _ => Err(A::Error::custom("a range needs from, to and steps")),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Axis {
    /// Number of values.
    pub fn len(&self) -> u64 {
        match self {
            Axis::List(v) => v.len() as u64,
            Axis::Range { steps, .. } => *steps,
        }
    }

    /// Value `i` (`i < len`).
    pub fn get(&self, i: u64) -> f64 {
        match self {
            Axis::List(v) => v[i as usize],
            Axis::Range { from, steps: 1, .. } => *from,
            Axis::Range { from, to, steps } => from + (to - from) * i as f64 / (*steps - 1) as f64,
        }
    }

    /// Check the axis: at least one value, all finite, a range with `from == to` or at
    /// least two steps, and no value twice (in a list).
    pub fn check(&self, key: &str) -> Result<()> {
        let bad = |msg: String| Err(bad_input(format!("sweep.{key}: {msg}")));
        match self {
            Axis::List(v) => {
                if v.is_empty() {
                    return bad("needs at least one value".into());
                }
                if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                    return bad(format!("{x} is not a finite number"));
                }
                let mut sorted = v.clone();
                sorted.sort_by(f64::total_cmp);
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    return bad(format!("{} appears twice", w[0]));
                }
            }
            Axis::Range { from, to, steps } => {
                if !(from.is_finite() && to.is_finite()) {
                    return bad(format!("from = {from}, to = {to} must be finite"));
                }
                if *steps == 1 && from != to {
                    return bad(format!(
                        "steps = 1 with from = {from} != to = {to}: give steps >= 2, or from = to for one value"
                    ));
                }
                if *steps >= 2 && from == to {
                    return bad(format!("from = to = {from} with steps = {steps} repeats one value"));
                }
            }
        }
        Ok(())
    }

    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }

    fn min(&self) -> f64 {
        self.values().fold(f64::INFINITY, f64::min)
    }

    fn max(&self) -> f64 {
        self.values().fold(f64::NEG_INFINITY, f64::max)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    pub frequency: Axis,
    pub duty: Axis,
    pub phase: Axis,
    /// Activation per frequency (L&W fit K, n per frequency): `[sweep.activation."1.25"]`.
    #[serde(default)]
    pub activation: BTreeMap<String, BTreeMap<String, f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    #[serde(default)]
    pub muscle: Muscle,
    #[serde(default)]
    pub activation: Activation,
    #[serde(default)]
    pub protocol: Protocol,
    #[serde(default)]
    pub energetics: Energetics,
    #[serde(default)]
    pub solver: SolverOptions,
    #[serde(default)]
    pub output: OutputOptions,
    pub sweep: SweepTable,
}

/// A whole grid: its axes, the base config and the per-frequency activation overrides.
/// Conditions are made on demand, so the grid's size costs no memory.
pub struct Grid {
    pub freqs: Axis,
    pub duties: Axis,
    pub phases: Axis,
    base: Config,
    /// `(frequency, overrides)` from `[sweep.activation."F"]`.
    overrides: Vec<(f64, BTreeMap<String, f64>)>,
}

/// Whether a `[sweep.activation."F"]` key names frequency `f` (numerically, so `"5"`
/// and `"5.0"` are the same frequency).
fn same_frequency(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

impl Grid {
    pub fn len(&self) -> u64 {
        self.freqs.len() * self.duties.len() * self.phases.len()
    }

    /// `(frequency index, duty index, phase index)` of condition `i` (frequency-major).
    pub fn index(&self, i: u64) -> (u64, u64, u64) {
        let (nd, np) = (self.duties.len(), self.phases.len());
        (i / (nd * np), (i / np) % nd, i % np)
    }

    /// The base config at frequency `f`, with its activation overrides.
    fn at_frequency(&self, f: f64) -> Result<Config> {
        let mut c = self.base.clone();
        c.protocol.frequency = f;
        if let Some((_, over)) = self.overrides.iter().find(|(g, _)| same_frequency(*g, f)) {
            for (k, v) in over {
                set_activation(&mut c.activation, k, *v)?;
            }
        }
        Ok(c)
    }

    /// The config of condition `i`.
    pub fn config(&self, i: u64) -> Result<Config> {
        let (f, d, p) = self.index(i);
        let mut c = self.at_frequency(self.freqs.get(f))?;
        c.protocol.duty = self.duties.get(d);
        c.protocol.phase = self.phases.get(p);
        Ok(c)
    }

    /// Check every condition's config against the config ranges without visiting every
    /// condition: the ranges of duty and phase do not depend on each other, and the one
    /// coupled limit (pulses per run) is largest at the longest duty and the lowest
    /// frequency, so each axis is checked with the other axes at their extremes.
    fn validate(&self, path: &Path) -> Result<()> {
        let (f_min, d_max, p0) = (self.freqs.min(), self.duties.max(), self.phases.get(0));
        let check = |f: f64, d: f64, p: f64| -> Result<()> {
            let mut c = self.at_frequency(f)?;
            c.protocol.duty = d;
            c.protocol.phase = p;
            c.validate().map_err(|e| bad_input(format!("{}: frequency {f}, duty {d}, phase {p}: {e}", path.display())))
        };
        for f in self.freqs.values() {
            check(f, d_max, p0)?;
        }
        for d in self.duties.values() {
            check(f_min, d, p0)?;
        }
        for p in self.phases.values() {
            check(f_min, d_max, p)?;
        }
        Ok(())
    }
}

fn set_activation(a: &mut Activation, key: &str, v: f64) -> Result<()> {
    match key {
        "tau1" => a.tau1 = v,
        "tau2" => a.tau2 = v,
        "k" => a.k = v,
        "n" => a.n = v,
        "delay" => a.delay = v,
        "gate_width" => a.gate_width = v,
        other => return Err(bad_input(format!("sweep.activation: unknown key {other:?}"))),
    }
    Ok(())
}

/// Read and check a sweep file: axes, the grid's size against `max_conditions` (before
/// anything is allocated or run), and every grid value against the config ranges.
pub fn load(path: &Path, max_conditions: u64) -> Result<Grid> {
    let text = crate::input::read_text(path)?;
    let f: SweepFile =
        toml::from_str(&text).map_err(|e| bad_input(format!("{}: {}", path.display(), e.to_string().trim())))?;
    let at = |e: anyhow::Error| bad_input(format!("{}: {e:#}", path.display()));
    f.sweep.frequency.check("frequency").map_err(at)?;
    f.sweep.duty.check("duty").map_err(at)?;
    f.sweep.phase.check("phase").map_err(at)?;
    let count = f.sweep.frequency.len() as u128 * f.sweep.duty.len() as u128 * f.sweep.phase.len() as u128;
    if count > max_conditions as u128 {
        return Err(bad_input(format!(
            "{}: the grid has {count} conditions ({} frequencies × {} duties × {} phases), more than the limit of \
             {max_conditions}; raise it with --max-conditions if you mean it",
            path.display(),
            f.sweep.frequency.len(),
            f.sweep.duty.len(),
            f.sweep.phase.len()
        )));
    }
    let mut overrides = Vec::new();
    for (key, over) in &f.sweep.activation {
        let fr: f64 = key.trim().parse().map_err(|_| {
            bad_input(format!("{}: sweep.activation.{key:?}: the key must be a frequency in Hz", path.display()))
        })?;
        if !f.sweep.frequency.values().any(|x| same_frequency(x, fr)) {
            return Err(bad_input(format!("{}: sweep.activation.{key:?} names no swept frequency", path.display())));
        }
        overrides.push((fr, over.clone()));
    }
    let base = Config {
        muscle: f.muscle,
        activation: f.activation,
        protocol: f.protocol,
        energetics: f.energetics,
        solver: f.solver,
        output: f.output,
        ..Default::default()
    };
    let g = Grid { freqs: f.sweep.frequency, duties: f.sweep.duty, phases: f.sweep.phase, base, overrides };
    g.validate(path)?;
    Ok(g)
}

pub const HEADER: &str = "frequency,duty,phase,work,heat,energy,efficiency,power,peak_force,n_pulses";

fn row(out: &mut String, g: &Grid, i: u64, s: &Summary) {
    let (f, d, p) = g.index(i);
    let eff = s.efficiency.map_or(String::new(), |e| e.to_string());
    let _ = writeln!(
        out,
        "{},{},{},{},{},{},{},{},{},{}",
        g.freqs.get(f),
        g.duties.get(d),
        g.phases.get(p),
        s.work,
        s.heat,
        s.energy,
        eff,
        s.power,
        s.peak_force,
        s.n_pulses
    );
}

/// Parse `I/N`.
fn shard(spec: &str) -> Result<(u64, u64)> {
    let bad = || bad_input(format!("--shard {spec:?}: expected I/N with 0 <= I < N"));
    let (i, n) = spec.split_once('/').ok_or_else(bad)?;
    let (i, n): (u64, u64) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Conditions `[start, end)` of shard `i` of `n`: contiguous blocks in grid order, so
/// concatenating the shards in order is the unsharded file.
fn shard_range(len: u64, i: u64, n: u64) -> (u64, u64) {
    let at = |k: u64| (len as u128 * k as u128 / n as u128) as u64;
    (at(i), at(i + 1))
}

/// Run conditions `[start, end)` in parallel, streaming rows in grid order to `w`, in
/// chunks so memory stays bounded whatever the grid size. A condition that fails or
/// gives a non-finite value stops the run with a message naming it.
pub fn run_range(g: &Grid, start: u64, end: u64, w: &mut impl Write, pb: &ProgressBar) -> Result<()> {
    const CHUNK: u64 = 4096;
    let mut at = start;
    while at < end {
        let stop = (at + CHUNK).min(end);
        let results: Vec<Result<(u64, Summary)>> = (at..stop)
            .into_par_iter()
            .map(|i| {
                let c = g.config(i)?;
                let name = || {
                    format!("frequency {}, duty {}, phase {}", c.protocol.frequency, c.protocol.duty, c.protocol.phase)
                };
                let s = simulate_summary(&c)
                    .map_err(|e| bad_input(format!("{}: the model could not be solved: {e}", name())))?;
                crate::input::finite(
                    &name(),
                    &[("work", s.work), ("heat", s.heat), ("power", s.power), ("peak_force", s.peak_force)],
                )?;
                pb.inc(1);
                Ok((i, s))
            })
            .collect();
        let mut text = String::new();
        for r in results {
            let (i, s) = r?;
            row(&mut text, g, i, &s);
        }
        w.write_all(text.as_bytes()).context("writing sweep.csv")?;
        at = stop;
    }
    Ok(())
}

/// One parsed row of `sweep.csv`.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub frequency: f64,
    pub duty: f64,
    pub phase: f64,
    pub efficiency: Option<f64>,
    pub power: f64,
}

/// Read `sweep.csv` rows (bad rows are bad input naming the line).
pub fn read_points(path: &Path, mut each: impl FnMut(Point) -> Result<()>) -> Result<()> {
    let f = fs::File::open(path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    for (n, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            if line != HEADER {
                return Err(bad_input(format!("{}, line 1: not a sweep.csv header", path.display())));
            }
            continue;
        }
        let c: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64> {
            c.get(i)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad_input(format!("{}, line {}: bad value in column {}", path.display(), n + 1, i + 1)))
        };
        if c.len() != 10 {
            return Err(bad_input(format!("{}, line {}: expected 10 columns", path.display(), n + 1)));
        }
        each(Point {
            frequency: num(0)?,
            duty: num(1)?,
            phase: num(2)?,
            efficiency: if c[6].is_empty() { None } else { Some(num(6)?) },
            power: num(7)?,
        })?;
    }
    Ok(())
}

/// Per (frequency, duty): the phase of maximum power and of maximum efficiency.
#[derive(Clone, Copy, Debug, Default)]
pub struct Optimum {
    pub best_power: Option<(f64, f64, Option<f64>)>,
    pub best_eff: Option<(f64, f64, f64)>,
}

impl Optimum {
    fn add(&mut self, p: &Point) {
        if self.best_power.is_none_or(|(_, pw, _)| p.power > pw) {
            self.best_power = Some((p.phase, p.power, p.efficiency));
        }
        if let Some(eff) = p.efficiency
            && self.best_eff.is_none_or(|(_, e, _)| eff > e)
        {
            self.best_eff = Some((p.phase, eff, p.power));
        }
    }
}

/// The optimum of one (frequency, duty) over its phases.
#[derive(Clone, Copy, Debug)]
pub struct Block {
    pub frequency: f64,
    pub duty: f64,
    pub optimum: Optimum,
}

pub const OPTIMA_HEADER: &str = "frequency,duty,phase_max_power,max_power,efficiency_at_max_power,phase_max_efficiency,max_efficiency,power_at_max_efficiency";

fn optima_row(out: &mut impl Write, b: &Block) -> std::io::Result<()> {
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    let m = &b.optimum;
    let (pp, pw, pe) = m.best_power.map_or((None, None, None), |(a, b, c)| (Some(a), Some(b), c));
    let (ep, ee, epw) = m.best_eff.map_or((None, None, None), |(a, b, c)| (Some(a), Some(b), Some(c)));
    writeln!(out, "{},{},{},{},{},{},{},{}", b.frequency, b.duty, opt(pp), opt(pw), opt(pe), opt(ep), opt(ee), opt(epw))
}

/// Heat maps and Fig. 7-style curves from the rows of a sweep.
pub fn plots(stage: &Staging, points: &[Point], blocks: &[Block], freqs: &[f64]) -> Result<()> {
    for &f in freqs {
        let pts: Vec<&Point> = points.iter().filter(|p| p.frequency == f).collect();
        for (what, unit, get) in [
            ("power", "P0·L0/s", (|p: &Point| Some(p.power)) as fn(&Point) -> Option<f64>),
            ("efficiency", "", |p: &Point| p.efficiency),
        ] {
            let cells: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|p| (p.phase, p.duty, get(p))).collect();
            plot::heatmap(
                &stage.path(&format!("heatmap_{what}_{f}Hz")),
                &format!("{what} at {f} Hz{}", if unit.is_empty() { String::new() } else { format!(" ({unit})") }),
                "Phase (% of cycle)",
                "Duty (fraction of cycle)",
                &cells,
            )?;
        }
    }
    // Fig. 7: at each duty, the best phase; one line per frequency.
    let mut power = Vec::new();
    let mut eff = Vec::new();
    for (k, &f) in freqs.iter().enumerate() {
        let mut by_duty: Vec<(f64, Optimum)> =
            blocks.iter().filter(|b| b.frequency == f).map(|b| (b.duty, b.optimum)).collect();
        by_duty.sort_by(|a, b| a.0.total_cmp(&b.0));
        let color = plot::PALETTE[k % (plot::PALETTE.len() - 1)];
        power.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_power.map(|(_, p, _)| (*d, p))).collect(),
            style: Style::Line,
            color,
        });
        eff.push(Series {
            name: format!("{f} Hz"),
            points: by_duty.iter().filter_map(|(d, m)| m.best_eff.map(|(_, e, _)| (*d, e))).collect(),
            style: Style::Line,
            color,
        });
    }
    plot::write(
        &stage.path("fig7_power"),
        &Chart {
            title: "Maximum power against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Power (P0·L0/s)".into(),
            series: power,
        },
    )?;
    plot::write(
        &stage.path("fig7_efficiency"),
        &Chart {
            title: "Maximum efficiency against duty (best phase)".into(),
            x_label: "Duty (fraction of cycle)".into(),
            y_label: "Efficiency (W/E)".into(),
            series: eff,
        },
    )
    .map_err(Into::into)
}

fn progress(global: &Global, len: u64) -> ProgressBar {
    if global.quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} conditions [{elapsed} < {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// Grids this large keep their CSVs only: no plots, and nothing held in memory.
const PLOT_LIMIT: usize = 200_000;

/// Write optima and plots from a finished `sweep.csv` in `stage`. Rows come in grid
/// order (phase fastest), so each (frequency, duty) is one run of rows: its optimum is
/// written as soon as the run ends, and memory stays bounded for any grid.
fn finish(stage: &Staging) -> Result<(u64, Vec<Block>, Vec<f64>)> {
    let mut points = Vec::new();
    let mut blocks: Vec<Block> = Vec::new();
    let mut freqs: Vec<f64> = Vec::new();
    let mut rows = 0u64;
    let mut w = BufWriter::new(fs::File::create(stage.path("optima.csv")).context("creating optima.csv")?);
    writeln!(w, "{OPTIMA_HEADER}").context("writing optima.csv")?;
    let mut current: Option<Block> = None;
    let mut first = Vec::new();
    read_points(&stage.path("sweep.csv"), |p| {
        rows += 1;
        match &mut current {
            Some(b) if b.frequency == p.frequency && b.duty == p.duty => b.optimum.add(&p),
            _ => {
                if let Some(b) = current.take() {
                    optima_row(&mut w, &b).context("writing optima.csv")?;
                    keep(&mut blocks, &mut first, b);
                }
                let mut b = Block { frequency: p.frequency, duty: p.duty, optimum: Optimum::default() };
                b.optimum.add(&p);
                current = Some(b);
            }
        }
        if freqs.len() < PLOT_LIMIT && !freqs.contains(&p.frequency) {
            freqs.push(p.frequency);
        }
        if points.len() < PLOT_LIMIT {
            points.push(p);
        }
        Ok(())
    })?;
    if let Some(b) = current.take() {
        optima_row(&mut w, &b).context("writing optima.csv")?;
        keep(&mut blocks, &mut first, b);
    }
    w.flush().context("writing optima.csv")?;
    if rows < PLOT_LIMIT as u64 {
        plots(stage, &points, &blocks, &freqs)?;
    }
    Ok((rows, if rows < PLOT_LIMIT as u64 { blocks } else { first }, freqs))
}

/// Keep a block's optimum for the plots (small grids) and the terminal summary (the
/// first few of any grid).
fn keep(blocks: &mut Vec<Block>, first: &mut Vec<Block>, b: Block) {
    if first.len() < 12 {
        first.push(b);
    }
    if blocks.len() < PLOT_LIMIT {
        blocks.push(b);
    }
}

impl Args {
    /// The arguments of `hillfit sweep CONFIG` (unsharded).
    pub fn for_config(config: PathBuf) -> Self {
        Self { config, shard: None, max_conditions: MAX_CONDITIONS }
    }
}

pub fn run(args: &Args, global: &Global) -> Result<()> {
    let g = load(&args.config, args.max_conditions)?;
    let (start, end) = match &args.shard {
        Some(s) => {
            let (i, n) = shard(s)?;
            shard_range(g.len(), i, n)
        }
        None => (0, g.len()),
    };
    let stage = Staging::new(&global.out_dir("sweep"), global.force, std::slice::from_ref(&args.config))?;
    let pb = progress(global, end - start);
    {
        let mut w = BufWriter::new(fs::File::create(stage.path("sweep.csv")).context("creating sweep.csv")?);
        writeln!(w, "{HEADER}").context("writing sweep.csv")?;
        run_range(&g, start, end, &mut w, &pb)?;
        w.flush().context("writing sweep.csv")?;
    }
    pb.finish_and_clear();
    if let Some(s) = &args.shard {
        fs::write(stage.path("shard.txt"), format!("{s}\n{start}\n{end}\n{}\n", g.len()))
            .context("writing shard.txt")?;
    }
    let (n, blocks, _) = finish(&stage)?;
    let dir = stage.commit()?;
    if global.nested {
        return Ok(());
    }
    say!(
        "{n} condition(s) of {} ({} frequencies × {} duties × {} phases)",
        g.len(),
        g.freqs.len(),
        g.duties.len(),
        g.phases.len()
    )?;
    for b in blocks.iter().take(12) {
        let (f, d, m) = (b.frequency, b.duty, &b.optimum);
        if let (Some((pp, pw, _)), Some((ep, ee, _))) = (m.best_power, m.best_eff) {
            say!("  {f} Hz, duty {d}: max power {pw:.5} at phase {pp}; max efficiency {ee:.4} at phase {ep}")?;
        }
    }
    say!("wrote {}/sweep.csv, optima.csv and plots", dir.display())?;
    Ok(())
}

pub fn merge(args: &MergeArgs, global: &Global) -> Result<()> {
    if args.shards.is_empty() {
        return Err(bad_input("merge: name the shard folders"));
    }
    // Order shards by their index; all must come from the same N and cover the grid.
    let mut parts: Vec<(u64, PathBuf)> = Vec::new();
    let mut total = None;
    let mut count = None;
    for dir in &args.shards {
        let meta = crate::input::read_text(&dir.join("shard.txt"))
            .map_err(|e| bad_input(format!("{}: not a shard folder ({e:#})", dir.display())))?;
        let l: Vec<&str> = meta.lines().collect();
        let bad = || bad_input(format!("{}/shard.txt: malformed", dir.display()));
        let (i, n) = shard(l.first().ok_or_else(bad)?)?;
        let len: u64 = l.get(3).and_then(|v| v.parse().ok()).ok_or_else(bad)?;
        if *count.get_or_insert(n) != n || *total.get_or_insert(len) != len {
            return Err(bad_input(format!("{}: from a different sweep or shard count", dir.display())));
        }
        parts.push((i, dir.clone()));
    }
    parts.sort();
    let n = count.unwrap_or(0);
    if parts.len() as u64 != n || parts.iter().enumerate().any(|(k, (i, _))| *i != k as u64) {
        return Err(bad_input(format!("merge: need each of the {n} shards exactly once")));
    }
    let stage = Staging::new(&global.out_dir("sweep"), global.force, &args.shards)?;
    {
        let mut w = BufWriter::new(fs::File::create(stage.path("sweep.csv")).context("creating sweep.csv")?);
        writeln!(w, "{HEADER}").context("writing sweep.csv")?;
        for (_, dir) in &parts {
            let path = dir.join("sweep.csv");
            let file = fs::File::open(&path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
            let mut r = std::io::BufReader::new(file);
            let mut head = String::new();
            r.by_ref().take(HEADER.len() as u64 + 2).read_line(&mut head).context("reading a shard")?;
            if head.trim_end_matches('\n') != HEADER {
                return Err(bad_input(format!("{}, line 1: not a sweep.csv header", path.display())));
            }
            std::io::copy(&mut r, &mut w).with_context(|| format!("copying {} into sweep.csv", path.display()))?;
        }
        w.flush().context("writing sweep.csv")?;
    }
    let (rows, _, _) = finish(&stage)?;
    if Some(rows) != total {
        return Err(bad_input(format!("merge: {rows} rows, the grid has {}", total.unwrap_or(0))));
    }
    let dir = stage.commit()?;
    say!("merged {n} shards: {rows} conditions into {}/sweep.csv", dir.display())?;
    Ok(())
}
