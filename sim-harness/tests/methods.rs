//! The method presets under configs/train load, build environments and mean what they say.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::encode::{ObservationSpec, Variant};
use slamnav_sim::learn::td3::Td3Config;
use slamnav_sim::mdp::env::PoseSource;
use slamnav_sim::mdp::reward::RewardKind;
use slamnav_sim::method::MethodConfig;
use std::path::PathBuf;

fn preset(name: &str) -> MethodConfig {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/train").join(format!("{name}.toml"));
    MethodConfig::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn every_preset_loads_and_builds_an_environment() {
    let expect = [
        ("ours-24", Variant::Full, 24, PoseSource::Slam, 136),
        ("ours-16", Variant::Full, 16, PoseSource::Slam, 104),
        ("ours-36", Variant::Full, 36, PoseSource::Slam, 200),
        ("np-gt", Variant::NoPointDistribution, 24, PoseSource::GroundTruth, 24),
        ("np-slam", Variant::NoPointDistribution, 24, PoseSource::Slam, 24),
        ("p-ate", Variant::Full, 24, PoseSource::Slam, 136),
        ("fixed-threshold", Variant::Full, 24, PoseSource::Slam, 136),
    ];
    for (name, variant, regions, pose, dims) in expect {
        let m = preset(name);
        assert_eq!(m.method, name);
        assert_eq!(m.observation.variant, variant, "{name}");
        assert_eq!(m.observation.regions, regions, "{name}");
        assert_eq!(m.pose_source, pose, "{name}");
        assert_eq!(m.observation_spec().dims(), dims, "{name}");
        let env = m.environment().unwrap();
        assert_eq!(env.dims(), dims);
    }
    assert_eq!(preset("np-slam").reward, RewardKind::Naive);
    assert_eq!(preset("ours-24").reward, RewardKind::DynamicRpe);
    assert_eq!(preset("p-ate").reward, RewardKind::Ate);
    assert!(matches!(preset("fixed-threshold").reward, RewardKind::FixedRpe { threshold_m } if threshold_m > 0.0));
    // the policy's encoder identity differs between layouts and variants
    assert_ne!(preset("ours-24").observation_spec().hash(), preset("ours-16").observation_spec().hash());
    assert_ne!(preset("np-gt").observation_spec().hash(), preset("ours-24").observation_spec().hash());
}

/// Checks that preset `variant` is preset `base` plus one change: `undo` asserts the change and
/// puts `base`'s value back, after which the two must serialise identically.
fn differs_only_in(base: &str, variant: &str, undo: impl FnOnce(&mut MethodConfig, &MethodConfig)) {
    let base_cfg = preset(base);
    let mut variant_cfg = preset(variant);
    undo(&mut variant_cfg, &base_cfg);
    assert_eq!(
        toml::to_string(&variant_cfg).unwrap(),
        toml::to_string(&base_cfg).unwrap(),
        "{variant} differs from {base} in more than the one change"
    );
}

#[test]
fn the_ddpg_variant_differs_from_ours_24_only_in_the_learner() {
    differs_only_in("ours-24", "ours-24-ddpg", |ddpg, ours| {
        let l = &ddpg.training.learner;
        assert!(!l.twin_critics && l.target_noise == 0.0 && l.policy_delay == 1, "plain DDPG: {l:?}");
        ddpg.training.learner = ours.training.learner.clone();
    });
}

/// The final runs' ablation row: ours-24 with hindsight relabelling switched off, nothing else.
#[test]
fn the_hindsight_ablation_differs_from_ours_24_only_in_relabelling() {
    assert_eq!(preset("ours-24").training.hindsight.map(|h| h.relabelled_per_decision), Some(4));
    differs_only_in("ours-24", "ours-24-no-hindsight", |ablation, ours| {
        assert_eq!(ablation.training.hindsight, None);
        ablation.training.hindsight = ours.training.hindsight;
    });
}

#[test]
fn the_reward_diagnosis_is_np_slam_with_the_method_s_reward() {
    differs_only_in("np-slam", "np-slam-rpe", |diag, np| {
        assert_eq!(diag.reward, RewardKind::DynamicRpe);
        assert_eq!(diag.observation_spec().hash(), np.observation_spec().hash(), "the naive state");
        diag.reward = np.reward;
    });
}

#[test]
fn the_state_diagnosis_is_ours_24_with_np_slam_s_reward() {
    differs_only_in("ours-24", "ours-24-naive-reward", |diag, ours| {
        assert_eq!(diag.reward, preset("np-slam").reward);
        assert_eq!(diag.observation_spec().hash(), ours.observation_spec().hash(), "the method's state");
        diag.reward = ours.reward;
    });
}

#[test]
fn the_pose_penalty_variants_differ_from_ours_24_only_in_r_pose() {
    for (name, r_pose) in [("ours-24-pose-small", -1.0), ("ours-24-no-pose", 0.0)] {
        differs_only_in("ours-24", name, |variant, ours| {
            assert_eq!(variant.reward_constants.pose, r_pose, "{name}");
            variant.reward_constants.pose = ours.reward_constants.pose;
        });
    }
}

#[test]
fn the_short_episode_variant_differs_from_ours_24_only_in_the_training_time_limit() {
    differs_only_in("ours-24", "ours-24-short-episodes", |short, _| {
        assert_eq!(short.training.max_episode_steps, Some(1000));
        assert_eq!(short.episode.max_steps, 3000, "evaluations keep the paper's limit");
        short.training.max_episode_steps = None;
    });
}

#[test]
fn bad_presets_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/train/ours-24.toml"))
        .unwrap();
    let cases = [
        (good.replace("regions = 24", "regions = 20"), "observation.regions"),
        (good.replace("pose_source = \"slam\"", "pose_source = \"gps\""), "pose_source"),
        (good.replace("kind = \"dynamic-rpe\"", "kind = \"magic\""), "reward"),
        (good.replace("max_steps = 3000", "max_steps = \"many\""), "episode.max_steps"),
        (good.replace("alpha = 3.0", "alpah = 3.0"), "alpah"),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let e = MethodConfig::load(&p).unwrap_err().to_string();
        assert!(e.contains(&format!("bad{i}.toml")) && e.contains(field), "case {i}: {e}");
    }
}

/// The learner checks differ from one another only in the learner: same world, state, pose,
/// reward and budget, so their success rates compare the learners.
#[test]
fn the_learner_checks_differ_only_in_the_learner() {
    let check = |name: &str| preset(&format!("checks/gallery-learner-{name}"));
    let (paper, small, small_ln) = (check("paper"), check("small"), check("small-ln"));
    for m in [&paper, &small, &small_ln] {
        assert_eq!(m.world, "gallery");
        assert_eq!(m.pose_source, PoseSource::GroundTruth);
        assert_eq!(m.reward, RewardKind::Naive);
        assert_eq!(m.observation.variant, Variant::Full);
        assert_eq!(m.training.total_steps, paper.training.total_steps);
        assert_eq!(m.training.seed, paper.training.seed);
        assert_eq!(m.episode, paper.episode);
        m.environment().unwrap();
    }
    assert_eq!(paper.training.learner.critic_hidden, vec![512, 512]);
    assert_eq!(small.training.learner.critic_hidden, vec![256, 256]);
    assert_eq!(small.training.learner.batch_size, 128);
    assert!(!small.training.learner.critic_layer_norm);
    assert!(small_ln.training.learner.critic_layer_norm);
    let without_norm = Td3Config { critic_layer_norm: false, ..small_ln.training.learner.clone() };
    assert_eq!(without_norm, small.training.learner, "small-ln is small plus LayerNorm");
}

/// A method's observation spec is built from its camera and its action specification: the
/// field of view its intrinsics were made from, and the speed limits its policy file's action
/// carries (the runtime refuses a file in which the two differ).
#[test]
fn the_observation_spec_is_built_from_the_camera_and_the_action() {
    for name in ["ours-24", "np-slam", "checks/gallery-learner-small-ln"] {
        let m = preset(name);
        let spec = m.observation_spec();
        let action = m.episode.action_spec();
        assert_eq!((spec.max_linear_mps, spec.max_angular_radps), (action.max_linear_mps, action.max_angular_radps));
        let hfov = m.camera().intrinsics.hfov_rad().to_degrees();
        assert!((spec.camera_hfov_deg - hfov).abs() < 1e-9, "{name}: {} against {hfov}", spec.camera_hfov_deg);
        assert_eq!(spec, ObservationSpec { camera_hfov_deg: 58.0, ..spec }, "{name}: the shipped policies' value");
    }
}

/// The hindsight check is the chosen learner's check with relabelling switched on, and nothing
/// else changed.
#[test]
fn the_hindsight_check_is_the_learner_check_plus_relabelling() {
    let base = preset("checks/gallery-learner-small-ln");
    let her = preset("checks/gallery-her-small-ln");
    assert_eq!(her.training.hindsight.map(|h| h.relabelled_per_decision), Some(4));
    assert_eq!(base.training.hindsight, None);
    let mut without = her.clone();
    without.training.hindsight = None;
    assert_eq!(without, base);
}

/// Every training preset trains with the learner the check chose (small-ln: its networks,
/// batch and LayerNorm, and one update per decision), so that the methods compare at one
/// learner; the DDPG ablation changes only the algorithm.
#[test]
fn every_training_preset_uses_the_chosen_learner() {
    let chosen = preset("checks/gallery-learner-small-ln").training;
    let final_runs = preset("ours-24").training;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/train");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_suffix(".toml").map(String::from))
        .collect();
    names.sort();
    assert!(names.len() >= 14, "{names:?}");
    for name in names {
        let t = preset(&name).training;
        let l = &t.learner;
        let sizes = (&l.actor_hidden, &l.critic_hidden, l.batch_size, l.critic_layer_norm);
        let want = (
            &chosen.learner.actor_hidden,
            &chosen.learner.critic_hidden,
            chosen.learner.batch_size,
            chosen.learner.critic_layer_norm,
        );
        assert_eq!(sizes, want, "{name}");
        assert_eq!(t.updates_per_step, chosen.updates_per_step, "{name}");
        if name != "ours-24-ddpg" {
            assert_eq!(*l, chosen.learner, "{name}: only the DDPG ablation changes the algorithm");
        }
        // One budget and one schedule for every method and ablation (the final runs).
        let budget = |t: &slamnav_sim::learn::config::TrainingConfig| {
            (
                t.total_steps,
                t.envs,
                t.warmup_steps,
                t.warmup_controller,
                t.exploration_decay_steps,
                t.eval_every_steps,
                t.eval_episodes,
            )
        };
        assert_eq!(budget(&t), budget(&final_runs), "{name}");
        if name != "ours-24-no-hindsight" {
            assert_eq!(t.hindsight, final_runs.hindsight, "{name}: only the ablation switches relabelling off");
        }
    }
}
