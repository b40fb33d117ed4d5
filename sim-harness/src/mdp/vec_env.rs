//! N environments stepped in parallel on worker threads, so training uses every core.
//!
//! Results are deterministic whatever the thread timing: each environment's episodes and
//! actions are its own, and episode seeds come from a fixed per-environment sequence
//! (`base + index + k·N` for its k-th draw; draws whose start cannot initialise SLAM are skipped).
//! An optional goal-distance schedule is a function of the run's clock: the control periods
//! run over all environments, the count `progress.json` reports. The trainer sends it with
//! every step (all environments at once in lock-step, one at a time in round-robin, at points
//! of the run that do not depend on thread timing), so a resumed run continues where it
//! stopped and the schedule keeps that determinism.

use crate::SimError;
use crate::mdp::env::{DecisionTrace, NavEnv, StepResult};
use serde::Serialize;
use slamnav_world::{EpisodeSampler, EpisodeSpec, RobotConfig, SamplerConfig};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

enum Request {
    /// An action and the run's clock (control periods over all environments) before it.
    Step([f32; 2], u64),
    Shutdown,
}

/// One worker's answer: the step, the observation after it (the next episode's first
/// observation when the episode ended), and the episode seed that is now running.
pub struct Transition {
    pub result: StepResult,
    pub observation: Vec<f32>,
    /// The last observation of the episode that just ended (bootstrapping on truncation needs it).
    pub final_observation: Option<Vec<f32>>,
    pub episode_seed: u64,
    /// The episode this step started (after the previous one ended), if any.
    pub started: Option<EpisodeStart>,
    /// The decision as hindsight relabelling needs it.
    pub trace: DecisionTrace,
}

/// What training drew for an episode: the numbers a run's `episodes.csv` records, so that what
/// the learner saw can be checked against the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeStart {
    pub seed: u64,
    /// The run's clock (control periods over all environments) when the episode was drawn.
    pub clock: u64,
    /// The schedule's largest start–goal distance at that clock, metres.
    pub max_goal_m: f64,
    /// This episode's start–goal distance, metres.
    pub goal_m: f64,
}

impl EpisodeStart {
    fn of(spec: &EpisodeSpec, clock: u64, rules: &SamplerConfig) -> Self {
        Self { seed: spec.seed, clock, max_goal_m: rules.max_goal_m, goal_m: spec.distance_m() }
    }
}

struct Worker {
    tx: Sender<Request>,
    rx: Receiver<Result<Transition, String>>,
    handle: Option<JoinHandle<()>>,
    first_obs: Vec<f32>,
    first_start: EpisodeStart,
}

pub struct VecEnv {
    workers: Vec<Worker>,
    /// Per environment: a step was sent and its result not yet received.
    in_flight: Vec<bool>,
}

/// Which episodes to draw at a given point of the run's clock (control periods over all
/// environments, whatever the decision period).
pub type SamplerSchedule = std::sync::Arc<dyn Fn(u64) -> SamplerConfig + Send + Sync>;

/// `SamplerConfig::default()` at every step.
pub fn fixed_schedule() -> SamplerSchedule {
    std::sync::Arc::new(|_| SamplerConfig::default())
}

impl VecEnv {
    /// `make(i)` builds environment i (on the calling thread); episodes are drawn from each
    /// environment's own world with the sampler rules `schedule` gives for the run's clock;
    /// `first_step` is the clock now (non-zero when a training run resumes).
    pub fn new(
        n: usize,
        base_seed: u64,
        first_step: u64,
        schedule: SamplerSchedule,
        make: impl Fn(usize) -> Result<NavEnv, SimError>,
    ) -> Result<Self, SimError> {
        let n = n.max(1);
        let mut workers = Vec::with_capacity(n);
        for i in 0..n {
            let mut env = make(i)?;
            let (tx, worker_rx) = channel::<Request>();
            let (worker_tx, rx) = channel::<Result<Transition, String>>();
            let sampler_world = env.world().clone();
            let radius = RobotConfig::default().radius_m;
            let seed_of = move |k: u64| base_seed.wrapping_add(i as u64).wrapping_add(k.wrapping_mul(n as u64));
            let mut next = 0u64;
            let first_rules = schedule(first_step);
            let first: EpisodeSpec =
                env.start_episode(&EpisodeSampler::new(&sampler_world, radius, first_rules), seed_of, &mut next)?;
            let first_start = EpisodeStart::of(&first, first_step, &first_rules);
            let first_obs = env.observation().to_vec();
            let schedule = schedule.clone();
            let handle = std::thread::Builder::new()
                .name(format!("env-{i}"))
                .spawn(move || {
                    let mut rules = first_rules;
                    let mut sampler = EpisodeSampler::new(&sampler_world, radius, rules);
                    let mut seed = first.seed;
                    while let Ok(Request::Step(action, clock)) = worker_rx.recv() {
                        let result = env.step(action);
                        let trace = env.last_decision().clone();
                        let ended = result.terminated || result.truncated;
                        let final_observation = ended.then(|| env.observation().to_vec());
                        let answer = if ended {
                            let now = schedule(clock);
                            if now != rules {
                                rules = now;
                                sampler = EpisodeSampler::new(&sampler_world, radius, rules);
                            }
                            env.start_episode(&sampler, seed_of, &mut next)
                                .map(|spec| {
                                    seed = spec.seed;
                                    (env.observation().to_vec(), Some(EpisodeStart::of(&spec, clock, &rules)))
                                })
                                .map_err(|e| e.to_string())
                        } else {
                            Ok((env.observation().to_vec(), None))
                        };
                        let msg = answer.map(|(observation, started)| Transition {
                            result,
                            observation,
                            final_observation,
                            episode_seed: seed,
                            started,
                            trace,
                        });
                        if worker_tx.send(msg).is_err() {
                            break;
                        }
                    }
                })
                .map_err(|e| SimError::Environment { index: i, reason: format!("cannot start its thread: {e}") })?;
            workers.push(Worker { tx, rx, handle: Some(handle), first_obs, first_start });
        }
        Ok(Self { in_flight: vec![false; workers.len()], workers })
    }

    pub fn len(&self) -> usize {
        self.workers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.workers.is_empty()
    }

    /// The first observation of every environment.
    pub fn initial_observations(&self) -> Vec<Vec<f32>> {
        self.workers.iter().map(|w| w.first_obs.clone()).collect()
    }

    /// The episode every environment started with.
    pub fn initial_starts(&self) -> Vec<EpisodeStart> {
        self.workers.iter().map(|w| w.first_start).collect()
    }

    /// Steps every environment with its action, in parallel; results in environment order.
    /// `clock` is the run's control-period count before this step: episodes that start after
    /// it are drawn with the schedule's rules at that count.
    pub fn step(&mut self, actions: &[[f32; 2]], clock: u64) -> Result<Vec<Transition>, SimError> {
        self.send_step(actions, clock)?;
        self.receive()
    }

    /// Starts a [`VecEnv::step`] and returns at once: the environments step on their threads
    /// while the caller does other work (the trainer's learner updates), then
    /// [`VecEnv::receive`] collects the results.
    pub fn send_step(&mut self, actions: &[[f32; 2]], clock: u64) -> Result<(), SimError> {
        if actions.len() != self.workers.len() {
            return Err(SimError::Usage(format!("{} actions for {} environments", actions.len(), self.workers.len())));
        }
        if self.in_flight.iter().any(|&f| f) {
            return Err(SimError::Usage("a step is already in flight: receive its results first".into()));
        }
        for (i, a) in actions.iter().enumerate() {
            self.send(i, *a, clock)?;
        }
        Ok(())
    }

    /// The results of the step [`VecEnv::send_step`] started, in environment order.
    pub fn receive(&mut self) -> Result<Vec<Transition>, SimError> {
        if !self.in_flight.iter().all(|&f| f) {
            return Err(SimError::Usage("no step in flight: send one first".into()));
        }
        (0..self.workers.len()).map(|i| self.receive_from(i)).collect()
    }

    /// Starts environment `i`'s step with `action` and returns at once; the others keep
    /// stepping or waiting as they are (the trainer's round-robin stepping).
    pub fn send(&mut self, i: usize, action: [f32; 2], clock: u64) -> Result<(), SimError> {
        let n = self.workers.len();
        let (Some(w), Some(flight)) = (self.workers.get(i), self.in_flight.get_mut(i)) else {
            return Err(SimError::Usage(format!("environment {i} of {n} does not exist")));
        };
        if *flight {
            return Err(SimError::Usage(format!("environment {i} already has a step in flight")));
        }
        w.tx.send(Request::Step(action, clock))
            .map_err(|_| SimError::Environment { index: i, reason: "its thread has stopped".into() })?;
        *flight = true;
        Ok(())
    }

    /// Waits for environment `i`'s step that [`VecEnv::send`] started.
    pub fn receive_from(&mut self, i: usize) -> Result<Transition, SimError> {
        let n = self.workers.len();
        let (Some(w), Some(flight)) = (self.workers.get(i), self.in_flight.get_mut(i)) else {
            return Err(SimError::Usage(format!("environment {i} of {n} does not exist")));
        };
        if !*flight {
            return Err(SimError::Usage(format!("environment {i} has no step in flight: send one first")));
        }
        *flight = false;
        w.rx.recv()
            .map_err(|_| SimError::Environment { index: i, reason: "its thread has stopped".into() })?
            .map_err(|reason| SimError::Environment { index: i, reason })
    }
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        for w in &mut self.workers {
            let _ = w.tx.send(Request::Shutdown);
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}
