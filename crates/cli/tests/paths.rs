//! `--out` as typed: normalised lexically before anything runs (`X/.` is `X`,
//! `new/x/..` is `new`), refused at once (exit 2) when it cannot be normalised or lies
//! under a file; failures name the file once; an interrupt while plotting is an
//! interrupt (exit 130, nothing left behind).

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::{run_env, scratch, stderr, workspace};

/// Every entry under `dir`, relative, sorted (hidden files included).
fn tree(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        for e in fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            out.push(p.strip_prefix(base).unwrap().display().to_string());
            if p.is_dir() {
                walk(base, &p, out);
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// No message repeats an OS error or speaks the backend's language.
fn plain(msg: &str) {
    assert!(msg.matches("os error").count() <= 1, "an OS error repeated: {msg}");
    for word in ["BackendError", "DrawingError", "Os {", "kind:", "panicked"] {
        assert!(!msg.contains(word), "{word:?} in {msg}");
    }
}

#[test]
fn out_with_dot_and_dot_dot_names_the_folder_meant() {
    let dir = scratch("paths-dots");
    let cfg = workspace("configs/fig2_block.toml");
    let ok = |out: &str, force: bool| {
        let mut args = vec!["simulate", cfg.as_str(), "--quiet", "--out", out];
        if force {
            args.push("--force");
        }
        let o = run_env(&dir, &args, &[], 60);
        assert!(o.status.success(), "--out {out}: {}", stderr(&o));
        o
    };
    // An existing hillfit output, replaced through `X/.` and `X/x/..`.
    ok("X", false);
    for out in ["X/.", "X/x/..", "./X/./"] {
        let o = ok(out, true);
        assert!(String::from_utf8_lossy(&o.stdout).contains("wrote X/summary.json"), "{out}");
        assert_eq!(tree(&dir.join("X")), [".hillfit-output", "summary.json", "trace.csv"], "{out}");
    }
    // New folders named the same ways.
    ok("new1/.", false);
    ok("new2/x/..", false);
    ok("new3/a/./b/../../c", false);
    assert!(dir.join("new1/summary.json").is_file() && dir.join("new2/summary.json").is_file());
    assert_eq!(tree(&dir.join("new2")), [".hillfit-output", "summary.json", "trace.csv"], "no new2/x");
    assert_eq!(tree(&dir.join("new3")), ["c", "c/.hillfit-output", "c/summary.json", "c/trace.csv"], "no new3/a");
    // An absolute path with `..` inside it.
    let abs = format!("{}/deep/../abs", dir.display());
    ok(&abs, false);
    assert!(dir.join("abs/summary.json").is_file() && !dir.join("deep").exists());
    let hidden: Vec<String> =
        tree(&dir).into_iter().filter(|p| p.contains(".hillfit-tmp") || p.contains("owner")).collect();
    assert!(hidden.is_empty(), "left behind: {hidden:?}");
}

#[test]
fn out_that_cannot_be_normalised_or_lies_under_a_file_is_refused_at_once() {
    let dir = scratch("paths-refused");
    fs::write(dir.join("notes.txt"), "keep").unwrap();
    // A sweep that would run for minutes: refused before any condition runs.
    fs::write(
        dir.join("big.toml"),
        "[sweep]\nfrequency = [1.0, 2.0]\nduty = { from = 0.1, to = 0.5, steps = 200 }\nphase = { from = -40.0, to = 40.0, steps = 200 }\n",
    )
    .unwrap();
    let deep = format!("{}/{}x", dir.display(), "../".repeat(dir.components().count() + 2));
    for (out, needle) in [
        ("/..", "above the filesystem root"),
        ("/../x", "above the filesystem root"),
        (deep.as_str(), "above the filesystem root"),
        ("notes.txt/sub", "notes.txt is a file, not a folder"),
        ("notes.txt/sub/deeper/.", "notes.txt is a file, not a folder"),
        ("notes.txt/sub/..", "not a folder"),
    ] {
        let start = Instant::now();
        let o = run_env(&dir, &["sweep", "big.toml", "--quiet", "--force", "--out", out], &[], 60);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "--out {out}: {msg}");
        assert!(msg.contains(needle) && msg.contains("--out"), "--out {out}: {msg}");
        plain(&msg);
        assert!(start.elapsed() < Duration::from_secs(10), "--out {out} ran the sweep before refusing");
    }
    assert_eq!(fs::read_to_string(dir.join("notes.txt")).unwrap(), "keep");
    assert_eq!(tree(&dir), ["big.toml", "notes.txt"]);
}

/// A figure that cannot be written (a file size limit stands in for a full disk) names
/// its file in plain words, once, and leaves nothing behind.
#[test]
#[cfg(target_os = "linux")]
fn a_failing_plot_names_its_file_once_in_plain_words() {
    let dir = scratch("paths-plot-full");
    fs::write(
        dir.join("s.toml"),
        "[protocol]\ncycles = 1\n[sweep]\nfrequency = [1.0, 2.0]\nduty = [0.2, 0.3]\nphase = [0.0, 10.0]\n",
    )
    .unwrap();
    // 16 blocks: the CSVs fit, the figures do not.
    let script =
        format!("trap '' XFSZ; ulimit -f 16; exec {} sweep s.toml --quiet --out out/s", env!("CARGO_BIN_EXE_hillfit"));
    let o = Command::new("sh").args(["-c", &script]).current_dir(&dir).output().unwrap();
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    assert!(msg.contains("writing ") && (msg.contains(".svg") || msg.contains(".png")), "{msg}");
    assert!(msg.contains("larger than this system allows"), "{msg}");
    plain(&msg);
    assert!(!dir.join("out").exists(), "left behind: {:?}", tree(&dir));
}

/// An interrupt that lands while a sweep draws its figures: the drawing fails on the
/// removed folder, and the run reports the interrupt, not the drawing.
#[test]
fn an_interrupt_while_plotting_exits_130_and_leaves_nothing() {
    let dir = scratch("paths-sigint-plot");
    fs::write(
        dir.join("s.toml"),
        "[protocol]\ncycles = 1\n[sweep]\nfrequency = [1.0, 2.0]\nduty = [0.2, 0.3]\nphase = [0.0, 10.0]\n",
    )
    .unwrap();
    for out in ["s", "a/b/s"] {
        let o =
            run_env(&dir, &["sweep", "s.toml", "--quiet", "--out", out], &[("HILLFIT_TEST_INTERRUPT", "plots")], 60);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(130), "{msg}");
        assert!(msg.contains("interrupted"), "{msg}");
        assert!(!msg.contains("error") && !msg.contains("drawing"), "{msg}");
        assert_eq!(tree(&dir), ["s.toml"], "left behind");
    }
}

/// The same with real signals, sent once the first figure of the sweep is on disk.
#[test]
#[cfg(target_os = "linux")]
fn sigint_while_figures_are_written_exits_130() {
    let dir = scratch("paths-sigint-real");
    fs::write(
        dir.join("s.toml"),
        "[protocol]\ncycles = 1\n[sweep]\nfrequency = [1.0, 2.0, 3.0]\nduty = [0.2, 0.3]\nphase = [0.0, 10.0]\n",
    )
    .unwrap();
    let figure_on_disk = || {
        fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(".hillfit-tmp"))
            .any(|e| {
                fs::read_dir(e.path())
                    .into_iter()
                    .flatten()
                    .flatten()
                    .any(|f| f.file_name().to_string_lossy().ends_with(".svg"))
            })
    };
    for round in 0..8 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hillfit"))
            .args(["sweep", "s.toml", "--quiet", "--out", "s"])
            .current_dir(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while !figure_on_disk() && child.try_wait().unwrap().is_none() {
            assert!(start.elapsed() < Duration::from_secs(60), "no figure written");
            std::thread::sleep(Duration::from_micros(200));
        }
        // Vary the moment within the figure phase from round to round.
        std::thread::sleep(Duration::from_millis(3 * round));
        let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
        let o = child.wait_with_output().unwrap();
        let msg = stderr(&o);
        if o.status.success() {
            // Finished before the signal: a whole output, which the next round replaces.
            let _ = fs::remove_dir_all(dir.join("s"));
            continue;
        }
        assert_eq!(o.status.code(), Some(130), "round {round}: {msg}");
        assert!(!msg.contains("error"), "round {round}: {msg}");
        assert_eq!(tree(&dir), ["s.toml"], "round {round}: left behind");
    }
}
