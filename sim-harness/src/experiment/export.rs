//! From trained actor weights to the frozen `.policy` body the runtime loads.

use crate::SimError;
use crate::learn::mlp::DenseWeights;
use crate::learn::normalize::ObsNormalizer;
use crate::method::MethodConfig;
use slamnav_runtime::policy::{Activation, ImageSize, Layer, PolicyBody, Provenance};

/// The policy body for `weights` (hidden ReLU layers, tanh output) trained with `method`; a
/// normaliser becomes a leading linear layer (see `learn::normalize`).
pub fn policy_body(
    method: &MethodConfig,
    normalizer: Option<&ObsNormalizer>,
    weights: &[DenseWeights],
    training_steps: u64,
    training_wall_s: f64,
    config_hash: u64,
    source: &str,
) -> Result<PolicyBody, SimError> {
    let spec = method.observation_spec();
    let last = weights.len().checked_sub(1).ok_or_else(|| SimError::Invalid("actor has no layers".into()))?;
    let layer = |w: &DenseWeights, activation| Layer {
        inputs: w.inputs as u32,
        outputs: w.outputs as u32,
        activation,
        weight: w.weight.clone(),
        bias: w.bias.clone(),
    };
    let standardise = normalizer.map(|n| layer(&n.as_layer(), Activation::Linear));
    let network =
        weights.iter().enumerate().map(|(i, w)| layer(w, if i == last { Activation::Tanh } else { Activation::Relu }));
    let layers = standardise.into_iter().chain(network).collect();
    Ok(PolicyBody {
        observation: spec,
        observation_hash: spec.hash(),
        action: method.episode.action_spec(),
        layers,
        provenance: Provenance {
            method: method.method.clone(),
            training_steps,
            training_wall_s,
            config_hash,
            source: source.into(),
            exporter_version: env!("CARGO_PKG_VERSION").into(),
        },
        training_image: Some(ImageSize { width: method.camera_width, height: method.camera_height }),
    })
}

/// A checkpoint found from a path: the run's method, the actor and the training counters.
pub struct CheckpointActor {
    pub method: MethodConfig,
    pub config_hash: u64,
    /// The actor's layers as trained (on standardised inputs when `normalizer` is set).
    pub weights: Vec<DenseWeights>,
    pub normalizer: Option<ObsNormalizer>,
    pub steps: u64,
    pub wall_s: f64,
    pub source: String,
}

impl CheckpointActor {
    /// The frozen policy body of this checkpoint.
    pub fn policy_body(&self) -> Result<PolicyBody, SimError> {
        let n = self.normalizer.as_ref();
        policy_body(&self.method, n, &self.weights, self.steps, self.wall_s, self.config_hash, &self.source)
    }
}

/// Accepts a run folder (its latest checkpoint), its `checkpoint/`, or a `checkpoints/step-N/`
/// snapshot; the run's `config.toml` is found in the folder or its parents.
pub fn load_checkpoint_actor(path: &std::path::Path) -> Result<CheckpointActor, SimError> {
    use crate::learn::checkpoint::{NETWORKS_FILE, layers, read_safetensors};
    let dir =
        if path.join("checkpoint").join(NETWORKS_FILE).exists() { path.join("checkpoint") } else { path.to_path_buf() };
    let networks = dir.join(NETWORKS_FILE);
    if !networks.exists() {
        return Err(SimError::Invalid(format!(
            "{}: no {NETWORKS_FILE} (give a run folder, its checkpoint/ or a checkpoints/step-N/ folder)",
            path.display()
        )));
    }
    let run_dir = dir
        .ancestors()
        .find(|d| d.join("config.toml").exists())
        .ok_or_else(|| SimError::Invalid(format!("{}: no config.toml in this folder or above", dir.display())))?;
    let config_path = run_dir.join("config.toml");
    let method = MethodConfig::load(&config_path)?;
    let text = std::fs::read_to_string(&config_path)
        .map_err(|source| SimError::Io { path: config_path.display().to_string(), source })?;
    let tensors = read_safetensors(&networks)?;
    let weights = layers(&tensors, "actor")?;
    let normalizer = ObsNormalizer::from_tensors(&tensors, method.observation_spec().dims())
        .map_err(|e| SimError::Invalid(format!("{}: {e}", networks.display())))?;
    // Steps: the checkpoint's progress.json, else the snapshot folder's name.
    let progress: Option<crate::experiment::run::Progress> =
        std::fs::read_to_string(dir.join("progress.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    let (steps, wall_s) = match progress {
        Some(p) => (p.steps, p.wall_s),
        None => {
            let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            (crate::experiment::run::snapshot_steps(&name).unwrap_or(0), 0.0)
        }
    };
    let source = format!(
        "{}{}",
        run_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        dir.strip_prefix(run_dir).map(|p| format!("/{}", p.display())).unwrap_or_default()
    );
    Ok(CheckpointActor {
        method,
        config_hash: slamnav_util::hash::fnv1a(text.as_bytes()),
        weights,
        normalizer,
        steps,
        wall_s,
        source,
    })
}

/// Max |Δ| between the checkpoint's actor run by the learner's own networks (on standardised
/// inputs, when it was trained so) and the frozen actor of `body` (on raw inputs), over `samples`
/// observations drawn uniformly from [−1, 1.5] per value (a superset of the encoder's ranges).
pub fn verify(ckpt: &CheckpointActor, body: &PolicyBody, samples: usize, seed: u64) -> Result<f64, SimError> {
    use crate::learn::mlp::{Tape, parallelism};
    let net = crate::learn::td3::actor_network(ckpt.weights.clone());
    let mut frozen = slamnav_runtime::policy::FrozenActor::new(body, "policy")?;
    let dims = frozen.input_dims();
    if net.input_dims() != dims {
        return Err(SimError::Invalid(format!(
            "the checkpoint's actor takes {} inputs, the policy {dims}",
            net.input_dims()
        )));
    }
    let mut rng = slamnav_util::rng::SplitMix64::new(seed);
    let obs: Vec<f32> = (0..samples * dims).map(|_| rng.uniform(-1.0, 1.5) as f32).collect();
    let mut net_input = obs.clone();
    if let Some(n) = &ckpt.normalizer {
        n.apply(&mut net_input);
    }
    let mut tape = Tape::default();
    net.forward(&mut tape, &net_input, None, samples, parallelism(1));
    let reference = tape.output();
    let mut worst = 0.0f64;
    for k in 0..samples {
        let a = frozen
            .act(&obs[k * dims..(k + 1) * dims])
            .ok_or_else(|| SimError::Invalid("the frozen actor refused a sampled observation".into()))?;
        for (i, v) in a.iter().enumerate() {
            worst = worst.max((f64::from(*v) - f64::from(reference[k * 2 + i])).abs());
        }
    }
    Ok(worst)
}
