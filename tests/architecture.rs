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
    ("wholearm-unify", &[]),
    ("wholearm-core", &[]),
    ("wholearm-plan", &["wholearm-core"]),
    ("wholearm-outcome", &["wholearm-core"]),
    ("wholearm-log", &["wholearm-core", "wholearm-outcome"]),
    // The log only for the live view (feature `live`, off by default).
    ("wholearm-ffi", &["wholearm-core", "wholearm-plan", "wholearm-log"]),
    ("wholearm-sim", &["wholearm-core", "wholearm-plan", "wholearm-outcome", "wholearm-log"]),
    (
        "wholearm-python",
        &["wholearm-unify", "wholearm-core", "wholearm-plan", "wholearm-outcome", "wholearm-log", "wholearm-sim"],
    ),
];

/// The only external crates the core may use: a real-time user links nothing else.
const CORE_EXTERNAL: &[&str] = &["clarabel", "nalgebra", "parry3d-f64", "serde", "thiserror", "toml"];

/// Top-level modules of each crate's source directory, bottom to top: a module may use only those before it.
const MODULES: &[(&str, &[&str])] = &[
    ("crates/core/src", &["file", "rng", "stats", "kinematics", "actuation", "robot", "world", "control"]),
    ("crates/plan/src", &["planner", "task", "sqp", "arm", "path", "ik", "reach", "explore", "grasp"]),
    ("crates/log/src", &["messages", "scene", "record", "read", "provenance", "live", "writer", "review", "render"]),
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

/// `cargo tree` of `package` (normal dependencies, the features given): one crate name per line.
fn tree(package: &str, features: &[&str]) -> String {
    let mut cmd = std::process::Command::new(env!("CARGO"));
    cmd.args(["tree", "-q", "-p", package, "-e", "normal", "--prefix", "none", "--format", "{p}"]);
    if !features.is_empty() {
        cmd.args(["--features", &features.join(",")]);
    }
    let out = cmd.current_dir(root()).output().expect("cargo tree");
    assert!(out.status.success(), "cargo tree -p {package}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The live view's server runs on tokio: the C ABI and the log carry it only when their `live` feature is asked
/// for, so a real-time library built as documented has no async runtime in it.
#[test]
fn the_real_time_libraries_carry_no_async_runtime_unless_asked() {
    let has_tokio = |t: &str| t.lines().any(|l| l.starts_with("tokio v"));
    for package in ["wholearm-ffi", "wholearm-log"] {
        assert!(!has_tokio(&tree(package, &[])), "{package} pulls in tokio without the live feature");
        assert!(has_tokio(&tree(package, &["live"])), "{package} with the live feature has no server (tokio)?");
    }
    assert!(!has_tokio(&tree("wholearm-core", &[])));
}

/// Each package's enabled features in `cargo tree` with `args` (normal, build and dev edges): name and version →
/// features.
fn features(args: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let out = std::process::Command::new(env!("CARGO"))
        .args(["tree", "-q", "-e", "normal,build,dev", "--prefix", "none", "--format", "{p}|{f}"])
        .args(args)
        .current_dir(root())
        .output()
        .expect("cargo tree");
    assert!(out.status.success(), "cargo tree {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let line = line.replace(" (*)", "");
        let Some((package, features)) = line.split_once('|') else { continue };
        // "name vX.Y.Z" without the path of a workspace member.
        let package = package.split_whitespace().take(2).collect::<Vec<_>>().join(" ");
        let set = map.entry(package).or_default();
        set.extend(features.split(',').map(str::trim).filter(|f| !f.is_empty()).map(str::to_string));
    }
    map
}

/// maturin builds the Python package on its own, and Cargo resolves features per build: every shared dependency
/// must get the same features in that build as in `cargo test`'s, or it is compiled again (with syn, every proc
/// macro and all that uses one). `crates/unify` asks for the union; this names any new difference.
#[test]
fn the_python_build_resolves_the_features_the_test_build_does() {
    let tests = features(&["--workspace", "--exclude", "wholearm-python"]);
    let python = features(&["-p", "wholearm-python", "--features", "extension-module"]);
    let differ: Vec<String> = python
        .iter()
        .filter_map(|(package, f)| {
            let t = tests.get(package)?;
            (t != f).then(|| {
                let only = |a: &BTreeSet<String>, b: &BTreeSet<String>| a.difference(b).cloned().collect::<Vec<_>>();
                format!("{package}: tests only {:?}, Python only {:?}", only(t, f), only(f, t))
            })
        })
        .collect();
    assert!(differ.is_empty(), "add these features to crates/unify/Cargo.toml:\n{}", differ.join("\n"));
    assert!(python.len() > 100 && tests.len() > python.len() / 2, "cargo tree listed too little");
}
