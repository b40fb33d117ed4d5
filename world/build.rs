//! Embeds every world file of `configs/worlds/` (the shipped worlds) so that binaries load them
//! by name without the source tree: a world added there ships without touching code.

#[path = "../build-support/embed.rs"]
mod embed;

fn main() {
    let worlds = embed::files("worlds", "toml");
    embed::write_table("shipped_worlds.rs", &worlds, |name, include| format!("({name:?}, {include})"));
}
