//! The dependency rule of the library's modules (see the crate docs): the
//! shared core uses no family, a family of the survey's taxonomy uses the core
//! and the families before it (point, curve, surface, lattice, blend), and only
//! the registry (`recipe`) sees them all. This test parses every file of the
//! shipped code (test modules excluded) with `syn` and resolves every path it
//! names — `use` trees with their groups, `super::` and `self::` paths, paths
//! in code, and names the root re-exports (`crate::Wires` is `blend`'s) — so
//! that a forbidden dependency cannot hide behind a re-export or a group.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use syn::visit::Visit;

const FAMILIES: [&str; 5] = ["point", "curve", "surface", "lattice", "blend"];
const CORE: [&str; 13] = [
    "aabb",
    "deformation",
    "error",
    "kind",
    "handle",
    "placement",
    "combine",
    "mask",
    "spec",
    "motion",
    "testing",
    "tool",
    "math",
];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file (`point/twist.rs` → [point, twist], `point/mod.rs` → [point], `lib.rs` → []).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().to_string()).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// Whether module `from` may use module `to`.
fn allowed(from: &str, to: &str) -> bool {
    let family = |m: &str| FAMILIES.iter().position(|f| *f == m);
    if from == to || from == "lib" || from == "recipe" {
        return true;
    }
    if CORE.contains(&from) {
        return CORE.contains(&to);
    }
    match (family(from), family(to)) {
        (Some(a), Some(b)) => b < a,
        (Some(_), None) => CORE.contains(&to),
        _ => false,
    }
}

fn is_test(attrs: &[syn::Attribute]) -> bool {
    attrs
        .iter()
        .any(|a| a.path().is_ident("cfg") && a.parse_args::<syn::Meta>().is_ok_and(|m| m.path().is_ident("test")))
}

/// Every path a file names, made absolute (from the crate's root), with its line.
struct Paths<'a> {
    module: &'a [String],
    out: Vec<(Vec<String>, usize)>,
}

impl Paths<'_> {
    /// `segments` as written, from the file's module: `crate::`, `super::`, `self::` resolved; others are not the crate's.
    fn push(&mut self, segments: Vec<String>, line: usize) {
        let Some(first) = segments.first() else { return };
        let absolute = match first.as_str() {
            "crate" => segments[1..].to_vec(),
            "self" => self.module.iter().cloned().chain(segments[1..].iter().cloned()).collect(),
            "super" => {
                let mut base = self.module.to_vec();
                let mut rest = &segments[..];
                while rest.first().is_some_and(|s| s == "super") {
                    base.pop();
                    rest = &rest[1..];
                }
                base.into_iter().chain(rest.iter().cloned()).collect()
            }
            _ => return,
        };
        self.out.push((absolute, line));
    }

    fn tree(&mut self, prefix: Vec<String>, tree: &syn::UseTree, line: usize) {
        match tree {
            syn::UseTree::Path(p) => {
                let mut next = prefix;
                next.push(p.ident.to_string());
                self.tree(next, &p.tree, line);
            }
            syn::UseTree::Name(n) => self.push(prefix.into_iter().chain([n.ident.to_string()]).collect(), line),
            syn::UseTree::Rename(r) => self.push(prefix.into_iter().chain([r.ident.to_string()]).collect(), line),
            syn::UseTree::Glob(_) => self.push(prefix, line),
            syn::UseTree::Group(g) => g.items.iter().for_each(|t| self.tree(prefix.clone(), t, line)),
        }
    }
}

impl<'ast> Visit<'ast> for Paths<'_> {
    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        if !is_test(&m.attrs) {
            syn::visit::visit_item_mod(self, m);
        }
    }
    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        if !is_test(&f.attrs) {
            syn::visit::visit_item_fn(self, f);
        }
    }
    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        if !is_test(&u.attrs) {
            self.tree(Vec::new(), &u.tree, u.use_token.span.start().line);
        }
    }
    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segments: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
        let line = p.segments.first().map_or(0, |s| s.ident.span().start().line);
        self.push(segments, line);
        syn::visit::visit_path(self, p);
    }
}

/// The names the root re-exports, each with the top-level module it comes from.
fn root_names(lib: &syn::File) -> HashMap<String, String> {
    fn walk(prefix: &[String], tree: &syn::UseTree, out: &mut HashMap<String, String>) {
        match tree {
            syn::UseTree::Path(p) => {
                let mut next = prefix.to_vec();
                next.push(p.ident.to_string());
                walk(&next, &p.tree, out);
            }
            syn::UseTree::Name(n) => {
                if let Some(top) = prefix.iter().find(|s| *s != "crate" && *s != "self") {
                    out.insert(n.ident.to_string(), top.clone());
                }
            }
            syn::UseTree::Rename(r) => {
                if let Some(top) = prefix.iter().find(|s| *s != "crate" && *s != "self") {
                    out.insert(r.rename.to_string(), top.clone());
                }
            }
            syn::UseTree::Glob(_) => {}
            syn::UseTree::Group(g) => g.items.iter().for_each(|t| walk(prefix, t, out)),
        }
    }
    let mut out = HashMap::new();
    for item in &lib.items {
        if let syn::Item::Use(u) = item {
            walk(&[], &u.tree, &mut out);
        }
    }
    out
}

/// The top-level module an absolute path leads to, if it is one of the crate's.
fn target(path: &[String], roots: &HashMap<String, String>) -> Option<String> {
    let first = path.first()?;
    if FAMILIES.contains(&first.as_str()) || CORE.contains(&first.as_str()) || first == "recipe" {
        return Some(first.clone());
    }
    roots.get(first).cloned()
}

fn broken_paths(src: &Path) -> (usize, Vec<String>) {
    let mut all = Vec::new();
    files(src, &mut all);
    let lib = syn::parse_file(&std::fs::read_to_string(src.join("lib.rs")).unwrap()).unwrap();
    let roots = root_names(&lib);
    let mut broken = Vec::new();
    let mut seen = 0;
    for file in &all {
        let module = module_path(src, file);
        let from = module.first().cloned().unwrap_or_else(|| "lib".to_string());
        let parsed = syn::parse_file(&std::fs::read_to_string(file).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let mut paths = Paths { module: &module, out: Vec::new() };
        paths.visit_file(&parsed);
        for (path, line) in paths.out {
            seen += 1;
            if let Some(to) = target(&path, &roots) {
                if !allowed(&from, &to) {
                    broken.push(format!("{}:{line}: {from} uses {to} (crate::{})", file.display(), path.join("::")));
                }
            }
        }
    }
    broken.sort();
    broken.dedup();
    (seen, broken)
}

#[test]
fn dependencies_run_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (seen, broken) = broken_paths(&src);
    assert!(seen > 500, "read {seen} paths");
    assert!(broken.is_empty(), "dependencies against the rule:\n{}", broken.join("\n"));
}

#[test]
fn the_rule_itself() {
    assert!(allowed("blend", "lattice") && allowed("blend", "curve") && allowed("lattice", "math"));
    assert!(!allowed("lattice", "blend") && !allowed("point", "blend") && !allowed("math", "point"));
    assert!(!allowed("point", "recipe") && allowed("recipe", "blend"));
}

/// Groups, `super::` paths, paths in code and root re-exports are all seen.
#[test]
fn hidden_paths_are_resolved() {
    let dir = tempfile_dir();
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("lattice")).unwrap();
    std::fs::create_dir_all(src.join("point")).unwrap();
    std::fs::write(src.join("lib.rs"), "pub mod lattice;\npub mod blend;\npub use blend::{Wires, Sweeper as S};\n")
        .unwrap();
    std::fs::write(src.join("blend.rs"), "pub struct Wires;\n").unwrap();
    std::fs::write(
        src.join("lattice/mod.rs"),
        "use crate::{aabb::Aabb, Wires};\nfn f() { let _ = crate::S::new(); }\n#[cfg(test)]\nmod tests { use crate::blend::Wires; }\n",
    )
    .unwrap();
    std::fs::write(src.join("point/mod.rs"), "use super::lattice::Ffd;\nuse crate::recipe::Spec;\n").unwrap();
    let (_, broken) = broken_paths(&src);
    let text = broken.join("\n");
    assert!(text.contains("lattice/mod.rs:1: lattice uses blend (crate::Wires)"), "{text}");
    assert!(text.contains("lattice/mod.rs:2: lattice uses blend (crate::S::new)"), "{text}");
    assert!(text.contains("point/mod.rs:1: point uses lattice (crate::lattice::Ffd)"), "{text}");
    assert!(text.contains("point/mod.rs:2: point uses recipe"), "{text}");
    assert_eq!(broken.len(), 4, "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tempfile_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spacewarp-architecture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
