//! Shared fixtures: small worlds written inline so every test states its geometry.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails
#![allow(dead_code)]

use slamnav_world::World;

/// A 20 × 20 m hall, 2.5 m high, walls textured with posters, plus `extra` TOML appended.
pub fn hall(extra: &str) -> World {
    let text = format!(
        r#"
name = "hall"
ceiling_height_m = 2.5
camera_height_m = 0.45
floor = "floor"
ceiling = "ceiling"
[surfaces.floor]
kind = "tiles"
[surfaces.ceiling]
kind = "plain"
[surfaces.wall]
kind = "posters"
seed = 1
[[walls]]
start = [-10.0, -10.0]
end = [10.0, -10.0]
surface = "wall"
[[walls]]
start = [10.0, -10.0]
end = [10.0, 10.0]
surface = "wall"
[[walls]]
start = [10.0, 10.0]
end = [-10.0, 10.0]
surface = "wall"
[[walls]]
start = [-10.0, 10.0]
end = [-10.0, -10.0]
surface = "wall"
[[spawn]]
name = "all"
min = [-9.0, -9.0]
max = [9.0, 9.0]
{extra}
"#
    );
    World::from_toml(&text, "hall.toml").expect("fixture world is valid")
}
