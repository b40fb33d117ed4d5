//! The project stands alone: nothing in the tree reads or cites material outside it (the paper's
//! design notes or a sibling folder), so that a clone is the whole of what it documents.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_tests::workspace;
use std::path::{Path, PathBuf};

/// Folders that are not the project's own text: build outputs, local run folders, VCS state.
const SKIPPED_DIRS: [&str; 5] = ["target", "runs", ".git", ".venv", "node_modules"];
/// Extensions of the files a reader or the build reads.
const TEXT_EXTENSIONS: [&str; 10] = ["rs", "md", "toml", "json5", "py", "sh", "yml", "yaml", "txt", "service"];
/// What must not appear: a citation of design notes that are not shipped, or a path out of the
/// tree.
const FORBIDDEN: [&str; 2] = ["DESIGN.md", "../shared"];

fn text_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            if !SKIPPED_DIRS.contains(&name.as_str()) {
                text_files(&path, out);
            }
        } else if path.extension().and_then(|e| e.to_str()).is_some_and(|e| TEXT_EXTENSIONS.contains(&e)) {
            out.push(path);
        }
    }
}

#[test]
fn no_file_cites_material_outside_the_tree() {
    let root = workspace();
    let mut files = Vec::new();
    text_files(&root, &mut files);
    assert!(files.len() > 50, "found only {} text files under {}", files.len(), root.display());
    let this_file = Path::new(file!()).file_name().map(|n| n.to_os_string());
    let mut offenders = Vec::new();
    for file in &files {
        if file.file_name().map(|n| n.to_os_string()) == this_file {
            continue; // names the forbidden strings to look for them
        }
        let Ok(text) = std::fs::read_to_string(file) else { continue };
        for (n, line) in text.lines().enumerate() {
            if FORBIDDEN.iter().any(|f| line.contains(f)) {
                offenders.push(format!("{}:{}: {}", file.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(offenders.is_empty(), "the project cites material outside it:\n{}", offenders.join("\n"));
}
