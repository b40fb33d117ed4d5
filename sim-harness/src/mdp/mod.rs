//! The paper's MDP pieces that live in the harness (the encoder is runtime code).

pub mod env;
pub mod hindsight;
pub mod reward;
pub mod vec_env;
