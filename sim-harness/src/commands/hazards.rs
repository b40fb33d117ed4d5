//! `slamnav-sim hazards`: a world's SLAM-hazard map ([`crate::hazard`]), drawn over its floor
//! plan, and how many of a controller's losses on the evaluation set (greedy-slam's, or a
//! trained policy's) a different heading would have avoided.

use crate::SimError;
use crate::commands::baseline::{self, BaselineKind, BaselineReport};
use crate::eval::EpisodeRecord;
use crate::hazard::{self, HazardMap, LossSite, ViewCounter};
use crate::mapview::MapView;
use crate::mdp::env::Outcome;
use crate::mdp::env::PoseSource;
use nalgebra::{Isometry2, Point2, Vector2};
use serde::Serialize;
use slamnav_runtime::policy::PolicyBody;
use slamnav_world::{CameraConfig, EpisodeSpec, RobotConfig, World};
use std::path::Path;

/// A world's hazard figures, and avoidability when a controller was run.
#[derive(Debug, Clone, Serialize)]
pub struct HazardFigures {
    pub world: String,
    pub world_version: u32,
    pub width: u32,
    pub height: u32,
    pub threshold: usize,
    pub reachable_cells: usize,
    pub reachable_floor_m2: f64,
    /// Share of the reachable floor where every heading is hazardous.
    pub blind_floor_share: f64,
    /// Mean share of hazardous headings over the reachable floor.
    pub hazardous_heading_share: f64,
    /// What drove the episodes: `greedy-slam`, or a policy file (None: the map alone).
    pub controller: Option<String>,
    /// Episodes run (0: the map alone).
    pub episodes: usize,
    pub controller_success: Option<f64>,
    /// The controller's losses (SLAM lost) and where they happened.
    pub losses: Vec<LossSite>,
    /// Share of the losses with a safe heading within ±90° of the goal at the last tracked pose.
    pub avoidability: Option<f64>,
    /// Median keypoints with depth in the view from the last tracked pose of the losses.
    pub loss_view_with_depth_median: Option<f64>,
    pub map_wall_s: f64,
}

/// The hazard map, and with `set` non-empty the driver's losses on it.
pub struct HazardRun {
    pub map: HazardMap,
    pub figures: HazardFigures,
    /// The driven episodes (with trajectories); empty for the map alone.
    pub episodes: Vec<EpisodeRecord>,
}

/// What drives the episodes whose losses the map judges.
pub enum Driver<'a> {
    /// The hand-written controller that heads for the goal on SLAM's pose (calibration's).
    GreedySlam,
    /// A trained policy, with the pose its method sees.
    Policy { body: &'a PolicyBody, name: &'a str, pose_source: PoseSource },
}

/// A controller's episodes on a set, as the figures read them.
#[derive(Clone, Copy)]
pub struct Driven<'a> {
    pub controller: &'a str,
    pub success_rate: f64,
    /// With trajectories, in the set's order.
    pub episodes: &'a [EpisodeRecord],
}

impl<'a> From<&'a BaselineReport> for Driven<'a> {
    fn from(r: &'a BaselineReport) -> Self {
        Self { controller: &r.controller, success_rate: r.summary.success_rate, episodes: &r.episodes_detail }
    }
}

pub fn run(
    world: &World,
    camera: CameraConfig,
    set: &[EpisodeSpec],
    threads: usize,
    driver: &Driver,
) -> Result<HazardRun, SimError> {
    let robot = RobotConfig::default();
    let t0 = std::time::Instant::now();
    let map = HazardMap::compute(world, camera, robot, threads)?;
    let map_wall_s = t0.elapsed().as_secs_f64();
    if set.is_empty() {
        let figures = figures(world, camera, &map, set, None, map_wall_s)?;
        return Ok(HazardRun { map, figures, episodes: Vec::new() });
    }
    let (controller, success_rate, episodes) = match driver {
        Driver::GreedySlam => {
            let r = baseline::run(world.clone(), camera, BaselineKind::GreedySlam, set, threads, true)?;
            (r.controller, r.summary.success_rate, r.episodes_detail)
        }
        Driver::Policy { body, name, pose_source } => {
            let cameras = crate::commands::evaluate::EvalCamera { policy: camera, wider: None };
            let r =
                crate::commands::evaluate::run(body, name, world.clone(), cameras, *pose_source, set, threads, true)?;
            (name.to_string(), r.summary.success_rate, r.records)
        }
    };
    let driven = Driven { controller: &controller, success_rate, episodes: &episodes };
    let figures = figures(world, camera, &map, set, Some(driven), map_wall_s)?;
    Ok(HazardRun { map, figures, episodes })
}

/// The figures of a map and, when given, a controller's episodes on `set` (with trajectories).
pub fn figures(
    world: &World,
    camera: CameraConfig,
    map: &HazardMap,
    set: &[EpisodeSpec],
    driven: Option<Driven>,
    map_wall_s: f64,
) -> Result<HazardFigures, SimError> {
    let losses = match driven {
        Some(d) => loss_sites(world, camera, map, set, d.episodes)?,
        None => Vec::new(),
    };
    let mut views: Vec<f64> = losses.iter().map(|s| f64::from(s.view.with_depth)).collect();
    let cell_area = map.cell_m * map.cell_m;
    Ok(HazardFigures {
        world: world.name.clone(),
        world_version: world.version,
        width: map.width,
        height: map.height,
        threshold: map.threshold,
        reachable_cells: map.cells.len(),
        reachable_floor_m2: map.cells.len() as f64 * cell_area,
        blind_floor_share: map.blind_floor_share(),
        hazardous_heading_share: map.hazardous_heading_share(),
        controller: driven.map(|d| d.controller.to_string()),
        episodes: driven.map_or(0, |d| d.episodes.len()),
        controller_success: driven.map(|d| d.success_rate),
        avoidability: hazard::avoidability(&losses),
        loss_view_with_depth_median: (!views.is_empty()).then(|| crate::commands::median(&mut views)),
        losses,
        map_wall_s,
    })
}

/// Where each SLAM loss of a controller's episodes happened, and whether a heading towards the
/// goal was safe there.
pub fn loss_sites(
    world: &World,
    camera: CameraConfig,
    map: &HazardMap,
    set: &[EpisodeSpec],
    episodes: &[EpisodeRecord],
) -> Result<Vec<LossSite>, SimError> {
    let mut counter = ViewCounter::new(camera, RobotConfig::default());
    let mut sites = Vec::new();
    for e in episodes.iter().filter(|e| e.outcome == Outcome::SlamLost) {
        let (Some(truth), Some(estimate)) = (&e.truth, &e.estimate) else {
            return Err(SimError::Invalid("avoidability needs the episodes' trajectories".into()));
        };
        let spec =
            set.get(e.index).ok_or_else(|| SimError::Invalid(format!("episode {} is not in the set", e.index)))?;
        let Some(last) = hazard::last_tracked(truth, estimate) else { continue };
        let p = Point2::new(last[0], last[1]);
        let goal = Point2::new(spec.goal[0], spec.goal[1]);
        let view = counter.count(world, Isometry2::new(p.coords, last[2]));
        let avoidable = map.safe_heading_towards(&p, &goal).unwrap_or(false);
        sites.push(LossSite { episode: e.index, last_tracked: last, goal: spec.goal, view, avoidable });
    }
    Ok(sites)
}

/// The map drawn over the floor plan: each reachable cell coloured by its share of hazardous
/// headings (green: none, red: all).
pub fn draw(world: &World, map: &HazardMap) -> Result<MapView, SimError> {
    let mut view = MapView::new(world)?;
    let h = map.cell_m / 2.0;
    for c in &map.cells {
        let (x, y) = (c.centre[0], c.centre[1]);
        let corners = [
            Point2::new(x - h, y - h),
            Point2::new(x + h, y - h),
            Point2::new(x + h, y + h),
            Point2::new(x - h, y + h),
        ];
        view.fill(&corners, hazard::share_colour(c.hazardous_share(map.threshold)));
    }
    view.draw_walls(world);
    Ok(view)
}

/// Most loss episodes drawn by [`draw_losses`].
const MAX_LOSS_PLOTS: usize = 8;

/// Draws up to eight avoidable losses into `dir` as `loss-NNN.png`: the controller's true path
/// (red) over the hazard map, its last tracked pose, the goal, and the safe headings there
/// within ±90° of the goal (blue rays). Returns the number drawn.
pub fn draw_losses(dir: &Path, world: &World, run: &HazardRun, set: &[EpisodeSpec]) -> Result<usize, SimError> {
    const PATH_RGBA: [u8; 4] = [200, 40, 40, 255];
    const SAFE_RGBA: [u8; 4] = [30, 90, 200, 255];
    const GOAL_RGBA: [u8; 4] = [20, 160, 60, 255];
    const GOAL_RADIUS_M: f64 = 0.5;
    const RAY_M: f64 = 0.8;
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.display().to_string(), source })?;
    let robot = RobotConfig::default().radius_m;
    let hfov = slamnav_world::camera::XTION_HFOV_DEG.to_radians();
    let mut drawn = 0;
    for site in run.figures.losses.iter().filter(|s| s.avoidable).take(MAX_LOSS_PLOTS) {
        let Some(record) = run.episodes.iter().find(|e| e.index == site.episode) else { continue };
        let Some(spec) = set.get(site.episode) else { continue };
        let mut view = draw(world, &run.map)?;
        let goal = Point2::new(spec.goal[0], spec.goal[1]);
        view.circle(goal, GOAL_RADIUS_M, [20, 160, 60, 50], Some(GOAL_RGBA));
        if let Some(truth) = &record.truth {
            let pts: Vec<Point2<f64>> = truth.iter().map(|p| Point2::new(p[0], p[1])).collect();
            view.polyline(&pts, PATH_RGBA, 2.0);
        }
        let p = Point2::new(site.last_tracked[0], site.last_tracked[1]);
        for k in run.map.safe_headings_towards(&p, &goal).unwrap_or_default() {
            view.polyline(&[p, p + hazard::heading_vector(k, run.map.headings) * RAY_M], SAFE_RGBA, 1.5);
        }
        let start = Isometry2::new(Vector2::new(spec.start[0], spec.start[1]), spec.start[2]);
        view.robot(&start, robot, hfov, [90, 90, 90, 255]);
        view.robot(&Isometry2::new(p.coords, site.last_tracked[2]), robot, hfov, PATH_RGBA);
        view.save(&dir.join(format!("loss-{:03}.png", site.episode)))?;
        drawn += 1;
    }
    Ok(drawn)
}

/// Markdown lines of the figures.
pub fn markdown(f: &HazardFigures) -> String {
    let pct = |x: f64| format!("{:.0} %", 100.0 * x);
    let mut s = format!(
        "**{}** (world version {}, {} × {}, a heading is hazardous below {} keypoints with depth)\n\n| figure | value |\n|---|---|\n",
        f.world, f.world_version, f.width, f.height, f.threshold
    );
    s += &format!("| reachable floor | {:.1} m² ({} cells) |\n", f.reachable_floor_m2, f.reachable_cells);
    s += &format!("| floor where every heading is hazardous | {} |\n", pct(f.blind_floor_share));
    s += &format!("| hazardous headings, mean over the floor | {} |\n", pct(f.hazardous_heading_share));
    if let (Some(who), true) = (&f.controller, f.episodes > 0) {
        s += &format!(
            "| {who} success ({} episodes) | {} |\n",
            f.episodes,
            f.controller_success.map_or("n/a".into(), pct)
        );
        s += &format!("| {who} losses | {} |\n", f.losses.len());
        s += &format!(
            "| avoidable losses (a safe heading within ±90° of the goal) | {} |\n",
            f.avoidability.map_or("n/a".into(), pct)
        );
        s += &format!(
            "| keypoints with depth at the last tracked pose, median | {} |\n",
            f.loss_view_with_depth_median.map_or("n/a".into(), |m| format!("{m:.0}"))
        );
    }
    s
}
