//! `slamnav-policy-export`: turns training checkpoints into frozen `.policy` files.
//!
//! The export, inspect and verify commands arrive with the trainer; until then the binary says so.

fn main() -> std::process::ExitCode {
    eprintln!("slamnav-policy-export: no commands yet (export, inspect and verify arrive with the trainer)");
    std::process::ExitCode::from(2)
}
