//! Embeds every committed episode set of `configs/eval/` (`W.json`: world W's evaluation set,
//! `W.validation.json`: its validation set) so that `--world W` finds its sets without the
//! source tree: a set added there ships without touching code. Likewise the method presets of
//! `configs/train/`, so that a policy's method names its preset (and its pose source).

#[path = "../build-support/embed.rs"]
mod embed;

fn main() {
    let sets = embed::files("eval", "json");
    embed::write_table("shipped_sets.rs", &sets, |stem, include| match stem.strip_suffix(".validation") {
        Some(world) => format!("({world:?}, Split::Validation, {include})"),
        None => format!("({stem:?}, Split::Evaluation, {include})"),
    });
    let presets = embed::files("train", "toml");
    embed::write_table("shipped_presets.rs", &presets, |name, include| format!("({name:?}, {include})"));
}
