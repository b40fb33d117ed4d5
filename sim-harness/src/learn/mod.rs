//! Learning: the paper's DDPG/TD3 agent (dense networks on CPU), its replay buffer and checkpoints, the
//! training loop over the vectorised environments, policy export, learning curves, and checks
//! of the learner on a known task.

pub mod check;
pub mod checkpoint;
pub mod config;
pub mod curves;
pub mod export;
pub mod mlp;
pub mod normalize;
pub mod pendulum;
pub mod replay;
pub mod run;
pub mod run_folder;
pub mod td3;
pub mod train;
