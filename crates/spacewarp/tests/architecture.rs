//! The dependency rule of the library's modules (see the crate docs): the
//! shared core uses no family, a family of the survey's taxonomy uses the core
//! and the families before it (point, curve, surface, lattice, blend), and only
//! the registry (`recipe`) sees them all. This test reads every `crate::…`
//! path in the shipped code of each file (test modules excluded) and fails on
//! the first that breaks the rule.

use std::path::{Path, PathBuf};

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

/// The top-level module a source file belongs to (`point/twist.rs` → `point`).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.trim_end_matches(".rs").to_string()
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

#[test]
fn dependencies_run_one_way() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    assert!(all.len() > 40, "found {} files", all.len());
    let mut broken = Vec::new();
    for file in &all {
        let from = module_of(&src, file);
        let text = std::fs::read_to_string(file).unwrap();
        let shipped = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
        for (n, line) in shipped.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            let mut rest = code;
            while let Some(i) = rest.find("crate::") {
                rest = &rest[i + 7..];
                let to: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                // `crate::{Aabb, …}`, `crate::deform_normal`: the root's re-exports of the core.
                if !(FAMILIES.contains(&to.as_str()) || CORE.contains(&to.as_str()) || to == "recipe") {
                    continue;
                }
                if !allowed(&from, &to) {
                    broken.push(format!("{}:{}: {from} uses {to}", file.display(), n + 1));
                }
            }
        }
    }
    assert!(broken.is_empty(), "dependencies against the rule:\n{}", broken.join("\n"));
}

#[test]
fn the_rule_itself() {
    assert!(allowed("blend", "lattice") && allowed("blend", "curve") && allowed("lattice", "math"));
    assert!(!allowed("lattice", "blend") && !allowed("point", "blend") && !allowed("math", "point"));
    assert!(!allowed("point", "recipe") && allowed("recipe", "blend"));
}
