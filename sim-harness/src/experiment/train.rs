//! `slamnav-sim train`: TD3 on the navigation MDP with N parallel environments, as a run
//! folder that survives being killed.
//!
//! The run folder it writes is described in [`crate::experiment::run`].
//!
//! A resumed run continues from the last checkpoint: episodes that were running when the
//! process died are restarted, everything else (replay, optimiser moments, counters, noise
//! schedule) continues, and the logs' rows written after that checkpoint are dropped (the steps
//! are trained again). One trainer at a time holds a folder (`run.lock`), and a checkpoint swap
//! interrupted at any point is completed or rolled back on resume ([`run`]).

use crate::SimError;
use crate::baseline::{AwareConfig, AwareController, GreedyConfig, GreedyController};
use crate::eval::Controller;
use crate::eval::{self, Summary};
use crate::experiment::export::policy_body;
use crate::experiment::run::{
    self, CHECKPOINT_DIR, CHECKPOINT_OLD_DIR, CHECKPOINT_TMP_DIR, EPISODES_CSV_HEADER, EVAL_CSV_HEADER, EpisodeRow,
    EvalRow, Progress, Run, RunLock, append_csv, io_err,
};
use crate::learn::config::{MemoryEstimate, Stepping, WarmupController};
use crate::learn::normalize::ObsNormalizer;
use crate::learn::replay::{Batch, ReplayBuffer};
use crate::learn::td3::Td3;
use crate::mdp::env::Outcome;
use crate::mdp::hindsight;
use crate::mdp::reward::RewardCase;
use crate::mdp::vec_env::{SamplerSchedule, VecEnv, fixed_schedule};
use crate::method::MethodConfig;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::policy::FrozenActor;
use slamnav_util::rng::SplitMix64;
use std::collections::VecDeque;
use std::path::Path;
use std::time::Instant;

/// Action dimensions of the navigation task (v, ω).
const ACTION_DIMS: usize = 2;
/// Episodes in the "recent success" statistic of the progress bar and train.csv.
const RECENT_EPISODES: usize = 50;
/// Learner updates between train.csv rows.
const LOG_EVERY_UPDATES: u64 = 200;

/// How the run reports progress (the binary draws a progress bar; tests stay quiet).
pub trait Reporter {
    fn progress(&mut self, _p: &Progress, _recent_success: f64, _critic_loss: f32, _steps_per_s: f64) {}
    fn evaluated(&mut self, _row: &EvalRow) {}
    /// Something went wrong that does not stop training (a learning-curve picture that could
    /// not be drawn): said once, and the run goes on.
    fn warn(&mut self, _message: &str) {}
    /// Asked after every step: true ends the session with a checkpoint (the binary answers
    /// true after SIGINT/SIGTERM, so an interrupted run loses nothing).
    fn should_stop(&mut self) -> bool {
        false
    }
}

pub struct Quiet;
impl Reporter for Quiet {}

/// Evaluates the current actor on the first `episodes` of the world's fixed set.
pub fn evaluate_actor(
    method: &MethodConfig,
    agent: &Td3,
    episodes: usize,
    threads: usize,
    steps: u64,
    wall_s: f64,
) -> Result<Summary, SimError> {
    let world = slamnav_world::load_world(&method.world)?;
    // Snapshots are chosen on these evaluations: the validation set, never the evaluation set.
    let file = method.training.validation_set.as_deref();
    let set = crate::episodes::resolve(&world, file, crate::episodes::Split::Validation)?;
    let n = episodes.min(set.episodes.len());
    let body =
        policy_body(method, agent.normalizer(), &agent.actor_weights(), steps, wall_s, 0, "training evaluation")?;
    let actor = FrozenActor::new(&body, "training evaluation")?;
    let records = eval::run_policy(method, &actor, &method.world, &set.episodes[..n], threads, false)?;
    Ok(Summary::of(&records, method.episode.control_period_s))
}

/// Trains until `total_steps` (or `stop_after_steps` more steps in this session, for tests and
/// time-boxed sessions), checkpointing as it goes.
pub fn train(run: &Run, stop_after_steps: Option<u64>, reporter: &mut dyn Reporter) -> Result<Progress, SimError> {
    let lock = run.lock()?;
    train_locked(run, &lock, stop_after_steps, reporter)
}

/// [`train`] for a caller that already holds the folder's lock (to change the run's budget
/// first, say).
/// Opens a session on the run folder: completes or rolls back an interrupted checkpoint swap,
/// reads the counters to resume from (or starts at zero), and drops log rows written after
/// that checkpoint. Returns the progress and whether the session resumes a checkpoint.
fn open_session(run: &Run) -> Result<(Progress, bool), SimError> {
    run::recover_checkpoint(&run.dir)?;
    let resumed = run.dir.join(CHECKPOINT_DIR).join("learner.json").exists();
    let snapshots = run.snapshots()?;
    if !resumed && let Some(last) = snapshots.last() {
        return Err(SimError::Invalid(format!(
            "{}: the run has snapshots up to step {last} but no checkpoint to resume from; \
             start a new run (the snapshots stay, for export)",
            run.dir.display()
        )));
    }
    let mut progress = match (resumed, run.progress()?) {
        (true, Some(p)) => p,
        (true, None) => {
            return Err(SimError::Invalid(format!("{}: checkpoint without progress.json", run.dir.display())));
        }
        _ => Progress {
            method: run.method.method.clone(),
            rng_state: SplitMix64::derive(run.method.training.seed, 0xAC7).state(),
            ..Default::default()
        },
    };
    // Rows a killed session wrote after the checkpoint describe steps that are trained again
    // (all of them when there is no checkpoint: the run starts over at step 0).
    let (steps, episodes) = (progress.steps, progress.episodes);
    let kept = |first: &str, below: u64| resumed && first.parse::<u64>().is_ok_and(|v| v < below);
    run::trim_csv(&run.dir.join("eval.csv"), |step| kept(step, steps + 1))?;
    run::trim_csv(&run.dir.join("train.csv"), |step| kept(step, steps + 1))?;
    run::trim_csv(&run.dir.join("episodes.csv"), |episode| kept(episode, episodes))?;
    progress.sessions += 1;
    Ok((progress, resumed))
}

/// The agent and its replay buffer: from the checkpoint when resuming, fresh otherwise.
fn load_learner(run: &Run, obs_dims: usize, resumed: bool) -> Result<(Td3, ReplayBuffer), SimError> {
    let tc = &run.method.training;
    check_memory(&run.dir, tc.memory_estimate(obs_dims, ACTION_DIMS), available_memory_bytes())?;
    let ckpt = run.dir.join(CHECKPOINT_DIR);
    Ok(if resumed {
        (
            Td3::load(tc.learner.clone(), obs_dims, ACTION_DIMS, &ckpt)?,
            ReplayBuffer::load(&ckpt.join("replay.bin"), obs_dims, ACTION_DIMS, tc.buffer_capacity)?,
        )
    } else {
        (
            Td3::new(tc.learner.clone(), obs_dims, ACTION_DIMS, tc.seed),
            ReplayBuffer::new(obs_dims, ACTION_DIMS, tc.buffer_capacity),
        )
    })
}

/// Who acts during the warm-up.
pub enum WarmupActor {
    /// Uniform random actions.
    Random,
    /// One hand-written controller per environment.
    Controllers(Vec<Box<dyn Controller + Send>>),
}

impl WarmupActor {
    /// The actor `controller` asks for, one controller per environment, on `spec`'s observation.
    pub fn new(controller: Option<WarmupController>, spec: &ObservationSpec, envs: usize) -> Result<Self, SimError> {
        let Some(c) = controller else { return Ok(Self::Random) };
        let one = || -> Result<Box<dyn Controller + Send>, SimError> {
            Ok(match c {
                WarmupController::Greedy => Box::new(GreedyController::new(spec, GreedyConfig::default())),
                WarmupController::Aware => Box::new(AwareController::new(spec, AwareConfig::default())?),
            })
        };
        Ok(Self::Controllers((0..envs).map(|_| one()).collect::<Result<_, _>>()?))
    }

    /// One action per environment for its current observation.
    pub fn act(&mut self, obs: &[Vec<f32>], rng: &mut SplitMix64) -> Vec<[f32; 2]> {
        let every: Vec<usize> = (0..obs.len()).collect();
        self.act_for(&every, obs, rng)
    }

    /// Actions for the environments `group` (in that order), each for its observation in `obs`.
    pub fn act_for(&mut self, group: &[usize], obs: &[Vec<f32>], rng: &mut SplitMix64) -> Vec<[f32; 2]> {
        match self {
            Self::Random => {
                (0..group.len()).map(|_| [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32]).collect()
            }
            Self::Controllers(c) => group
                .iter()
                .map(|&i| match (c.get_mut(i), obs.get(i)) {
                    (Some(c), Some(o)) => c.act(o),
                    _ => [0.0, 0.0],
                })
                .collect(),
        }
    }

    /// Environment `i` started a new episode (controllers with memory forget the last one).
    pub fn episode_ended(&mut self, i: usize) {
        if let Self::Controllers(c) = self
            && let Some(c) = c.get_mut(i)
        {
            c.reset();
        }
    }
}

/// The actor's actions for the environments `group` (in that order), each for its observation
/// in `obs`, with Gaussian exploration noise of `sigma`, clamped to the action box. `flat` is
/// the batch buffer (at least `group.len()` × dims).
fn explore(
    agent: &Td3,
    group: &[usize],
    obs: &[Vec<f32>],
    flat: &mut [f32],
    sigma: f64,
    rng: &mut SplitMix64,
) -> Vec<[f32; 2]> {
    let dims = obs.first().map_or(0, Vec::len);
    let rows = group.len();
    for (k, &i) in group.iter().enumerate() {
        flat[k * dims..(k + 1) * dims].copy_from_slice(&obs[i]);
    }
    let a = agent.act(&flat[..rows * dims], rows);
    (0..rows)
        .map(|k| {
            let mut out = [0.0f32; ACTION_DIMS];
            for (j, v) in out.iter_mut().enumerate() {
                *v = (f64::from(a[k * ACTION_DIMS + j]) + sigma * rng.normal()).clamp(-1.0, 1.0) as f32;
            }
            out
        })
        .collect()
}

pub fn train_locked(
    run: &Run,
    _lock: &RunLock,
    stop_after_steps: Option<u64>,
    reporter: &mut dyn Reporter,
) -> Result<Progress, SimError> {
    let mut s = Session::open(run, stop_after_steps)?;
    if s.progress.steps == 0 && !s.resumed {
        s.evaluate(reporter)?;
    }
    let tc = &run.method.training;
    let n = s.envs.len();
    let round_robin = tc.stepping == Stepping::RoundRobin;
    let every: Vec<usize> = (0..n).collect();
    // The environments waiting for their next action: at first all of them; then those whose
    // results were just stored (one in round-robin, all in lock-step).
    let mut waiting = every.clone();
    let mut turn = 0usize;
    while s.progress.steps < tc.total_steps && s.progress.steps < s.session_limit {
        // Act, and (with `overlap_updates`) learn from what is already stored while they step.
        s.act(&waiting)?;
        if s.pending_updates > 0 {
            s.run_pending_updates()?;
        }
        // Store what came back: environment `turn`'s result (round-robin) or every result.
        let group: Vec<usize> = if round_robin { vec![turn] } else { every.clone() };
        turn = (turn + 1) % n;
        s.collect(&group)?;
        s.credit_updates(group.len())?;
        let interrupted = reporter.should_stop();
        let done = s.progress.steps >= tc.total_steps;
        let boundary = s.progress.steps >= s.next_eval
            || s.progress.steps >= s.next_ckpt
            || done
            || s.progress.steps >= s.session_limit
            || interrupted;
        if s.pending_updates > 0 && (!tc.overlap_updates || boundary) {
            s.run_pending_updates()?;
        }
        s.progress.updates = s.agent.updates();
        let elapsed = s.session_start.elapsed().as_secs_f64().max(1e-9);
        reporter.progress(
            &s.progress,
            recent_rate(&s.recent),
            s.log.last_loss,
            (s.progress.steps - s.session_first_step) as f64 / elapsed,
        );
        if s.progress.steps >= s.next_eval || done {
            s.next_eval += tc.eval_every_steps;
            s.evaluate(reporter)?;
        }
        if s.progress.steps >= s.next_ckpt || done || s.progress.steps >= s.session_limit || interrupted {
            s.next_ckpt += tc.checkpoint_every_steps;
            s.checkpoint(done)?;
        }
        if interrupted {
            break;
        }
        waiting = group;
    }
    Ok(s.progress)
}

/// One training session on a run folder, in the phases of a step: opening the run
/// ([`Session::open`]), acting and collecting what the environments return (episodes, their
/// rows, hindsight copies), learning (update credit and updates), and evaluating and
/// checkpointing at their boundaries.
struct Session<'r> {
    run: &'r Run,
    progress: Progress,
    /// Whether the session continues a checkpoint.
    resumed: bool,
    agent: Td3,
    replay: ReplayBuffer,
    rng: SplitMix64,
    envs: VecEnv,
    obs: Vec<Vec<f32>>,
    /// The action each environment is stepping with.
    actions: Vec<[f32; ACTION_DIMS]>,
    /// Batch buffer of the actor's forward pass.
    flat: Vec<f32>,
    warmup: WarmupActor,
    spec: ObservationSpec,
    /// Each environment's running episode (a resumed session starts fresh episodes); its
    /// `periods` is what the budget has counted of it so far.
    episode_rows: Vec<EpisodeRow>,
    /// With hindsight relabelling: each environment's running episode, decision by decision.
    running: Vec<Vec<hindsight::Stored>>,
    recent: VecDeque<bool>,
    batch: Batch,
    update_credit: f64,
    /// Updates due but not yet run (with `overlap_updates`: run during the next step).
    pending_updates: u32,
    log: UpdateLog,
    session_start: Instant,
    wall_before: f64,
    session_first_step: u64,
    next_ckpt: u64,
    next_eval: u64,
    session_limit: u64,
}

impl<'r> Session<'r> {
    /// Checks the run's settings, resumes or starts its counters, learner and replay, and
    /// starts the environments.
    fn open(run: &'r Run, stop_after_steps: Option<u64>) -> Result<Self, SimError> {
        let m = &run.method;
        let tc = &m.training;
        let file = run.dir.join("config.toml").display().to_string();
        tc.validate(&file)?;
        let obs_dims = m.observation_spec().dims();
        let (progress, resumed) = open_session(run)?;
        let (agent, replay) = load_learner(run, obs_dims, resumed)?;
        if tc.normalize_observations && agent.normalizer().is_none() && agent.updates() > 0 {
            return Err(SimError::Invalid(format!(
                "{file}: training.normalize_observations is on, but this run has trained {} updates on raw \
                 observations: start a new run to train with it",
                agent.updates()
            )));
        }
        let rng = SplitMix64::new(progress.rng_state);
        // Each session draws fresh episode seeds (restarted episodes are new episodes).
        let env_seed = tc.seed.wrapping_add(u64::from(progress.sessions).wrapping_mul(0x9E37_79B9));
        let schedule: SamplerSchedule = match tc.goal_curriculum {
            Some(c) => std::sync::Arc::new(move |step| c.sampler_at(step)),
            None => fixed_schedule(),
        };
        let mut training_method = m.clone();
        if let Some(limit) = tc.max_episode_steps {
            training_method.episode.max_steps = limit;
        }
        let envs = VecEnv::new(tc.envs, env_seed, progress.steps, schedule, |_| training_method.environment())?;
        let obs = envs.initial_observations();
        let n = envs.len();
        let episode_rows =
            envs.initial_starts().into_iter().enumerate().map(|(i, start)| EpisodeRow::new(i, start)).collect();
        let spec = m.observation_spec();
        let warmup = WarmupActor::new(tc.warmup_controller, &spec, n)?;
        Ok(Self {
            run,
            resumed,
            agent,
            replay,
            rng,
            obs,
            actions: vec![[0.0f32; ACTION_DIMS]; n],
            flat: vec![0.0f32; n * obs_dims],
            warmup,
            spec,
            episode_rows,
            running: vec![Vec::new(); n],
            recent: VecDeque::with_capacity(RECENT_EPISODES),
            batch: Batch::default(),
            update_credit: 0.0,
            pending_updates: 0,
            log: UpdateLog::default(),
            session_start: Instant::now(),
            wall_before: progress.wall_s,
            session_first_step: progress.steps,
            next_ckpt: (progress.steps / tc.checkpoint_every_steps + 1) * tc.checkpoint_every_steps,
            next_eval: (progress.steps / tc.eval_every_steps + 1) * tc.eval_every_steps,
            session_limit: stop_after_steps.map(|s| progress.steps + s).unwrap_or(u64::MAX),
            envs,
            progress,
        })
    }

    /// The run's wall time so far, seconds: earlier sessions' and this one's.
    fn wall(&self) -> f64 {
        self.wall_before + self.session_start.elapsed().as_secs_f64()
    }

    /// Chooses and sends the next action of each of the `waiting` environments: the warm-up
    /// actor's, then the actor's with exploration noise.
    fn act(&mut self, waiting: &[usize]) -> Result<(), SimError> {
        let tc = &self.run.method.training;
        let chosen = if self.progress.steps < tc.warmup_steps {
            self.warmup.act_for(waiting, &self.obs, &mut self.rng)
        } else {
            let sigma = tc.noise_at(self.progress.steps);
            explore(&self.agent, waiting, &self.obs, &mut self.flat, sigma, &mut self.rng)
        };
        for (&i, a) in waiting.iter().zip(chosen) {
            self.actions[i] = a;
            self.envs.send(i, a, self.progress.steps)?;
        }
        Ok(())
    }

    /// Stores what the environments `group` returned: the transition, the episode's row, and at
    /// an episode's end its log row and (with hindsight) its relabelled copies.
    fn collect(&mut self, group: &[usize]) -> Result<(), SimError> {
        let m = &self.run.method;
        let tc = &m.training;
        let transitions: Vec<(usize, crate::mdp::vec_env::Transition)> =
            group.iter().map(|&i| self.envs.receive_from(i).map(|t| (i, t))).collect::<Result<_, _>>()?;
        for (i, t) in transitions {
            let row = &mut self.episode_rows[i];
            // Budgets count control periods, whatever the decision period (action_repeat).
            self.progress.steps += u64::from(t.result.info.step.saturating_sub(row.periods));
            let next = t.final_observation.as_deref().unwrap_or(&t.observation);
            self.replay.push(&self.obs[i], &self.actions[i], t.result.reward as f32, next, t.result.terminated);
            if tc.hindsight.is_some() {
                self.running[i].push(hindsight::Stored {
                    observation: self.obs[i].clone(),
                    action: self.actions[i],
                    next_observation: next.to_vec(),
                    trace: t.trace,
                });
            }
            row.decisions += 1;
            row.periods = t.result.info.step;
            row.episode_return += t.result.reward;
            row.pose_penalties += u32::from(t.result.info.reward_case == RewardCase::Pose);
            if t.result.terminated || t.result.truncated {
                row.episode = self.progress.episodes;
                row.outcome = t.result.info.outcome;
                append_csv(&self.run.dir.join("episodes.csv"), EPISODES_CSV_HEADER, &*row)?;
                // A worker answers an ended episode with the next one's start, or with an error.
                let start = t.started.ok_or_else(|| SimError::Environment {
                    index: i,
                    reason: "ended an episode without starting the next".into(),
                })?;
                *row = EpisodeRow::new(i, start);
                self.progress.episodes += 1;
                self.warmup.episode_ended(i);
                if let Some(h) = tc.hindsight {
                    let episode = std::mem::take(&mut self.running[i]);
                    let copies = hindsight::future_copies(
                        &episode,
                        h.relabelled_per_decision,
                        &self.spec,
                        m.reward,
                        &m.reward_constants,
                        &mut self.rng,
                    );
                    for c in &copies {
                        self.replay.push(&c.observation, &c.action, c.reward, &c.next_observation, c.terminated);
                        self.progress.relabelled += 1;
                        self.progress.relabelled_arrivals += u64::from(c.case == RewardCase::Arrive);
                    }
                }
                if self.recent.len() == RECENT_EPISODES {
                    self.recent.pop_front();
                }
                self.recent.push_back(t.result.info.outcome == Some(Outcome::Success));
            }
            self.obs[i] = t.observation;
        }
        Ok(())
    }

    /// Credits the updates `stored` results earn once the warm-up is over and a batch is in the
    /// buffer (fitting the observation normaliser first, if asked).
    fn credit_updates(&mut self, stored: usize) -> Result<(), SimError> {
        let tc = &self.run.method.training;
        if self.progress.steps >= tc.warmup_steps && self.replay.len() >= tc.learner.batch_size {
            if tc.normalize_observations && self.agent.normalizer().is_none() {
                let obs_dims = self.spec.dims();
                let fitted = ObsNormalizer::fit(self.replay.observations(), obs_dims, tc.observation_std_floor)?;
                self.agent.set_normalizer(fitted)?;
            }
            self.update_credit += tc.updates_per_step * stored as f64;
            let due = self.update_credit.floor();
            self.update_credit -= due;
            self.pending_updates += due as u32;
        }
        Ok(())
    }

    /// Runs the updates due, writing `train.csv` rows as they fall due.
    fn run_pending_updates(&mut self) -> Result<(), SimError> {
        let due = std::mem::take(&mut self.pending_updates);
        let (dir, progress, recent) = (&self.run.dir, &self.progress, &self.recent);
        let noise = self.run.method.training.noise_at(progress.steps);
        let (start, before) = (self.session_start, self.wall_before);
        let wall = || before + start.elapsed().as_secs_f64();
        run_updates(due, &mut self.agent, &self.replay, &mut self.rng, &mut self.batch, &mut self.log, |updates, l| {
            train_row(dir, progress, updates, wall(), recent, l, noise)
        })
    }

    /// Evaluates the actor on the validation set and logs it (`eval.csv`, the curves).
    fn evaluate(&mut self, reporter: &mut dyn Reporter) -> Result<(), SimError> {
        let (m, n) = (&self.run.method, self.envs.len());
        let (step, w) =
            if self.progress.steps == 0 && !self.resumed { (0, 0.0) } else { (self.progress.steps, self.wall()) };
        let summary = evaluate_actor(m, &self.agent, m.training.eval_episodes, n, step, w)?;
        let row = EvalRow { step, wall_s: w, summary };
        append_csv(&self.run.dir.join("eval.csv"), EVAL_CSV_HEADER, &row)?;
        reporter.evaluated(&row);
        self.progress.last_eval = Some(row.summary);
        // The curves are a picture of eval.csv, which is written: training goes on without one.
        if step > 0
            && let Err(e) = crate::experiment::curves::draw_run(&self.run.dir)
        {
            reporter.warn(&format!("learning curves not drawn: {e}"));
        }
        Ok(())
    }

    /// Writes the checkpoint with the counters as they stand.
    fn checkpoint(&mut self, done: bool) -> Result<(), SimError> {
        self.progress.rng_state = self.rng.state();
        self.progress.wall_s = self.wall();
        self.progress.finished = done;
        save_checkpoint(self.run, &self.agent, &self.replay, &self.progress)
    }
}

const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

/// Refuses a run whose buffer and networks would not fit in the memory the machine has free
/// (an allocation beyond it aborts the process, or drives the machine into swap for hours),
/// with the estimate and what to lower. `available` None: no figure to check against.
fn check_memory(dir: &Path, estimate: MemoryEstimate, available: Option<f64>) -> Result<(), SimError> {
    let Some(available) = available else { return Ok(()) };
    if estimate.total_bytes() <= available {
        return Ok(());
    }
    Err(SimError::Invalid(format!(
        "{}: training would need about {:.1} GiB (replay buffer {:.1} GiB, networks {:.1} GiB) and the machine \
         has {:.1} GiB available: lower training.buffer_capacity or the learner's hidden widths",
        dir.join("config.toml").display(),
        estimate.total_bytes() / GIB,
        estimate.replay_bytes / GIB,
        estimate.network_bytes / GIB,
        available / GIB
    )))
}

/// The memory the machine has available (Linux `MemAvailable`), bytes; None elsewhere.
fn available_memory_bytes() -> Option<f64> {
    const KIB: f64 = 1024.0;
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * KIB)
}

/// One `train.csv` row: the losses since the last row, where the run stands.
fn train_row(
    dir: &Path,
    progress: &Progress,
    updates: u64,
    wall_s: f64,
    recent: &VecDeque<bool>,
    log: &UpdateLog,
    exploration_noise: f64,
) -> Result<(), SimError> {
    let n = log.loss_n.max(1) as f64;
    let row = serde_json::json!({
        "step": progress.steps, "updates": updates, "wall_s": wall_s,
        "episodes": progress.episodes,
        "recent_success_rate": recent_rate(recent),
        "critic_loss": log.loss_sum / n, "mean_q": log.q_sum / n,
        "actor_loss": if log.actor_n > 0 { Some(log.actor_sum / log.actor_n as f64) } else { None },
        "exploration_noise": exploration_noise,
    });
    append_csv(&dir.join("train.csv"), TRAIN_CSV_HEADER, &row)
}

/// Losses accumulated between `train.csv` rows.
#[derive(Debug, Default)]
struct UpdateLog {
    last_loss: f32,
    loss_sum: f64,
    q_sum: f64,
    actor_sum: f64,
    loss_n: u64,
    actor_n: u64,
}

/// Runs `count` learner updates on batches sampled from `replay`; `row_due` is called with the
/// accumulated losses every `LOG_EVERY_UPDATES` updates (and the log then restarts).
fn run_updates(
    count: u32,
    agent: &mut Td3,
    replay: &ReplayBuffer,
    rng: &mut SplitMix64,
    batch: &mut Batch,
    log: &mut UpdateLog,
    mut row_due: impl FnMut(u64, &UpdateLog) -> Result<(), SimError>,
) -> Result<(), SimError> {
    let batch_size = agent.config().batch_size;
    for _ in 0..count {
        replay.sample(batch_size, rng, batch);
        let s = agent.update(batch);
        log.last_loss = s.critic_loss;
        log.loss_sum += f64::from(s.critic_loss);
        log.q_sum += f64::from(s.mean_q);
        log.loss_n += 1;
        if let Some(a) = s.actor_loss {
            log.actor_sum += f64::from(a);
            log.actor_n += 1;
        }
        if agent.updates().is_multiple_of(LOG_EVERY_UPDATES) && log.loss_n > 0 {
            row_due(agent.updates(), log)?;
            *log = UpdateLog { last_loss: log.last_loss, ..UpdateLog::default() };
        }
    }
    Ok(())
}

const TRAIN_CSV_HEADER: &[&str] = &[
    "step",
    "updates",
    "wall_s",
    "episodes",
    "recent_success_rate",
    "critic_loss",
    "mean_q",
    "actor_loss",
    "exploration_noise",
];

fn recent_rate(recent: &VecDeque<bool>) -> f64 {
    if recent.is_empty() { 0.0 } else { recent.iter().filter(|s| **s).count() as f64 / recent.len() as f64 }
}

/// Removes a folder left by an earlier (possibly killed) checkpoint swap; its absence is fine,
/// any other failure is an error (a folder that cannot be removed would break the next rename).
fn remove_if_present(dir: &std::path::Path) -> Result<(), SimError> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io_err(dir)(e)),
        _ => Ok(()),
    }
}

/// Writes the latest checkpoint atomically (a new folder renamed over the old one), then the
/// per-step network snapshot and progress.json.
fn save_checkpoint(run: &Run, agent: &Td3, replay: &ReplayBuffer, progress: &Progress) -> Result<(), SimError> {
    let tmp = run.dir.join(CHECKPOINT_TMP_DIR);
    remove_if_present(&tmp)?;
    std::fs::create_dir_all(&tmp).map_err(io_err(&tmp))?;
    agent.save(&tmp)?;
    replay.save(&tmp.join("replay.bin"))?;
    let text = serde_json::to_string_pretty(progress).map_err(|e| SimError::Invalid(e.to_string()))?;
    std::fs::write(tmp.join("progress.json"), &text).map_err(io_err(&tmp))?;
    // The snapshot first: a kill after it and before the swap resumes from the previous
    // checkpoint and writes the same snapshot again; one after the swap finds it written.
    run::write_snapshot(&run.dir, &tmp, progress.steps)?;
    let ckpt = run.dir.join(CHECKPOINT_DIR);
    let old = run.dir.join(CHECKPOINT_OLD_DIR);
    remove_if_present(&old)?;
    if ckpt.exists() {
        std::fs::rename(&ckpt, &old).map_err(io_err(&ckpt))?;
    }
    std::fs::rename(&tmp, &ckpt).map_err(io_err(&ckpt))?;
    remove_if_present(&old)?;
    // A copy beside the checkpoint for people and scripts; resume reads checkpoint/progress.json.
    run::write_atomically(&run.dir.join("progress.json"), text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_beyond_the_available_memory_is_refused_with_the_estimate() {
        let dir = Path::new("runs/x");
        let huge = MemoryEstimate { replay_bytes: 5e14, network_bytes: 1e9 };
        let e = check_memory(dir, huge, Some(8.0 * GIB)).unwrap_err().to_string();
        assert!(e.contains("runs/x/config.toml") && e.contains("training.buffer_capacity"), "{e}");
        assert!(e.contains("replay buffer 465661.3 GiB") && e.contains("8.0 GiB available"), "{e}");
        check_memory(dir, MemoryEstimate { replay_bytes: 1e9, network_bytes: 1e6 }, Some(8.0 * GIB)).unwrap();
        check_memory(dir, huge, None).expect("no figure to check against");
    }
}
