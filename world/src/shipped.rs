//! The worlds that ship with slamnav, embedded so that every binary can load them by name
//! without the source tree (`--world env1` as well as `--world path/to/file.toml`).

use crate::WorldError;
use crate::world::World;
use std::path::Path;

/// (name, file text) of every shipped world — each `configs/worlds/NAME.toml`, by name (the
/// build script lists the folder).
pub const SHIPPED_WORLDS: &[(&str, &str)] = include!(concat!(env!("OUT_DIR"), "/shipped_worlds.rs"));

/// Loads a world by shipped name (`env1`) or by file path.
pub fn load_world(name_or_path: &str) -> Result<World, WorldError> {
    if let Some((name, text)) = SHIPPED_WORLDS.iter().find(|(n, _)| *n == name_or_path) {
        return World::from_toml(text, &format!("configs/worlds/{name}.toml (built in)"));
    }
    let path = Path::new(name_or_path);
    if !path.exists() && path.extension().is_none() {
        // A bare name that is no file: most likely a mistyped shipped world.
        let shipped = SHIPPED_WORLDS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ");
        let source = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        return Err(WorldError::Unknown { name: name_or_path.into(), shipped, source });
    }
    World::load(path)
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_world_file_ships_under_its_own_name() {
        let names: Vec<&str> = super::SHIPPED_WORLDS.iter().map(|(n, _)| *n).collect();
        for expected in ["env1", "env2", "env3", "env1-harsh", "gallery"] {
            assert!(names.contains(&expected), "{expected} not in {names:?}");
        }
        for name in names {
            let w = super::load_world(name).unwrap();
            assert_eq!(w.name, name, "configs/worlds/{name}.toml names itself '{}'", w.name);
        }
    }

    #[test]
    fn an_unknown_world_name_lists_the_shipped_ones() {
        let e = super::load_world("env9").unwrap_err().to_string();
        assert!(e.contains("'env9'") && e.contains("env1, env1-harsh, env2, env3, gallery"), "{e}");
    }
}
