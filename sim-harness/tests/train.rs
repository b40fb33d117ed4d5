//! The training loop end to end on a tiny budget: a run killed half-way resumes from its
//! checkpoint, writes its CSVs and curve, and its actor exports to a `.policy` that verifies
//! against the checkpoint and loads in the runtime.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::policy::{load_actor, write_policy};
use slamnav_sim::experiment::export::{load_checkpoint_actor, verify};
use slamnav_sim::experiment::run::Run;
use slamnav_sim::experiment::train::{Quiet, train};
use slamnav_sim::method::MethodConfig;

const TINY: &str = r#"
method = "ours-24"
world = "gallery"
pose_source = "slam"
[observation]
variant = "full"
regions = 24
[reward]
kind = "dynamic-rpe"
[episode]
max_steps = 40
[training]
total_steps = 240
envs = 2
warmup_steps = 60
buffer_capacity = 1000
updates_per_step = 0.5
checkpoint_every_steps = 80
eval_every_steps = 120
eval_episodes = 1
[training.learner]
actor_hidden = [32, 32]
critic_hidden = [32, 32]
batch_size = 16
"#;

/// The tiny run with observation standardisation on: its statistics are fitted once, kept over a
/// resume, and folded into the exported actor.
fn tiny_normalised() -> String {
    TINY.replace("[training]\n", "[training]\nnormalize_observations = true\n")
}

#[test]
fn a_run_resumes_exports_and_loads_in_the_runtime() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, tiny_normalised()).unwrap();
    let run_dir = dir.path().join("run");
    let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
    // First session stops early, as a killed process would (at its last checkpoint).
    let p1 = train(&run, Some(120), &mut Quiet).unwrap();
    assert_eq!((p1.steps, p1.sessions, p1.finished), (120, 1, false));
    let fitted = load_checkpoint_actor(&run_dir).unwrap().normalizer.expect("fitted after the warm-up");
    assert!(Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).is_err(), "never overwrites a run");

    let run = Run::open(&run_dir).unwrap();
    let p2 = train(&run, None, &mut Quiet).unwrap();
    assert_eq!((p2.steps, p2.sessions, p2.finished), (240, 2, true));
    assert!(p2.updates > p1.updates && p2.wall_s > p1.wall_s);
    assert!(p2.episodes >= 4, "≤ 40-step episodes, 60 steps per environment and session: {}", p2.episodes);

    let eval = std::fs::read_to_string(run_dir.join("eval.csv")).unwrap();
    let steps: Vec<&str> = eval.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(steps, vec!["0", "120", "240"], "evaluations at 0, every 120 steps and at the end");
    assert!(run_dir.join("learning-curve.png").exists());
    for s in [80, 160, 240] {
        assert!(run_dir.join(format!("checkpoints/step-{s:09}/networks.safetensors")).exists(), "snapshot {s}");
    }

    let ckpt = load_checkpoint_actor(&run_dir).unwrap();
    assert_eq!(ckpt.steps, 240);
    assert_eq!(ckpt.normalizer.as_ref(), Some(&fitted), "a resumed run keeps its statistics");
    let body = ckpt.policy_body().unwrap();
    let policy = dir.path().join("tiny.policy");
    write_policy(&policy, &body).unwrap();
    let worst = verify(&ckpt, &body, 1000, 1).unwrap();
    assert!(worst <= 1e-5, "frozen actor differs from the checkpoint by {worst}");
    let (loaded, mut actor) = load_actor(&policy, &ckpt.method.observation_spec()).unwrap();
    assert_eq!(loaded.provenance.training_steps, 240);
    let a = actor.act(&vec![0.1; loaded.observation.dims()]).unwrap();
    assert!(a.iter().all(|v| v.abs() <= 1.0));

    // An earlier snapshot is a different actor, and verify says so.
    let early = load_checkpoint_actor(&run_dir.join("checkpoints/step-000000080")).unwrap();
    assert_eq!(early.steps, 80);
    assert!(verify(&early, &body, 100, 1).unwrap() > 1e-5);
}

/// Asks to stop after a number of steps, as the binary does after SIGINT.
struct StopAfter(u32);

impl slamnav_sim::experiment::train::Reporter for StopAfter {
    fn should_stop(&mut self) -> bool {
        self.0 = self.0.saturating_sub(1);
        self.0 == 0
    }
}

#[test]
fn an_interrupted_session_checkpoints_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run_dir = dir.path().join("run");
    let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
    let p = train(&run, None, &mut StopAfter(25)).unwrap();
    assert_eq!((p.steps, p.finished), (50, false), "25 steps of two environments, then a checkpoint");
    let saved = Run::open(&run_dir).unwrap().progress().unwrap().unwrap();
    assert_eq!(saved.steps, 50, "the checkpoint holds the interrupted step, not the last interval");
    let p2 = train(&Run::open(&run_dir).unwrap(), None, &mut Quiet).unwrap();
    assert_eq!((p2.steps, p2.sessions, p2.finished), (240, 2, true));

    // Networks trained on raw observations cannot be switched to standardised ones mid-run.
    let config = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(&config, text.replace("normalize_observations = false", "normalize_observations = true")).unwrap();
    let e = train(&Run::open(&run_dir).unwrap(), None, &mut Quiet).unwrap_err().to_string();
    assert!(e.contains("normalize_observations") && e.contains("new run"), "{e}");
}

#[test]
fn a_training_time_limit_shortens_training_episodes_only() {
    let episodes = |limit: Option<u32>| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = dir.path().join("tiny.toml");
        let mut text = TINY.replace("max_steps = 40", "max_steps = 400");
        if let Some(l) = limit {
            text = text.replace("[training]\n", &format!("[training]\nmax_episode_steps = {l}\n"));
        }
        std::fs::write(&cfg, text).unwrap();
        let run = Run::create(&dir.path().join("run"), MethodConfig::load(&cfg).unwrap()).unwrap();
        train(&run, None, &mut Quiet).unwrap().episodes
    };
    let limited = episodes(Some(20));
    assert!(limited >= 12, "120 steps per environment in ≤ 20-step episodes: {limited}");
    assert!(limited > episodes(None), "the limit is what ends them");

    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("zero.toml");
    std::fs::write(&cfg, TINY.replace("[training]\n", "[training]\nmax_episode_steps = 0\n")).unwrap();
    let e = MethodConfig::load(&cfg).and_then(|m| Run::create(&dir.path().join("run"), m)).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("training.max_episode_steps"), "{e}");
}

/// The curriculum reads the run's clock, the control periods `progress.json` counts, whatever
/// the decision period and across a resume: every training episode in `episodes.csv` was drawn
/// with the band the schedule gives at the period count when it started.
#[test]
fn the_curriculum_runs_on_the_control_period_clock_across_resumes() {
    use slamnav_sim::learn::config::GoalCurriculum;
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    let text = TINY
        .replace("max_steps = 40", "max_steps = 40\naction_repeat = 5")
        .replace("total_steps = 240", "total_steps = 480")
        .replace(
            "[training.learner]",
            "[training.goal_curriculum]\nstart_max_goal_m = 1.2\nramp_steps = 240\n[training.learner]",
        );
    std::fs::write(&cfg, text).unwrap();
    let run_dir = dir.path().join("run");
    let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
    let first = train(&run, Some(240), &mut Quiet).unwrap();
    let last = train(&Run::open(&run_dir).unwrap(), None, &mut Quiet).unwrap();
    assert_eq!((first.steps, last.steps), (240, 480));

    let curriculum = GoalCurriculum { start_max_goal_m: 1.2, ramp_steps: 240 };
    let csv = std::fs::read_to_string(run_dir.join("episodes.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            ["clock", "max_goal_m", "goal_m", "periods", "decisions"]
                .iter()
                .map(|c| cells[col(c)].parse::<f64>().unwrap())
                .collect()
        })
        .collect();
    assert!(rows.len() >= 8, "≤ 40-period episodes over 480 periods: {} rows", rows.len());
    for r in &rows {
        let (clock, band, goal, periods, decisions) = (r[0], r[1], r[2], r[3], r[4]);
        assert!(clock <= 480.0);
        assert!((band - curriculum.sampler_at(clock as u64).max_goal_m).abs() < 1e-9, "band at clock {clock}: {band}");
        assert!(goal <= band + 1e-9, "goal {goal} m beyond the band {band} m");
        assert!(decisions * 5.0 >= periods && periods > 0.0, "a decision holds 5 periods: {decisions} / {periods}");
    }
    // Every environment starts an episode at least every 40 periods plus one 5-period decision,
    // i.e. every 2 × 45 on the clock of two environments; counting decisions instead of
    // periods would leave the clock at a fifth of the run (≤ 96).
    let latest = rows.iter().map(|r| r[0]).fold(0.0, f64::max);
    assert!(latest >= 480.0 - 2.0 * 45.0, "the last episodes start near the end of the 480-period run, clock {latest}");
    let total: f64 = rows.iter().map(|r| r[3]).sum();
    assert!(total <= 480.0, "episodes.csv counts {total} periods, more than the run ran");
    assert!(rows.iter().any(|r| r[0] >= 240.0 && r[1] == 5.0), "the full 1–5 m band is reached after the ramp");
}

/// A kill between the checkpoint swap's two renames leaves `checkpoint.old/` and a complete
/// `checkpoint.tmp/` and no `checkpoint/`; rows logged after the checkpoint would repeat. The
/// next session installs the newer checkpoint, continues from its step, and logs every step
/// once. A second trainer on the folder is refused while one holds it, and a changed budget is
/// what a later resume trains to.
#[test]
fn a_run_killed_inside_the_checkpoint_swap_resumes_without_loss_or_repeats() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let run_dir = dir.path().join("run");
    let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
    let p1 = train(&run, Some(160), &mut Quiet).unwrap();
    assert_eq!(p1.steps, 160);

    // The state of a kill between the renames, with a row the lost session logged after it.
    std::fs::rename(run_dir.join("checkpoint"), run_dir.join("checkpoint.tmp")).unwrap();
    std::fs::create_dir_all(run_dir.join("checkpoint.old")).unwrap();
    std::fs::write(run_dir.join("checkpoint.old/progress.json"), "{\"steps\": 80}").unwrap();
    let eval_csv = run_dir.join("eval.csv");
    let logged = std::fs::read_to_string(&eval_csv).unwrap();
    std::fs::write(&eval_csv, format!("{logged}999,1.0\n")).unwrap();

    let mut run = Run::open(&run_dir).unwrap();
    let lock = run.lock().unwrap();
    let e =
        slamnav_sim::experiment::train::train(&Run::open(&run_dir).unwrap(), None, &mut Quiet).unwrap_err().to_string();
    assert!(e.contains("is being trained by process"), "a second trainer is refused: {e}");
    run.set_total_steps(320, &lock).unwrap();
    let p2 = slamnav_sim::experiment::train::train_locked(&run, &lock, Some(80), &mut Quiet).unwrap();
    assert_eq!((p2.steps, p2.sessions), (240, 2), "continued from the newer checkpoint, not from 0 or 80");
    assert!(!run_dir.join("checkpoint.tmp").exists() && !run_dir.join("checkpoint.old").exists());
    drop(lock);

    let steps: Vec<u64> = std::fs::read_to_string(&eval_csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(!steps.contains(&999), "the lost session's row is dropped");
    assert_eq!(steps, vec![0, 120, 240], "every evaluation logged once, in order");
    let p3 = train(&Run::open(&run_dir).unwrap(), None, &mut Quiet).unwrap();
    assert_eq!((p3.steps, p3.finished), (320, true), "the recorded budget, not the preset's 240");
}

/// With `overlap_updates` the learner's updates run while the environments step: a run does
/// the same number of updates as without it (updates due before a checkpoint are run first),
/// and two such runs end with the same networks (the schedule is fixed, not a race).
#[test]
fn overlapped_updates_keep_the_update_count_and_are_reproducible() {
    let run = |overlap: bool| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = dir.path().join("tiny.toml");
        std::fs::write(&cfg, TINY.replace("[training]\n", &format!("[training]\noverlap_updates = {overlap}\n")))
            .unwrap();
        let run_dir = dir.path().join("run");
        let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
        let p = train(&run, None, &mut Quiet).unwrap();
        (p, load_checkpoint_actor(&run_dir).unwrap().weights)
    };
    let (sequential, sequential_actor) = run(false);
    let (overlapped, overlapped_actor) = run(true);
    let (again, again_actor) = run(true);
    assert_eq!((overlapped.steps, overlapped.updates), (sequential.steps, sequential.updates));
    assert!(overlapped.updates > 0);
    assert_eq!((again.updates, again.episodes), (overlapped.updates, overlapped.episodes));
    assert_eq!(again_actor, overlapped_actor, "overlapped training is reproducible");
    assert_ne!(overlapped_actor, sequential_actor, "the acting actor is one decision older, so the runs differ");
}

/// Round-robin stepping (no barrier between the environments) is reproducible, with and
/// without overlapped updates, and trains the same budget with the same number of updates as
/// lock-step; the runs differ from lock-step's, since actions are chosen at other moments.
#[test]
fn round_robin_stepping_is_reproducible_and_keeps_the_budget() {
    let run = |extra: &str| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = dir.path().join("tiny.toml");
        std::fs::write(&cfg, TINY.replace("[training]\n", &format!("[training]\n{extra}"))).unwrap();
        let run_dir = dir.path().join("run");
        let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
        let p = train(&run, None, &mut Quiet).unwrap();
        (p, load_checkpoint_actor(&run_dir).unwrap().weights)
    };
    let (lock_step, lock_step_actor) = run("");
    for overlap in [false, true] {
        let extra = format!("stepping = \"round-robin\"\noverlap_updates = {overlap}\n");
        let (first, first_actor) = run(&extra);
        let (again, again_actor) = run(&extra);
        assert!(first.finished && first.steps >= 240, "{first:?}");
        assert!(first.updates > 0);
        // Both stepping modes earn updates_per_step per decision; they may end a decision apart.
        assert!(first.updates.abs_diff(lock_step.updates) <= 2, "{} vs {}", first.updates, lock_step.updates);
        assert_eq!((again.steps, again.updates, again.episodes), (first.steps, first.updates, first.episodes));
        assert_eq!(again_actor, first_actor, "round-robin training (overlap {overlap}) is reproducible");
        assert_ne!(first_actor, lock_step_actor, "actions are chosen at other moments than in lock-step");
    }
}

/// With hindsight relabelling, every finished episode adds relabelled decisions to the replay
/// buffer, among them arrivals (a goal at a place the robot reached); `progress.json` counts both.
#[test]
fn hindsight_relabelling_stores_arrivals_the_episodes_never_had() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("her.toml");
    let text =
        TINY.replace("[training.learner]", "[training.hindsight]\nrelabelled_per_decision = 2\n[training.learner]");
    std::fs::write(&cfg, text).unwrap();
    let run = Run::create(&dir.path().join("run"), MethodConfig::load(&cfg).unwrap()).unwrap();
    let p = train(&run, None, &mut Quiet).unwrap();
    assert!(p.episodes >= 4, "{}", p.episodes);
    assert!(p.relabelled > 0, "no decision relabelled over {} episodes", p.episodes);
    assert!(p.relabelled_arrivals > 0 && p.relabelled_arrivals <= p.relabelled, "{p:?}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.dir.join("checkpoint/progress.json")).unwrap()).unwrap();
    assert_eq!(saved["relabelled"], p.relabelled);
}

/// The warm-up's controller acts as `baseline`'s does on the same observations, one per
/// environment, and forgets an episode when it ends; unset, the warm-up stays uniform random.
#[test]
fn a_warm_up_controller_acts_as_the_baseline_does() {
    use slamnav_runtime::encode::ObservationSpec;
    use slamnav_sim::baseline::{GreedyConfig, GreedyController};
    use slamnav_sim::eval::Controller;
    use slamnav_sim::experiment::train::WarmupActor;
    use slamnav_sim::learn::config::WarmupController;
    use slamnav_util::rng::SplitMix64;

    let spec = ObservationSpec::paper(12);
    let dims = spec.dims();
    let k = spec.target_offset();
    // Goals ahead-left, ahead-right and behind; clear depth everywhere.
    let obs = |bearing: f32| {
        let mut o = vec![1.0; dims];
        o[k] = 0.6;
        o[k + 1] = bearing;
        o
    };
    let mut warmup = WarmupActor::new(Some(WarmupController::Greedy), &spec, 2).unwrap();
    let mut reference =
        [GreedyController::new(&spec, GreedyConfig::default()), GreedyController::new(&spec, GreedyConfig::default())];
    let mut rng = SplitMix64::new(1);
    for (t, bearings) in [[0.2, -0.3], [0.9, 0.1], [-0.8, 0.0]].into_iter().enumerate() {
        let mut batch: Vec<Vec<f32>> = bearings.iter().map(|&b| obs(b)).collect();
        if t == 0 {
            // A wall 0.4 m ahead of the first robot: its controller starts an avoidance turn,
            // state that the end of its episode must clear.
            batch[0][k + 2..k + 2 + spec.depth_bins].fill(0.1);
        }
        let got = warmup.act(&batch, &mut rng);
        let want: Vec<[f32; 2]> = reference.iter_mut().zip(&batch).map(|(c, o)| c.act(o)).collect();
        assert_eq!(got, want, "decision {t}");
        if t == 1 {
            assert!(reference[0].avoiding(), "the wall started an avoidance manoeuvre");
            warmup.episode_ended(0);
            reference[0].reset();
        }
    }
    let mut random = WarmupActor::new(None, &spec, 2).unwrap();
    let a = random.act(&[obs(0.0), obs(0.0)], &mut SplitMix64::new(7));
    assert!(a.iter().flatten().all(|v| (-1.0..=1.0).contains(v)) && a[0] != a[1]);
    // The SLAM-aware controller needs the map-point state.
    assert!(WarmupActor::new(Some(WarmupController::Aware), &ObservationSpec::naive(), 1).is_err());
    WarmupActor::new(Some(WarmupController::Aware), &spec, 1).unwrap();
}

/// A run whose warm-up is driven by the greedy controller trains to its end.
#[test]
fn a_run_with_a_greedy_warm_up_trains() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("greedy.toml");
    std::fs::write(&cfg, TINY.replace("[training.learner]", "warmup_controller = \"greedy\"\n[training.learner]"))
        .unwrap();
    let method = MethodConfig::load(&cfg).unwrap();
    assert_eq!(method.training.warmup_controller, Some(slamnav_sim::learn::config::WarmupController::Greedy));
    let run = Run::create(&dir.path().join("run"), method).unwrap();
    let p = train(&run, None, &mut Quiet).unwrap();
    assert!(p.finished && p.episodes >= 4, "{p:?}");
}

/// A buffer of 10¹² transitions (a typo of a few zeros) is refused before anything is
/// allocated, naming the estimate and the key to lower, instead of aborting the process.
#[test]
fn a_buffer_beyond_the_machines_memory_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("huge.toml");
    std::fs::write(&cfg, TINY.replace("buffer_capacity = 1000", "buffer_capacity = 1000000000000")).unwrap();
    let run = Run::create(&dir.path().join("run"), MethodConfig::load(&cfg).unwrap()).unwrap();
    let e = train(&run, None, &mut Quiet).unwrap_err().to_string();
    assert!(e.contains("GiB available") && e.contains("training.buffer_capacity"), "{e}");
}
