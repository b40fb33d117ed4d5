//! Bad world files fail with errors that name the file, the item and the field.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_world::World;

const BASE: &str = r#"
name = "t"
ceiling_height_m = 2.5
camera_height_m = 0.45
floor = "f"
ceiling = "f"
[surfaces.f]
kind = "plain"
[[spawn]]
name = "s"
min = [0.0, 0.0]
max = [1.0, 1.0]
"#;

fn error_of(extra: &str) -> String {
    let text = format!("{BASE}{extra}");
    match World::from_toml(&text, "bad_world.toml") {
        Ok(_) => panic!("world should be rejected:\n{extra}"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "error '{msg}' should mention '{p}'");
    }
}

#[test]
fn unknown_surface_name() {
    let msg = error_of("[[walls]]\nstart = [0.0, 0.0]\nend = [1.0, 0.0]\nsurface = \"marble\"\n");
    assert_names(&msg, &["bad_world.toml", "walls[0]", "surface", "unknown surface 'marble'", "defined: f"]);
}

#[test]
fn unknown_surface_kind() {
    let msg = error_of("[surfaces.x]\nkind = \"velvet\"\n");
    assert_names(&msg, &["bad_world.toml", "surfaces.x.kind", "velvet"]);
}

#[test]
fn degenerate_wall() {
    let msg = error_of("[[walls]]\nstart = [1.0, 1.0]\nend = [1.0, 1.0]\nsurface = \"f\"\n");
    assert_names(&msg, &["bad_world.toml", "walls[0]", "end", "degenerate wall"]);
}

#[test]
fn unreadable_number() {
    let msg = error_of("[[walls]]\nstart = [0.0, \"one\"]\nend = [1.0, 0.0]\nsurface = \"f\"\n");
    assert_names(&msg, &["bad_world.toml", "walls[0].start[1]", "string"]);
    // And the line of the offending value.
    assert!(msg.contains(":15:"), "{msg}");
}

#[test]
fn missing_key() {
    let msg = error_of("[[walls]]\nstart = [0.0, 0.0]\nsurface = \"f\"\n");
    assert_names(&msg, &["bad_world.toml", "walls[0]", "missing field `end`"]);
}

#[test]
fn unknown_key_is_a_typo_not_ignored() {
    let msg = error_of("[[walls]]\nstart = [0.0, 0.0]\nend = [1.0, 0.0]\nsurface = \"f\"\nheigth_m = 2.0\n");
    assert_names(&msg, &["bad_world.toml", "walls[0]", "heigth_m"]);
}

#[test]
fn non_convex_furniture() {
    let msg = error_of(
        "[[boxes]]\nname = \"sofa\"\npolygon = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.3], [2.0, 1.0], [0.0, 1.0]]\nheight_m = 0.5\nsurface = \"f\"\n",
    );
    assert_names(&msg, &["bad_world.toml", "boxes[0] ('sofa')", "polygon", "convex"]);
}

#[test]
fn camera_above_ceiling() {
    let text = BASE.replace("camera_height_m = 0.45", "camera_height_m = 3.0");
    let msg = World::from_toml(&text, "bad_world.toml").unwrap_err().to_string();
    assert_names(&msg, &["bad_world.toml", "camera_height_m", "below the ceiling"]);
}

#[test]
fn missing_file_names_the_path() {
    let msg = World::load(std::path::Path::new("/nonexistent/w.toml")).unwrap_err().to_string();
    assert_names(&msg, &["/nonexistent/w.toml", "cannot read"]);
}

/// A wall 1000 m (or 1e12 m) away is refused, naming the field, before any grid over the plan
/// is allocated.
#[test]
fn coordinates_far_from_the_origin() {
    for far in ["1000.0", "1e12"] {
        let msg = error_of(&format!("[[walls]]\nstart = [0.0, 0.0]\nend = [{far}, 0.0]\nsurface = \"f\"\n"));
        assert_names(&msg, &["bad_world.toml", "walls[0]", "end", "more than 100 m from the origin"]);
    }
}
