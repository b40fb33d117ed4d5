//! The SLAM-hazard map: for every cell of a world's reachable floor and a ring of headings,
//! whether the camera's view there holds enough keypoints with depth for tracking to hold.
//!
//! Tracking is lost when too few map points are matched as inliers, and only keypoints with a
//! valid depth become map points while the robot turns in place (no parallax to triangulate the
//! others). A view that runs out of keypoints with depth — a plain surface close up, or texture
//! beyond the depth range — is therefore where SLAM is lost whatever the controller does. The
//! map says where those views are, so that a world's difficulty can be judged before any
//! controller drives it: a loss that every route passes through cannot be avoided by a policy,
//! one next to a safe heading can.
//!
//! The counting is the tracker's own: its ORB extractor with the settings it uses at the
//! image's size, and its depth rule (`slamnav_slam::frame::keypoint_depth`, which
//! `Frame::new` reads keypoint depth with).

use crate::SimError;
use nalgebra::{Isometry2, Point2, Vector2};
use serde::Serialize;
use slamnav_slam::frame::keypoint_depth;
use slamnav_slam::image::GrayImage;
use slamnav_slam::orb::{Descriptor, KeyPoint, OrbExtractor};
use slamnav_slam::tracker::TrackerConfig;
use slamnav_world::sampler::OccupancyGrid;
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RgbdImage, RobotConfig, World};
use std::f64::consts::TAU;

/// Side of one floor cell, metres.
pub const CELL_M: f64 = 0.25;
/// Headings per cell, evenly spaced from east (0 rad) counter-clockwise.
pub const HEADINGS: usize = 32;
/// A view with fewer keypoints with depth than this is hazardous: twice the 30 inlier map points
/// below which tracking is lost (ORB-SLAM2's rule, the tracker's at every size), since not every
/// keypoint with depth is matched as an inlier. Measured where greedy-slam lost tracking: the
/// view from its last tracked pose held a median of 55 keypoints with depth on env1 (25 losses
/// in 40 episodes) and 53 on env2 (33 losses, with the tracker before the consistency check's
/// persistence), at 320 × 240.
pub const MIN_DEPTH_KEYPOINTS: usize = 60;
/// Half-width of the cone of headings around the goal bearing that avoidability accepts: any
/// heading that still makes progress towards the goal.
pub const AVOID_HALF_ANGLE_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// What the tracker's extractor finds in one view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ViewCount {
    pub keypoints: u32,
    /// Keypoints with a valid depth under them: the ones that can become map points.
    pub with_depth: u32,
}

/// Renders views and counts their keypoints with depth, as the tracker would see them.
pub struct ViewCounter {
    renderer: Renderer,
    image: RgbdImage,
    gray: GrayImage,
    /// The frame's depth in metres, as the tracker takes it.
    depth_m: Vec<f32>,
    extractor: OrbExtractor,
    robot: RobotConfig,
    keypoints: Vec<KeyPoint>,
    descriptors: Vec<Descriptor>,
}

impl ViewCounter {
    pub fn new(camera: CameraConfig, robot: RobotConfig) -> Self {
        let renderer = Renderer::new(camera);
        let image = renderer.new_image();
        let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
        Self {
            renderer,
            image,
            gray: GrayImage::new(w as usize, h as usize),
            depth_m: vec![0.0; w as usize * h as usize],
            extractor: OrbExtractor::new(TrackerConfig::for_image(w).orb),
            robot,
            keypoints: Vec::new(),
            descriptors: Vec::new(),
        }
    }

    /// The view of a robot standing at `world_from_robot` (its camera at the robot's mount).
    pub fn count(&mut self, world: &World, world_from_robot: Isometry2<f64>) -> ViewCount {
        let world_from_camera = DiffDrive::new(self.robot, world_from_robot).world_from_camera(world);
        self.renderer.render(world, &world_from_camera, 0, &mut self.image);
        self.gray.data.copy_from_slice(&self.image.gray);
        self.extractor.extract(&self.gray, &mut self.keypoints, &mut self.descriptors);
        self.image.depth_m(&mut self.depth_m);
        let w = self.image.width as usize;
        let with_depth = self.keypoints.iter().filter(|k| keypoint_depth(&self.depth_m, w, k) > 0.0).count();
        ViewCount { keypoints: self.keypoints.len() as u32, with_depth: with_depth as u32 }
    }
}

/// One reachable floor cell and its views.
#[derive(Debug, Clone, Serialize)]
pub struct HazardCell {
    /// Centre of the cell [x, y], metres.
    pub centre: [f64; 2],
    /// Keypoints with depth per heading (heading k of n faces k·2π/n rad).
    pub with_depth: Vec<u32>,
}

impl HazardCell {
    pub fn hazardous(&self, heading: usize, threshold: usize) -> bool {
        self.with_depth.get(heading).is_none_or(|&n| (n as usize) < threshold)
    }

    /// Share of the cell's headings that are hazardous.
    pub fn hazardous_share(&self, threshold: usize) -> f64 {
        let n = self.with_depth.len().max(1);
        (0..self.with_depth.len()).filter(|&k| self.hazardous(k, threshold)).count() as f64 / n as f64
    }
}

/// The hazard map of one world at one camera size.
#[derive(Debug, Clone, Serialize)]
pub struct HazardMap {
    pub world: String,
    pub world_version: u32,
    pub width: u32,
    pub height: u32,
    pub cell_m: f64,
    pub headings: usize,
    pub threshold: usize,
    /// Lower-left corner of the cell lattice, metres.
    pub origin: [f64; 2],
    pub columns: usize,
    pub rows: usize,
    /// Reachable cells, row by row from the south-west.
    pub cells: Vec<HazardCell>,
    /// Index into `cells` per lattice position (None: not reachable), row-major.
    #[serde(skip)]
    index: Vec<Option<usize>>,
}

impl HazardMap {
    /// Renders every reachable cell's views on `threads` threads, at [`CELL_M`] and
    /// [`HEADINGS`]. A cell is reachable when the robot's disk fits at its centre and the centre
    /// connects to a spawn region.
    pub fn compute(world: &World, camera: CameraConfig, robot: RobotConfig, threads: usize) -> Result<Self, SimError> {
        Self::compute_with(world, camera, robot, CELL_M, HEADINGS, threads)
    }

    /// [`Self::compute`] at another cell size and heading count (a coarse map for a quick look).
    pub fn compute_with(
        world: &World,
        camera: CameraConfig,
        robot: RobotConfig,
        cell_m: f64,
        headings: usize,
        threads: usize,
    ) -> Result<Self, SimError> {
        if !(cell_m.is_finite() && cell_m > 0.0) || headings == 0 {
            return Err(SimError::Invalid(format!("hazard map: cell {cell_m} m, {headings} headings")));
        }
        if world.spawn.is_empty() {
            return Err(SimError::Invalid(format!("world '{}' has no spawn region", world.name)));
        }
        let grid = OccupancyGrid::new(world, robot.radius_m, slamnav_world::SamplerConfig::default().resolution_m);
        let reachable = grid.reachable(&world.spawn);
        let (lo, hi) = world.bounds();
        let columns = ((hi.x - lo.x) / cell_m).ceil().max(1.0) as usize;
        let rows = ((hi.y - lo.y) / cell_m).ceil().max(1.0) as usize;
        let centre =
            |c: usize, r: usize| Point2::new(lo.x + (c as f64 + 0.5) * cell_m, lo.y + (r as f64 + 0.5) * cell_m);
        let mut index = vec![None; columns * rows];
        let mut centres = Vec::new();
        for r in 0..rows {
            for c in 0..columns {
                let p = centre(c, r);
                if reachable(&p) {
                    index[r * columns + c] = Some(centres.len());
                    centres.push(p);
                }
            }
        }
        let threads = threads.clamp(1, centres.len().max(1));
        let chunk = centres.len().div_ceil(threads).max(1);
        let counts: Vec<Vec<u32>> = std::thread::scope(|scope| {
            let workers: Vec<_> = centres
                .chunks(chunk)
                .map(|part| {
                    scope.spawn(move || {
                        let mut counter = ViewCounter::new(camera, robot);
                        part.iter()
                            .map(|p| {
                                (0..headings)
                                    .map(|k| {
                                        let yaw = heading_yaw(k, headings);
                                        counter.count(world, Isometry2::new(p.coords, yaw)).with_depth
                                    })
                                    .collect::<Vec<u32>>()
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            workers.into_iter().map(|w| w.join()).collect::<Result<Vec<_>, _>>()
        })
        .map_err(|_| SimError::Invalid("a hazard-map worker thread panicked".into()))?
        .into_iter()
        .flatten()
        .collect();
        let cells =
            centres.iter().zip(counts).map(|(p, with_depth)| HazardCell { centre: [p.x, p.y], with_depth }).collect();
        Ok(Self {
            world: world.name.clone(),
            world_version: world.version,
            width: camera.intrinsics.width,
            height: camera.intrinsics.height,
            cell_m,
            headings,
            threshold: MIN_DEPTH_KEYPOINTS,
            origin: [lo.x, lo.y],
            columns,
            rows,
            cells,
            index,
        })
    }

    /// The reachable cell holding `p`, if any.
    pub fn cell_at(&self, p: &Point2<f64>) -> Option<&HazardCell> {
        let c = ((p.x - self.origin[0]) / self.cell_m).floor();
        let r = ((p.y - self.origin[1]) / self.cell_m).floor();
        if c < 0.0 || r < 0.0 || c >= self.columns as f64 || r >= self.rows as f64 {
            return None;
        }
        self.index[r as usize * self.columns + c as usize].map(|i| &self.cells[i])
    }

    /// The reachable cell nearest to `p` (a pose may sit in a cell whose centre the robot's
    /// disk does not fit).
    pub fn nearest_cell(&self, p: &Point2<f64>) -> Option<&HazardCell> {
        self.cell_at(p).or_else(|| {
            self.cells.iter().min_by(|a, b| {
                let d = |c: &HazardCell| (c.centre[0] - p.x).powi(2) + (c.centre[1] - p.y).powi(2);
                d(a).total_cmp(&d(b))
            })
        })
    }

    /// Share of the reachable floor where every heading is hazardous: places no heading
    /// can keep tracking from.
    pub fn blind_floor_share(&self) -> f64 {
        let blind = self.cells.iter().filter(|c| c.hazardous_share(self.threshold) >= 1.0).count();
        blind as f64 / self.cells.len().max(1) as f64
    }

    /// Mean share of hazardous headings over the reachable floor.
    pub fn hazardous_heading_share(&self) -> f64 {
        let sum: f64 = self.cells.iter().map(|c| c.hazardous_share(self.threshold)).sum();
        sum / self.cells.len().max(1) as f64
    }

    /// Whether, standing at `p`, some heading within ±`AVOID_HALF_ANGLE_RAD` of the bearing to
    /// `goal` is not hazardous (None when `p` is on no reachable cell).
    pub fn safe_heading_towards(&self, p: &Point2<f64>, goal: &Point2<f64>) -> Option<bool> {
        self.safe_headings_towards(p, goal).map(|safe| !safe.is_empty())
    }

    /// The headings within ±`AVOID_HALF_ANGLE_RAD` of the bearing to `goal` that are not
    /// hazardous at `p` (None when `p` is on no reachable cell).
    pub fn safe_headings_towards(&self, p: &Point2<f64>, goal: &Point2<f64>) -> Option<Vec<usize>> {
        let cell = self.nearest_cell(p)?;
        let bearing = (goal.y - p.y).atan2(goal.x - p.x);
        Some(
            (0..self.headings)
                .filter(|&k| {
                    angle_between(heading_yaw(k, self.headings), bearing) <= AVOID_HALF_ANGLE_RAD + 1e-9
                        && !cell.hazardous(k, self.threshold)
                })
                .collect(),
        )
    }
}

/// Yaw of heading `k` of `headings`, radians.
pub fn heading_yaw(k: usize, headings: usize) -> f64 {
    k as f64 * TAU / headings.max(1) as f64
}

fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Where a loss happened and whether it was avoidable.
#[derive(Debug, Clone, Serialize)]
pub struct LossSite {
    pub episode: usize,
    /// True pose [x, y, yaw] at the last period SLAM still had a pose.
    pub last_tracked: [f64; 3],
    pub goal: [f64; 2],
    /// Keypoints with depth in the view from the last tracked pose.
    pub view: ViewCount,
    /// A heading within ±90° of the goal bearing there is not hazardous.
    pub avoidable: bool,
}

/// The last pose SLAM tracked in an episode: the true pose of the last step whose estimate is
/// finite (the start pose when SLAM never had one after it).
pub fn last_tracked(truth: &[[f64; 3]], estimate: &[[f64; 3]]) -> Option<[f64; 3]> {
    let last = estimate.iter().rposition(|e| e.iter().all(|v| v.is_finite()));
    match last {
        Some(i) => truth.get(i).copied(),
        None => truth.first().copied(),
    }
}

/// Share of the losses that were avoidable (None without losses).
pub fn avoidability(sites: &[LossSite]) -> Option<f64> {
    (!sites.is_empty()).then(|| sites.iter().filter(|s| s.avoidable).count() as f64 / sites.len() as f64)
}

/// Colour of a cell by its share of hazardous headings: green (none) through yellow to red (all).
pub fn share_colour(share: f64) -> [u8; 4] {
    let s = share.clamp(0.0, 1.0);
    let (r, g) = if s < 0.5 { (2.0 * s, 1.0) } else { (1.0, 2.0 * (1.0 - s)) };
    [(40.0 + 200.0 * r) as u8, (40.0 + 160.0 * g) as u8, 50, 150]
}

/// Unit vector of heading `k` of `headings`, for drawing.
pub fn heading_vector(k: usize, headings: usize) -> Vector2<f64> {
    let a = heading_yaw(k, headings);
    Vector2::new(a.cos(), a.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 12 × 12 m room of plain walls with one book-covered box (1.2 m square, 1.6 m tall) at
    /// its centre (6, 6).
    const BOX_ROOM: &str = r#"
name = "box-room"
ceiling_height_m = 2.5
camera_height_m = 0.45
floor = "plain"
ceiling = "plain"
[surfaces.plain]
kind = "plain"
[surfaces.books]
kind = "books"
seed = 7
[[walls]]
start = [0.0, 0.0]
end = [12.0, 0.0]
surface = "plain"
[[walls]]
start = [12.0, 0.0]
end = [12.0, 12.0]
surface = "plain"
[[walls]]
start = [12.0, 12.0]
end = [0.0, 12.0]
surface = "plain"
[[walls]]
start = [0.0, 12.0]
end = [0.0, 0.0]
surface = "plain"
[[boxes]]
rect = { centre = [6.0, 6.0], size = [1.2, 1.2] }
height_m = 1.6
surface = "books"
[[spawn]]
name = "room"
min = [0.5, 0.5]
max = [11.5, 11.5]
"#;

    fn world() -> World {
        World::from_toml(BOX_ROOM, "box-room.toml").expect("test world parses")
    }

    fn counter() -> ViewCounter {
        ViewCounter::new(CameraConfig::xtion(320, 240), RobotConfig::default())
    }

    #[test]
    fn textured_box_close_up_has_keypoints_with_depth() {
        let w = world();
        // 1.4 m west of the box's face, facing east at it.
        let v = counter().count(&w, Isometry2::new(Vector2::new(4.0, 6.0), 0.0));
        assert!(v.with_depth as usize >= 3 * MIN_DEPTH_KEYPOINTS, "{v:?}");
        assert!(v.with_depth <= v.keypoints);
    }

    #[test]
    fn plain_wall_is_hazardous() {
        let w = world();
        // 1.5 m from the plain west wall, facing it, the box behind.
        let v = counter().count(&w, Isometry2::new(Vector2::new(1.5, 6.0), std::f64::consts::PI));
        assert!((v.with_depth as usize) < MIN_DEPTH_KEYPOINTS, "{v:?}");
    }

    #[test]
    fn texture_beyond_the_depth_range_has_keypoints_but_no_depth() {
        let w = world();
        // 4.9 m from the box's west face (beyond the 4 m depth range), facing it.
        let v = counter().count(&w, Isometry2::new(Vector2::new(0.5, 6.0), 0.0));
        assert!(v.keypoints as usize >= MIN_DEPTH_KEYPOINTS, "the far texture is seen: {v:?}");
        assert!((v.with_depth as usize) < MIN_DEPTH_KEYPOINTS, "but has no depth: {v:?}");
    }

    /// An 8 × 4 m room of plain walls with the book box near its east end, at (6.8, 2.0).
    fn long_room() -> World {
        let text = BOX_ROOM
            .replace("[12.0, 0.0]", "[8.0, 0.0]")
            .replace("[12.0, 12.0]", "[8.0, 4.0]")
            .replace("[0.0, 12.0]", "[0.0, 4.0]")
            .replace("centre = [6.0, 6.0], size = [1.2, 1.2]", "centre = [6.8, 2.0], size = [1.0, 1.0]")
            .replace("max = [11.5, 11.5]", "max = [7.5, 3.5]");
        World::from_toml(&text, "long-room.toml").expect("test world parses")
    }

    #[test]
    fn map_marks_headings_towards_the_box_safe_and_away_hazardous() {
        let w = long_room();
        // Half-metre cells and 8 headings keep the test quick; the counting is the same.
        let (cell, headings) = (0.5, 8);
        let map = HazardMap::compute_with(&w, CameraConfig::xtion(320, 240), RobotConfig::default(), cell, headings, 2)
            .expect("map");
        assert_eq!(map.headings, 8);
        // Cells inside the box are not reachable; cells in the open are.
        assert!(map.cell_at(&Point2::new(6.8, 2.0)).is_none());
        let west_of_box = map.cell_at(&Point2::new(4.6, 2.1)).expect("reachable");
        let (east, west) = (0, headings / 2);
        assert!(!west_of_box.hazardous(east, map.threshold), "{:?}", west_of_box.with_depth);
        assert!(west_of_box.hazardous(west, map.threshold), "{:?}", west_of_box.with_depth);
        // At the west end the box is beyond the depth range and the walls are plain.
        let far = map.cell_at(&Point2::new(0.7, 2.1)).expect("reachable");
        assert_eq!(far.hazardous_share(map.threshold), 1.0, "{:?}", far.with_depth);
        assert!(map.blind_floor_share() > 0.0 && map.blind_floor_share() < 1.0);
        // A goal beyond the box from the cell west of it: facing it keeps the box in view.
        assert_eq!(map.safe_heading_towards(&Point2::new(4.6, 2.1), &Point2::new(7.6, 3.5)), Some(true));
        // From the west end, no heading holds tracking.
        assert_eq!(map.safe_heading_towards(&Point2::new(0.7, 2.1), &Point2::new(3.0, 2.0)), Some(false));
    }

    #[test]
    fn last_tracked_is_the_truth_at_the_last_finite_estimate() {
        let truth = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let nan = [f64::NAN; 3];
        assert_eq!(last_tracked(&truth, &[[0.0; 3], [1.0, 0.0, 0.0], nan]), Some([1.0, 0.0, 0.0]));
        assert_eq!(last_tracked(&truth, &[nan, nan, nan]), Some([0.0, 0.0, 0.0]));
    }

    #[test]
    fn angles_wrap() {
        assert!((angle_between(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
        assert!((angle_between(heading_yaw(HEADINGS / 4, HEADINGS), std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    }
}
