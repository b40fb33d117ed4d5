//! Build-script helper shared by `world/build.rs` and `sim-harness/build.rs`: a table of the
//! files of a `configs/` folder, each embedded with `include_str!`, written into `OUT_DIR` for
//! the crate to `include!`. A file added to the folder ships without touching code.

use std::path::PathBuf;

/// The files of `../configs/<folder>` (relative to the crate) ending in `.<ext>`, as (file stem,
/// absolute path), sorted by stem; the build reruns when the folder changes.
pub fn files(folder: &str, ext: &str) -> Vec<(String, PathBuf)> {
    let dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default()).join("../configs").join(folder);
    println!("cargo::rerun-if-changed={}", dir.display());
    let mut files: Vec<(String, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == ext))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.to_string(), p.canonicalize().ok()?)))
        .collect();
    files.sort();
    files
}

/// Writes `&[ row, … ]` into `OUT_DIR/<name>`, one row per entry: `row(stem, include)` where
/// `include` is the `include_str!(…)` expression of the file.
pub fn write_table(name: &str, entries: &[(String, PathBuf)], row: impl Fn(&str, &str) -> String) {
    let mut code = String::from("&[\n");
    for (stem, path) in entries {
        let include = format!("include_str!({:?})", path.display().to_string());
        code.push_str(&format!("    {},\n", row(stem, &include)));
    }
    code.push(']');
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default()).join(name);
    std::fs::write(&out, code).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
}
