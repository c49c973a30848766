//! Claim: dependencies point down the pipeline. A crate depends only on the crates below it (the table in
//! ARCHITECTURE.md), the core links none of the physics, logging, plotting, threading or command-line stacks, and
//! inside each crate a module uses only the modules declared below it, with no cycle among sibling modules at any
//! depth. The test reads the manifests and the sources as text, so it fails as soon as an import goes the wrong way.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Each workspace crate and the workspace crates it may depend on (directly). Order: bottom to top.
const CRATES: &[(&str, &[&str])] = &[
    ("wholearm-core", &[]),
    ("wholearm-plan", &["wholearm-core"]),
    ("wholearm-ffi", &["wholearm-core", "wholearm-plan"]),
    ("wholearm-outcome", &["wholearm-core"]),
    ("wholearm-log", &["wholearm-core", "wholearm-outcome"]),
    ("wholearm-sim", &["wholearm-core", "wholearm-plan", "wholearm-outcome", "wholearm-log"]),
    ("wholearm-python", &["wholearm-core", "wholearm-plan", "wholearm-outcome", "wholearm-log", "wholearm-sim"]),
];

/// The only external crates the core may use: a real-time user links nothing else.
const CORE_EXTERNAL: &[&str] = &["clarabel", "nalgebra", "parry3d-f64", "serde", "thiserror", "toml"];

/// Top-level modules of each crate's source directory, bottom to top: a module may use only those before it.
const MODULES: &[(&str, &[&str])] = &[
    ("crates/core/src", &["file", "rng", "stats", "kinematics", "actuation", "robot", "world", "control"]),
    ("crates/plan/src", &["planner", "task", "sqp", "arm", "ik", "reach", "explore", "grasp"]),
    ("crates/log/src", &["messages", "scene", "record", "read", "provenance", "writer", "review", "render"]),
    ("crates/sim/src", &["bench", "scenario", "plan", "scene", "sensors", "plant", "probe", "run", "sweep", "soak"]),
    ("python/src", &["errors", "arrays", "robot", "control", "sim", "log"]),
];

fn manifest(dir: &Path) -> toml::Table {
    let text = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
    toml::from_str(&text).unwrap()
}

fn dependencies(t: &toml::Table) -> BTreeSet<String> {
    t.get("dependencies").and_then(|d| d.as_table()).map(|d| d.keys().cloned().collect()).unwrap_or_default()
}

fn crate_dirs() -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let crates = std::fs::read_dir(root().join("crates")).unwrap().map(|e| e.unwrap().path());
    for dir in crates.chain([root().join("python")]) {
        if dir.join("Cargo.toml").exists() {
            let name = manifest(&dir)["package"]["name"].as_str().unwrap().to_string();
            out.insert(name, dir);
        }
    }
    out
}

#[test]
fn crates_depend_only_on_crates_below_them() {
    let dirs = crate_dirs();
    let known: BTreeSet<&str> = CRATES.iter().map(|(n, _)| *n).collect();
    for name in dirs.keys() {
        assert!(known.contains(name.as_str()), "crate {name} is not in the layer table of tests/architecture.rs");
    }
    for (name, allowed) in CRATES {
        let Some(dir) = dirs.get(*name) else { continue };
        for dep in dependencies(&manifest(dir)) {
            if dep.starts_with("wholearm") {
                assert!(allowed.contains(&dep.as_str()), "{name} depends on {dep}, which is not below it");
            }
        }
    }
    let core = dependencies(&manifest(&dirs["wholearm-core"]));
    for dep in &core {
        assert!(CORE_EXTERNAL.contains(&dep.as_str()), "wholearm-core depends on {dep}: the core must stay small");
    }
    // The facade and CLI may use everything, but nothing may use the facade.
    for (name, dir) in &dirs {
        assert!(!dependencies(&manifest(dir)).contains("wholearm"), "{name} depends on the top-level crate");
    }
}

/// The source with comments and string literals blanked, so that doc links and messages do not count as imports.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    let (mut in_str, mut in_line_comment) = (false, false);
    while let Some(c) = chars.next() {
        if in_line_comment {
            if c == '\n' {
                in_line_comment = false;
                out.push('\n');
            }
            continue;
        }
        if in_str {
            match c {
                '\\' => {
                    chars.next();
                }
                '"' => in_str = false,
                '\n' => out.push('\n'),
                _ => {}
            }
            continue;
        }
        match c {
            '/' if chars.peek() == Some(&'/') => in_line_comment = true,
            '"' => in_str = true,
            // A char literal such as '"' must not open a string.
            '\'' => {
                let mut look = chars.clone();
                match (look.next(), look.next()) {
                    // An escaped char literal ('\n', '\'', '\"'): skip to its closing quote.
                    (Some('\\'), _) => {
                        chars.next();
                        chars.next();
                        for d in chars.by_ref() {
                            if d == '\'' {
                                break;
                            }
                        }
                    }
                    (Some(_), Some('\'')) => {
                        chars.next();
                        chars.next();
                    }
                    // A lifetime or label.
                    _ => out.push(c),
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// The module path of a source file relative to its crate's `src` (`control/monitor.rs` → ["control", "monitor"]).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Every module path a file refers to: `crate::a::b` gives [a, b]; `super::b` in module [a, c] gives [a, b].
fn references(module: &[String], code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let path_after = |rest: &str| -> Vec<String> {
        let mut parts = Vec::new();
        let mut r = rest;
        while let Some(tail) = r.strip_prefix("::") {
            let id = ident(tail);
            if id.is_empty() {
                break;
            }
            r = &tail[id.len()..];
            parts.push(id);
        }
        parts
    };
    for (i, _) in code.match_indices("crate::") {
        if i > 0 && code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
            continue;
        }
        out.push(path_after(&code[i + "crate".len()..]));
    }
    for (i, _) in code.match_indices("super::") {
        if i > 0 && code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        // `super` is the parent of the file's module: the crate root for control/mod.rs (module [control]),
        // `control` for control/monitor.rs (module [control, monitor]).
        let mut base: Vec<String> = module.to_vec();
        base.pop();
        let mut rest = &code[i + "super".len()..];
        while let Some(t) = rest.strip_prefix("::super") {
            base.pop();
            rest = t;
        }
        let mut path = base;
        path.extend(path_after(rest));
        out.push(path);
    }
    out
}

#[test]
fn modules_use_only_modules_below_them_and_form_no_cycles() {
    for (dir, order) in MODULES {
        let src = root().join(dir);
        let mut files = Vec::new();
        sources(&src, &mut files);
        // Edges between sibling modules at every depth: (parent, from, to).
        let mut edges: BTreeSet<(Vec<String>, String, String)> = BTreeSet::new();
        for file in &files {
            let module = module_path(&src, file);
            let code = code_only(&std::fs::read_to_string(file).unwrap());
            for target in references(&module, &code) {
                // The first place where the two paths part: the sibling modules that depend on each other.
                let common = module.iter().zip(&target).take_while(|(a, b)| a == b).count();
                if common < module.len() && common < target.len() {
                    let parent = module[..common].to_vec();
                    edges.insert((parent, module[common].clone(), target[common].clone()));
                }
            }
        }
        for (parent, from, to) in &edges {
            if parent.is_empty() {
                let rank = |m: &str| order.iter().position(|o| *o == m);
                let is_module =
                    |m: &str| files.iter().any(|f| module_path(&src, f).first().map(String::as_str) == Some(m));
                for m in [from, to] {
                    assert!(
                        rank(m).is_some() || !is_module(m),
                        "{dir}: module {m} is not in the layer table of tests/architecture.rs"
                    );
                }
                if let (Some(a), Some(b)) = (rank(from), rank(to)) {
                    assert!(b < a, "{dir}: module {from} uses {to}, which is above it in {order:?}");
                }
            }
        }
        // No cycle among siblings at any depth.
        let mut graph: BTreeMap<(Vec<String>, String), BTreeSet<String>> = BTreeMap::new();
        for (parent, from, to) in &edges {
            graph.entry((parent.clone(), from.clone())).or_default().insert(to.clone());
        }
        for ((parent, start), _) in graph.iter() {
            // Depth-first search from `start` back to itself.
            let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
            let mut seen = BTreeSet::new();
            while let Some((node, path)) = stack.pop() {
                for next in graph.get(&(parent.clone(), node.clone())).into_iter().flatten() {
                    assert!(next != start, "{dir}: modules form a cycle under {parent:?}: {path:?} → {next}");
                    if seen.insert(next.clone()) {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
    }
}

#[test]
fn the_scanner_sees_imports_and_ignores_comments_and_strings() {
    let code = code_only(
        "use crate::a::b; // crate::z\nlet s = \"crate::y\"; let c = '\"'; let d = '\\''; fn f<'a>() {}\nsuper::q::r();",
    );
    let refs = references(&["m".to_string(), "n".to_string()], &code);
    assert_eq!(
        refs,
        vec![vec!["a".to_string(), "b".to_string()], vec!["m".to_string(), "q".to_string(), "r".to_string()]]
    );
}

/// The Python bindings are a workspace member (one lock file, one target directory) but not a default member:
/// `cargo test` at the top must not build them (pyo3's extension-module feature leaves libpython unlinked).
#[test]
fn the_python_crate_is_a_member_but_not_a_default_member() {
    let top = manifest(&root());
    let workspace = top["workspace"].as_table().unwrap();
    let list = |key: &str| -> Vec<String> {
        workspace[key].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect()
    };
    assert!(list("members").contains(&"python".to_string()));
    assert!(!list("default-members").iter().any(|m| m.starts_with("python")), "{:?}", list("default-members"));
    let python = manifest(&root().join("python"));
    let features = python["features"]["extension-module"].as_array().unwrap();
    assert_eq!(features[0].as_str(), Some("pyo3/extension-module"), "the feature maturin turns on");
    assert!(python.get("features").and_then(|f| f.get("default")).is_none(), "extension-module must not be default");
}
