//! Running a controller over a fixed evaluation set and summarising the outcomes (paper §4.1,
//! eq. 10). Used by the baseline, by evaluation during training and by `eval`.
//!
//! Episodes run on worker threads, but each episode's result depends only on its spec and the
//! controller, so the records are the same whatever the thread count or timing.

use crate::SimError;
use crate::mdp::env::{EpisodeConfig, NavEnv, Outcome, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::Serialize;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::policy::FrozenActor;
use slamnav_world::EpisodeSpec;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Anything that maps an observation to an action in [−1, 1]².
pub trait Controller {
    /// Called at the start of every episode (controllers with memory forget it here).
    fn reset(&mut self) {}
    fn act(&mut self, observation: &[f32]) -> [f32; 2];
}

/// A frozen actor as an evaluation controller: the robot's own inference code.
pub struct PolicyController(pub FrozenActor);

impl Controller for PolicyController {
    fn act(&mut self, observation: &[f32]) -> [f32; 2] {
        // A refused observation (never expected from the encoder) stops the robot.
        self.0.act(observation).unwrap_or([-1.0, 0.0])
    }
}

/// An environment for evaluating a controller (the reward is irrelevant there).
pub fn evaluation_env(
    world: &slamnav_world::World,
    camera: slamnav_world::CameraConfig,
    episode: EpisodeConfig,
    spec: ObservationSpec,
    pose_source: PoseSource,
) -> Result<NavEnv, SimError> {
    NavEnv::new(
        world.clone(),
        camera,
        slamnav_world::RobotConfig::default(),
        episode,
        spec,
        pose_source,
        RewardKind::Naive,
        RewardConfig::default(),
    )
}

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    pub index: usize,
    pub seed: u64,
    pub outcome: Outcome,
    pub steps: u32,
    pub path_length_m: f64,
    /// Position error of the SLAM pose at the last step (None when SLAM had no pose).
    pub final_loc_error_m: Option<f64>,
    /// True poses [x, y, yaw] per step, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<Vec<[f64; 3]>>,
    /// SLAM poses per step ([NaN; 3] while SLAM had none), when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate: Option<Vec<[f64; 3]>>,
    /// Map points tracked in the frame after each step, when trajectories are asked for: how
    /// tracking faded before a loss.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracked: Option<Vec<u32>>,
}

/// Rates over a set of episodes (each in [0, 1]) and means (None when no episode qualifies).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    pub episodes: usize,
    pub success_rate: f64,
    /// 95 % Wilson interval of the success rate.
    #[serde(default)]
    pub success_ci95: (f64, f64),
    pub collision_rate: f64,
    pub slam_lost_rate: f64,
    pub pose_diverged_rate: f64,
    pub timeout_rate: f64,
    /// Eq. 10 over the episodes that did not end in a collision and had a SLAM pose at the end.
    pub mean_final_loc_error_m: Option<f64>,
    /// The same over successful episodes only.
    pub mean_success_loc_error_m: Option<f64>,
    pub mean_path_length_m: f64,
    pub mean_time_s: f64,
}

impl Summary {
    pub fn of(records: &[EpisodeRecord], control_period_s: f64) -> Self {
        let n = records.len().max(1) as f64;
        let rate = |o: Outcome| records.iter().filter(|r| r.outcome == o).count() as f64 / n;
        let mean = |xs: Vec<f64>| (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64);
        let loc = |keep: &dyn Fn(&EpisodeRecord) -> bool| {
            mean(records.iter().filter(|r| keep(r)).filter_map(|r| r.final_loc_error_m).collect())
        };
        let wins = records.iter().filter(|r| r.outcome == Outcome::Success).count();
        Self {
            episodes: records.len(),
            success_rate: rate(Outcome::Success),
            success_ci95: slamnav_util::stats::wilson_interval(wins, records.len()),
            collision_rate: rate(Outcome::Collision),
            slam_lost_rate: rate(Outcome::SlamLost),
            pose_diverged_rate: rate(Outcome::PoseDiverged),
            timeout_rate: rate(Outcome::Timeout),
            mean_final_loc_error_m: loc(&|r| r.outcome != Outcome::Collision),
            mean_success_loc_error_m: loc(&|r| r.outcome == Outcome::Success),
            mean_path_length_m: records.iter().map(|r| r.path_length_m).sum::<f64>() / n,
            mean_time_s: records.iter().map(|r| r.steps as f64 * control_period_s).sum::<f64>() / n,
        }
    }
}

/// Runs one episode to its end.
pub fn run_episode(
    env: &mut NavEnv,
    controller: &mut dyn Controller,
    index: usize,
    spec: &EpisodeSpec,
    keep_trajectory: bool,
) -> EpisodeRecord {
    controller.reset();
    let mut obs = env.reset(spec).to_vec();
    let pose3 = |p: &nalgebra::Isometry2<f64>| [p.translation.x, p.translation.y, p.rotation.angle()];
    let mut truth = keep_trajectory.then(|| vec![pose3(&env.robot().world_from_robot)]);
    let mut estimate = keep_trajectory.then(|| vec![env.estimated_pose().map_or([f64::NAN; 3], |p| pose3(&p))]);
    let mut tracked = keep_trajectory.then(Vec::new);
    let mut path = 0.0;
    loop {
        let before = env.robot().world_from_robot.translation.vector;
        let action = controller.act(&obs);
        let r = env.step(action);
        path += (env.robot().world_from_robot.translation.vector - before).norm();
        if let Some(t) = truth.as_mut() {
            t.push(pose3(&env.robot().world_from_robot));
        }
        if let Some(e) = estimate.as_mut() {
            e.push(env.estimated_pose().map_or([f64::NAN; 3], |p| pose3(&p)));
        }
        if let Some(t) = tracked.as_mut() {
            t.push(u32::try_from(r.info.tracked_points).unwrap_or(u32::MAX));
        }
        if let Some(outcome) = r.info.outcome {
            return EpisodeRecord {
                index,
                seed: spec.seed,
                outcome,
                steps: r.info.step,
                path_length_m: path,
                final_loc_error_m: r.info.ate_m,
                truth,
                estimate,
                tracked,
            };
        }
        obs.copy_from_slice(env.observation());
    }
}

/// Runs every episode of `set` on `threads` workers, each with its own environment and
/// controller from the factories, and returns the records in set order.
pub fn run_set<E, C>(
    set: &[EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
    make_env: E,
    make_controller: C,
) -> Result<Vec<EpisodeRecord>, SimError>
where
    E: Fn() -> Result<NavEnv, SimError> + Sync,
    C: Fn() -> Box<dyn Controller> + Sync,
{
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<EpisodeRecord>>> = Mutex::new(vec![None; set.len()]);
    let threads = threads.clamp(1, set.len().max(1));
    std::thread::scope(|scope| -> Result<(), SimError> {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| -> Result<(), SimError> {
                    let mut env = make_env()?;
                    let mut controller = make_controller();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(spec) = set.get(i) else { return Ok(()) };
                        let record = run_episode(&mut env, controller.as_mut(), i, spec, keep_trajectories);
                        if let Ok(mut s) = slots.lock() {
                            s[i] = Some(record);
                        }
                    }
                })
            })
            .collect();
        for w in workers {
            w.join().map_err(|_| SimError::Invalid("an evaluation worker panicked".into()))??;
        }
        Ok(())
    })?;
    let slots = slots.into_inner().map_err(|_| SimError::Invalid("evaluation results poisoned".into()))?;
    slots
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.ok_or_else(|| SimError::Invalid(format!("episode {i} produced no result"))))
        .collect()
}

/// A frozen actor on `episodes` of `world` under `method`'s episode rules, encoder and pose
/// source (training's periodic evaluation and the results page both measure this way).
pub fn run_policy(
    method: &crate::method::MethodConfig,
    actor: &FrozenActor,
    world: &str,
    episodes: &[EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
) -> Result<Vec<EpisodeRecord>, SimError> {
    let m = crate::method::MethodConfig { world: world.into(), ..method.clone() };
    run_set(
        episodes,
        threads,
        keep_trajectories,
        || m.environment(),
        || Box::new(PolicyController(actor.clone())) as Box<dyn Controller>,
    )
}

/// Draws every unsuccessful episode of `records` into `dir` as `episode-NNN-<outcome>.png`.
pub fn plot_failures(
    dir: &std::path::Path,
    world: &slamnav_world::World,
    set: &[EpisodeSpec],
    records: &[EpisodeRecord],
) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.display().to_string(), source })?;
    for rec in records.iter().filter(|r| r.outcome != Outcome::Success) {
        let file = dir.join(format!("episode-{:03}-{:?}.png", rec.index, rec.outcome).to_lowercase());
        plot_episode(world, &set[rec.index], rec, &file)?;
    }
    Ok(())
}

/// Draws an episode's true (blue) and SLAM (orange) trajectories, start and goal on the map.
pub fn plot_episode(
    world: &slamnav_world::World,
    spec: &EpisodeSpec,
    record: &EpisodeRecord,
    path: &std::path::Path,
) -> Result<(), SimError> {
    use crate::mapview::MapView;
    use nalgebra::Point2;
    const TRUTH_RGBA: [u8; 4] = [30, 90, 200, 255];
    const SLAM_RGBA: [u8; 4] = [235, 120, 20, 255];
    const GOAL_RGBA: [u8; 4] = [20, 160, 60, 255];
    const GOAL_RADIUS_M: f64 = 0.5;
    let mut view = MapView::new(world)?;
    let pts = |poses: &[[f64; 3]]| -> Vec<Point2<f64>> {
        poses.iter().filter(|p| p[0].is_finite()).map(|p| Point2::new(p[0], p[1])).collect()
    };
    view.circle(Point2::new(spec.goal[0], spec.goal[1]), GOAL_RADIUS_M, [20, 160, 60, 50], Some(GOAL_RGBA));
    if let Some(t) = &record.truth {
        view.polyline(&pts(t), TRUTH_RGBA, 2.0);
    }
    if let Some(e) = &record.estimate {
        view.polyline(&pts(e), SLAM_RGBA, 1.5);
    }
    let start = nalgebra::Isometry2::new(nalgebra::Vector2::new(spec.start[0], spec.start[1]), spec.start[2]);
    view.robot(
        &start,
        slamnav_world::RobotConfig::default().radius_m,
        slamnav_world::camera::XTION_HFOV_DEG.to_radians(),
        TRUTH_RGBA,
    );
    if let Some(last) = record.truth.as_ref().and_then(|t| t.last()) {
        let end = nalgebra::Isometry2::new(nalgebra::Vector2::new(last[0], last[1]), last[2]);
        view.robot(
            &end,
            slamnav_world::RobotConfig::default().radius_m,
            slamnav_world::camera::XTION_HFOV_DEG.to_radians(),
            [200, 30, 30, 255],
        );
    }
    view.save(path)
}
