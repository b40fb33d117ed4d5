//! Which goal the robot drives to: a list from the config, goals that arrive while it runs
//! (rviz's "2D Goal Pose"), or both. Pure: the runner offers it goals and tells it when one is
//! reached; it answers with the current goal and refuses goals the policy was not trained for.

use nalgebra::Point2;
use std::collections::VecDeque;

/// How much of a refused goal's frame name a refusal shows, characters.
const SHOWN_FRAME_CHARS: usize = 64;

/// What the mission accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionRules {
    /// Goals must be given in this frame (SLAM's map frame, anchored at the start pose).
    pub map_frame: String,
    /// Goals farther than this from the robot are refused: the policy was trained on goals
    /// 1–5 m away and its target observation saturates beyond its range.
    pub max_goal_distance_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    rules: MissionRules,
    queue: VecDeque<Point2<f64>>,
    current: Option<Point2<f64>>,
    /// Goals may still arrive from outside (a goal topic), so an empty mission waits.
    listening: bool,
    pub reached: u64,
    /// Goals offered and refused, by reason (`malformed` stays 0: a mission is offered goals).
    pub refused: crate::messages::GoalRefusals,
    /// Goals from outside that were accepted.
    pub accepted: u64,
}

impl Mission {
    /// `goals` in the map frame, driven in order; `listening` when goals can arrive at run time.
    pub fn new(goals: Vec<Point2<f64>>, listening: bool, rules: MissionRules) -> Self {
        let mut queue: VecDeque<_> = goals.into();
        let current = queue.pop_front();
        Self { rules, queue, current, listening, reached: 0, refused: Default::default(), accepted: 0 }
    }

    pub fn current(&self) -> Option<Point2<f64>> {
        self.current
    }

    /// No goal now and none to come: the run is over.
    pub fn finished(&self) -> bool {
        self.current.is_none() && self.queue.is_empty() && !self.listening
    }

    /// A goal from outside, in `frame`, with the robot at `robot` (map frame). An accepted goal
    /// replaces the current one (the queue stays); a refused one changes nothing and the
    /// reason says why.
    pub fn offer(&mut self, frame: &str, goal: Point2<f64>, robot: Point2<f64>) -> Result<(), String> {
        let refuse = |m: &mut Self, count: fn(&mut crate::messages::GoalRefusals) -> &mut u64, reason: String| {
            *count(&mut m.refused) += 1;
            Err(reason)
        };
        if frame != self.rules.map_frame {
            // A frame name from outside is shown cut short: a 1 MB name must not fill the log.
            let shown: String = frame.chars().take(SHOWN_FRAME_CHARS).collect();
            let cut = if shown.len() < frame.len() { "…" } else { "" };
            return refuse(
                self,
                |r| &mut r.frame,
                format!(
                    "goal in frame \"{shown}{cut}\": goals must be in \"{}\" (no transforms here)",
                    self.rules.map_frame
                ),
            );
        }
        if !(goal.x.is_finite() && goal.y.is_finite()) {
            return refuse(self, |r| &mut r.not_finite, "goal is not finite".into());
        }
        let d = (goal - robot).norm();
        if d > self.rules.max_goal_distance_m {
            return refuse(
                self,
                |r| &mut r.distance,
                format!(
                    "goal ({:.2}, {:.2}) is {d:.2} m away, beyond {} m (the policy was trained on 1–5 m)",
                    goal.x, goal.y, self.rules.max_goal_distance_m
                ),
            );
        }
        self.current = Some(goal);
        self.accepted += 1;
        Ok(())
    }

    /// The current goal is reached: the next queued one becomes current, if any.
    pub fn goal_reached(&mut self) -> Option<Point2<f64>> {
        self.reached += 1;
        self.current = self.queue.pop_front();
        self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rules() -> MissionRules {
        MissionRules { map_frame: "map".into(), max_goal_distance_m: 7.5 }
    }

    #[test]
    fn a_list_is_driven_in_order_and_then_the_mission_ends() {
        let mut m = Mission::new(vec![Point2::new(3.0, 0.0), Point2::new(3.0, 2.0)], false, rules());
        assert_eq!(m.current(), Some(Point2::new(3.0, 0.0)));
        assert_eq!(m.goal_reached(), Some(Point2::new(3.0, 2.0)));
        assert!(!m.finished());
        assert_eq!(m.goal_reached(), None);
        assert!(m.finished());
        assert_eq!(m.reached, 2);
    }

    #[test]
    fn a_listening_mission_waits_and_takes_goals_that_pass_its_rules() {
        let mut m = Mission::new(vec![], true, rules());
        assert_eq!(m.current(), None);
        assert!(!m.finished(), "it waits for a goal");
        let here = Point2::new(1.0, 1.0);
        assert!(m.offer("odom", Point2::new(2.0, 1.0), here).unwrap_err().contains("\"map\""));
        assert!(m.offer("map", Point2::new(20.0, 1.0), here).unwrap_err().contains("beyond 7.5 m"));
        assert!(m.offer("map", Point2::new(f64::NAN, 1.0), here).is_err());
        let by =
            |frame, not_finite, distance| crate::messages::GoalRefusals { malformed: 0, not_finite, frame, distance };
        assert_eq!((m.current(), m.refused), (None, by(1, 1, 1)));
        // A frame name from outside is shown cut short (a 1 MB name would fill the log).
        let long = "x".repeat(1 << 20);
        let e = m.offer(&long, Point2::new(2.0, 1.0), here).unwrap_err();
        assert!(e.len() < 200 && e.contains("…"), "{} bytes", e.len());
        assert_eq!((m.refused, m.accepted), (by(2, 1, 1), 0));
        m.offer("map", Point2::new(4.0, -1.0), here).unwrap();
        assert_eq!(m.accepted, 1);
        assert_eq!(m.current(), Some(Point2::new(4.0, -1.0)));
        // A new goal replaces the current one.
        m.offer("map", Point2::new(0.0, 3.0), here).unwrap();
        assert_eq!(m.current(), Some(Point2::new(0.0, 3.0)));
        assert_eq!(m.goal_reached(), None);
        assert!(!m.finished());
    }
}
