//! The learner: the paper's DDPG/TD3 agent (dense networks on CPU), its replay buffer,
//! observation normalisation, checkpoints of its weights, its configuration, and checks of the
//! learner on a known task (Pendulum). Knows nothing of methods, evaluation or baselines: the
//! training loop that uses it on the navigation task is `crate::experiment`.

pub mod check;
pub mod checkpoint;
pub mod config;
pub mod mlp;
pub mod normalize;
pub mod pendulum;
pub mod replay;
pub mod td3;
