//! Golden outputs, held byte for byte: the `summary.json` of every bundled simulate
//! config (as `hillfit simulate` writes it), under `fixtures/golden/`, and the summaries
//! with `[solver] method = "rodas5p"`, which no bundled config uses. (The sweep's golden
//! `sweep.csv` is the study crate's: `crates/study/tests/golden.rs`.)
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

use std::path::PathBuf;

use hillfit_model::simulate_summary;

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
