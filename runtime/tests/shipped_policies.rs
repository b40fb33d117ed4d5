//! Every policy shipped in `configs/policies/` loads in the runtime, matches the encoder of its
//! own observation spec, says which method it is, and acts within its limits.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::encode::Encoder;
use slamnav_runtime::policy::load_actor;
use std::path::PathBuf;

#[test]
fn shipped_policies_load_and_act() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/policies");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "policy"))
        .collect();
    files.sort();
    let names: Vec<String> = files.iter().map(|p| p.file_stem().unwrap().to_string_lossy().into_owned()).collect();
    for method in ["ours-24", "np-slam", "np-gt"] {
        assert!(names.iter().any(|n| n == method), "configs/policies/{method}.policy is missing: {names:?}");
    }
    for (path, name) in files.iter().zip(&names) {
        let spec = slamnav_runtime::policy::read_policy(path).unwrap().observation;
        let (body, mut actor) = load_actor(path, &spec).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&body.provenance.method, name, "{name}: the file is named after its method");
        assert!(body.provenance.training_steps > 0, "{name}: trained");
        assert!((1..=50).contains(&body.action.action_repeat), "{name}: action repeat");
        // A wider camera is cropped to the policy's view and scaled to this (format 4).
        let image = body.training_image.unwrap_or_else(|| panic!("{name}: no training image size"));
        assert_eq!((image.width, image.height), (320, 240), "{name}: the presets train at 320 × 240");
        let dims = Encoder::new(spec).unwrap().dims();
        assert_eq!(actor.input_dims(), dims, "{name}: input size is the encoder's");
        for fill in [0.0f32, 0.5, -0.5, 1.0] {
            let a = actor.act(&vec![fill; dims]).unwrap_or_else(|| panic!("{name}: no action"));
            assert!(a.iter().all(|v| v.is_finite() && v.abs() <= 1.0), "{name}: action {a:?} out of [-1, 1]");
        }
    }
}
