//! REP 105 frames: SLAM localises the base in `map`, the base's own odometry places it in
//! `odom`, and tf takes one parent per frame, so the runtime publishes `map → odom` (the
//! correction of the odometry's drift) rather than a second parent of `base_link`. Pure:
//! the zenoh subscriber and publisher are in `io::zenoh_ros2`.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What the runtime puts on `/tf`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TfMode {
    /// Nothing.
    #[default]
    Off,
    /// `map → odom`, from SLAM's pose and the base's odometry at the image's stamp (REP 105:
    /// every TurtleBot's base publishes `odom → base_link`). Needs `base_odom_topic`.
    MapToOdom,
    /// `map → base_link` directly: only where nothing else publishes a parent of the base
    /// frame (a bare base, a bag replay).
    MapToBase,
}

/// Reads the mode's name; `false` is `off`, and `true` (the setting before the modes existed,
/// which meant `map-to-base`) is refused with the choice spelt out, since on a TurtleBot the
/// old meaning gives `base_link` two parents.
impl<'de> Deserialize<'de> for TfMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Name(String),
            Flag(bool),
        }
        match Raw::deserialize(d)? {
            Raw::Name(name) => match name.as_str() {
                "off" => Ok(TfMode::Off),
                "map-to-odom" => Ok(TfMode::MapToOdom),
                "map-to-base" => Ok(TfMode::MapToBase),
                other => Err(D::Error::custom(format!(
                    "\"{other}\" is not a tf mode: \"off\", \"map-to-odom\" or \"map-to-base\""
                ))),
            },
            Raw::Flag(false) => Ok(TfMode::Off),
            Raw::Flag(true) => Err(D::Error::custom(
                "tf = true: say which transform, \"map-to-odom\" (REP 105; the base publishes odom -> base_link, \
                 as every TurtleBot does) or \"map-to-base\" (nothing else gives the base frame a parent)",
            )),
        }
    }
}

/// A planar pose [x m, y m, yaw rad] as a transform `parent_from_child`.
pub type Pose2 = [f64; 3];

/// `a ∘ b`: with `a = x_from_y` and `b = y_from_z`, `x_from_z`.
pub fn compose(a: Pose2, b: Pose2) -> Pose2 {
    let (s, c) = a[2].sin_cos();
    [a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2])]
}

/// The inverse transform: `y_from_x` of `x_from_y`.
pub fn inverse(a: Pose2) -> Pose2 {
    let (s, c) = a[2].sin_cos();
    [-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2])]
}

fn wrap(angle: f64) -> f64 {
    let a = angle.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI { a - std::f64::consts::TAU } else { a }
}

/// How far past the newest odometry sample an image may be and still take it (held, not
/// extrapolated): a base at 20 Hz leaves up to 50 ms between samples, and the image is often
/// processed before the next arrives. At a TurtleBot's 0.26 m/s the hold errs by under 3 cm;
/// at the policy's 0.06 m/s, under 6 mm.
pub const MAX_ODOM_HOLD_NS: u64 = 100_000_000;

/// How much odometry is kept: images are processed within a frame or two of capture.
pub const ODOM_HISTORY_NS: u64 = 2_000_000_000;

/// The base's recent odometry (`odom_from_base` by stamp), to look up at an image's stamp.
#[derive(Debug, Clone, Default)]
pub struct OdomHistory {
    samples: VecDeque<(u64, Pose2)>,
}

impl OdomHistory {
    /// Adds a sample; out-of-order and repeated stamps are dropped (returns false), and
    /// samples older than [`ODOM_HISTORY_NS`] before the newest are forgotten.
    pub fn push(&mut self, stamp_ns: u64, odom_from_base: Pose2) -> bool {
        if self.samples.back().is_some_and(|&(t, _)| stamp_ns <= t) || !odom_from_base.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.samples.push_back((stamp_ns, odom_from_base));
        while self.samples.front().is_some_and(|&(t, _)| t + ODOM_HISTORY_NS < stamp_ns) {
            self.samples.pop_front();
        }
        true
    }

    /// `odom_from_base` at `stamp_ns`: interpolated between the samples around it, or the
    /// newest held for at most [`MAX_ODOM_HOLD_NS`]; `None` outside that (no odometry yet, an
    /// image older than the history, or a base that stopped publishing).
    pub fn at(&self, stamp_ns: u64) -> Option<Pose2> {
        let after = self.samples.partition_point(|&(t, _)| t < stamp_ns);
        match (after.checked_sub(1).and_then(|i| self.samples.get(i)), self.samples.get(after)) {
            (_, Some(&(t1, p1))) if t1 == stamp_ns => Some(p1),
            (Some(&(t0, p0)), Some(&(t1, p1))) => {
                let f = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
                let turn = wrap(p1[2] - p0[2]);
                Some([p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1]), wrap(p0[2] + f * turn)])
            }
            (Some(&(t0, p0)), None) if stamp_ns - t0 <= MAX_ODOM_HOLD_NS => Some(p0),
            _ => None,
        }
    }
}

/// `map → odom` from SLAM's `map_from_base` and the base's `odom_from_base` at one instant.
pub fn map_from_odom(map_from_base: Pose2, odom_from_base: Pose2) -> Pose2 {
    compose(map_from_base, inverse(odom_from_base))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pose2, b: Pose2, tol: f64) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol && wrap(a[2] - b[2]).abs() < tol
    }

    #[test]
    fn compose_and_inverse_are_rigid_transforms() {
        let a = [1.0, -2.0, 0.7];
        let b = [0.3, 0.4, -2.9];
        assert!(close(compose(a, inverse(a)), [0.0; 3], 1e-12));
        assert!(close(compose(inverse(a), compose(a, b)), b, 1e-12));
        // A quarter turn maps x to y.
        assert!(close(
            compose([0.0, 0.0, std::f64::consts::FRAC_PI_2], [1.0, 0.0, 0.0]),
            [0.0, 1.0, std::f64::consts::FRAC_PI_2],
            1e-12
        ));
    }

    /// What tf does with the result: map → odom → base gives SLAM's map → base.
    #[test]
    fn map_to_odom_chains_with_the_odometry_to_slams_pose() {
        let slam = [2.0, 1.0, 0.4];
        let odom = [2.3, 0.6, 0.55]; // drifted
        assert!(close(compose(map_from_odom(slam, odom), odom), slam, 1e-12));
        // Odometry without drift from the start pose: map and odom coincide.
        assert!(close(map_from_odom(slam, slam), [0.0; 3], 1e-12));
    }

    #[test]
    fn odometry_is_interpolated_at_the_stamp_held_briefly_and_refused_beyond() {
        let mut h = OdomHistory::default();
        assert_eq!(h.at(5), None, "no odometry yet");
        assert!(h.push(1_000_000_000, [0.0, 0.0, 3.0]));
        assert!(h.push(1_050_000_000, [0.05, 0.01, -3.0])); // across ±π
        assert!(!h.push(1_050_000_000, [9.0, 9.0, 0.0]), "a repeated stamp");
        assert!(!h.push(1_040_000_000, [9.0, 9.0, 0.0]), "out of order");
        assert!(!h.push(1_060_000_000, [f64::NAN, 0.0, 0.0]), "not finite");
        let mid = h.at(1_025_000_000).unwrap();
        assert!(close(mid, [0.025, 0.005, std::f64::consts::PI], 1e-9), "{mid:?}: the short way round");
        assert_eq!(h.at(1_050_000_000), Some([0.05, 0.01, -3.0]));
        assert_eq!(h.at(1_050_000_000 + MAX_ODOM_HOLD_NS), Some([0.05, 0.01, -3.0]), "held");
        assert_eq!(h.at(1_050_000_001 + MAX_ODOM_HOLD_NS), None, "the base stopped publishing");
        assert_eq!(h.at(999_999_999), None, "older than the history");
        for k in 0..100u64 {
            h.push(1_100_000_000 + k * 50_000_000, [0.0; 3]);
        }
        assert_eq!(h.at(1_025_000_000), None, "forgotten after {ODOM_HISTORY_NS} ns");
    }
}
