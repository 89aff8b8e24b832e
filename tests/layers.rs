//! The walls the architecture promises (README "Architecture"), checked from
//! the sources: the numeric core depends on no runtime, CLI, plotting, thread
//! pool or device crate, and its modules form layers, each importing only the
//! ones below it (so there is no import loop).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Crates that must stay out of each library crate's dependency closure.
const FORBIDDEN: [(&str, &[&str]); 3] = [
    (
        "coastnav-core",
        &["tokio", "clap", "plotters", "rayon", "serialport", "mio", "indicatif"],
    ),
    ("coastnav-sim", &["tokio", "clap", "plotters", "rayon", "serialport"]),
    ("coastnav-daemon", &["clap", "plotters", "rayon", "indicatif"]),
];

/// The core's top-level modules from the bottom up: a module may import only
/// those before it.
const CORE_LAYERS: [&str; 13] = [
    "check",
    "ubx",
    "gnss",
    "obs",
    "ingest",
    "nav",
    "integrity",
    "config",
    "exclusion",
    "engine",
    "session",
    "replay",
    "schema",
];

/// Package name -> the names of its dependencies, from Cargo.lock (which lists
/// dev-dependencies too: the closure checked is a superset of the build's).
fn lock_graph() -> BTreeMap<String, Vec<String>> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("Cargo.lock")).expect("Cargo.lock");
    let lock: toml::Value = toml::from_str(&text).expect("Cargo.lock parses");
    let mut graph = BTreeMap::new();
    for p in lock["package"].as_array().expect("packages") {
        let deps = p
            .get("dependencies")
            .and_then(toml::Value::as_array)
            .map(|d| {
                // "name" or "name version" when several versions are locked
                d.iter()
                    .filter_map(|x| x.as_str()?.split(' ').next().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        graph.insert(p["name"].as_str().unwrap().to_string(), deps);
    }
    graph
}

fn closure(graph: &BTreeMap<String, Vec<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![from.to_string()];
    while let Some(p) = todo.pop() {
        if seen.insert(p.clone()) {
            todo.extend(graph.get(&p).into_iter().flatten().cloned());
        }
    }
    seen
}

#[test]
fn library_crates_keep_out_the_layers_above() {
    let graph = lock_graph();
    for (krate, banned) in FORBIDDEN {
        let deps = closure(&graph, krate);
        assert!(deps.len() > 1, "{krate} not in Cargo.lock");
        let found: Vec<_> = banned.iter().filter(|b| deps.contains(**b)).collect();
        assert!(found.is_empty(), "{krate} depends (transitively) on {found:?}");
    }
    // and the core is not built on the other coastnav crates
    let core = closure(&graph, "coastnav-core");
    assert!(!core.iter().any(|d| d != "coastnav-core" && d.starts_with("coastnav")));
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules a source file names through `crate::` (in `use`
/// lines, groups `crate::{a, b::c}` and inline paths), comments left out.
fn crate_imports(text: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for line in text.lines().map(str::trim_start).filter(|l| !l.starts_with("//")) {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                let inner = group.split('}').next().unwrap_or_default();
                names.extend(
                    inner
                        .split(',')
                        .filter_map(|n| n.trim().split("::").next())
                        .map(String::from),
                );
            } else {
                let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                names.insert(name);
            }
        }
    }
    names.retain(|n| !n.is_empty() && n.chars().next().is_some_and(char::is_lowercase));
    names
}

#[test]
fn core_modules_import_only_layers_below() {
    let src = Path::new(ROOT).join("crates/core/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let rank = |m: &str| CORE_LAYERS.iter().position(|l| *l == m);
    let mut edges = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let first = rel.iter().next().unwrap().to_string_lossy();
        let module = first.trim_end_matches(".rs");
        if module == "lib" {
            continue;
        }
        let own = rank(module).unwrap_or_else(|| panic!("{}: module {module} not in CORE_LAYERS", rel.display()));
        for target in crate_imports(&std::fs::read_to_string(f).unwrap()) {
            if target == module {
                continue;
            }
            let theirs = rank(&target).unwrap_or_else(|| panic!("{}: crate::{target} unknown", rel.display()));
            assert!(
                theirs < own,
                "{} ({module}) imports crate::{target}, a layer at or above its own",
                rel.display()
            );
            edges += 1;
        }
    }
    // the scan found the imports it is meant to check
    assert!(edges > 30, "only {edges} imports found");
}

#[test]
fn import_scan_reads_groups_and_skips_comments() {
    let found = crate_imports("use crate::{gnss::time, obs};\n// crate::engine\nlet x = crate::nav::wls::solve();");
    assert_eq!(found, ["gnss", "nav", "obs"].map(String::from).into_iter().collect());
}
