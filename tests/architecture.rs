//! The module graph of `src/`: imports run one way.
//!
//! Reads every `crate::…`, `super::…` and `self::…` path in `src/` (and, in a `mod.rs` or
//! `lib.rs`, paths that start with one of its own child modules), maps each to the module it
//! names, and fails on any import circle, naming it. It also checks the layer order the crate
//! doc states: params → dof → geometry, thruster, urdf → config → alloc → plot → replay → cli,
//! ros.
//!
//! Comments are left out (a doc link is not an import), and so is a file's trailing
//! `#[cfg(test)]` module: test code may use any module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`alloc::qp`, `` for the crate root) of a file under `src/`.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without comments, string literals and its trailing test module.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(at) => &text[..at],
        None => text,
    };
    let mut out = String::new();
    for line in text.lines() {
        let code = match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        };
        // Drop string literals (error texts may mention paths).
        let mut in_str = false;
        let mut prev = ' ';
        for c in code.chars() {
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                out.push(c);
            }
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// Every path that follows `start` (`crate::`, `super::`, …): `a::b::c`, with `{x, y::z}`
/// groups expanded.
fn paths_after(code: &str, start: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find(start) {
        let before = rest[..at].chars().last();
        rest = &rest[at + start.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        expand(rest, Vec::new(), &mut found);
    }
    found
}

fn expand(text: &str, prefix: Vec<String>, found: &mut Vec<Vec<String>>) {
    let text = text.trim_start();
    if let Some(inner) = text.strip_prefix('{') {
        let mut depth = 0;
        let mut item = String::new();
        for c in inner.chars() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => break,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    expand(&item, prefix.clone(), found);
                    item.clear();
                    continue;
                }
                _ => {}
            }
            item.push(c);
        }
        expand(&item, prefix, found);
        return;
    }
    let ident: String = text
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    if ident.is_empty() {
        if !prefix.is_empty() {
            found.push(prefix);
        }
        return;
    }
    let mut path = prefix;
    path.push(ident.clone());
    let after = &text[ident.len()..];
    match after.strip_prefix("::") {
        Some(more) => expand(more, path, found),
        None => found.push(path),
    }
}

/// The longest prefix of `path` that is a module.
fn module_named(path: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    (1..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
}

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

struct Graph {
    edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
}

fn graph() -> Graph {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for file in &files {
        if file.ends_with("main.rs") {
            continue; // the binary, not a module of the library
        }
        let me = module_of(&src, file);
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        let mut targets = Vec::new();
        for p in paths_after(&code, "crate::") {
            targets.push(p);
        }
        let parent: Vec<String> = me[..me.len().saturating_sub(1)].to_vec();
        for p in paths_after(&code, "super::") {
            targets.push(parent.iter().cloned().chain(p).collect());
        }
        for p in paths_after(&code, "self::") {
            targets.push(me.iter().cloned().chain(p).collect());
        }
        // `use child::Item;` in a mod.rs / lib.rs.
        let is_dir_module = file.ends_with("mod.rs") || file.ends_with("lib.rs");
        if is_dir_module {
            for line in code.lines() {
                let line = line.trim_start();
                let Some(rest) = line
                    .strip_prefix("pub use ")
                    .or_else(|| line.strip_prefix("use "))
                else {
                    continue;
                };
                let mut found = Vec::new();
                expand(rest, Vec::new(), &mut found);
                for p in found {
                    let child: Vec<String> = me.iter().cloned().chain(p.clone()).collect();
                    if module_named(&child, &modules).is_some_and(|m| m.len() > me.len()) {
                        targets.push(child);
                    }
                }
            }
        }
        for t in targets {
            if let Some(m) = module_named(&t, &modules) {
                if m != me {
                    edges.entry(me.clone()).or_default().insert(m);
                }
            }
        }
        edges.entry(me).or_default();
    }
    Graph { edges }
}

/// A circle through the graph, if there is one.
fn find_circle(g: &Graph) -> Option<Vec<Vec<String>>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        g: &Graph,
        at: &Vec<String>,
        marks: &mut BTreeMap<Vec<String>, Mark>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        marks.insert(at.clone(), Mark::Open);
        stack.push(at.clone());
        for next in g.edges.get(at).into_iter().flatten() {
            match marks.get(next).copied().unwrap_or(Mark::New) {
                Mark::Open => {
                    let from = stack.iter().position(|m| m == next).unwrap();
                    let mut circle = stack[from..].to_vec();
                    circle.push(next.clone());
                    return Some(circle);
                }
                Mark::New => {
                    if let Some(c) = visit(g, next, marks, stack) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        stack.pop();
        marks.insert(at.clone(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for m in g.edges.keys() {
        if marks.get(m).copied().unwrap_or(Mark::New) == Mark::New {
            if let Some(c) = visit(g, m, &mut marks, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn src_modules_import_each_other_without_a_circle() {
    let g = graph();
    assert!(g.edges.len() > 10, "found only {} modules", g.edges.len());
    if let Some(circle) = find_circle(&g) {
        let names: Vec<String> = circle.iter().map(|m| name(m)).collect();
        panic!("import circle: {}", names.join(" -> "));
    }
}

#[test]
fn top_level_modules_import_only_lower_layers() {
    // The layers of the crate doc, lowest first; a module may import its own layer's
    // submodules and any lower layer.
    let layers: &[&[&str]] = &[
        &["params"],
        &["dof"],
        &["geometry", "thruster", "urdf", "battery"],
        &["config"],
        &["alloc"],
        &["plot"],
        &["replay"],
        &["cli", "ros"],
    ];
    let layer_of = |m: &[String]| {
        let top = m.first().map(String::as_str)?;
        layers.iter().position(|l| l.contains(&top))
    };
    let g = graph();
    let mut wrong = Vec::new();
    for (from, tos) in &g.edges {
        let Some(lf) = layer_of(from) else { continue };
        for to in tos {
            let Some(lt) = layer_of(to) else { continue };
            let same_top = from.first() == to.first();
            if lt > lf || (lt == lf && !same_top) {
                wrong.push(format!("{} imports {}", name(from), name(to)));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layer order: {}",
        wrong.join("; ")
    );
    // Every top-level module of the library is in a layer.
    for m in g.edges.keys() {
        assert!(
            m.is_empty() || layer_of(m).is_some(),
            "module {} is in no layer of this test (and of the crate doc)",
            name(m)
        );
    }
}

#[test]
fn the_graph_reader_finds_a_planted_circle() {
    // The reader itself: a circle a -> b -> a through `crate::` and `super::` is found.
    let mut edges = BTreeMap::new();
    let a = vec!["a".to_string()];
    let b = vec!["a".to_string(), "b".to_string()];
    let code_a = code_of("use crate::a::b::Thing; // crate::c is a comment\n");
    let code_b = code_of("use super::{Other, b::Me};\nlet s = \"crate::d\";\n");
    let modules: BTreeSet<Vec<String>> = [a.clone(), b.clone()].into_iter().collect();
    let to_b: BTreeSet<Vec<String>> = paths_after(&code_a, "crate::")
        .iter()
        .filter_map(|p| module_named(p, &modules))
        .collect();
    assert_eq!(to_b, [b.clone()].into_iter().collect());
    let to_a: BTreeSet<Vec<String>> = paths_after(&code_b, "super::")
        .iter()
        .map(|p| {
            a.iter()
                .cloned()
                .chain(p.iter().cloned())
                .collect::<Vec<_>>()
        })
        .filter_map(|p| module_named(&p, &modules))
        .filter(|m| *m != b)
        .collect();
    assert_eq!(to_a, [a.clone()].into_iter().collect());
    edges.insert(a.clone(), to_b);
    edges.insert(b.clone(), to_a);
    let circle = find_circle(&Graph { edges }).expect("the planted circle");
    assert_eq!(circle.first(), circle.last());
}
