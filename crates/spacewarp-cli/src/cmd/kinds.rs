//! `spacewarp kinds` and `spacewarp schema`: the catalogue of recipe kinds.

use super::Outcome;
use crate::{out, Failure};
use spacewarp::recipe::{kind_info, Recipe, CATALOGUE, KINDS};

/// Prints every kind, or `only`, with its parameters.
pub fn run(only: Option<&str>) -> Outcome {
    let kinds: Vec<_> = match only {
        Some(k) => vec![kind_info(k)
            .ok_or_else(|| Failure::Input(format!("unknown kind `{k}`: choose one of {}", KINDS.join(", "))))?],
        None => CATALOGUE.iter().collect(),
    };
    for k in kinds {
        out!("{}\n    {} (survey {}).", k.name, k.summary, k.section);
        for p in k.params() {
            let status = if p.required {
                "required".to_string()
            } else if let Some(d) = &p.default {
                format!("default {d}")
            } else {
                "optional".to_string()
            };
            out!("    {:<14} {status:<20} {}", p.name, p.doc.replace('\n', " "));
        }
        out!();
    }
    Ok(())
}

/// Prints the JSON Schema of recipes.
pub fn schema() -> Outcome {
    let s = serde_json::to_string_pretty(&Recipe::json_schema()).map_err(|e| Failure::Internal(e.to_string()))?;
    out!("{s}");
    Ok(())
}
