//! `slamnav-sim calibrate`: the world calibration protocol of docs/worlds.md on one world.
//!
//! The three hand-written controllers drive the world's fixed evaluation set and three figures
//! say whether the world is as hard to localise in as the paper's scene it stands in for:
//!
//! 1. success(greedy-slam) / success(greedy-gt) within ±0.10 of the paper's NP-SLAM / NP-GT;
//! 2. of the episodes greedy-slam fails and greedy-gt succeeds, at least 60 % end in a SLAM
//!    loss or a diverged pose (the difficulty is localisation, not obstacles);
//! 4. success(greedy-gt) ≥ 50 % (goals are reachable often enough to learn from).
//!
//! Two more are reported beside them and decide nothing: the aware controller's gain over
//! greedy-slam (once condition 3: whether path choice wins the losses back is for the learned
//! method to show), and avoidability — the share of greedy-slam's losses where, at the last
//! tracked pose, the hazard map holds a safe heading towards the goal (target ≥ 50 %: room for a
//! policy to win).
//!
//! The figures are a pure function of the three outcome lists and the avoidability
//! ([`figures`]), tested on constructed outcomes.

use crate::SimError;
use crate::commands::baseline::{self, BaselineKind, BaselineReport};
use crate::commands::hazards::{self, HazardFigures};
use crate::hazard::HazardMap;
use crate::mdp::env::Outcome;
use serde::Serialize;
use slamnav_util::stats::wilson_interval;
use slamnav_world::{CameraConfig, EpisodeSpec, World};

/// Largest distance of the greedy-slam / greedy-gt ratio from the paper's NP-SLAM / NP-GT.
pub const RATIO_TOLERANCE: f64 = 0.10;
/// Smallest share of greedy-slam's extra failures that must be SLAM losses or divergences.
pub const MIN_LOCALISATION_SHARE: f64 = 0.60;
/// Gain of the aware controller over greedy-slam that once made condition 3, as a share of
/// episodes (reported against it, deciding nothing).
pub const MIN_AWARE_GAIN: f64 = 0.15;
/// Share of greedy-slam's losses that should be avoidable (reported, deciding nothing).
pub const MIN_AVOIDABILITY: f64 = 0.50;
/// Smallest success of greedy-gt.
pub const MIN_GREEDY_GT: f64 = 0.50;
/// Slack of the comparisons against the limits: rates are multiples of 1/episodes, so a rate
/// that equals a limit must not fail it by rounding.
const ROUNDING_SLACK: f64 = 1e-12;

/// The paper's success rates (NP-SLAM, NP-GT; Table 2, 100 episodes) of the scene each of our
/// worlds stands in for. `env1-harsh` is env1 before calibration, held to env1's figures.
const PAPER_BASELINES: &[(&str, f64, f64)] =
    &[("env1", 0.33, 0.61), ("env1-harsh", 0.33, 0.61), ("env2", 0.42, 0.65), ("env3", 0.37, 0.63)];

/// The paper's NP-SLAM / NP-GT ratio for a shipped world, if it stands in for one of its scenes.
pub fn paper_ratio(world: &str) -> Option<f64> {
    PAPER_BASELINES.iter().find(|(w, _, _)| *w == world).map(|(_, slam, gt)| slam / gt)
}

/// One condition of the protocol, with its measured value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Condition {
    pub name: &'static str,
    /// None when the value is undefined (e.g. a ratio over a zero success rate).
    pub value: Option<f64>,
    pub target: String,
    pub holds: bool,
    /// Whether the world's calibration depends on it (else it is reported beside).
    pub required: bool,
}

/// The four figures of the protocol.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figures {
    pub episodes: usize,
    pub greedy_gt_success: f64,
    pub greedy_slam_success: f64,
    pub aware_success: f64,
    pub paper_ratio: f64,
    /// Episodes greedy-slam fails and greedy-gt succeeds in.
    pub extra_failures: usize,
    /// Of those, the ones that end in a SLAM loss or a diverged pose.
    pub extra_localisation_failures: usize,
    pub conditions: Vec<Condition>,
    /// Every required condition holds: the world is calibrated.
    pub all_hold: bool,
}

fn is_localisation_failure(o: Outcome) -> bool {
    matches!(o, Outcome::SlamLost | Outcome::PoseDiverged)
}

/// The protocol's figures from the three controllers' outcomes on the same episodes (in order)
/// and the avoidability of greedy-slam's losses (None: no losses, or not measured).
pub fn figures(
    gt: &[Outcome],
    slam: &[Outcome],
    aware: &[Outcome],
    avoidability: Option<f64>,
    paper_ratio: f64,
) -> Result<Figures, SimError> {
    let n = gt.len();
    if n == 0 || slam.len() != n || aware.len() != n {
        return Err(SimError::Invalid(format!(
            "calibration needs the same non-empty episodes for every controller, got {n} / {} / {}",
            slam.len(),
            aware.len()
        )));
    }
    let rate = |xs: &[Outcome]| xs.iter().filter(|o| **o == Outcome::Success).count() as f64 / n as f64;
    let (s_gt, s_slam, s_aware) = (rate(gt), rate(slam), rate(aware));
    let extra: Vec<Outcome> = gt
        .iter()
        .zip(slam)
        .filter(|(g, s)| **g == Outcome::Success && **s != Outcome::Success)
        .map(|(_, s)| *s)
        .collect();
    let localisation = extra.iter().filter(|o| is_localisation_failure(**o)).count();
    let ratio = (s_gt > 0.0).then(|| s_slam / s_gt);
    let share = (!extra.is_empty()).then(|| localisation as f64 / extra.len() as f64);
    let gain = s_aware - s_slam;
    let conditions = vec![
        Condition {
            name: "greedy-slam / greedy-gt",
            value: ratio,
            target: format!(
                "{:.2}–{:.2} (paper {paper_ratio:.2} ± {RATIO_TOLERANCE:.2})",
                paper_ratio - RATIO_TOLERANCE,
                paper_ratio + RATIO_TOLERANCE
            ),
            holds: ratio.is_some_and(|r| (r - paper_ratio).abs() <= RATIO_TOLERANCE + ROUNDING_SLACK),
            required: true,
        },
        Condition {
            name: "localisation share of greedy-slam's extra failures",
            value: share,
            target: format!("≥ {MIN_LOCALISATION_SHARE:.2}"),
            holds: share.is_some_and(|s| s >= MIN_LOCALISATION_SHARE - ROUNDING_SLACK),
            required: true,
        },
        Condition {
            name: "greedy-gt",
            value: Some(s_gt),
            target: format!("≥ {MIN_GREEDY_GT:.2}"),
            holds: s_gt >= MIN_GREEDY_GT - ROUNDING_SLACK,
            required: true,
        },
        Condition {
            name: "aware − greedy-slam (reported)",
            value: Some(gain),
            target: format!("≥ {MIN_AWARE_GAIN:.2}"),
            holds: gain >= MIN_AWARE_GAIN - ROUNDING_SLACK,
            required: false,
        },
        Condition {
            name: "avoidable share of greedy-slam's losses (reported)",
            value: avoidability,
            target: format!("≥ {MIN_AVOIDABILITY:.2}"),
            holds: avoidability.is_some_and(|a| a >= MIN_AVOIDABILITY - ROUNDING_SLACK),
            required: false,
        },
    ];
    let all_hold = conditions.iter().filter(|c| c.required).all(|c| c.holds);
    Ok(Figures {
        episodes: n,
        greedy_gt_success: s_gt,
        greedy_slam_success: s_slam,
        aware_success: s_aware,
        paper_ratio,
        extra_failures: extra.len(),
        extra_localisation_failures: localisation,
        conditions,
        all_hold,
    })
}

/// One controller's line of the calibration table.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerLine {
    pub controller: &'static str,
    pub success_rate: f64,
    /// 95 % Wilson interval of the success rate.
    pub success_interval: (f64, f64),
    pub slam_lost_rate: f64,
    pub pose_diverged_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    pub wall_s: f64,
}

#[derive(Debug, Serialize)]
pub struct CalibrationReport {
    pub world: String,
    pub world_version: u32,
    pub controllers: Vec<ControllerLine>,
    pub figures: Figures,
    /// The hazard map's figures and where greedy-slam's losses happened.
    pub hazards: HazardFigures,
    /// Every controller's episodes, in the order of [`Self::controllers`].
    #[serde(skip)]
    pub details: Vec<BaselineReport>,
}

pub fn run(
    world: World,
    camera: CameraConfig,
    set: &[EpisodeSpec],
    threads: usize,
    paper_ratio_override: Option<f64>,
    keep_trajectories: bool,
) -> Result<CalibrationReport, SimError> {
    let ratio = paper_ratio_override.or_else(|| paper_ratio(&world.name)).ok_or_else(|| {
        SimError::Invalid(format!(
            "world '{}' stands in for none of the paper's scenes: pass --paper-ratio NP_SLAM/NP_GT",
            world.name
        ))
    })?;
    let mut details = Vec::new();
    for kind in BaselineKind::ALL {
        // Greedy-slam's trajectories always: avoidability needs its last tracked poses.
        let keep = keep_trajectories || kind == BaselineKind::GreedySlam;
        details.push(baseline::run(world.clone(), camera, kind, set, threads, keep)?);
    }
    let t0 = std::time::Instant::now();
    let map = HazardMap::compute(&world, camera, slamnav_world::RobotConfig::default(), threads)?;
    let hazards = hazards::figures(&world, camera, &map, set, Some((&details[1]).into()), t0.elapsed().as_secs_f64())?;
    let outcomes = |r: &BaselineReport| r.episodes_detail.iter().map(|e| e.outcome).collect::<Vec<_>>();
    let figures =
        figures(&outcomes(&details[0]), &outcomes(&details[1]), &outcomes(&details[2]), hazards.avoidability, ratio)?;
    let controllers = BaselineKind::ALL
        .iter()
        .zip(&details)
        .map(|(kind, r)| {
            let s = &r.summary;
            let wins = r.episodes_detail.iter().filter(|e| e.outcome == Outcome::Success).count();
            ControllerLine {
                controller: kind.name(),
                success_rate: s.success_rate,
                success_interval: wilson_interval(wins, s.episodes),
                slam_lost_rate: s.slam_lost_rate,
                pose_diverged_rate: s.pose_diverged_rate,
                collision_rate: s.collision_rate,
                timeout_rate: s.timeout_rate,
                wall_s: r.wall_s,
            }
        })
        .collect();
    Ok(CalibrationReport {
        world: world.name.clone(),
        world_version: world.version,
        controllers,
        figures,
        hazards,
        details,
    })
}

/// Episodes drawn by [`plot_rescued`] at most.
const MAX_RESCUE_PLOTS: usize = 6;

/// Draws up to six episodes in which greedy-slam loses tracking (or diverges) and the aware
/// controller arrives — the paper's Figure 6 in our worlds — into `dir` as
/// `rescued-NNN.png`: greedy-slam's true path in red with its SLAM estimate in orange, the
/// aware controller's true path in blue. Needs a report run with trajectories. Returns the
/// number drawn.
pub fn plot_rescued(
    dir: &std::path::Path,
    world: &World,
    set: &[EpisodeSpec],
    report: &CalibrationReport,
) -> Result<usize, SimError> {
    use crate::mapview::MapView;
    use nalgebra::{Isometry2, Point2, Vector2};
    const GREEDY_RGBA: [u8; 4] = [200, 40, 40, 255];
    const GREEDY_SLAM_RGBA: [u8; 4] = [235, 140, 20, 220];
    const AWARE_RGBA: [u8; 4] = [30, 90, 200, 255];
    const GOAL_RGBA: [u8; 4] = [20, 160, 60, 255];
    const GOAL_RADIUS_M: f64 = 0.5;
    let [_, slam, aware] = report.details.as_slice() else {
        return Err(SimError::Invalid("a calibration report holds three controllers".into()));
    };
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.display().to_string(), source })?;
    let pts = |poses: &[[f64; 3]]| -> Vec<Point2<f64>> {
        poses.iter().filter(|p| p[0].is_finite()).map(|p| Point2::new(p[0], p[1])).collect()
    };
    let robot = slamnav_world::RobotConfig::default().radius_m;
    let mut drawn = 0;
    for (g, a) in slam.episodes_detail.iter().zip(&aware.episodes_detail) {
        if drawn == MAX_RESCUE_PLOTS {
            break;
        }
        if !(is_localisation_failure(g.outcome) && a.outcome == Outcome::Success) {
            continue;
        }
        let (Some(gt), Some(ge), Some(at)) = (&g.truth, &g.estimate, &a.truth) else {
            return Err(SimError::Invalid("plotting needs the episodes' trajectories".into()));
        };
        let spec = &set[g.index];
        let mut view = MapView::new(world)?;
        view.circle(Point2::new(spec.goal[0], spec.goal[1]), GOAL_RADIUS_M, [20, 160, 60, 50], Some(GOAL_RGBA));
        view.polyline(&pts(at), AWARE_RGBA, 2.5);
        view.polyline(&pts(gt), GREEDY_RGBA, 2.0);
        view.polyline(&pts(ge), GREEDY_SLAM_RGBA, 1.2);
        let start = Isometry2::new(Vector2::new(spec.start[0], spec.start[1]), spec.start[2]);
        let hfov = slamnav_world::camera::XTION_HFOV_DEG.to_radians();
        view.robot(&start, robot, hfov, AWARE_RGBA);
        if let Some(last) = gt.last() {
            let end = Isometry2::new(Vector2::new(last[0], last[1]), last[2]);
            view.robot(&end, robot, hfov, GREEDY_RGBA);
        }
        view.save(&dir.join(format!("rescued-{:03}.png", g.index)))?;
        drawn += 1;
    }
    Ok(drawn)
}

/// Markdown of a report: the controllers' outcomes and the four conditions.
pub fn markdown(r: &CalibrationReport) -> String {
    let pct = |x: f64| format!("{:.0} %", 100.0 * x);
    let mut s = format!(
        "**{}** (world version {}, {} episodes)\n\n| controller | success (95 % interval) | SLAM lost | pose diverged | collision | timeout |\n|---|---|---|---|---|---|\n",
        r.world, r.world_version, r.figures.episodes
    );
    for c in &r.controllers {
        s += &format!(
            "| {} | {} ({:.0}–{:.0}) | {} | {} | {} | {} |\n",
            c.controller,
            pct(c.success_rate),
            100.0 * c.success_interval.0,
            100.0 * c.success_interval.1,
            pct(c.slam_lost_rate),
            pct(c.pose_diverged_rate),
            pct(c.collision_rate),
            pct(c.timeout_rate)
        );
    }
    s += "\n| condition | value | target | holds |\n|---|---|---|---|\n";
    for c in &r.figures.conditions {
        let v = c.value.map_or("n/a".to_string(), |v| format!("{v:.2}"));
        let holds = match (c.holds, c.required) {
            (true, _) => "yes",
            (false, true) => "**no**",
            (false, false) => "no",
        };
        s += &format!("| {} | {v} | {} | {holds} |\n", c.name, c.target);
    }
    let h = &r.hazards;
    s += &format!(
        "\n{}: hazard map at {} × {} (a heading is hazardous below {} keypoints with depth): every heading hazardous on {} of the reachable floor ({:.1} m²), {} of headings hazardous on average; {} greedy-slam losses, {} of them avoidable.\n",
        if r.figures.all_hold { "Calibrated" } else { "Not calibrated" },
        h.width,
        h.height,
        h.threshold,
        pct(h.blind_floor_share),
        h.reachable_floor_m2,
        pct(h.hazardous_heading_share),
        h.losses.len(),
        h.avoidability.map_or("n/a".into(), pct),
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use Outcome::{Collision as C, PoseDiverged as D, SlamLost as L, Success as S, Timeout as T};

    fn repeat(parts: &[(Outcome, usize)]) -> Vec<Outcome> {
        parts.iter().flat_map(|(o, n)| std::iter::repeat_n(*o, *n)).collect()
    }

    #[test]
    fn a_calibrated_world_meets_every_condition() {
        // 100 episodes: greedy-gt 60 successes; greedy-slam keeps 33 of them and loses 27 (20
        // to SLAM, 3 diverged, 4 collisions); the aware controller wins 50.
        let gt = repeat(&[(S, 60), (C, 40)]);
        let slam = repeat(&[(S, 33), (L, 20), (D, 3), (C, 4), (C, 40)]);
        let aware = repeat(&[(S, 50), (T, 10), (C, 40)]);
        let f = figures(&gt, &slam, &aware, Some(0.6), 33.0 / 61.0).unwrap();
        assert_eq!((f.greedy_gt_success, f.greedy_slam_success, f.aware_success), (0.60, 0.33, 0.50));
        assert_eq!((f.extra_failures, f.extra_localisation_failures), (27, 23));
        let values: Vec<Option<f64>> = f.conditions.iter().map(|c| c.value).collect();
        assert!((values[0].unwrap() - 0.55).abs() < 1e-12);
        assert!((values[1].unwrap() - 23.0 / 27.0).abs() < 1e-12);
        assert!((values[2].unwrap() - 0.60).abs() < 1e-12);
        assert!((values[3].unwrap() - 0.17).abs() < 1e-12);
        assert_eq!(values[4], Some(0.6));
        assert!(f.all_hold, "{:?}", f.conditions);
    }

    #[test]
    fn today_s_env1_fails_the_ratio_and_each_condition_can_fail_alone() {
        let holds = |f: &Figures| f.conditions.iter().map(|c| c.holds).collect::<Vec<_>>();
        // env1 before calibration: greedy-gt 54 %, greedy-slam 14 %.
        let gt = repeat(&[(S, 54), (C, 46)]);
        let slam = repeat(&[(S, 14), (L, 40), (C, 46)]);
        let aware = repeat(&[(S, 30), (L, 24), (C, 46)]);
        let f = figures(&gt, &slam, &aware, Some(0.5), 0.54).unwrap();
        assert_eq!(holds(&f), [false, true, true, true, true], "{:?}", f.conditions);
        assert!(!f.all_hold);
        // Extra failures that are collisions, not losses.
        let slam_c = repeat(&[(S, 30), (C, 24), (C, 46)]);
        let f = figures(&gt, &slam_c, &repeat(&[(S, 50), (C, 50)]), None, 0.54).unwrap();
        assert_eq!(holds(&f), [true, false, true, true, false]);
        assert!(!f.all_hold);
        // Goals too hard even on the true pose.
        let gt_low = repeat(&[(S, 40), (C, 60)]);
        let f = figures(&gt_low, &repeat(&[(S, 22), (L, 18), (C, 60)]), &repeat(&[(S, 40), (C, 60)]), Some(0.7), 0.54)
            .unwrap();
        assert_eq!(holds(&f), [true, true, false, true, true]);
        assert!(!f.all_hold);
    }

    #[test]
    fn the_reported_figures_decide_nothing() {
        // No room for the aware controller and few avoidable losses: calibrated all the same.
        let gt = repeat(&[(S, 54), (C, 46)]);
        let slam = repeat(&[(S, 30), (L, 24), (C, 46)]);
        let f = figures(&gt, &slam, &repeat(&[(S, 30), (L, 24), (C, 46)]), Some(0.2), 0.54).unwrap();
        let reported: Vec<(bool, bool)> = f.conditions.iter().map(|c| (c.required, c.holds)).collect();
        assert_eq!(reported, [(true, true), (true, true), (true, true), (false, false), (false, false)]);
        assert!(f.all_hold);
    }

    #[test]
    fn undefined_figures_do_not_hold_and_mismatched_sets_are_refused() {
        let none = repeat(&[(C, 10)]);
        let f = figures(&none, &none, &none, None, 0.54).unwrap();
        assert_eq!(f.conditions[0].value, None, "no greedy-gt success: no ratio");
        assert_eq!(f.conditions[1].value, None, "no extra failures: no share");
        assert!(!f.all_hold);
        assert!(figures(&none, &none[..5], &none, None, 0.54).is_err());
        assert!(figures(&[], &[], &[], None, 0.54).is_err());
    }

    #[test]
    fn the_paper_ratios_are_table_2_s() {
        assert!((paper_ratio("env1").unwrap() - 33.0 / 61.0).abs() < 1e-12);
        assert_eq!(paper_ratio("env1-harsh"), paper_ratio("env1"));
        assert!((paper_ratio("env2").unwrap() - 42.0 / 65.0).abs() < 1e-12);
        assert!((paper_ratio("env3").unwrap() - 37.0 / 63.0).abs() < 1e-12);
        assert_eq!(paper_ratio("gallery"), None);
    }
}
