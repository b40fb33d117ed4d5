//! `slamnav-policy-export`: turns training checkpoints into frozen `.policy` files, prints what
//! a policy file holds, and checks that a policy computes what its checkpoint computes.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use slamnav_runtime::policy::{PolicyBody, read_policy, write_policy};
use slamnav_sim::experiment::export::{load_checkpoint_actor, verify};
use std::path::PathBuf;

/// Largest |Δ| between checkpoint and policy that `verify` accepts.
const VERIFY_TOLERANCE: f64 = 1e-5;

#[derive(Parser)]
#[command(name = "slamnav-policy-export", version, about = "Training checkpoints to frozen .policy files")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Freeze a checkpoint's actor into a .policy file.
    Export {
        /// A run folder (its latest checkpoint), its checkpoint/ or a checkpoints/step-N/ folder.
        #[arg(long)]
        checkpoint: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Also run `verify` on the written file.
        #[arg(long)]
        verify: bool,
    },
    /// Print what a policy file holds.
    Inspect {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Run checkpoint and policy on sampled observations; fails if they differ by more than 1e-5.
    Verify {
        #[arg(long)]
        checkpoint: PathBuf,
        #[arg(long)]
        policy: PathBuf,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        #[arg(long)]
        json: bool,
    },
}

fn summary(body: &PolicyBody) -> serde_json::Value {
    let p = &body.provenance;
    let o = &body.observation;
    serde_json::json!({
        "method": p.method,
        "training_steps": p.training_steps,
        "training_wall_s": p.training_wall_s,
        "config_hash": format!("{:016x}", p.config_hash),
        "source": p.source,
        "exporter_version": p.exporter_version,
        "format_version": slamnav_runtime::policy::POLICY_FORMAT_VERSION,
        "observation": o,
        "observation_dims": o.dims(),
        "observation_hash": format!("{:016x}", body.observation_hash),
        "action": body.action,
        "layers": body.layers.iter().map(|l| format!("{}→{} {:?}", l.inputs, l.outputs, l.activation)).collect::<Vec<_>>(),
        "parameters": body.layers.iter().map(|l| l.weight.len() + l.bias.len()).sum::<usize>(),
        "training_image": body.training_image,
    })
}

fn run_verify(checkpoint: &std::path::Path, policy: &std::path::Path, samples: usize) -> Result<f64> {
    let ckpt = load_checkpoint_actor(checkpoint)?;
    let body = read_policy(policy)?;
    let worst = verify(&ckpt, &body, samples.max(1), 0x7E57)?;
    anyhow::ensure!(
        worst <= VERIFY_TOLERANCE,
        "{} differs from {}: max |Δ| = {worst:.3e} > {VERIFY_TOLERANCE:e}",
        policy.display(),
        checkpoint.display()
    );
    Ok(worst)
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Export { checkpoint, out, verify: also_verify } => {
            let ckpt = load_checkpoint_actor(&checkpoint)?;
            let body = ckpt.policy_body()?;
            // Refuse to write a file the runtime could not load.
            slamnav_runtime::policy::FrozenActor::new(&body, &out.display().to_string())?;
            write_policy(&out, &body).with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{} ({} steps) -> {} ({} bytes)",
                ckpt.method.method,
                ckpt.steps,
                out.display(),
                std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0)
            );
            if also_verify {
                let worst = run_verify(&checkpoint, &out, 1000)?;
                println!("verified: max |Δ| = {worst:.2e} over 1000 observations");
            }
        }
        Command::Inspect { file, json } => {
            let body = read_policy(&file)?;
            let s = summary(&body);
            if json {
                println!("{s}");
            } else {
                let p = &body.provenance;
                println!("{}", file.display());
                println!(
                    "  method        {} ({} steps, {:.1} h of training)",
                    p.method,
                    p.training_steps,
                    p.training_wall_s / 3600.0
                );
                println!(
                    "  source        {} (config {:016x}, exported by slamnav {})",
                    p.source, p.config_hash, p.exporter_version
                );
                println!(
                    "  observation   {:?}, {} sectors × 2 rings, {} values, spec {:016x}",
                    body.observation.variant,
                    body.observation.sectors,
                    body.observation.dims(),
                    body.observation_hash
                );
                println!(
                    "  camera        {:.1}° across, trained on {}",
                    body.observation.camera_hfov_deg,
                    body.training_image.map_or("images of an unrecorded size (format before 4)".into(), |i| format!(
                        "{}×{} images",
                        i.width, i.height
                    ))
                );
                println!(
                    "  action        v ≤ {} m/s, |ω| ≤ {} rad/s, period {} s, a decision every {} period(s)",
                    body.action.max_linear_mps,
                    body.action.max_angular_radps,
                    body.action.control_period_s,
                    body.action.action_repeat
                );
                println!(
                    "  layers        {}",
                    s["layers"]
                        .as_array()
                        .map(|a| a.iter().filter_map(|v| v.as_str()).collect::<Vec<_>>().join(", "))
                        .unwrap_or_default()
                );
                println!("  parameters    {}", s["parameters"]);
            }
        }
        Command::Verify { checkpoint, policy, samples, json } => {
            let worst = run_verify(&checkpoint, &policy, samples)?;
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "samples": samples, "max_abs_diff": worst, "tolerance": VERIFY_TOLERANCE, "ok": true })
                );
            } else {
                println!("ok: max |Δ| = {worst:.2e} over {samples} observations (tolerance {VERIFY_TOLERANCE:e})");
            }
        }
    }
    Ok(())
}
