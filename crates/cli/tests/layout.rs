//! The crates' source layout: every file says what it holds, none is over 700 lines, and a
//! crate's modules import one another without a circle (a `use crate::a` in `b` and a path
//! back from `a` to `b`). Files and circles are checked in every crate of `crates/`
//! ([`NO_CIRCLE`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const MAX_LINES: usize = 700;

/// The crates (folders of `crates/`): every file of each says what it holds and is at most
/// [`MAX_LINES`] long.
const CRATES: [&str; 9] = [
    "graph",
    "detect",
    "mitigate",
    "stability",
    "sim",
    "config",
    "study",
    "report",
    "cli",
];

/// The crates whose modules import one another without a circle: all of them.
const NO_CIRCLE: [&str; 9] = [
    "graph",
    "detect",
    "mitigate",
    "stability",
    "sim",
    "config",
    "study",
    "report",
    "cli",
];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn root(krate: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(krate)
}

fn src(krate: &str) -> PathBuf {
    root(krate).join("src")
}

/// The names at the first level of `crate::…` paths in `code`: `crate::a::b` gives `a`,
/// `crate::{a::b, c::{d, e}}` gives `a` and `c`.
fn crate_paths(code: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let tail = &rest[at + "crate::".len()..];
        if let Some(group) = tail.strip_prefix('{') {
            let (mut depth, mut start) = (1, true);
            for (i, ch) in group.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 1 => break,
                    '}' => depth -= 1,
                    ',' if depth == 1 => start = true,
                    c if start && (c.is_alphanumeric() || c == '_') => {
                        let end = group[i..]
                            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                            .map_or(group.len(), |e| i + e);
                        names.push(group[i..end].to_string());
                        start = false;
                    }
                    _ => {}
                }
            }
        } else {
            let end = tail
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(tail.len());
            names.push(tail[..end].to_string());
        }
        rest = tail;
    }
    names
}

/// Top-level module → the top-level modules whose items it uses (root re-exports resolved
/// to the module they come from), unit tests left out.
fn module_graph(krate: &str) -> BTreeMap<String, BTreeSet<String>> {
    let lib = std::fs::read_to_string(src(krate).join("lib.rs")).unwrap();
    let code = |text: &str| -> String {
        text.lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let lib = code(&lib);
    let mut modules = BTreeSet::new();
    let mut from = BTreeMap::new();
    for stmt in lib.split(';') {
        let stmt = stmt.trim();
        if let Some(m) = stmt.strip_prefix("pub mod ").or(stmt.strip_prefix("mod ")) {
            modules.insert(m.trim().to_string());
        } else if let Some(path) = stmt.strip_prefix("pub use ") {
            let (module, items) = path.split_once("::").unwrap();
            for item in items.split(|c: char| "{},".contains(c) || c.is_whitespace()) {
                let name = item.rsplit("::").next().unwrap();
                if !name.is_empty() {
                    from.insert(name.to_string(), module.to_string());
                }
            }
        }
    }
    let mut files = Vec::new();
    sources(&src(krate), &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in files {
        let rel = file.strip_prefix(src(krate)).unwrap();
        let top = rel.iter().next().unwrap().to_str().unwrap();
        let top = top.strip_suffix(".rs").unwrap_or(top).to_string();
        // Unit tests build experiments through the crate's own API, as a user would: they
        // are not part of the module structure.
        if top == "lib" || rel.iter().any(|p| p == "tests.rs" || p == "tests") {
            continue;
        }
        let text = code(&std::fs::read_to_string(&file).unwrap());
        let uses = graph.entry(top.clone()).or_default();
        for name in crate_paths(&text) {
            let target = if modules.contains(&name) {
                Some(name)
            } else {
                from.get(&name).cloned()
            };
            if let Some(t) = target.filter(|t| *t != top) {
                uses.insert(t);
            }
        }
    }
    graph
}

/// A circle of `graph` through `path`'s last module, if any.
fn circle(
    graph: &BTreeMap<String, BTreeSet<String>>,
    path: &mut Vec<String>,
    done: &mut BTreeSet<String>,
) -> Option<Vec<String>> {
    let last = path.last().unwrap().clone();
    for next in graph.get(&last).into_iter().flatten() {
        if let Some(at) = path.iter().position(|m| m == next) {
            let mut c = path[at..].to_vec();
            c.push(next.clone());
            return Some(c);
        }
        if !done.contains(next) {
            path.push(next.clone());
            if let Some(c) = circle(graph, path, done) {
                return Some(c);
            }
            path.pop();
        }
    }
    done.insert(last);
    None
}

#[test]
fn every_file_says_what_it_holds_and_none_is_too_long() {
    for krate in CRATES {
        let mut files = Vec::new();
        sources(&src(krate), &mut files);
        if root(krate).join("tests").is_dir() {
            sources(&root(krate).join("tests"), &mut files);
        }
        assert!(files.len() > 2, "{krate}");
        check_files(files);
    }
}

fn check_files(files: Vec<PathBuf>) {
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(
            text.starts_with("//!"),
            "{} has no `//!` line",
            file.display()
        );
        let lines = text.lines().count();
        assert!(lines <= MAX_LINES, "{}: {lines} lines", file.display());
    }
}

#[test]
fn crate_paths_take_the_first_level_of_each_path() {
    let code = "use crate::a::B;\nuse crate::{c::{d, e}, f};\nlet x = crate::g(1);";
    assert_eq!(crate_paths(code), ["a", "c", "f", "g"]);
}

#[test]
fn the_modules_import_no_circle() {
    for krate in NO_CIRCLE {
        let graph = module_graph(krate);
        assert!(graph.values().any(|uses| !uses.is_empty()), "{krate}");
        let mut done = BTreeSet::new();
        for start in graph.keys() {
            if let Some(c) = circle(&graph, &mut vec![start.clone()], &mut done) {
                panic!("{krate}: import circle: {}", c.join(" → "));
            }
        }
    }
}
