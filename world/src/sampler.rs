//! Episode sampling: collision-free start and goal poses with the goal reachable from the start.

use crate::WorldError;
use crate::world::{SpawnRegion, World};
use nalgebra::Point2;
use parry2d_f64::math::Vector as PVec;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::{ConvexPolygon, Segment};
use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;
use std::collections::VecDeque;

/// Occupancy of the plane for a disk robot: a cell is free when a disk of the inflation radius
/// centred on the cell centre touches nothing.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    pub origin: Point2<f64>,
    pub resolution_m: f64,
    pub width: usize,
    pub height: usize,
    pub inflation_m: f64,
    free: Vec<bool>,
    /// Connected-component label per cell (0 = occupied).
    label: Vec<u32>,
}

impl OccupancyGrid {
    pub fn new(world: &World, inflation_m: f64, resolution_m: f64) -> Self {
        let (lo, hi) = world.bounds();
        let pad = inflation_m + resolution_m;
        let origin = Point2::new(lo.x - pad, lo.y - pad);
        let width = (((hi.x - lo.x) + 2.0 * pad) / resolution_m).ceil() as usize + 1;
        let height = (((hi.y - lo.y) + 2.0 * pad) / resolution_m).ceil() as usize + 1;
        let mut free = vec![true; width * height];
        let centre = |ix: usize, iy: usize| {
            PVec::new(origin.x + (ix as f64 + 0.5) * resolution_m, origin.y + (iy as f64 + 0.5) * resolution_m)
        };
        // Only cells inside each obstacle's inflated bounding box can be blocked by it.
        let mut block = |min: Point2<f64>, max: Point2<f64>, dist: &dyn Fn(PVec) -> f64| {
            let ix0 = (((min.x - inflation_m - origin.x) / resolution_m).floor().max(0.0)) as usize;
            let iy0 = (((min.y - inflation_m - origin.y) / resolution_m).floor().max(0.0)) as usize;
            let ix1 = ((((max.x + inflation_m - origin.x) / resolution_m).ceil()) as usize).min(width - 1);
            let iy1 = ((((max.y + inflation_m - origin.y) / resolution_m).ceil()) as usize).min(height - 1);
            for iy in iy0..=iy1 {
                for ix in ix0..=ix1 {
                    if dist(centre(ix, iy)) <= inflation_m {
                        free[iy * width + ix] = false;
                    }
                }
            }
        };
        for w in &world.walls {
            let seg = Segment::new(PVec::new(w.start.x, w.start.y), PVec::new(w.end.x, w.end.y));
            let min = Point2::new(w.start.x.min(w.end.x), w.start.y.min(w.end.y));
            let max = Point2::new(w.start.x.max(w.end.x), w.start.y.max(w.end.y));
            block(min, max, &|p| seg.distance_to_local_point(p, true));
        }
        for f in &world.furniture {
            let pts: Vec<PVec> = f.footprint.iter().map(|p| PVec::new(p.x, p.y)).collect();
            if let Some(poly) = ConvexPolygon::from_convex_polyline(pts) {
                let min = f
                    .footprint
                    .iter()
                    .fold(Point2::new(f64::MAX, f64::MAX), |a, p| Point2::new(a.x.min(p.x), a.y.min(p.y)));
                let max = f
                    .footprint
                    .iter()
                    .fold(Point2::new(f64::MIN, f64::MIN), |a, p| Point2::new(a.x.max(p.x), a.y.max(p.y)));
                block(min, max, &|p| poly.distance_to_local_point(p, true));
            }
        }
        let mut grid = Self { origin, resolution_m, width, height, inflation_m, free, label: Vec::new() };
        grid.label_components();
        grid
    }

    pub fn cell_of(&self, p: &Point2<f64>) -> Option<(usize, usize)> {
        let ix = ((p.x - self.origin.x) / self.resolution_m).floor();
        let iy = ((p.y - self.origin.y) / self.resolution_m).floor();
        if ix < 0.0 || iy < 0.0 || ix >= self.width as f64 || iy >= self.height as f64 {
            return None;
        }
        Some((ix as usize, iy as usize))
    }

    pub fn is_free(&self, p: &Point2<f64>) -> bool {
        self.cell_of(p).map(|(x, y)| self.free[y * self.width + x]).unwrap_or(false)
    }

    /// True when a collision-free path connects the two points' cells.
    pub fn connected(&self, a: &Point2<f64>, b: &Point2<f64>) -> bool {
        match (self.cell_of(a), self.cell_of(b)) {
            (Some((ax, ay)), Some((bx, by))) => {
                let (la, lb) = (self.label[ay * self.width + ax], self.label[by * self.width + bx]);
                la != 0 && la == lb
            }
            _ => false,
        }
    }

    /// Area of the free space connected to any free cell inside the given regions, m².
    pub fn reachable_area_m2(&self, regions: &[SpawnRegion]) -> f64 {
        let labels = self.region_components(regions);
        let cells = self.label.iter().filter(|l| labels.binary_search(l).is_ok()).count();
        cells as f64 * self.resolution_m * self.resolution_m
    }

    /// A test of whether a point is free and connected to a free cell inside one of the
    /// regions: somewhere an episode's robot can be. The components are found once.
    pub fn reachable<'g>(&'g self, regions: &[SpawnRegion]) -> impl Fn(&Point2<f64>) -> bool + 'g {
        let labels = self.region_components(regions);
        move |p| {
            self.cell_of(p)
                .map(|(x, y)| self.label[y * self.width + x])
                .is_some_and(|l| l != 0 && labels.binary_search(&l).is_ok())
        }
    }

    /// Labels of the components that touch a free cell inside the regions, sorted.
    fn region_components(&self, regions: &[SpawnRegion]) -> Vec<u32> {
        let mut labels = Vec::new();
        for r in regions {
            let (Some((x0, y0)), Some((x1, y1))) = (self.cell_of(&r.min), self.cell_of(&r.max)) else { continue };
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let l = self.label[y * self.width + x];
                    if l != 0 {
                        labels.push(l);
                    }
                }
            }
        }
        labels.sort_unstable();
        labels.dedup();
        labels
    }

    /// 8-connected components; a diagonal move needs both orthogonal neighbours free, so paths
    /// never squeeze between two blocked corners.
    fn label_components(&mut self) {
        let (w, h) = (self.width, self.height);
        self.label = vec![0; w * h];
        let mut next = 1u32;
        let mut queue = VecDeque::new();
        for start in 0..w * h {
            if !self.free[start] || self.label[start] != 0 {
                continue;
            }
            self.label[start] = next;
            queue.push_back(start);
            while let Some(c) = queue.pop_front() {
                let (x, y) = ((c % w) as i64, (c / w) as i64);
                for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)] {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if !self.free[n] || self.label[n] != 0 {
                        continue;
                    }
                    if dx != 0 && dy != 0 {
                        let side_a = y as usize * w + nx as usize;
                        let side_b = ny as usize * w + x as usize;
                        if !self.free[side_a] || !self.free[side_b] {
                            continue;
                        }
                    }
                    self.label[n] = next;
                    queue.push_back(n);
                }
            }
            next += 1;
        }
    }
}

/// Rules for drawing episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SamplerConfig {
    /// Straight-line start–goal distance band, metres (paper: 1–5 m).
    pub min_goal_m: f64,
    pub max_goal_m: f64,
    /// Extra clearance beyond the robot radius for start and goal, metres.
    pub margin_m: f64,
    /// Occupancy-grid cell size, metres.
    pub resolution_m: f64,
    /// Clearance of the start position from every obstacle, metres. At least the depth camera's
    /// minimum range, so that whichever way the robot faces, the first frame has valid depth
    /// to initialise SLAM from (a robot parked against a wall would otherwise start blind).
    pub start_clearance_m: f64,
    /// Draws before giving up.
    pub max_tries: u32,
}

impl Default for SamplerConfig {
    fn default() -> Self {
        Self {
            min_goal_m: 1.0,
            max_goal_m: 5.0,
            margin_m: 0.05,
            resolution_m: 0.05,
            start_clearance_m: 0.6,
            max_tries: 100_000,
        }
    }
}

/// One episode's start pose and goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    pub seed: u64,
    /// Start pose [x, y, yaw] (m, m, rad).
    pub start: [f64; 3],
    /// Goal position [x, y] (m).
    pub goal: [f64; 2],
}

impl EpisodeSpec {
    /// The goal in the start pose's frame (x forward, y left), metres: where the robot is told
    /// to go (the runtime's `[goal]`, training's SLAM map frame). One formula for both, so that
    /// they hold the same numbers to the last bit.
    pub fn goal_in_start_frame(&self) -> [f64; 2] {
        let (dx, dy) = (self.goal[0] - self.start[0], self.goal[1] - self.start[1]);
        let (cos, sin) = (self.start[2].cos(), self.start[2].sin());
        [cos * dx + sin * dy, -sin * dx + cos * dy]
    }

    pub fn distance_m(&self) -> f64 {
        ((self.goal[0] - self.start[0]).powi(2) + (self.goal[1] - self.start[1]).powi(2)).sqrt()
    }
}

/// Draws episodes in a world for a robot of a given radius, deterministically by seed.
pub struct EpisodeSampler<'w> {
    world: &'w World,
    config: SamplerConfig,
    robot_radius_m: f64,
    grid: OccupancyGrid,
}

impl<'w> EpisodeSampler<'w> {
    pub fn new(world: &'w World, robot_radius_m: f64, config: SamplerConfig) -> Self {
        let grid = OccupancyGrid::new(world, robot_radius_m + config.margin_m, config.resolution_m);
        Self { world, config, robot_radius_m, grid }
    }

    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    fn point_ok(&self, p: &Point2<f64>) -> bool {
        self.grid.is_free(p) && self.world.clearance(p) > self.robot_radius_m + self.config.margin_m
    }

    fn draw_point(&self, rng: &mut SplitMix64) -> Point2<f64> {
        let total: f64 = self.world.spawn.iter().map(|s| s.area()).sum();
        let mut pick = rng.uniform(0.0, total);
        let mut region = &self.world.spawn[0];
        for s in &self.world.spawn {
            region = s;
            if pick < s.area() {
                break;
            }
            pick -= s.area();
        }
        Point2::new(rng.uniform(region.min.x, region.max.x), rng.uniform(region.min.y, region.max.y))
    }

    /// The episode for `seed`: start and goal in spawn regions, both collision-free with margin,
    /// `min_goal_m ≤ |goal − start| ≤ max_goal_m`, and connected through free space.
    pub fn sample(&self, seed: u64) -> Result<EpisodeSpec, WorldError> {
        let mut rng = SplitMix64::derive(seed, 0x5EED_E915);
        let c = &self.config;
        for _ in 0..c.max_tries {
            let start = self.draw_point(&mut rng);
            if !self.point_ok(&start) || self.world.clearance(&start) < c.start_clearance_m {
                continue;
            }
            let yaw = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
            // A few goals per start keeps the distance band from starving small worlds.
            for _ in 0..32 {
                let goal = self.draw_point(&mut rng);
                let d = (goal - start).norm();
                if d < c.min_goal_m || d > c.max_goal_m || !self.point_ok(&goal) || !self.grid.connected(&start, &goal)
                {
                    continue;
                }
                return Ok(EpisodeSpec { seed, start: [start.x, start.y, yaw], goal: [goal.x, goal.y] });
            }
        }
        Err(WorldError::Sampling {
            world: self.world.name.clone(),
            reason: format!("no valid start/goal pair in {} draws", c.max_tries),
        })
    }
}
