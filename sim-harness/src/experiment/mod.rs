//! Experiments: training a method's policy on the navigation task with the learner
//! (`crate::learn`), the run folder (its config, logs, checkpoints, lock and resume), evaluation
//! during training, policy export, and learning curves drawn from run folders.

pub mod curves;
pub mod export;
pub mod run;
pub mod train;
