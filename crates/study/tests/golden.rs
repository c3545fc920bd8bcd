//! The `sweep.csv` of `configs/sweep_dogfish.toml`, held byte for byte under
//! `fixtures/golden/`, written by the study crate's own grid and writer (what `hillfit
//! sweep` runs). A change meant to move these numbers regenerates the file in the same
//! commit and says what moved:
//!
//! ```text
//! HILLFIT_BLESS=1 cargo test -p hillfit-study --test golden
//! ```

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(format!("{}/../..", env!("CARGO_MANIFEST_DIR")))
}

#[test]
fn golden_sweep_of_sweep_dogfish() {
    let text = std::fs::read_to_string(root().join("configs/sweep_dogfish.toml")).unwrap();
    let grid = hillfit_study::load_str(&text, hillfit_study::MAX_CONDITIONS).unwrap();
    assert_eq!(grid.len(), 2400);
    let dir = std::env::temp_dir().join(format!("hillfit-study-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    hillfit_study::files::write_sweep(&dir, &grid, (0, grid.len()), &|_| {}).unwrap();
    let got = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let path = root().join("fixtures/golden/sweep_dogfish.csv");
    if std::env::var_os("HILLFIT_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&path, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap();
    if got != want {
        let (n, (g, w)) = got
            .lines()
            .zip(want.lines())
            .enumerate()
            .find(|(_, (g, w))| g != w)
            .unwrap_or((got.lines().count().min(want.lines().count()), ("(end)", "(end)")));
        panic!("{}: line {} differs:\n  now  {g}\n  held {w}\n(HILLFIT_BLESS=1 regenerates it)", path.display(), n + 1);
    }
}
