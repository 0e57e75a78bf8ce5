//! The registry (`spacewarp::recipe::CATALOGUE`, one line a kind in
//! `crates/spacewarp/src/recipe.rs`) is the one list of kinds. Each test here
//! walks it against one place a kind must also appear — the example recipes,
//! the gallery, the README's kinds table, the crate's re-exports — and a
//! failure names the file to edit and what to add there. The benchmark of
//! every kind and the recipe fuzzer read the registry and the examples
//! themselves, so a new kind needs no edit there; two tests hold them to it.

use spacewarp::recipe::{Recipe, CATALOGUE};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: cannot read: {e}"))
}

/// The `.toml` files of a folder of the repository, by stem, sorted.
fn tomls(rel: &str) -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(root().join(rel))
        .unwrap_or_else(|e| panic!("{rel}: cannot list: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.file_stem().unwrap().to_string_lossy().to_string(), p))
        .collect();
    out.sort();
    out
}

/// Every example recipe: its stem and the recipe, with the files it names read.
fn examples() -> Vec<(String, Recipe)> {
    tomls("examples/recipes")
        .into_iter()
        .map(|(stem, path)| {
            let recipe = spacewarp_mesh::run::read_recipe(&path).unwrap_or_else(|e| {
                let hint = if e.contains("unknown variant") {
                    "\nA new kind needs its line in crates/spacewarp/src/recipe/registry.rs (`registry! { … }`)."
                } else {
                    ""
                };
                panic!("{e}{hint}")
            });
            (stem, recipe)
        })
        .collect()
}

/// The example recipes that use `kind`, by stem.
fn using<'a>(examples: &'a [(String, Recipe)], kind: &str) -> Vec<&'a (String, Recipe)> {
    examples.iter().filter(|(_, r)| r.deform.iter().any(|s| s.uses(kind))).collect()
}

#[test]
fn every_kind_has_an_example_recipe() {
    let examples = examples();
    let missing: Vec<String> = CATALOGUE
        .iter()
        .filter(|k| using(&examples, k.name).is_empty())
        .map(|k| {
            format!(
                "kind `{0}`: no example recipe uses it. Add examples/recipes/{0}.toml with a [[deform]] of kind = \"{0}\" \
                 and a [gallery] table (title, cite, caption; see examples/recipes/twist.toml)",
                k.name
            )
        })
        .collect();
    assert!(missing.is_empty(), "\n{}", missing.join("\n"));
}

#[test]
fn every_kind_has_a_gallery_picture() {
    let examples = examples();
    let missing: Vec<String> = CATALOGUE
        .iter()
        .filter_map(|k| {
            let users = using(&examples, k.name);
            let drawn = users.iter().any(|(_, r)| r.gallery.is_some());
            (!drawn && !users.is_empty()).then(|| {
                format!(
                    "kind `{}`: examples/recipes/{}.toml uses it but has no [gallery] table, so the gallery does not \
                     draw it. Add one at its end: [gallery] with title, cite and caption (and base, wireframe, left \
                     where the default superellipsoid does not suit; see examples/recipes/wires.toml)",
                    k.name, users[0].0
                )
            })
        })
        .collect();
    assert!(missing.is_empty(), "\n{}", missing.join("\n"));
}

#[test]
fn every_kind_has_a_readme_row() {
    let readme = read("README.md");
    let table: Vec<&str> = readme.lines().filter(|l| l.starts_with("| `")).collect();
    let missing: Vec<String> = CATALOGUE
        .iter()
        .filter(|k| {
            let cell = format!("`{}`", k.name);
            !table.iter().any(|row| row.split('|').nth(1).is_some_and(|c| c.contains(&cell)))
        })
        .map(|k| {
            format!(
                "README.md: the kinds table has no row for `{0}`. Add `| `{0}` | {1} | {2} |` beside its family's rows",
                k.name, k.summary, k.section
            )
        })
        .collect();
    assert!(missing.is_empty(), "\n{}", missing.join("\n"));
}

/// The names a file makes public: its `pub use` items (the alias where one is given, and the original) and its `pub struct`s.
fn re_exports(rel: &str) -> BTreeSet<String> {
    fn walk(tree: &syn::UseTree, out: &mut BTreeSet<String>) {
        match tree {
            syn::UseTree::Path(p) => walk(&p.tree, out),
            syn::UseTree::Name(n) => {
                out.insert(n.ident.to_string());
            }
            syn::UseTree::Rename(r) => {
                out.insert(r.ident.to_string());
                out.insert(r.rename.to_string());
            }
            syn::UseTree::Group(g) => g.items.iter().for_each(|t| walk(t, out)),
            syn::UseTree::Glob(_) => {}
        }
    }
    let file = syn::parse_file(&read(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let mut out = BTreeSet::new();
    let public = |v: &syn::Visibility| matches!(v, syn::Visibility::Public(_));
    for item in &file.items {
        match item {
            syn::Item::Use(u) if public(&u.vis) => walk(&u.tree, &mut out),
            syn::Item::Struct(s) if public(&s.vis) => {
                out.insert(s.ident.to_string());
            }
            _ => {}
        }
    }
    out
}

#[test]
fn every_technique_is_re_exported() {
    let lib = "crates/spacewarp/src/lib.rs";
    let root_names = re_exports(lib);
    let mut missing = Vec::new();
    for k in CATALOGUE {
        let (family, ty) = k
            .technique
            .split_once("::")
            .unwrap_or_else(|| panic!("kind `{}`: technique `{}` is not `family::Type`", k.name, k.technique));
        let module = format!("crates/spacewarp/src/{family}/mod.rs");
        let alone = format!("crates/spacewarp/src/{family}.rs");
        let home = if root().join(&module).exists() { module } else { alone };
        if !re_exports(&home).contains(ty) {
            missing.push(format!(
                "{home}: kind `{}`'s technique `{ty}` is not re-exported there. Add `pub use FILE::{ty};`",
                k.name
            ));
        }
        // The root's are the registry's own (`recipe::techniques`): listed again, a name would have two homes.
        if root_names.contains(ty) {
            missing.push(format!(
                "{lib}: kind `{}`'s technique `{ty}` is listed there, but the registry line re-exports it already \
                 (`pub use recipe::techniques::*`): remove it",
                k.name
            ));
        }
    }
    assert!(
        read(lib).contains("pub use recipe::techniques::*;"),
        "{lib}: the root no longer re-exports the registry's techniques (`pub use recipe::techniques::*;`)"
    );
    assert!(missing.is_empty(), "\n{}", missing.join("\n"));
}

/// `benches/catalogue.rs` times every space kind through the registry and
/// the example recipes, so a new kind needs no benchmark edit; this holds it to that.
#[test]
fn the_catalogue_benchmark_walks_the_registry() {
    let bench = read("crates/spacewarp/benches/catalogue.rs");
    assert!(
        bench.contains("for kind in CATALOGUE") && bench.contains("examples/recipes"),
        "crates/spacewarp/benches/catalogue.rs"
    );
    let manifest = read("crates/spacewarp/Cargo.toml");
    assert!(
        manifest.contains("name = \"catalogue\""),
        "crates/spacewarp/Cargo.toml: add [[bench]] name = \"catalogue\""
    );
}

/// The recipe fuzzer starts from every example recipe, so every kind is a
/// seed with no copy in `fuzz/corpus/recipe/` (the stable smoke test runs
/// the examples through the fuzz target too).
#[test]
fn every_kind_seeds_the_recipe_fuzzer() {
    let run = read("fuzz/run.sh");
    assert!(
        run.contains("../examples/recipes") && run.contains("$(seeds \"$t\")"),
        "fuzz/run.sh: the recipe target must read examples/recipes as a seed corpus"
    );
    let smoke = read("crates/spacewarp-mesh/tests/fuzz_corpus.rs");
    assert!(
        smoke.contains("each_in(\"examples/recipes\", spacewarp_mesh::fuzz::recipe)"),
        "crates/spacewarp-mesh/tests/fuzz_corpus.rs: run the examples through the recipe target"
    );
}

/// Every example recipe reads, builds, and comes back the same through TOML
/// and JSON; each entry's `kind` is the tag it is written with.
#[test]
fn every_example_recipe_builds_and_round_trips() {
    for (stem, recipe) in examples() {
        let file = format!("examples/recipes/{stem}.toml");
        recipe.stages().unwrap_or_else(|e| panic!("{file}: {e}"));
        let again =
            Recipe::from_toml(&recipe.to_toml().unwrap()).unwrap_or_else(|e| panic!("{file}: written back: {e}"));
        assert_eq!(again, recipe, "{file}: TOML round trip");
        let json = serde_json::to_string(&recipe).unwrap();
        assert_eq!(serde_json::from_str::<Recipe>(&json).unwrap(), recipe, "{file}: JSON round trip");
        for spec in &recipe.deform {
            let tag = serde_json::to_value(spec).unwrap()["kind"].as_str().unwrap().to_string();
            assert_eq!(spec.kind(), tag, "{file}");
        }
    }
}

/// The catalogue agrees with the schema, and every kind says where the survey has it.
#[test]
fn the_catalogue_describes_every_kind() {
    let schema = serde_json::to_string(&Recipe::json_schema()).unwrap();
    for k in CATALOGUE {
        assert!(schema.contains(&format!("\"{}\"", k.name)), "the schema lacks `{}`", k.name);
        assert!(
            k.section.starts_with('§'),
            "crates/spacewarp/src/recipe.rs: kind `{}`'s section must start with § (got {:?})",
            k.name,
            k.section
        );
        assert!(!k.summary.is_empty() && !k.params().is_empty(), "kind `{}`", k.name);
    }
}
