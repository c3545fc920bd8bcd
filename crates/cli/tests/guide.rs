//! The user guide (`docs/guide`) against the binary and itself: each command's reference
//! page carries that command's `--help` as the binary prints it (`HILLFIT_BLESS=1`
//! rewrites the blocks), every page is in the book's summary, every relative link and
//! image resolves, and the README stays a short page.

use std::fs;
use std::path::PathBuf;

use crate::{hillfit, scratch, workspace};

const COMMANDS: [&str; 10] =
    ["simulate", "analyze", "isometric", "estimate", "synth", "fit", "design", "sweep", "merge", "reproduce"];

#[test]
fn each_command_page_carries_its_help() {
    let dir = scratch("guide-help");
    let bless = std::env::var_os("HILLFIT_BLESS").is_some();
    for cmd in COMMANDS {
        let o = hillfit(&dir, &[cmd, "--help"]);
        assert!(o.status.success(), "{cmd} --help");
        let help = String::from_utf8(o.stdout).unwrap();
        let path = workspace(&format!("docs/guide/src/reference/{cmd}.md"));
        let page = fs::read_to_string(&path).unwrap();
        let open =
            format!("<!-- help: hillfit {cmd} --help (held to the binary by crates/cli/tests/guide.rs) -->\n```text\n");
        let (a, b) =
            (page.find(&open).expect("the help block's opening"), page.find("```\n<!-- end help -->").unwrap());
        let want = format!("{}{open}{help}{}", &page[..a], &page[b..]);
        // Compared word by word: how clap wraps the help depends on the features the
        // build unified (a workspace build wraps at 100 columns, a lone one does not).
        let words = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
        if bless {
            fs::write(&path, &want).unwrap();
        } else {
            assert_eq!(
                words(&page),
                words(&want),
                "{path} is not `hillfit {cmd} --help` (HILLFIT_BLESS=1 rewrites it)"
            );
        }
    }
}

/// The targets of `](…)` links in `text`, without anchors, skipping web addresses.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(j) = rest.find(')') else { break };
        let target = rest[..j].split('#').next().unwrap_or("");
        if !target.is_empty() && !target.contains("://") {
            out.push(target.to_owned());
        }
        rest = &rest[j..];
    }
    out
}

#[test]
fn every_guide_page_is_in_the_summary_and_every_link_resolves() {
    let src = PathBuf::from(workspace("docs/guide/src"));
    let summary = fs::read_to_string(src.join("SUMMARY.md")).unwrap();
    let listed = links(&summary);
    let mut pages = Vec::new();
    for dir in [src.clone(), src.join("reference")] {
        for e in fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "md") && p.file_name().unwrap() != "SUMMARY.md" {
                pages.push(p);
            }
        }
    }
    for p in &pages {
        let rel = p.strip_prefix(&src).unwrap().to_string_lossy().replace('\\', "/");
        assert!(listed.contains(&rel), "{rel} is not in SUMMARY.md");
        let text = fs::read_to_string(p).unwrap();
        let here = p.parent().unwrap();
        for t in links(&text) {
            assert!(here.join(&t).exists(), "{rel}: link {t} does not resolve");
        }
        // `{{#include …}}` targets too.
        for line in text.lines().filter_map(|l| l.strip_prefix("{{#include ")) {
            let t = line.trim_end_matches("}}").split(':').next().unwrap();
            assert!(here.join(t).is_file(), "{rel}: include {t} does not resolve");
        }
    }
    for t in &listed {
        assert!(src.join(t).is_file(), "SUMMARY.md lists {t}, which is not there");
    }
}

#[test]
fn the_readme_is_a_short_page_whose_links_resolve() {
    let root = PathBuf::from(workspace(""));
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    assert!(readme.lines().count() <= 300, "README.md has {} lines", readme.lines().count());
    for t in links(&readme) {
        assert!(root.join(&t).exists(), "README: link {t} does not resolve");
    }
}

/// `scripts/test.sh` runs the Python tests against the `hillfit` of cargo's own target
/// directory (it hard-coded `target/`, so with `CARGO_TARGET_DIR` set 21 tests failed):
/// it asks `cargo metadata`, which follows `CARGO_TARGET_DIR`.
#[test]
fn the_test_script_finds_the_binary_where_cargo_builds_it() {
    let script = fs::read_to_string(workspace("scripts/test.sh")).unwrap();
    assert!(!script.contains("$PWD/target/debug/hillfit"), "scripts/test.sh hard-codes the target directory");
    assert!(script.contains("cargo metadata") && script.contains("target_directory"));
    assert!(script.contains("HILLFIT_BIN=\"$target/debug/hillfit\""));
    let elsewhere = scratch("target-dir").join("elsewhere");
    let o = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(workspace(""))
        .env("CARGO_TARGET_DIR", &elsewhere)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(meta["target_directory"].as_str().map(PathBuf::from), Some(elsewhere));
}
