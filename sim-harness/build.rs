//! Embeds every committed episode set of `configs/eval/` (`W.json`: world W's evaluation set,
//! `W.validation.json`: its validation set) so that `--world W` finds its sets without the
//! source tree: a set added there ships without touching code. Likewise the method presets of
//! `configs/train/`, so that a policy's method names its preset (and its pose source).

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
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    let out = out_dir.join("shipped_sets.rs");
    std::fs::write(&out, code).unwrap_or_else(|e| panic!("{}: {e}", out.display()));

    let dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default()).join("../configs/train");
    println!("cargo::rerun-if-changed={}", dir.display());
    let mut presets: Vec<(String, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.to_string(), p.canonicalize().ok()?)))
        .collect();
    presets.sort();
    let mut code = String::from("&[\n");
    for (name, path) in &presets {
        code.push_str(&format!("    ({name:?}, include_str!({:?})),\n", path.display().to_string()));
    }
    code.push(']');
    let out = out_dir.join("shipped_presets.rs");
    std::fs::write(&out, code).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}
