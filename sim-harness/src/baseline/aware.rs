//! A hand-written SLAM-aware controller: the greedy controller, steered by the map points.
//!
//! It reads only what the policy reads — the full observation of the method (η(T), η(M), the
//! target and the depth scan, on the SLAM pose) — and uses the map-point distribution the way
//! the paper argues a learned policy can:
//!
//! * **keep tracked points in view**: when the points tracked in this frame fall below
//!   [`AwareConfig::warn_tracked`], stop and turn in place towards the side of the view that
//!   still holds the tracked points until tracking recovers (or a time budget runs out);
//! * **arcs along textured surfaces**: steer for the goal's bearing only when the camera would
//!   see stored map points facing it, else for the nearest heading whose view holds them;
//! * **turn the textured way round**: a turn in place towards a goal behind the robot goes
//!   towards the side of the view that holds most of the tracked points (they stay in view
//!   longest), else the way whose sectors hold stored map points, not necessarily the shorter
//!   way; a direction in which tracking faded is not tried again in the same manoeuvre;
//! * **slow down when the tracked count falls**, so the frame-to-frame change stays small.
//!
//! Obstacle avoidance is the greedy controller's, unchanged, so the two differ only in how they
//! treat localisation. It is the yardstick of how much a world's SLAM failures can be avoided by
//! path choice with the map-point information alone.

use super::{GreedyConfig, GreedyController};
use crate::SimError;
use crate::eval::Controller;
use slamnav_runtime::encode::{ETA, ObservationSpec, RINGS, Variant};
use std::f64::consts::{PI, TAU};

/// Tuning of the SLAM-aware controller (counts are map points, speeds shares of the limits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AwareConfig {
    pub greedy: GreedyConfig,
    /// Tracked points in the view's regions below which the controller turns back towards them.
    pub warn_tracked: f64,
    /// Tracked points above which it seeks the goal again (hysteresis above `warn_tracked`).
    pub resume_tracked: f64,
    /// Stored points below which a sector counts as blank when choosing a turn direction.
    pub blank_sector_points: f64,
    /// Forward speed share while tracking is weak.
    pub weak_speed: f64,
    /// Turn rate share while turning back towards tracked points.
    pub recover_turn: f64,
    /// Longest recovery, periods: a view that never holds `resume_tracked` points must not hold
    /// the robot forever.
    pub max_recover_steps: u32,
    /// Periods after a recovery before the next may start (the goal gets its turn).
    pub recover_cooldown_steps: u32,
    /// Periods driven forward, towards the textured side, when both turn directions lost
    /// tracking (a new viewpoint before trying again).
    pub reposition_steps: u32,
    /// Share of the tracked points on one side of the view above which a turn in place goes
    /// towards that side, the long way round if need be.
    pub lopsided_share: f64,
    /// Stored points a heading's view must hold to be steered along instead of the goal's.
    pub view_points: f64,
    /// Largest angle between the steered heading and the goal's bearing, radians: beyond it
    /// the controller heads for the goal whatever the view (a detour that leads away from the
    /// goal only times out).
    pub max_detour_rad: f64,
}

impl Default for AwareConfig {
    fn default() -> Self {
        Self {
            greedy: GreedyConfig::default(),
            warn_tracked: 75.0,
            resume_tracked: 110.0,
            blank_sector_points: 15.0,
            weak_speed: 0.4,
            recover_turn: 0.6,
            max_recover_steps: 40,
            recover_cooldown_steps: 40,
            reposition_steps: 60,
            lopsided_share: 0.7,
            view_points: 60.0,
            max_detour_rad: 1.2,
        }
    }
}

/// Where the observation keeps what the controller reads.
#[derive(Debug, Clone)]
struct Layout {
    sectors: usize,
    /// Half the camera's horizontal field of view, radians.
    half_fov_rad: f64,
    count_ref: f64,
    /// Offsets of the N value of η(T)'s regions left and right of straight ahead.
    tracked_left: Vec<usize>,
    tracked_right: Vec<usize>,
    /// Offset of η(M)'s first value (region 0's N).
    map_at: usize,
}

impl Layout {
    fn of(spec: &ObservationSpec) -> Result<Self, SimError> {
        if spec.variant != Variant::Full {
            return Err(SimError::Invalid("the aware controller reads the map-point state (variant = full)".into()));
        }
        let t = spec.t_regions();
        let (mut tracked_left, mut tracked_right) = (Vec::new(), Vec::new());
        for (slot, &region) in t.iter().enumerate() {
            let sector = region % spec.sectors;
            // Sector k spans [k·w, (k+1)·w) counter-clockwise from straight ahead: the first
            // half of the ring is left of the heading, the second right.
            if 2 * sector < spec.sectors {
                tracked_left.push(slot * ETA);
            } else {
                tracked_right.push(slot * ETA);
            }
        }
        Ok(Self {
            sectors: spec.sectors,
            half_fov_rad: spec.camera_hfov_deg.to_radians() / 2.0,
            count_ref: spec.count_ref,
            tracked_left,
            tracked_right,
            map_at: t.len() * ETA,
        })
    }

    /// Undoes the encoder's N → ln(1 + N) / ln(1 + count_ref).
    fn count(&self, normalised: f32) -> f64 {
        ((f64::from(normalised) * (1.0 + self.count_ref).ln()).exp() - 1.0).max(0.0)
    }

    fn tracked(&self, obs: &[f32]) -> (f64, f64) {
        let sum = |at: &[usize]| at.iter().map(|&i| self.count(obs[i])).sum::<f64>();
        (sum(&self.tracked_left), sum(&self.tracked_right))
    }

    /// Stored points in sector `k` (both rings).
    fn stored(&self, obs: &[f32], k: usize) -> f64 {
        (0..RINGS).map(|ring| self.count(obs[self.map_at + (ring * self.sectors + k) * ETA])).sum()
    }

    /// Stored points the camera would see facing `heading` (robot frame, radians): each sector's
    /// count weighted by the share of it the field of view covers.
    fn in_view(&self, obs: &[f32], heading: f64) -> f64 {
        let w = TAU / self.sectors as f64;
        (0..self.sectors)
            .map(|k| {
                // The sector's span relative to the heading, wrapped to (−π, π].
                let centre = (k as f64 + 0.5) * w - heading;
                let centre = centre.sin().atan2(centre.cos());
                let h = self.half_fov_rad;
                let overlap = ((centre + w / 2.0).min(h) - (centre - w / 2.0).max(-h)).max(0.0);
                self.stored(obs, k) * overlap / w
            })
            .sum()
    }

    /// Blank sectors a turn from straight ahead to `bearing` sweeps, turning in `direction`
    /// (+1 counter-clockwise), from the sector beside the heading to the one holding the bearing.
    fn blank_on_the_way(&self, obs: &[f32], bearing: f64, direction: f64, blank: f64) -> usize {
        let w = TAU / self.sectors as f64;
        let sweep = if direction > 0.0 { bearing.rem_euclid(TAU) } else { (-bearing).rem_euclid(TAU) };
        let steps = (sweep / w).ceil() as usize;
        (1..=steps.min(self.sectors))
            .filter(|&i| {
                let angle = direction * (i as f64 - 0.5) * w;
                let k = ((angle.rem_euclid(TAU) / w) as usize).min(self.sectors - 1);
                self.stored(obs, k) < blank
            })
            .count()
    }
}

/// Turn-rate share above which greedy's command counts as a turn (one that can lose texture).
const TURNING_SHARE: f64 = 0.2;
/// Turn-rate share of the drive to a new viewpoint: a gentle arc towards the textured side.
const REPOSITION_TURN: f64 = 0.5;

/// Headings tried across ±`max_detour_rad` of the goal's bearing (plus one).
const STEER_CANDIDATES: usize = 24;

/// What the controller remembers within an episode (all of it forgotten at the next).
#[derive(Debug, Clone, Default)]
struct Memory {
    /// Turning back towards tracked points until tracking recovers.
    recovering: bool,
    /// Periods the running recovery may still last, and periods before another may start.
    recover_left: u32,
    cooldown_left: u32,
    /// The direction of the running turn in place towards the goal (+1 left).
    turn: Option<f64>,
    /// Directions in which tracking faded during the running manoeuvre: [left, right].
    faded: [bool; 2],
    /// Periods of the drive to a new viewpoint still to go, and its turn direction.
    reposition_left: u32,
    reposition_dir: f64,
}

#[derive(Clone)]
pub struct AwareController {
    config: AwareConfig,
    greedy: GreedyController,
    layout: Layout,
    target_at: usize,
    memory: Memory,
}

impl AwareController {
    /// Fails for an observation without the map-point distribution.
    pub fn new(spec: &ObservationSpec, config: AwareConfig) -> Result<Self, SimError> {
        Ok(Self {
            config,
            greedy: GreedyController::new(spec, config.greedy),
            layout: Layout::of(spec)?,
            target_at: spec.dims() - (2 + spec.depth_bins + 2),
            memory: Memory::default(),
        })
    }

    /// The heading to steer for, relative to the robot: the goal's bearing when its view holds
    /// stored points (or when no heading near it does), else the heading nearest to it whose
    /// view does — an arc along the textured surfaces.
    fn steer_angle(&self, obs: &[f32], bearing: f64) -> f64 {
        let c = &self.config;
        if self.layout.in_view(obs, bearing) >= c.view_points {
            return bearing;
        }
        (0..=STEER_CANDIDATES)
            .map(|i| bearing + c.max_detour_rad * (2.0 * i as f64 / STEER_CANDIDATES as f64 - 1.0))
            .filter(|h| self.layout.in_view(obs, *h) >= c.view_points)
            .min_by(|a, b| (a - bearing).abs().total_cmp(&(b - bearing).abs()))
            .map_or(bearing, |h| h.sin().atan2(h.cos()))
    }

    fn faded_index(direction: f64) -> usize {
        usize::from(direction < 0.0)
    }
}

impl Controller for AwareController {
    fn reset(&mut self) {
        self.greedy.reset();
        self.memory = Memory::default();
    }

    fn act(&mut self, obs: &[f32]) -> [f32; 2] {
        let c = self.config;
        let base = self.greedy.act(obs);
        let w_base = f64::from(base[1]);
        let action = |v: f64, w: f64| [(2.0 * v.clamp(0.0, 1.0) - 1.0) as f32, w.clamp(-1.0, 1.0) as f32];
        if self.greedy.avoiding() {
            // Obstacles first: a collision ends the episode as surely as a loss.
            return base;
        }
        let (left, right) = self.layout.tracked(obs);
        let tracked = left + right;
        let towards_points = if left >= right { 1.0 } else { -1.0 };
        let bearing = f64::from(obs[self.target_at + 1]) * PI;
        let m = &mut self.memory;
        if m.reposition_left > 0 {
            m.reposition_left -= 1;
            if m.reposition_left == 0 {
                m.faded = [false; 2];
            }
            return action(c.weak_speed, REPOSITION_TURN * m.reposition_dir);
        }
        m.cooldown_left = m.cooldown_left.saturating_sub(1);
        if tracked < c.warn_tracked && !m.recovering && m.cooldown_left == 0 {
            // The way we were turning lost the texture: do not try it again this manoeuvre.
            let turning = m.turn.or((w_base.abs() > TURNING_SHARE).then_some(w_base));
            if let Some(d) = turning {
                m.faded[Self::faded_index(d)] = true;
            }
            m.recovering = true;
            m.recover_left = c.max_recover_steps;
        } else if m.recovering && (tracked > c.resume_tracked || m.recover_left == 0) {
            m.recovering = false;
            m.cooldown_left = c.recover_cooldown_steps;
        }
        if m.recovering {
            m.recover_left = m.recover_left.saturating_sub(1);
            // In place: translating on a weak map is what lets the pose drift.
            return action(0.0, c.recover_turn * towards_points);
        }

        let heading = self.steer_angle(obs, bearing);
        let (layout, m) = (&self.layout, &mut self.memory);
        if heading.abs() <= c.greedy.turn_in_place_rad {
            m.turn = None;
            if bearing.abs() <= c.greedy.turn_in_place_rad {
                m.faded = [false; 2];
            }
            let weak = ((tracked - c.warn_tracked) / (c.resume_tracked - c.warn_tracked)).clamp(0.0, 1.0);
            let speed = c.weak_speed + (1.0 - c.weak_speed) * weak;
            let w = (heading / c.greedy.heading_gain_rad).clamp(-1.0, 1.0);
            return action(heading.cos().max(0.0) * speed, w);
        }
        // Turn in place towards the steered heading.
        let direction = match m.turn {
            Some(d) if !m.faded[Self::faded_index(d)] => d,
            _ => {
                let short = if heading >= 0.0 { 1.0 } else { -1.0 };
                match (m.faded[Self::faded_index(short)], m.faded[Self::faded_index(-short)]) {
                    (true, true) => {
                        // Both ways lost the texture: move to a new viewpoint first.
                        m.reposition_left = c.reposition_steps;
                        m.reposition_dir = towards_points;
                        return action(c.weak_speed, REPOSITION_TURN * towards_points);
                    }
                    (true, false) => -short,
                    (false, true) => short,
                    (false, false) => {
                        // Points tracked on one side of the view stay in it longest when the
                        // turn goes towards them; otherwise the way round over stored points.
                        let lopsided = left.max(right) >= c.lopsided_share * tracked.max(1.0);
                        let blank = |d: f64| layout.blank_on_the_way(obs, heading, d, c.blank_sector_points);
                        if lopsided {
                            towards_points
                        } else if blank(-short) < blank(short) {
                            -short
                        } else {
                            short
                        }
                    }
                }
            }
        };
        m.turn = Some(direction);
        action(0.0, direction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SECTORS: usize = 12;

    /// An observation of the 24-region layout: tracked points left/right of the view, stored
    /// points per sector (both rings share them), goal and a clear depth scan.
    fn obs(tracked: (f64, f64), stored: &[f64; SECTORS], goal_m: f64, bearing_rad: f64) -> Vec<f32> {
        let spec = ObservationSpec::paper(SECTORS);
        let n = |count: f64| ((1.0 + count).ln() / (1.0 + spec.count_ref).ln()) as f32;
        let mut o = vec![0.0f32; spec.dims()];
        let layout = Layout::of(&spec).unwrap();
        for &i in &layout.tracked_left {
            o[i] = n(tracked.0 / layout.tracked_left.len() as f64);
        }
        for &i in &layout.tracked_right {
            o[i] = n(tracked.1 / layout.tracked_right.len() as f64);
        }
        for (k, &s) in stored.iter().enumerate() {
            for ring in 0..RINGS {
                o[layout.map_at + (ring * SECTORS + k) * ETA] = n(s / RINGS as f64);
            }
        }
        let t = spec.dims() - (2 + spec.depth_bins + 2);
        o[t] = (goal_m / spec.goal_range_ref_m) as f32;
        o[t + 1] = (bearing_rad / PI) as f32;
        for b in 0..spec.depth_bins {
            o[t + 2 + b] = 1.0;
        }
        o
    }

    fn controller() -> AwareController {
        AwareController::new(&ObservationSpec::paper(SECTORS), AwareConfig::default()).unwrap()
    }

    #[test]
    fn counts_are_decoded_from_the_observation() {
        let spec = ObservationSpec::paper(SECTORS);
        let layout = Layout::of(&spec).unwrap();
        let mut stored = [0.0; SECTORS];
        stored[3] = 80.0;
        let o = obs((60.0, 140.0), &stored, 3.0, 0.0);
        let (l, r) = layout.tracked(&o);
        assert!((l - 60.0).abs() < 1e-3 && (r - 140.0).abs() < 1e-3, "{l} {r}");
        assert!((layout.stored(&o, 3) - 80.0).abs() < 1e-3);
        assert!(layout.stored(&o, 4) < 1e-6);
    }

    #[test]
    fn with_good_tracking_it_drives_like_the_greedy_controller() {
        let mut aware = controller();
        let mut greedy = GreedyController::new(&ObservationSpec::paper(SECTORS), GreedyConfig::default());
        let o = obs((150.0, 150.0), &[100.0; SECTORS], 3.0, 0.2);
        assert_eq!(aware.act(&o), greedy.act(&o));
    }

    #[test]
    fn when_tracking_fades_it_turns_towards_the_tracked_points_and_slows() {
        let mut c = controller();
        // Goal to the right, but the points still tracked are on the left of the view.
        let a = c.act(&obs((50.0, 10.0), &[100.0; SECTORS], 3.0, -0.4));
        assert!(a[1] > 0.0, "turns left, towards the tracked points: {a:?}");
        assert_eq!(a[0], -1.0, "in place: {a:?}");
        // Still recovering between the two thresholds (hysteresis) ...
        assert!(c.act(&obs((70.0, 20.0), &[100.0; SECTORS], 3.0, -0.4))[1] > 0.0);
        // ... and back to the goal once tracking is good again.
        assert!(c.act(&obs((120.0, 100.0), &[100.0; SECTORS], 3.0, -0.4))[1] < 0.0);
    }

    #[test]
    fn a_recovery_that_never_recovers_gives_the_goal_its_turn() {
        let cfg = AwareConfig::default();
        let mut c = controller();
        let weak = obs((50.0, 10.0), &[100.0; SECTORS], 3.0, -0.4);
        for _ in 0..cfg.max_recover_steps {
            assert!(c.act(&weak)[1] > 0.0, "recovering towards the points");
        }
        // The budget is spent: heads for the goal (right) for the cooldown, weak as tracking is.
        for _ in 0..cfg.recover_cooldown_steps {
            assert!(c.act(&weak)[1] < 0.0);
        }
        assert!(c.act(&weak)[1] > 0.0, "and may recover again after it");
    }

    #[test]
    fn a_recovery_without_budget_ends_at_once() {
        let cfg = AwareConfig { max_recover_steps: 0, ..AwareConfig::default() };
        let mut c = AwareController::new(&ObservationSpec::paper(SECTORS), cfg).unwrap();
        let weak = obs((50.0, 10.0), &[100.0; SECTORS], 3.0, -0.4);
        assert!(c.act(&weak)[1] > 0.0, "one recovery period");
        assert!(c.act(&weak)[1] < 0.0, "then the goal");
    }

    #[test]
    fn a_goal_beside_a_blank_view_is_approached_on_an_arc_that_keeps_the_texture_in_view() {
        // Stored points only ahead (sectors 1 and 12); the goal 60° to the left looks at nothing.
        let mut stored = [0.0; SECTORS];
        stored[0] = 60.0;
        stored[SECTORS - 1] = 60.0;
        let bearing = 60f64.to_radians();
        let spec = ObservationSpec::paper(SECTORS);
        let mut greedy = GreedyController::new(&spec, GreedyConfig::default());
        let o = obs((150.0, 150.0), &stored, 3.0, bearing);
        assert_eq!(greedy.act(&o), [-1.0, 1.0], "greedy turns in place towards the blank view");
        let a = controller().act(&o);
        assert!(a[0] > 0.5 && a[1] > 0.0, "drives forward, turning left less far: {a:?}");
        // The steered heading keeps sector 1's points in the field of view.
        let c = controller();
        let heading = c.steer_angle(&o, bearing);
        assert!(heading > 0.0 && heading < 29f64.to_radians(), "{}", heading.to_degrees());
        assert!(c.layout.in_view(&o, heading) >= AwareConfig::default().view_points);
    }

    #[test]
    fn a_goal_behind_is_turned_to_the_textured_way_round() {
        // Goal behind on the left (150°): the short way (left) sweeps sectors 1–4 which hold no
        // stored points; the right holds texture all the way round.
        let mut stored = [0.0; SECTORS];
        for s in &mut stored[6..] {
            *s = 60.0;
        }
        stored[0] = 60.0;
        let bearing = 150f64.to_radians();
        let a = controller().act(&obs((150.0, 150.0), &stored, 3.0, bearing));
        assert_eq!(a, [-1.0, -1.0], "turns right in place, the long way over texture");
        // With texture on both sides the shorter way wins.
        let a = controller().act(&obs((150.0, 150.0), &[60.0; SECTORS], 3.0, bearing));
        assert_eq!(a, [-1.0, 1.0]);
    }

    #[test]
    fn a_turn_in_place_goes_towards_the_side_that_holds_the_tracked_points() {
        // Goal behind on the left, but 80 % of the tracked points are on the right of the view.
        let bearing = 150f64.to_radians();
        let a = controller().act(&obs((40.0, 160.0), &[60.0; SECTORS], 3.0, bearing));
        assert_eq!(a, [-1.0, -1.0], "right, the long way, keeping the points in view");
        let a = controller().act(&obs((100.0, 100.0), &[60.0; SECTORS], 3.0, bearing));
        assert_eq!(a, [-1.0, 1.0], "balanced: the short way");
    }

    #[test]
    fn a_direction_that_lost_tracking_is_not_tried_again() {
        let mut c = controller();
        let bearing = 150f64.to_radians();
        let all = [60.0; SECTORS];
        assert_eq!(c.act(&obs((150.0, 150.0), &all, 3.0, bearing))[1], 1.0, "starts left, the short way");
        // Tracking fades while turning left: turn back towards the points ...
        let a = c.act(&obs((10.0, 60.0), &all, 3.0, bearing));
        assert!(a[1] < 0.0, "{a:?}");
        // ... and, recovered, go round the other way (for the cooldown and beyond).
        for _ in 0..=AwareConfig::default().recover_cooldown_steps {
            assert_eq!(c.act(&obs((150.0, 150.0), &all, 3.0, bearing))[1], -1.0);
        }
        // That fades too: neither way is left, so it moves to a new viewpoint.
        c.act(&obs((10.0, 60.0), &all, 3.0, bearing));
        let a = c.act(&obs((150.0, 150.0), &all, 3.0, bearing));
        assert!(a[0] > -1.0, "drives forward to a new viewpoint: {a:?}");
    }
}
