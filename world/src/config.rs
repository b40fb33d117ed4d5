//! Reading TOML files with errors that name the file, the item and the field.

use crate::WorldError;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads and deserialises a TOML file; type errors and missing keys report the dotted path of
/// the offending item (`walls[3].start[1]`) and the line and column in the file.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, WorldError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| WorldError::Io { file: path.display().to_string(), source })?;
    parse_toml(&text, &path.display().to_string())
}

/// As [`load_toml`], for text already in memory; `file` names it in errors.
pub fn parse_toml<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, WorldError> {
    let de = toml::Deserializer::parse(text).map_err(|e| toml_error(text, file, "", &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        toml_error(text, file, &path, e.inner())
    })
}

fn toml_error(text: &str, file: &str, path: &str, e: &toml::de::Error) -> WorldError {
    let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
    WorldError::Parse {
        file: file.to_string(),
        line,
        column,
        path: if path.is_empty() || path == "." { "(top level)".to_string() } else { path.to_string() },
        message: e.message().trim().to_string(),
    }
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map(|i| offset - i).unwrap_or(offset + 1);
    (line, column)
}
