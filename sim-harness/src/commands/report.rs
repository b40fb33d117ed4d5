//! `slamnav-sim report`: the results page from run folders — the paper's Tables 1–4, the
//! localisation-error table, the training curves of every run (Figure 5) and trajectories where
//! NP-SLAM loses tracking and the method does not (Figure 6).
//!
//! Every number on the page is measured: each run's latest checkpoint (or the snapshot named by
//! `--at-steps` or `--chosen`) is frozen into the runtime's actor and evaluated on the worlds'
//! committed evaluation sets with the run's own episode rules and pose source. Evaluations are
//! cached in the run folder (`report-eval/<world>-<episodes>-step<N>.json`), keyed by the
//! checkpoint's step, so a page is rebuilt cheaply until a run trains further; a run's own
//! `slamnav-sim eval --json` records of the same snapshot (`eval.json` for its training world,
//! `eval-<world>.json` for the others, as `scripts/final_runs.sh` writes them) are used as they
//! are, so a page of final runs costs no evaluation already made.

use crate::SimError;
use crate::eval::{self, Summary};
use crate::experiment::export::load_checkpoint_actor;
use crate::experiment::run::Run;
use crate::mdp::env::{Outcome, PoseSource};
use crate::mdp::reward::RewardKind;
use crate::method::MethodConfig;
use serde::{Deserialize, Serialize};
use slamnav_runtime::policy::FrozenActor;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Goal-distance bands of the episode-class table, metres (the sets' goals lie 1–5 m away).
const DISTANCE_BANDS_M: [(f64, f64); 4] = [(1.0, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 5.5)];

/// The straight-line distance from an episode's start to its goal, metres.
fn goal_distance_m(e: &slamnav_world::EpisodeSpec) -> f64 {
    (e.goal[0] - e.start[0]).hypot(e.goal[1] - e.start[1])
}

/// An outcome's column in the episode-class cells.
fn outcome_column(o: Outcome) -> usize {
    match o {
        Outcome::Success => 0,
        Outcome::SlamLost => 1,
        Outcome::Collision => 2,
        Outcome::PoseDiverged => 3,
        Outcome::Timeout => 4,
    }
}

/// Figure 6 draws at most this many episodes.
const MAX_FIGURE6_EPISODES: usize = 3;
/// Folder inside a run that caches its evaluations.
const CACHE_DIR: &str = "report-eval";

/// The paper's margins (its §4: Table 2 and the localisation errors) that the page checks.
const TARGET_OURS_OVER_NP_SLAM: f64 = 0.16;
/// NP-GT 61 % against the method's 49 % on Env 1 (Table 2).
const TARGET_NP_GT_OVER_OURS: f64 = 0.12;
const TARGET_LOC_ERROR_RATIO: f64 = 1.0 / 3.0;
/// "Dynamic ≫ pre-set threshold", read as at least the paper's smallest margin between methods.
const TARGET_DYNAMIC_OVER_FIXED: f64 = TARGET_OURS_OVER_NP_SLAM;

pub struct ReportOptions {
    pub runs: Vec<PathBuf>,
    pub out: PathBuf,
    /// Folder for the PNGs (default: `images/` beside `out`).
    pub images: Option<PathBuf>,
    pub worlds: Vec<String>,
    pub episodes: usize,
    pub threads: usize,
    /// Markdown appended under "Reading" (the human interpretation survives regeneration).
    pub notes: Option<PathBuf>,
    /// The command line, printed on the page.
    pub command: String,
    /// Evaluate every run at its first snapshot at or after this many environment steps, so
    /// runs trained for different lengths are compared at one budget (default: each run's latest
    /// checkpoint).
    pub at_steps: Option<u64>,
    /// Evaluate every run at the snapshot its `chosen-step.txt` names (the one chosen on the
    /// validation set by `scripts/final_runs.sh`).
    pub chosen: bool,
}

/// Which snapshot of a run the page reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Snapshot {
    Latest,
    AtOrAfter(u64),
    Chosen,
}

impl ReportOptions {
    fn snapshot(&self) -> Result<Snapshot, SimError> {
        match (self.at_steps, self.chosen) {
            (Some(_), true) => Err(SimError::Invalid("give --at-steps or --chosen, not both".into())),
            (Some(n), false) => Ok(Snapshot::AtOrAfter(n)),
            (None, true) => Ok(Snapshot::Chosen),
            (None, false) => Ok(Snapshot::Latest),
        }
    }
}

/// The file in a run folder that names its chosen snapshot.
pub const CHOSEN_STEP_FILE: &str = "chosen-step.txt";

/// What the page reads of an `eval --json` record.
#[derive(Debug, Deserialize)]
struct EvalRecord {
    world: String,
    split: crate::episodes::Split,
    training_steps: u64,
    pose_source: PoseSource,
    #[serde(flatten)]
    summary: Summary,
    /// Absent in records written before `eval` listed episodes.
    #[serde(default)]
    per_episode: Vec<RecordedEpisode>,
}

#[derive(Debug, Deserialize)]
struct RecordedEpisode {
    outcome: Outcome,
}

/// One run's evaluation on one world.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WorldResult {
    pub world: String,
    pub step: u64,
    pub summary: Summary,
    /// Outcome per episode of the set, in order.
    pub outcomes: Vec<Outcome>,
}

/// One run folder with its evaluations.
pub struct RunResult {
    pub dir: PathBuf,
    pub name: String,
    pub method: MethodConfig,
    pub steps: u64,
    /// Wall time of training up to `steps` (None where the training log does not cover it).
    pub wall_s: Option<f64>,
    /// Training sessions, known for the latest checkpoint only (a snapshot does not record it).
    pub sessions: Option<u32>,
    pub results: BTreeMap<String, WorldResult>,
    actor: FrozenActor,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io { path: path.display().to_string(), source }
}

impl RunResult {
    fn load(dir: &Path, which: Snapshot) -> Result<Self, SimError> {
        let run = Run::open(dir)?;
        let progress = run
            .progress()?
            .ok_or_else(|| SimError::Invalid(format!("{}: no checkpoint yet (train it first)", dir.display())))?;
        let (ckpt, steps, wall_s, sessions) = match which {
            Snapshot::Latest => {
                (load_checkpoint_actor(dir)?, progress.steps, Some(progress.wall_s), Some(progress.sessions))
            }
            Snapshot::AtOrAfter(budget) => {
                let (step, snapshot) = snapshot_at(&run, budget)?;
                (load_checkpoint_actor(&snapshot)?, step, wall_at(dir, step), None)
            }
            Snapshot::Chosen => {
                let (step, snapshot) = chosen_snapshot(&run)?;
                // The wall time of the whole run: choosing a snapshot needs every evaluation.
                (load_checkpoint_actor(&snapshot)?, step, Some(progress.wall_s), Some(progress.sessions))
            }
        };
        let body = ckpt.policy_body()?;
        let actor = FrozenActor::new(&body, &dir.display().to_string())?;
        let name = dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
        Ok(Self {
            dir: dir.to_path_buf(),
            name,
            method: run.method,
            steps,
            wall_s,
            sessions,
            results: BTreeMap::new(),
            actor,
        })
    }

    /// Evaluates on `world` (or reads the cached evaluation of this checkpoint).
    fn evaluate_world(&mut self, world: &str, episodes: usize, threads: usize) -> Result<(), SimError> {
        let cache = self.dir.join(CACHE_DIR).join(format!("{world}-{episodes}-step{}.json", self.steps));
        if let Ok(text) = std::fs::read_to_string(&cache)
            && let Ok(r) = serde_json::from_str::<WorldResult>(&text)
        {
            self.results.insert(world.into(), r);
            return Ok(());
        }
        let w = slamnav_world::load_world(world)?;
        let set = crate::episodes::resolve(&w, None, crate::episodes::Split::Evaluation)?;
        let n = episodes.min(set.episodes.len());
        if let Some(r) = self.recorded(world, n)? {
            self.results.insert(world.into(), r);
            return Ok(());
        }
        let records = eval::run_policy(&self.method, &self.actor, world, &set.episodes[..n], threads, false)?;
        let r = WorldResult {
            world: world.into(),
            step: self.steps,
            summary: Summary::of(&records, self.method.episode.control_period_s),
            outcomes: records.iter().map(|r| r.outcome).collect(),
        };
        let dir = self.dir.join(CACHE_DIR);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let text = serde_json::to_string_pretty(&r).map_err(|e| SimError::Invalid(e.to_string()))?;
        std::fs::write(&cache, text).map_err(io(&cache))?;
        self.results.insert(world.into(), r);
        Ok(())
    }
}

impl RunResult {
    /// The run's own `eval --json` record of this snapshot on `world` over `n` evaluation
    /// episodes with its own pose source, if it has one (None: evaluate afresh).
    fn recorded(&self, world: &str, n: usize) -> Result<Option<WorldResult>, SimError> {
        let file = if world == self.method.world { "eval.json".to_string() } else { format!("eval-{world}.json") };
        let path = self.dir.join(file);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(SimError::Io { path: path.display().to_string(), source }),
        };
        let r: EvalRecord = serde_json::from_str(&text)
            .map_err(|e| SimError::Invalid(format!("{}: not an eval --json record ({e})", path.display())))?;
        let same = r.world == world
            && r.split == crate::episodes::Split::Evaluation
            && r.training_steps == self.steps
            && r.pose_source == self.method.pose_source
            && r.summary.episodes == n;
        Ok(same.then(|| WorldResult {
            world: r.world,
            step: r.training_steps,
            summary: r.summary,
            outcomes: r.per_episode.iter().map(|e| e.outcome).collect(),
        }))
    }
}

/// The snapshot a run's `chosen-step.txt` names.
fn chosen_snapshot(run: &Run) -> Result<(u64, PathBuf), SimError> {
    let path = run.dir.join(CHOSEN_STEP_FILE);
    let text = std::fs::read_to_string(&path).map_err(|source| SimError::Io {
        path: format!("{} (choose a snapshot first: scripts/final_runs.sh)", path.display()),
        source,
    })?;
    let step: u64 = text
        .trim()
        .parse()
        .map_err(|e| SimError::Invalid(format!("{}: \"{}\" is not a step ({e})", path.display(), text.trim())))?;
    let dir = run.snapshot_dir(step);
    if !dir.is_dir() {
        return Err(SimError::Invalid(format!(
            "{}: names step {step}, but {} is missing",
            path.display(),
            dir.display()
        )));
    }
    Ok((step, dir))
}

/// The run's first snapshot with N ≥ `budget` steps: the trainer snapshots just after crossing
/// each interval, so this is the network that had `budget` steps of experience.
fn snapshot_at(run: &Run, budget: u64) -> Result<(u64, PathBuf), SimError> {
    let steps = run.snapshots()?;
    match steps.iter().find(|&&s| s >= budget) {
        Some(&s) => Ok((s, run.snapshot_dir(s))),
        None => Err(SimError::Invalid(format!(
            "{}: no snapshot at or after {budget} steps (latest: {}); train it further or lower --at-steps",
            run.dir.display(),
            steps.last().map_or_else(|| "none".to_string(), u64::to_string)
        ))),
    }
}

/// Wall time at `step`, from the last training-log row at or before it (None without a log).
fn wall_at(dir: &Path, step: u64) -> Option<f64> {
    let rows = crate::experiment::curves::read_csv_columns(&dir.join("train.csv"), "step", &["wall_s"]).ok()?;
    rows.into_iter().next()?.into_iter().filter(|&(s, _)| s <= step as f64).map(|(_, w)| w).next_back()
}

/// The worlds a method's tables use: the region layouts are compared on the training world only
/// (the paper's Table 1); every other method is also tested on the unseen worlds (Tables 3, 4).
fn worlds_for<'a>(method: &str, worlds: &'a [String]) -> &'a [String] {
    match method {
        "ours-16" | "ours-36" => &worlds[..worlds.len().min(1)],
        _ => worlds,
    }
}

/// Runs of one method preset with the same settings but for the seed, for mean and spread.
struct Group<'a> {
    method: String,
    /// The paper's label, with the first run's folder name when a method has several settings.
    label: String,
    runs: Vec<&'a RunResult>,
}

/// Runs that differ only in their seed share this key.
fn settings_key(m: &MethodConfig) -> String {
    let mut unseeded = m.clone();
    unseeded.training.seed = 0;
    toml::to_string(&unseeded).unwrap_or_default()
}

impl Group<'_> {
    /// Mean and (min, max) of `f` over the runs that have `world`.
    fn stat(&self, world: &str, f: impl Fn(&Summary) -> Option<f64>) -> Option<(f64, f64, f64, usize)> {
        let xs: Vec<f64> =
            self.runs.iter().filter_map(|r| r.results.get(world)).filter_map(|r| f(&r.summary)).collect();
        if xs.is_empty() {
            return None;
        }
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some((mean, lo, hi, xs.len()))
    }
}

impl Group<'_> {
    /// Successes and episodes of every run on `world`, pooled.
    fn pooled_successes(&self, world: &str) -> (usize, usize) {
        self.runs.iter().filter_map(|r| r.results.get(world)).fold((0, 0), |(wins, n), r| {
            let s = &r.summary;
            (wins + (s.success_rate * s.episodes as f64).round() as usize, n + s.episodes)
        })
    }

    /// The 95 % Wilson interval of the pooled success rate, as a cell.
    fn success_interval(&self, world: &str) -> String {
        match self.pooled_successes(world) {
            (_, 0) => "—".into(),
            (wins, n) => {
                let (lo, hi) = slamnav_util::stats::wilson_interval(wins, n);
                format!("{:.0}–{:.0} % ({wins}/{n})", 100.0 * lo, 100.0 * hi)
            }
        }
    }
}

/// The paper's success rate (its Tables 1–4) for a preset on the world of the same name.
fn paper_success(method: &str, world: &str) -> Option<f64> {
    let column = match world {
        "env1" => 0,
        "env2" => 1,
        "env3" => 2,
        _ => return None,
    };
    let row: [f64; 3] = match method {
        "np-gt" => [0.61, 0.65, 0.63],
        "np-slam" => [0.33, 0.42, 0.37],
        "ours-24" => [0.49, 0.60, 0.53],
        "p-ate" => [0.05, 0.10, 0.08],
        "fixed-threshold" => [0.04, 0.04, 0.05],
        // Table 1 compares the region layouts on Env 1 only.
        "ours-16" if column == 0 => [0.31, f64::NAN, f64::NAN],
        "ours-36" if column == 0 => [0.23, f64::NAN, f64::NAN],
        _ => return None,
    };
    Some(row[column]).filter(|v| v.is_finite())
}

fn pct(s: Option<(f64, f64, f64, usize)>) -> String {
    match s {
        None => "—".into(),
        Some((m, _, _, 1)) => format!("{:.0} %", 100.0 * m),
        Some((m, lo, hi, _)) => format!("{:.0} % ({:.0}–{:.0})", 100.0 * m, 100.0 * lo, 100.0 * hi),
    }
}

fn metres(s: Option<(f64, f64, f64, usize)>) -> String {
    match s {
        None => "—".into(),
        Some((m, _, _, 1)) => format!("{m:.3}"),
        Some((m, lo, hi, _)) => format!("{m:.3} ({lo:.3}–{hi:.3})"),
    }
}

/// An outcome as the JSON outputs spell it (`slam-lost`, …).
fn outcome_name(o: Outcome) -> String {
    serde_json::to_value(o).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_else(|| format!("{o:?}"))
}

/// The paper's label for a preset.
fn label(method: &str) -> String {
    match method {
        "ours-24" => "Ours (24 regions)".into(),
        "ours-16" => "Ours (16 regions)".into(),
        "ours-36" => "Ours (36 regions)".into(),
        "np-gt" => "NP-GT".into(),
        "np-slam" => "NP-SLAM".into(),
        "p-ate" => "P-ATE".into(),
        "fixed-threshold" => "pre-set RPE threshold".into(),
        other => other.into(),
    }
}

fn outcome_table(out: &mut String, groups: &[&Group], world: &str) {
    let _ = writeln!(
        out,
        "| method | runs | success | paper | success, 95 % interval | collision | SLAM lost | pose diverged | timeout |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
    for g in groups {
        let Some((_, _, _, n)) = g.stat(world, |s| Some(s.success_rate)) else { continue };
        let _ = writeln!(
            out,
            "| {} | {n} | {} | {} | {} | {} | {} | {} | {} |",
            g.label,
            pct(g.stat(world, |s| Some(s.success_rate))),
            paper_success(&g.method, world).map_or_else(|| "—".to_string(), |p| format!("{:.0} %", 100.0 * p)),
            g.success_interval(world),
            pct(g.stat(world, |s| Some(s.collision_rate))),
            pct(g.stat(world, |s| Some(s.slam_lost_rate))),
            pct(g.stat(world, |s| Some(s.pose_diverged_rate))),
            pct(g.stat(world, |s| Some(s.timeout_rate))),
        );
    }
    out.push('\n');
}

/// Builds the page; returns the Markdown and writes the PNGs.
pub fn run(opts: &ReportOptions) -> Result<String, SimError> {
    if opts.runs.is_empty() {
        return Err(SimError::Invalid("--runs: give at least one run folder".into()));
    }
    let images =
        opts.images.clone().unwrap_or_else(|| opts.out.parent().unwrap_or_else(|| Path::new(".")).join("images"));
    std::fs::create_dir_all(&images).map_err(io(&images))?;
    let runs = load_runs(opts)?;
    let groups = group_runs(&runs);
    let env1 = opts.worlds.first().cloned().unwrap_or_else(|| "env1".into());
    let page = Page { opts, images: &images, env1: &env1 };
    let mut md = String::new();
    page.header(&mut md);
    page.budget(&mut md, &runs);
    page.outcome_tables(&mut md, &groups);
    page.localisation(&mut md, &groups);
    page.margins(&mut md, &groups);
    page.episode_classes(&mut md, &groups)?;
    page.training_curves(&mut md, &runs)?;
    page.figure6(&mut md, &groups)?;
    page.notes(&mut md)?;
    page.methods(&mut md, &groups);
    std::fs::write(&opts.out, &md).map_err(io(&opts.out))?;
    Ok(md)
}

/// Every run folder, evaluated on the worlds its method is reported on.
fn load_runs(opts: &ReportOptions) -> Result<Vec<RunResult>, SimError> {
    let which = opts.snapshot()?;
    let mut runs = Vec::new();
    for dir in &opts.runs {
        let mut r = RunResult::load(dir, which)?;
        for world in worlds_for(&r.method.method, &opts.worlds) {
            r.evaluate_world(world, opts.episodes, opts.threads)?;
        }
        runs.push(r);
    }
    Ok(runs)
}

/// Runs of one method and settings (seeds apart) as one group, in the order their first run was
/// given: that run's group represents its method in the tables of one method per row and in
/// the margins. A method with several settings is labelled with each group's first run.
fn group_runs(runs: &[RunResult]) -> Vec<Group<'_>> {
    let mut groups: Vec<Group> = Vec::new();
    for r in runs {
        let key = settings_key(&r.method);
        match groups.iter_mut().find(|g| g.method == r.method.method && settings_key(&g.runs[0].method) == key) {
            Some(g) => g.runs.push(r),
            None => {
                groups.push(Group { method: r.method.method.clone(), label: label(&r.method.method), runs: vec![r] })
            }
        }
    }
    let names: Vec<String> = groups.iter().map(|g| g.method.clone()).collect();
    for g in &mut groups {
        if names.iter().filter(|m| **m == g.method).count() > 1 {
            g.label = format!("{} `{}`", g.label, g.runs[0].name);
        }
    }
    groups
}

/// The first group of a method.
fn find<'g, 'r>(groups: &'g [Group<'r>], method: &str) -> Option<&'g Group<'r>> {
    groups.iter().find(|g| g.method == method)
}

/// Every group of the named methods, in the order named.
fn pick<'g, 'r>(groups: &'g [Group<'r>], methods: &[&str]) -> Vec<&'g Group<'r>> {
    methods.iter().flat_map(|n| groups.iter().filter(move |g| g.method == *n)).collect()
}

/// What every section of the page needs: the options, where pictures go, the training world.
struct Page<'a> {
    opts: &'a ReportOptions,
    images: &'a Path,
    env1: &'a str,
}

impl Page<'_> {
    /// A picture's path as the page links it (relative to the page's folder).
    fn rel(&self, p: &Path) -> String {
        let base = self.opts.out.parent().unwrap_or_else(|| Path::new("."));
        p.strip_prefix(base).unwrap_or(p).display().to_string()
    }

    /// The title, what was measured, and the command that made the page.
    fn header(&self, md: &mut String) {
        let opts = self.opts;
        let world_list = opts.worlds.join(", ");
        let _ = writeln!(md, "# Results: the paper's evaluation in our worlds\n");
        let which = match (opts.at_steps, opts.chosen) {
            (Some(n), _) => format!("Each run's first snapshot at or after {n} environment steps (one budget for all)"),
            (None, true) => "Each run's snapshot chosen on the validation set (its `chosen-step.txt`)".to_string(),
            (None, false) => "Each run's latest checkpoint".to_string(),
        };
        let _ = writeln!(
            md,
            "Generated by `slamnav-sim report`; every number below is measured from the run folders it names. \
             {which} is frozen into the runtime's actor and evaluated on the first {} \
             episodes of each world's committed evaluation set ({world_list}; the region layouts on the first \
             only), with the run's own episode rules and pose source. Rates are shares of episodes; with \
             several runs of one method the cell is the mean and (min–max) over runs, and the success \
             interval is the 95 % Wilson interval of all their episodes pooled. The paper's column is its \
             figure for the world of the same name.\n",
            opts.episodes
        );
        let _ = writeln!(md, "```\n{}\n```\n", opts.command);
    }

    /// Each run's training budget.
    fn budget(&self, md: &mut String, runs: &[RunResult]) {
        let _ = writeln!(md, "## Budget\n");
        let _ = writeln!(md, "| run | method | trained on | seed | environment steps | wall time | sessions |");
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for r in runs {
            let _ = writeln!(
                md,
                "| `{}` | {} | {} | {} | {} | {} | {} |",
                r.name,
                r.method.method,
                r.method.world,
                r.method.training.seed,
                r.steps,
                r.wall_s.map_or_else(|| "—".to_string(), |w| format!("{:.2} h", w / 3600.0)),
                r.sessions.map_or_else(|| "—".to_string(), |n| n.to_string())
            );
        }
        md.push('\n');
    }

    /// Tables 1–4: outcomes by method, world and threshold.
    fn outcome_tables(&self, md: &mut String, groups: &[Group]) {
        let (opts, env1) = (self.opts, self.env1);
        let _ = writeln!(md, "## Table 1 — region layouts on {env1}\n");
        outcome_table(md, &pick(groups, &["ours-16", "ours-24", "ours-36"]), env1);
        let _ = writeln!(md, "## Table 2 — methods on {env1}\n");
        outcome_table(md, &pick(groups, &["np-gt", "np-slam", "ours-24", "p-ate"]), env1);
        for world in opts.worlds.iter().skip(1) {
            let _ = writeln!(md, "## Table 3 — methods on {world} (not trained on)\n");
            outcome_table(md, &pick(groups, &["np-gt", "np-slam", "ours-24", "p-ate"]), world);
        }
        let _ = writeln!(md, "## Table 4 — dynamic against pre-set RPE threshold\n");
        let _ = writeln!(
            md,
            "| method | {} |",
            opts.worlds.iter().map(|w| format!("success {w}")).collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(md, "|---|{}", "---|".repeat(opts.worlds.len()));
        for g in pick(groups, &["ours-24", "fixed-threshold"]) {
            let cells: Vec<String> = opts
                .worlds
                .iter()
                .map(|w| {
                    let paper = paper_success(&g.method, w)
                        .map_or_else(String::new, |p| format!(" (paper {:.0} %)", 100.0 * p));
                    format!("{}{paper}", pct(g.stat(w, |s| Some(s.success_rate))))
                })
                .collect();
            let _ = writeln!(md, "| {} | {} |", g.label, cells.join(" | "));
        }
        md.push('\n');
    }

    /// Localisation error (eq. 10) by method and world.
    fn localisation(&self, md: &mut String, groups: &[Group]) {
        let opts = self.opts;
        let all: Vec<&Group> = groups.iter().collect();
        let _ = writeln!(md, "## Localisation error (eq. 10), metres\n");
        let _ = writeln!(md, "At the end of every episode that did not end in a collision, and at success only.\n");
        let _ = writeln!(md, "| method | world | end of episode | at success |");
        let _ = writeln!(md, "|---|---|---|---|");
        for g in &all {
            for w in &opts.worlds {
                if g.stat(w, |s| Some(s.success_rate)).is_none() {
                    continue;
                }
                let _ = writeln!(
                    md,
                    "| {} | {w} | {} | {} |",
                    g.label,
                    metres(g.stat(w, |s| s.mean_final_loc_error_m)),
                    metres(g.stat(w, |s| s.mean_success_loc_error_m))
                );
            }
        }
        md.push('\n');
    }

    /// The paper's claims as targets, each measured and judged.
    fn margins(&self, md: &mut String, groups: &[Group]) {
        let opts = self.opts;
        let find = |m: &str| find(groups, m);
        let _ = writeln!(md, "## The paper's margins\n");
        let _ = writeln!(md, "| claim | world | target | measured | |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        let success = |m: &str, w: &str| find(m).and_then(|g| g.stat(w, |s| Some(s.success_rate))).map(|s| s.0);
        let loc = |m: &str, w: &str| find(m).and_then(|g| g.stat(w, |s| s.mean_final_loc_error_m)).map(|s| s.0);
        let verdict = |ok: bool| if ok { "met" } else { "missed" };
        for w in &opts.worlds {
            if let (Some(o), Some(n)) = (success("ours-24", w), success("np-slam", w)) {
                let d = o - n;
                let _ = writeln!(
                    md,
                    "| Ours − NP-SLAM success | {w} | ≥ +{:.0} points | {:+.0} points | {} |",
                    100.0 * TARGET_OURS_OVER_NP_SLAM,
                    100.0 * d,
                    verdict(d >= TARGET_OURS_OVER_NP_SLAM)
                );
            }
            if let (Some(o), Some(g)) = (success("ours-24", w), success("np-gt", w)) {
                let d = g - o;
                let _ = writeln!(
                    md,
                    "| NP-GT − Ours success | {w} | ≤ {:.0} points | {:+.0} points | {} |",
                    100.0 * TARGET_NP_GT_OVER_OURS,
                    100.0 * d,
                    verdict(d <= TARGET_NP_GT_OVER_OURS)
                );
            }
            if let (Some(o), Some(n)) = (loc("ours-24", w), loc("np-slam", w))
                && n > 0.0
            {
                let ratio = o / n;
                let _ = writeln!(
                    md,
                    "| Ours / NP-SLAM end-of-episode loc. error | {w} | ≤ 1/3 | {ratio:.2} ({o:.3} / {n:.3} m) | {} |",
                    verdict(ratio <= TARGET_LOC_ERROR_RATIO)
                );
            }
            if let (Some(o), Some(f)) = (success("ours-24", w), success("fixed-threshold", w)) {
                let _ = writeln!(
                    md,
                    "| dynamic ≫ pre-set threshold | {w} | much higher | {:.0} % vs {:.0} % | {} |",
                    100.0 * o,
                    100.0 * f,
                    verdict(o > f + TARGET_DYNAMIC_OVER_FIXED)
                );
            }
        }
        md.push('\n');
    }

    /// How episodes end on the training world by their straight-line goal distance, every run
    /// of a method pooled, and the episodes that no run of a SLAM method wins: where and how
    /// each method fails.
    fn episode_classes(&self, md: &mut String, groups: &[Group]) -> Result<(), SimError> {
        let env1 = self.env1;
        let with_outcomes: Vec<&Group> = groups
            .iter()
            .filter(|g| g.runs.iter().all(|r| r.results.get(env1).is_some_and(|w| !w.outcomes.is_empty())))
            .collect();
        if with_outcomes.is_empty() {
            return Ok(());
        }
        let w = slamnav_world::load_world(env1)?;
        let set = crate::episodes::resolve(&w, None, crate::episodes::Split::Evaluation)?;
        let distance = |i: usize| set.episodes.get(i).map(goal_distance_m);
        let _ = writeln!(md, "## How episodes end on {env1}, by goal distance\n");
        let _ = writeln!(
            md,
            "Every run of a method pooled (episodes × runs); the straight-line distance from start to goal. \
             Cells: success / SLAM lost / collision / pose diverged / time-out, as shares of the band's episodes.\n"
        );
        let _ = writeln!(md, "| method | {} |", DISTANCE_BANDS_M.map(|(lo, hi)| format!("{lo}–{hi} m")).join(" | "));
        let _ = writeln!(md, "|---|{}", "---|".repeat(DISTANCE_BANDS_M.len()));
        let band_of = |d: f64| DISTANCE_BANDS_M.iter().position(|&(lo, hi)| d >= lo && d < hi);
        for g in &with_outcomes {
            let mut counts = [[0usize; 5]; DISTANCE_BANDS_M.len()];
            for r in &g.runs {
                let Some(wr) = r.results.get(env1) else { continue };
                for (i, &o) in wr.outcomes.iter().enumerate() {
                    if let Some(b) = distance(i).and_then(band_of) {
                        counts[b][outcome_column(o)] += 1;
                    }
                }
            }
            let cells: Vec<String> = counts
                .iter()
                .map(|c| {
                    let n: usize = c.iter().sum();
                    if n == 0 {
                        return "—".to_string();
                    }
                    let share = |k: usize| format!("{:.0}", 100.0 * c[k] as f64 / n as f64);
                    format!("{} / {} / {} / {} / {} ({n})", share(0), share(1), share(2), share(3), share(4))
                })
                .collect();
            let _ = writeln!(md, "| {} | {} |", g.label, cells.join(" | "));
        }
        md.push('\n');
        // Episodes that no run of a SLAM method wins, and how they end.
        let slam_runs: Vec<&RunResult> = with_outcomes
            .iter()
            .filter(|g| g.runs[0].method.pose_source == PoseSource::Slam)
            .flat_map(|g| g.runs.iter().copied())
            .collect();
        let n = slam_runs.iter().filter_map(|r| r.results.get(env1)).map(|w| w.outcomes.len()).min().unwrap_or(0);
        if slam_runs.is_empty() || n == 0 {
            return Ok(());
        }
        let outcome = |r: &RunResult, i: usize| r.results.get(env1).map(|w| w.outcomes[i]);
        let never_won: Vec<usize> =
            (0..n).filter(|&i| slam_runs.iter().all(|r| outcome(r, i) != Some(Outcome::Success))).collect();
        let always_lost =
            never_won.iter().filter(|&&i| slam_runs.iter().all(|r| outcome(r, i) == Some(Outcome::SlamLost))).count();
        let won_by_all = (0..n).filter(|&i| slam_runs.iter().all(|r| outcome(r, i) == Some(Outcome::Success))).count();
        let _ = writeln!(
            md,
            "Of the first {n} episodes, **{}** are won by no run on SLAM's pose ({} runs), and **{always_lost}** of \
             them end with SLAM lost in every run; {won_by_all} are won by every run.\n",
            never_won.len(),
            slam_runs.len()
        );
        Ok(())
    }

    /// Figure 5: the success rate during training, every run on one plot.
    fn training_curves(&self, md: &mut String, runs: &[RunResult]) -> Result<(), SimError> {
        let (opts, images, env1) = (self.opts, self.images, self.env1);
        let rel = |p: &Path| self.rel(p);
        let curve = images.join("results-training-success.png");
        let dirs: Vec<&Path> = runs.iter().map(|r| r.dir.as_path()).collect();
        let until = opts.at_steps.map(|_| runs.iter().map(|r| r.steps).max().unwrap_or(0));
        crate::experiment::curves::draw_seed_bands(&dirs, until, &curve, &format!("success during training ({env1})"))?;
        let _ = writeln!(md, "## Figure 5 — success rate during training\n");
        let _ = writeln!(
            md,
            "Each run's periodic evaluation on the validation set (its `eval.csv`): runs whose folders differ only \
             in a `-s<seed>` suffix are one line, the mean of the seeds, with their range shaded; above against \
             environment steps (control periods), below against wall-clock hours, evaluations included.\n\n\
             ![training curves]({})\n",
            rel(&curve)
        );
        Ok(())
    }

    /// Figure 6: episodes where NP-SLAM loses tracking and the method does not.
    fn figure6(&self, md: &mut String, groups: &[Group]) -> Result<(), SimError> {
        let (opts, images, env1) = (self.opts, self.images, self.env1);
        let rel = |p: &Path| self.rel(p);
        let find = |m: &str| find(groups, m);
        let _ = writeln!(md, "## Figure 6 — where NP-SLAM loses tracking and Ours does not\n");
        let pair = find("ours-24").and_then(|o| find("np-slam").map(|n| (o.runs[0], n.runs[0])));
        match pair {
            None => {
                let _ = writeln!(md, "Needs an `ours-24` and an `np-slam` run.\n");
            }
            Some((ours, np)) => {
                let (Some(ro), Some(rn)) = (ours.results.get(env1), np.results.get(env1)) else {
                    return Err(SimError::Invalid(format!("{env1} was not evaluated")));
                };
                let w = slamnav_world::load_world(env1)?;
                let set = crate::episodes::resolve(&w, None, crate::episodes::Split::Evaluation)?;
                let distance = |i: usize| set.episodes.get(i).map_or(0.0, goal_distance_m);
                // The paper's picture: NP-SLAM lost where Ours arrives, the longest such routes
                // first; then episodes where Ours is at least not lost.
                let mut chosen: Vec<usize> = (0..ro.outcomes.len().min(rn.outcomes.len()))
                    .filter(|&i| rn.outcomes[i] == Outcome::SlamLost && ro.outcomes[i] != Outcome::SlamLost)
                    .collect();
                chosen.sort_by(|&a, &b| {
                    (ro.outcomes[a] != Outcome::Success)
                        .cmp(&(ro.outcomes[b] != Outcome::Success))
                        .then(distance(b).total_cmp(&distance(a)))
                });
                chosen.truncate(MAX_FIGURE6_EPISODES);
                if chosen.is_empty() {
                    let _ =
                        writeln!(md, "No episode of the {} on {env1} has NP-SLAM lost and Ours not.\n", opts.episodes);
                } else {
                    let specs: Vec<_> = chosen.iter().map(|&i| set.episodes[i]).collect();
                    let _ = writeln!(
                        md,
                        "Blue: true path; orange: the SLAM estimate; green: the goal. Left Ours (`{}`), right NP-SLAM (`{}`).\n",
                        ours.name, np.name
                    );
                    let _ = writeln!(md, "| episode (goal distance) | Ours | NP-SLAM |");
                    let _ = writeln!(md, "|---|---|---|");
                    let rec_o = eval::run_policy(&ours.method, &ours.actor, env1, &specs, opts.threads, true)?;
                    let rec_n = eval::run_policy(&np.method, &np.actor, env1, &specs, opts.threads, true)?;
                    for (k, &i) in chosen.iter().enumerate() {
                        let fo = images.join(format!("results-fig6-{env1}-{i:03}-ours.png"));
                        let fnp = images.join(format!("results-fig6-{env1}-{i:03}-np-slam.png"));
                        eval::plot_episode(&w, &specs[k], &rec_o[k], &fo)?;
                        eval::plot_episode(&w, &specs[k], &rec_n[k], &fnp)?;
                        let _ = writeln!(
                            md,
                            "| {i} ({:.1} m) | ![ours]({}) {} | ![np-slam]({}) {} |",
                            distance(i),
                            rel(&fo),
                            outcome_name(rec_o[k].outcome),
                            rel(&fnp),
                            outcome_name(rec_n[k].outcome)
                        );
                    }
                    md.push('\n');
                }
            }
        }
        Ok(())
    }

    /// The interpretation, from the notes file.
    fn notes(&self, md: &mut String) -> Result<(), SimError> {
        let opts = self.opts;
        let _ = writeln!(md, "## Reading\n");
        match &opts.notes {
            Some(p) => {
                let notes = std::fs::read_to_string(p).map_err(io(p))?;
                md.push_str(notes.trim_end());
                md.push('\n');
            }
            None => {
                let _ = writeln!(md, "(No notes file given: `--notes FILE` adds the interpretation here.)");
            }
        }
        Ok(())
    }

    /// What each method is: observation, pose, reward, decision period.
    fn methods(&self, md: &mut String, groups: &[Group]) {
        let _ = writeln!(md, "\n## Methods\n");
        for g in groups {
            let m = &g.runs[0].method;
            let reward = match m.reward {
                RewardKind::DynamicRpe if m.reward_constants.pose_floor_m > 0.0 => format!(
                    "RPE with the dynamic threshold (eq. 7–9), floored at {} m (a deviation from eq. 9)",
                    m.reward_constants.pose_floor_m
                ),
                RewardKind::DynamicRpe => "RPE with the dynamic threshold (eq. 7–9)".to_string(),
                RewardKind::FixedRpe { threshold_m } => format!("RPE with a pre-set threshold of {threshold_m} m"),
                RewardKind::Ate => "ATE difference (P-ATE)".into(),
                RewardKind::Naive => "arrive / collision / approach (Tai et al.)".into(),
            };
            let pose = match m.pose_source {
                PoseSource::Slam => "SLAM pose",
                PoseSource::GroundTruth => "ground-truth pose",
            };
            let _ = writeln!(
                md,
                "- **{}** (`{}`): {:?} observation ({} regions), {pose}, reward: {reward}; decision every {} control period(s) of {} s.",
                g.label,
                g.method,
                m.observation.variant,
                m.observation.regions,
                m.episode.action_repeat,
                m.episode.control_period_s
            );
        }
    }
}
