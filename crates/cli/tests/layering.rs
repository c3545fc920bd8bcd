//! The crates' dependency graph is the one `docs/ARCHITECTURE.md` draws: each crate's
//! normal dependencies on the workspace's crates, exactly, and each only on crates
//! listed above it (read from `cargo metadata`).

use std::collections::BTreeMap;
use std::process::Command;

use crate::workspace;

/// `crate -> [dependencies]` as the drawing lists them, in its order.
fn drawn() -> Vec<(String, Vec<String>)> {
    let doc = std::fs::read_to_string(workspace("docs/ARCHITECTURE.md")).unwrap();
    doc.lines()
        .filter_map(|l| l.trim().strip_prefix("hillfit-"))
        .filter_map(|l| l.split_once("->"))
        .map(|(name, deps)| {
            let deps = deps.trim();
            let deps = if deps == "(nothing)" {
                vec![]
            } else {
                deps.split(',').map(|d| format!("hillfit-{}", d.trim())).collect()
            };
            (format!("hillfit-{}", name.trim()), deps)
        })
        .collect()
}

#[test]
fn the_crate_graph_is_the_drawn_one() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(workspace(""))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut actual: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let mut deps: Vec<String> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null() && d["name"].as_str().unwrap().starts_with("hillfit-"))
            .map(|d| d["name"].as_str().unwrap().to_owned())
            .collect();
        deps.sort();
        actual.insert(name.to_owned(), deps);
    }
    let drawn = drawn();
    assert_eq!(drawn.len(), actual.len(), "ARCHITECTURE.md draws {drawn:?}, the workspace has {actual:?}");
    for (i, (name, deps)) in drawn.iter().enumerate() {
        let mut sorted = deps.clone();
        sorted.sort();
        assert_eq!(actual.get(name), Some(&sorted), "{name}: ARCHITECTURE.md draws {deps:?}");
        for d in deps {
            let at = drawn.iter().position(|(n, _)| n == d).unwrap_or(usize::MAX);
            assert!(at < i, "{name} depends on {d}, which is not above it in the drawing");
        }
    }
}
