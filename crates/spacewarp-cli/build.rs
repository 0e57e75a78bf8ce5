//! Lists every example recipe (`examples/recipes/*.toml`) for the command,
//! which carries them in its binary: the gallery draws those with a
//! `[gallery]` table, and `spacewarp bench --kind` times them. A new example
//! recipe is picked up without an edit here.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR")?);
    let dir = manifest.join("../../examples/recipes");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut recipes: Vec<(String, PathBuf)> = Vec::new();
    for entry in std::fs::read_dir(&dir)? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "toml") {
            if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
                recipes.push((stem.to_string(), std::fs::canonicalize(&path)?));
            }
        }
    }
    recipes.sort();
    let mut out = String::from(
        "/// Every example recipe: its file stem and its text, by name.\npub const RECIPES: &[(&str, &str)] = &[\n",
    );
    for (stem, path) in &recipes {
        writeln!(out, "    ({stem:?}, include_str!({:?})),", path.display().to_string())?;
    }
    out.push_str("];\n");
    let target = Path::new(&std::env::var("OUT_DIR")?).join("recipes.rs");
    std::fs::write(target, out)?;
    Ok(())
}
