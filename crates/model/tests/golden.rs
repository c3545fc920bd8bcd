//! Golden outputs, held byte for byte: the `summary.json` of every bundled simulate
//! config (as `hillfit simulate` writes it) and the `sweep.csv` of
//! `configs/sweep_dogfish.toml` (as `hillfit sweep` writes it), under `fixtures/golden/`;
//! and the summaries with `[solver] method = "rodas5p"`, which no bundled config uses.
//!
//! A change that is meant to move these numbers regenerates them in the same commit and
//! says what moved:
//!
//! ```text
//! HILLFIT_BLESS=1 cargo test -p hillfit-model --test lib golden
//! ```
//!
//! On a mismatch the failure names the file, the first differing line and the largest
//! relative move of any number in it.

use std::fmt::Write as _;
use std::path::PathBuf;

use hillfit_model::{Config, simulate_summary};
use rayon::prelude::*;

use crate::bundled;

/// The bundled configs that `hillfit simulate` runs.
const SIMULATE: [&str; 7] =
    ["dogfish_0.71", "dogfish_1.25", "dogfish_5", "mouse_3", "fig2_twitch", "fig2_block", "calcium_train"];

fn golden_path(file: &str) -> PathBuf {
    PathBuf::from(format!("{}/../../fixtures/golden/{file}", env!("CARGO_MANIFEST_DIR")))
}

fn blessing() -> bool {
    std::env::var_os("HILLFIT_BLESS").is_some_and(|v| v == "1")
}

/// The largest relative difference between corresponding numbers of two texts of the
/// same shape (`None` when their tokens do not line up), with the pair.
fn largest_move(a: &str, b: &str) -> Option<(f64, String, String)> {
    let split = |s: &str| -> Vec<String> {
        s.split(|c: char| c.is_whitespace() || ",:{}[]\"".contains(c))
            .filter(|t| !t.is_empty())
            .map(str::to_owned)
            .collect()
    };
    let (ta, tb) = (split(a), split(b));
    if ta.len() != tb.len() {
        return None;
    }
    let mut worst = (0.0, String::new(), String::new());
    for (x, y) in ta.iter().zip(&tb) {
        match (x.parse::<f64>(), y.parse::<f64>()) {
            (Ok(u), Ok(v)) => {
                let r = if u == v { 0.0 } else { (u - v).abs() / u.abs().max(v.abs()) };
                if r > worst.0 {
                    worst = (r, x.clone(), y.clone());
                }
            }
            _ if x != y => return None,
            _ => {}
        }
    }
    Some(worst)
}

/// Compare `text` with the golden file (or rewrite it when blessing).
fn hold(file: &str, text: &str) {
    let path = golden_path(file);
    if blessing() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (HILLFIT_BLESS=1 writes the goldens)", path.display()));
    if want == text {
        return;
    }
    // The first differing line, or the first line one text has and the other lacks.
    let line = want
        .lines()
        .zip(text.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(want.lines().count().min(text.lines().count()));
    let moved = match largest_move(&want, text) {
        Some((r, a, b)) => format!("largest relative move {r:e} ({a} → {b})"),
        None => "the shapes differ".to_owned(),
    };
    panic!(
        "{file} differs from its golden, first at line {}:\n  golden: {}\n  now:    {}\n{moved}",
        line + 1,
        want.lines().nth(line).unwrap_or(""),
        text.lines().nth(line).unwrap_or("")
    );
}

#[test]
fn golden_summaries_of_the_bundled_configs() {
    for name in SIMULATE {
        let s = simulate_summary(&bundled(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        // As `hillfit simulate` writes summary.json.
        let json = serde_json::to_string_pretty(&s).unwrap() + "\n";
        hold(&format!("summary_{name}.json"), &json);
    }
}

/// The same configs with the second integrator (no bundled config selects it).
#[test]
fn golden_summaries_with_rodas5p() {
    for name in SIMULATE {
        let mut cfg = bundled(name);
        cfg.solver.method = hillfit_model::params::Method::Rodas5p;
        let s = simulate_summary(&cfg).unwrap_or_else(|e| panic!("{name}: {e}"));
        let json = serde_json::to_string_pretty(&s).unwrap() + "\n";
        hold(&format!("summary_{name}_rodas5p.json"), &json);
    }
}

/// An axis of a sweep file: a list, or `{ from, to, steps }` with both ends (the CLI's
/// `Axis::values`).
fn axis(v: &toml::Value) -> Vec<f64> {
    let num = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap();
    match v {
        toml::Value::Array(a) => a.iter().map(num).collect(),
        toml::Value::Table(t) => {
            let (from, to) = (num(&t["from"]), num(&t["to"]));
            match t["steps"].as_integer().unwrap() as usize {
                0 => vec![],
                1 => vec![from],
                n => (0..n).map(|i| from + (to - from) * i as f64 / (n - 1) as f64).collect(),
            }
        }
        other => panic!("not an axis: {other}"),
    }
}

/// The grid of a sweep file in the order `hillfit sweep` runs it (frequency-major),
/// each condition's config as the CLI's `load` builds it.
fn sweep_grid(file: &str) -> Vec<(f64, f64, f64, Config)> {
    let path = format!("{}/../../configs/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut table: toml::Table = text.parse().unwrap_or_else(|e| panic!("{path}: {e}"));
    let sweep = table.remove("sweep").expect("a [sweep] table");
    let base: Config = toml::Value::Table(table).try_into().unwrap_or_else(|e| panic!("{path}: {e}"));
    let (freqs, duties, phases) = (axis(&sweep["frequency"]), axis(&sweep["duty"]), axis(&sweep["phase"]));
    let overrides = sweep.get("activation").and_then(toml::Value::as_table);
    let mut grid = Vec::new();
    for &f in &freqs {
        let mut c = base.clone();
        c.protocol.frequency = f;
        if let Some(over) = overrides.and_then(|o| o.get(&format!("{f}"))).and_then(toml::Value::as_table) {
            for (k, v) in over {
                let v = v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap();
                let a = &mut c.activation;
                match k.as_str() {
                    "tau1" => a.tau1 = v,
                    "tau2" => a.tau2 = v,
                    "k" => a.k = v,
                    "n" => a.n = v,
                    "delay" => a.delay = v,
                    "gate_width" => a.gate_width = v,
                    other => panic!("{path}: sweep.activation: unknown key {other:?}"),
                }
            }
        }
        for &d in &duties {
            for &p in &phases {
                let mut t = c.clone();
                t.protocol.duty = d;
                t.protocol.phase = p;
                t.validate().unwrap_or_else(|e| panic!("{path}: frequency {f}, duty {d}, phase {p}: {e}"));
                grid.push((f, d, p, t));
            }
        }
    }
    grid
}

#[test]
fn golden_sweep_of_sweep_dogfish() {
    let grid = sweep_grid("sweep_dogfish.toml");
    assert_eq!(grid.len(), 2400);
    let sums: Vec<_> = grid.par_iter().map(|(_, _, _, c)| simulate_summary(c).unwrap()).collect();
    // As `hillfit sweep` writes sweep.csv (`sweep::HEADER`, `sweep::row`).
    let mut csv = String::from("frequency,duty,phase,work,heat,energy,efficiency,power,peak_force,n_pulses\n");
    for ((f, d, p, _), s) in grid.iter().zip(&sums) {
        let eff = s.efficiency.map_or(String::new(), |e| e.to_string());
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{}",
            f, d, p, s.work, s.heat, s.energy, eff, s.power, s.peak_force, s.n_pulses
        );
    }
    hold("sweep_dogfish.csv", &csv);
}
