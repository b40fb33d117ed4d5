//! Embeds every committed episode set of `configs/eval/` (`W.json`: world W's evaluation set,
//! `W.validation.json`: its validation set) so that `--world W` finds its sets without the
//! source tree: a set added there ships without touching code.

use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default()).join("../configs/eval");
    println!("cargo::rerun-if-changed={}", dir.display());
    let mut sets: Vec<(String, &str, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "json"))
        .filter_map(|p| {
            let stem = p.file_stem()?.to_str()?.to_string();
            let (world, split) = match stem.strip_suffix(".validation") {
                Some(w) => (w.to_string(), "Validation"),
                None => (stem, "Evaluation"),
            };
            Some((world, split, p.canonicalize().ok()?))
        })
        .collect();
    sets.sort();
    let mut code = String::from("&[\n");
    for (world, split, path) in &sets {
        code.push_str(&format!("    ({world:?}, Split::{split}, include_str!({:?})),\n", path.display().to_string()));
    }
    code.push(']');
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default()).join("shipped_sets.rs");
    std::fs::write(&out, code).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}
