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
const CORE: [&str; 14] = [
    "aabb",
    "sensitivity",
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
    /// Whether the path being read is a re-export (`pub use`): a name, not a dependency of code.
    naming: bool,
    /// The paths of code and private `use`s, for the cycle check.
    code: Vec<Vec<String>>,
    /// Whether the path being read is in a `use` item.
    in_use: bool,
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
            // A `use` path may start at a child module (`pub use twist::Twist;` in `point/mod.rs`).
            _ if self.in_use => self.module.iter().cloned().chain(segments.iter().cloned()).collect(),
            _ => return,
        };
        if !self.naming {
            self.code.push(absolute.clone());
        }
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
            self.naming = matches!(u.vis, syn::Visibility::Public(_));
            self.in_use = true;
            self.tree(Vec::new(), &u.tree, u.use_token.span.start().line);
            (self.naming, self.in_use) = (false, false);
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
            // The registry's techniques (`recipe::techniques::*`): each kind's `family::Type`.
            syn::UseTree::Glob(_) if prefix.iter().map(String::as_str).eq(["recipe", "techniques"]) => {
                for k in spacewarp::recipe::CATALOGUE {
                    if let Some((family, ty)) = k.technique.split_once("::") {
                        out.insert(ty.to_string(), family.to_string());
                    }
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
        let mut paths = Paths { module: &module, out: Vec::new(), naming: false, code: Vec::new(), in_use: false };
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

/// A cycle through a re-export is found; a `pub use` alone makes none.
/// The root's flat names for the kinds' techniques come from the registry
/// (`pub use recipe::techniques::*`): each is resolved to its family, so an
/// import of `crate::Twist` is `point`'s.
#[test]
fn the_registrys_root_names_are_resolved_to_their_families() {
    let lib =
        syn::parse_file(&std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs")).unwrap())
            .unwrap();
    let roots = root_names(&lib);
    for (name, family) in
        [("Twist", "point"), ("Wires", "blend"), ("Ffd", "lattice"), ("Blend", "combine"), ("Wire", "blend")]
    {
        assert_eq!(roots.get(name).map(String::as_str), Some(family), "{name}");
    }
}

#[test]
fn cycles_are_found_through_re_exports() {
    let dir = tempfile_dir().join("cycle");
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("point")).unwrap();
    std::fs::write(src.join("lib.rs"), "pub mod point;\n").unwrap();
    std::fs::write(src.join("point/mod.rs"), "mod a;\nmod b;\npub use a::A;\npub use b::B;\n").unwrap();
    std::fs::write(src.join("point/a.rs"), "pub struct A;\nfn f() -> crate::point::B { todo() }\n").unwrap();
    std::fs::write(src.join("point/b.rs"), "use super::a::A;\npub struct B(A);\n").unwrap();
    let graph = module_graph(&src);
    let (a, b) = (vec!["point".to_string(), "a".to_string()], vec!["point".to_string(), "b".to_string()]);
    assert!(graph[&a].contains(&b) && graph[&b].contains(&a), "{graph:?}");
    assert!(graph[&vec!["point".to_string()]].is_empty(), "{graph:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn tempfile_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spacewarp-architecture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Per module file: the modules its code depends on, re-exports followed to
/// where an item is defined (a `pub use` only names, so it makes no edge).
fn module_graph(src: &Path) -> HashMap<Vec<String>, std::collections::BTreeSet<Vec<String>>> {
    let mut all = Vec::new();
    files(src, &mut all);
    let mut parsed = HashMap::new();
    for file in &all {
        let module = module_path(src, file);
        parsed.insert(module, syn::parse_file(&std::fs::read_to_string(file).unwrap()).unwrap());
    }
    // Per module: the names its `pub use`s bring in, as absolute paths.
    let mut names: HashMap<Vec<String>, HashMap<String, Vec<String>>> = HashMap::new();
    for (module, file) in &parsed {
        let mut p = Paths { module, out: Vec::new(), naming: true, code: Vec::new(), in_use: true };
        for item in &file.items {
            if let syn::Item::Use(u) = item {
                if matches!(u.vis, syn::Visibility::Public(_)) {
                    p.tree(Vec::new(), &u.tree, 0);
                }
            }
        }
        let map = names.entry(module.clone()).or_default();
        for (path, _) in p.out {
            if let Some(last) = path.last() {
                map.insert(last.clone(), path);
            }
        }
    }
    // The module defining what `path` names: descend into child modules, follow re-exports.
    let resolve = |path: &[String]| -> Vec<String> {
        let mut at: Vec<String> = Vec::new();
        let mut rest: Vec<String> = path.to_vec();
        for _ in 0..16 {
            let Some(first) = rest.first().cloned() else { break };
            let mut child = at.clone();
            child.push(first.clone());
            if parsed.contains_key(&child) {
                at = child;
                rest.remove(0);
            } else if let Some(target) = names.get(&at).and_then(|m| m.get(&first)) {
                let mut next = target.clone();
                next.extend(rest.drain(1..));
                at = Vec::new();
                rest = next;
            } else {
                break;
            }
        }
        at
    };
    let mut graph = HashMap::new();
    for (module, file) in &parsed {
        let mut p = Paths { module, out: Vec::new(), naming: false, code: Vec::new(), in_use: false };
        p.visit_file(file);
        let deps: std::collections::BTreeSet<Vec<String>> = p
            .code
            .iter()
            .map(|path| resolve(path))
            .filter(|m| m != module && !m.is_empty() && !module.starts_with(m))
            .collect();
        graph.insert(module.clone(), deps);
    }
    graph
}

/// No two files depend on each other, directly or through others; nor do two folders.
#[test]
fn no_cycle_between_files_or_folders() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = module_graph(&src);
    let cycles = |graph: &HashMap<Vec<String>, std::collections::BTreeSet<Vec<String>>>| {
        // A module is on a cycle when it reaches itself.
        let mut found = Vec::new();
        for start in graph.keys() {
            let mut stack: Vec<Vec<String>> = graph[start].iter().cloned().collect();
            let mut seen = std::collections::HashSet::new();
            while let Some(m) = stack.pop() {
                if &m == start {
                    found.push(start.join("::"));
                    break;
                }
                if seen.insert(m.clone()) {
                    stack.extend(graph.get(&m).into_iter().flatten().cloned());
                }
            }
        }
        found.sort();
        found
    };
    // The one cycle by nature: a recipe entry (`Spec`, the registry's enum)
    // may be a blend or a composition of entries (`recipe/combine.rs`), so the
    // two types hold each other.
    let by_nature = ["recipe::combine", "recipe::registry"];
    let files: Vec<String> = cycles(&graph).into_iter().filter(|m| !by_nature.contains(&m.as_str())).collect();
    assert!(files.is_empty(), "files on a cycle of dependencies: {files:?}");
    // Folders: the first segment of each module.
    let mut folders: HashMap<Vec<String>, std::collections::BTreeSet<Vec<String>>> = HashMap::new();
    for (m, deps) in &graph {
        let top = m.iter().take(1).cloned().collect::<Vec<_>>();
        let entry = folders.entry(top.clone()).or_default();
        entry.extend(
            deps.iter().map(|d| d.iter().take(1).cloned().collect::<Vec<_>>()).filter(|d| *d != top && !d.is_empty()),
        );
    }
    let tops = cycles(&folders);
    assert!(tops.is_empty(), "folders on a cycle of dependencies: {tops:?}");
}
