//! The frozen policy: the `.policy` file format and the actor the robot runs.
//!
//! File layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `SLAMNAVP` |
//! | 4 | format version (u32) |
//! | 8 | body length N (u64) |
//! | N | body: [`PolicyBody`], postcard |
//! | 4 | CRC-32 (IEEE) of the body |
//!
//! The header is read before the body is parsed, so a file from another program or a newer
//! format is refused with that reason, not with a decoding error.

mod actor;

pub use actor::{FrozenActor, MAX_LAYER_WIDTH};

use crate::encode::ObservationSpec;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const POLICY_MAGIC: [u8; 8] = *b"SLAMNAVP";
/// Version of the file layout and body schema this build writes. Version 2 added
/// [`ActionSpec::action_repeat`], version 3 the acceleration limits the policy was trained
/// with, version 4 the image size it was trained at ([`PolicyBody::training_image`]); older
/// files are still read (version 1 as one decision per period, 1 and 2 as trained without a
/// ramp, 1 to 3 without a known image size).
pub const POLICY_FORMAT_VERSION: u32 = 4;
/// Oldest format version this build reads.
pub const POLICY_OLDEST_READABLE_VERSION: u32 = 1;
/// Largest accepted [`ActionSpec::action_repeat`].
pub const MAX_ACTION_REPEAT: u32 = 50;
const HEADER_BYTES: usize = 8 + 4 + 8;
const CHECKSUM_BYTES: usize = 4;
/// No real policy comes near this; a larger length field means a corrupt file.
const MAX_BODY_BYTES: u64 = 512 * 1024 * 1024;

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{path}: truncated: {got} bytes, the {part} needs {need}")]
    Truncated { path: String, part: &'static str, need: u64, got: u64 },
    #[error("{path}: not a slamnav policy file (magic {found:?}, expected {expected:?})")]
    Magic { path: String, found: String, expected: String },
    #[error("{path}: format version {found}, this build reads versions {oldest} to {supported}")]
    Version { path: String, found: u32, oldest: u32, supported: u32 },
    #[error("{path}: checksum mismatch: stored {stored:08x}, computed {computed:08x} (file corrupted)")]
    Checksum { path: String, stored: u32, computed: u32 },
    #[error("{path}: {trailing} unexpected bytes after the checksum")]
    Trailing { path: String, trailing: u64 },
    #[error("{path}: body: {reason}")]
    Malformed { path: String, reason: String },
    #[error(
        "{path}: trained for another observation encoder: observation.{field} is {policy} in the policy, {runtime} in this runtime (spec hash {policy_hash:016x} vs {runtime_hash:016x})"
    )]
    SpecMismatch { path: String, field: String, policy: String, runtime: String, policy_hash: u64, runtime_hash: u64 },
    #[error("{path}: {field}: {reason}")]
    Invalid { path: String, field: String, reason: String },
}

/// Output activation of a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    Relu,
    Tanh,
    Linear,
}

/// One dense layer, `y = act(x · W + b)` with `weight` row-major [inputs, outputs].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    pub inputs: u32,
    pub outputs: u32,
    pub activation: Activation,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

/// How the actor's two outputs in [−1, 1] become a command (the training episodes' scaling:
/// v = (a₀ + 1)/2 · v_max, ω = a₁ · ω_max).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActionSpec {
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    /// The control period the policy was trained at, seconds.
    pub control_period_s: f64,
    /// Control periods each action is held for: the policy decides every `action_repeat`
    /// periods, as it did in training (the runtime holds its command in between).
    pub action_repeat: u32,
    /// The ramp the commands went through in training (m/s², rad/s²; `f64::INFINITY`: none,
    /// as in files of format 1 and 2). The runtime ramps by these, or by its own limits where
    /// those are stricter (`control::decision`).
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_radps2: f64,
}

/// Version-3 bodies: the same without the training image size.
#[derive(Serialize, Deserialize)]
struct PolicyBodyV3 {
    observation: ObservationSpec,
    observation_hash: u64,
    action: ActionSpec,
    layers: Vec<Layer>,
    provenance: Provenance,
}

impl From<PolicyBodyV3> for PolicyBody {
    fn from(v: PolicyBodyV3) -> Self {
        Self {
            observation: v.observation,
            observation_hash: v.observation_hash,
            action: v.action,
            layers: v.layers,
            provenance: v.provenance,
            training_image: None,
        }
    }
}

/// Version-2 bodies: the same without the acceleration limits.
#[derive(Serialize, Deserialize)]
struct ActionSpecV2 {
    max_linear_mps: f64,
    max_angular_radps: f64,
    control_period_s: f64,
    action_repeat: u32,
}

#[derive(Serialize, Deserialize)]
struct PolicyBodyV2 {
    observation: ObservationSpec,
    observation_hash: u64,
    action: ActionSpecV2,
    layers: Vec<Layer>,
    provenance: Provenance,
}

impl From<PolicyBodyV2> for PolicyBody {
    fn from(v: PolicyBodyV2) -> Self {
        Self {
            observation: v.observation,
            observation_hash: v.observation_hash,
            action: ActionSpec {
                max_linear_mps: v.action.max_linear_mps,
                max_angular_radps: v.action.max_angular_radps,
                control_period_s: v.action.control_period_s,
                action_repeat: v.action.action_repeat,
                max_linear_accel_mps2: f64::INFINITY,
                max_angular_accel_radps2: f64::INFINITY,
            },
            layers: v.layers,
            provenance: v.provenance,
            training_image: None,
        }
    }
}

/// Version-1 bodies: the same without [`ActionSpec::action_repeat`].
#[derive(Serialize, Deserialize)]
struct ActionSpecV1 {
    max_linear_mps: f64,
    max_angular_radps: f64,
    control_period_s: f64,
}

#[derive(Serialize, Deserialize)]
struct PolicyBodyV1 {
    observation: ObservationSpec,
    observation_hash: u64,
    action: ActionSpecV1,
    layers: Vec<Layer>,
    provenance: Provenance,
}

impl From<PolicyBodyV1> for PolicyBody {
    fn from(v: PolicyBodyV1) -> Self {
        Self {
            observation: v.observation,
            observation_hash: v.observation_hash,
            action: ActionSpec {
                max_linear_mps: v.action.max_linear_mps,
                max_angular_radps: v.action.max_angular_radps,
                control_period_s: v.action.control_period_s,
                action_repeat: 1,
                max_linear_accel_mps2: f64::INFINITY,
                max_angular_accel_radps2: f64::INFINITY,
            },
            layers: v.layers,
            provenance: v.provenance,
            training_image: None,
        }
    }
}

impl ActionSpec {
    /// Seconds between the policy's decisions (each action is held this long).
    pub fn decision_period_s(&self) -> f64 {
        self.control_period_s * f64::from(self.action_repeat)
    }

    /// The bounds the policy's commands stayed within in training: its speeds (no reversing)
    /// and its ramp.
    pub fn speed_limits(&self) -> crate::messages::SpeedLimits {
        crate::messages::SpeedLimits {
            max_linear_mps: self.max_linear_mps,
            min_linear_mps: 0.0,
            max_angular_radps: self.max_angular_radps,
            max_linear_accel_mps2: self.max_linear_accel_mps2,
            max_angular_accel_radps2: self.max_angular_accel_radps2,
        }
    }

    /// Command (v m/s, ω rad/s) for an action in [−1, 1]².
    pub fn command(&self, action: [f32; 2]) -> (f64, f64) {
        let a0 = (f64::from(action[0]).clamp(-1.0, 1.0) + 1.0) / 2.0;
        let a1 = f64::from(action[1]).clamp(-1.0, 1.0);
        (a0 * self.max_linear_mps, a1 * self.max_angular_radps)
    }
}

/// Where a policy came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Method preset (ours-24, np-slam, …).
    pub method: String,
    pub training_steps: u64,
    pub training_wall_s: f64,
    /// FNV-1a of the resolved training config text.
    pub config_hash: u64,
    /// Run folder name or other free text.
    pub source: String,
    /// slamnav version that exported it.
    pub exporter_version: String,
}

/// An image size, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyBody {
    pub observation: ObservationSpec,
    pub observation_hash: u64,
    pub action: ActionSpec,
    pub layers: Vec<Layer>,
    pub provenance: Provenance,
    /// The camera image size SLAM ran at in training: a wider camera is cropped to the
    /// policy's field of view and scaled to it, so that the tracker sees what it saw in
    /// training (`io::source::crop`). `None` in files before format version 4.
    pub training_image: Option<ImageSize>,
}

/// Serialises a policy into the file layout above.
pub fn encode_policy(body: &PolicyBody) -> Result<Vec<u8>, PolicyError> {
    let payload = postcard::to_stdvec(body)
        .map_err(|e| PolicyError::Malformed { path: "<memory>".into(), reason: e.to_string() })?;
    Ok(framed(POLICY_FORMAT_VERSION, &payload))
}

/// Header, body and checksum around an encoded body of format `version`.
fn framed(version: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_BYTES + payload.len() + CHECKSUM_BYTES);
    out.extend_from_slice(&POLICY_MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out
}

/// Parses and checks a policy file's bytes; `path` only names the file in errors.
pub fn decode_policy(bytes: &[u8], path: &str) -> Result<PolicyBody, PolicyError> {
    let p = || path.to_string();
    let got = bytes.len() as u64;
    if bytes.len() < 8 {
        return Err(PolicyError::Truncated { path: p(), part: "magic", need: 8, got });
    }
    if bytes[..8] != POLICY_MAGIC {
        return Err(PolicyError::Magic {
            path: p(),
            found: String::from_utf8_lossy(&bytes[..8]).into_owned(),
            expected: String::from_utf8_lossy(&POLICY_MAGIC).into_owned(),
        });
    }
    if bytes.len() < HEADER_BYTES {
        return Err(PolicyError::Truncated { path: p(), part: "header", need: HEADER_BYTES as u64, got });
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if !(POLICY_OLDEST_READABLE_VERSION..=POLICY_FORMAT_VERSION).contains(&version) {
        return Err(PolicyError::Version {
            path: p(),
            found: version,
            oldest: POLICY_OLDEST_READABLE_VERSION,
            supported: POLICY_FORMAT_VERSION,
        });
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[12..20]);
    let body_len = u64::from_le_bytes(len8);
    if body_len > MAX_BODY_BYTES {
        return Err(PolicyError::Malformed { path: p(), reason: format!("body length {body_len} is implausible") });
    }
    let need = HEADER_BYTES as u64 + body_len + CHECKSUM_BYTES as u64;
    if got < need {
        return Err(PolicyError::Truncated { path: p(), part: "body and checksum", need, got });
    }
    if got > need {
        return Err(PolicyError::Trailing { path: p(), trailing: got - need });
    }
    let body_end = HEADER_BYTES + body_len as usize;
    let payload = &bytes[HEADER_BYTES..body_end];
    let c = &bytes[body_end..];
    let stored = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    let computed = crc32fast::hash(payload);
    if stored != computed {
        return Err(PolicyError::Checksum { path: p(), stored, computed });
    }
    let malformed = |e: postcard::Error| PolicyError::Malformed { path: p(), reason: e.to_string() };
    let body: PolicyBody = if version == 1 {
        postcard::from_bytes::<PolicyBodyV1>(payload).map_err(malformed)?.into()
    } else if version == 2 {
        postcard::from_bytes::<PolicyBodyV2>(payload).map_err(malformed)?.into()
    } else if version == 3 {
        postcard::from_bytes::<PolicyBodyV3>(payload).map_err(malformed)?.into()
    } else {
        postcard::from_bytes(payload).map_err(malformed)?
    };
    if let Some(image) = body.training_image {
        let sides = slamnav_slam::camera::IMAGE_SIDE_PX;
        for (field, side) in [("training_image.width", image.width), ("training_image.height", image.height)] {
            if !sides.contains(&side) {
                return Err(PolicyError::Invalid {
                    path: p(),
                    field: field.into(),
                    reason: format!("{side} px: each side must be {}–{} px", sides.start(), sides.end()),
                });
            }
        }
    }
    if !(1..=MAX_ACTION_REPEAT).contains(&body.action.action_repeat) {
        return Err(PolicyError::Invalid {
            path: p(),
            field: "action.action_repeat".into(),
            reason: format!("must be 1–{MAX_ACTION_REPEAT}, got {}", body.action.action_repeat),
        });
    }
    // A checksum proves the file is what was written, not that what was written is sane: limits
    // that are not positive finite numbers would make every command invalid (NaN) or unbounded.
    let a = &body.action;
    for (field, value) in [
        ("action.max_linear_mps", a.max_linear_mps),
        ("action.max_angular_radps", a.max_angular_radps),
        ("action.control_period_s", a.control_period_s),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(PolicyError::Invalid {
                path: p(),
                field: field.into(),
                reason: format!("must be a positive finite number, got {value}"),
            });
        }
    }
    for (field, value) in [
        ("action.max_linear_accel_mps2", a.max_linear_accel_mps2),
        ("action.max_angular_accel_radps2", a.max_angular_accel_radps2),
    ] {
        // Infinity is a valid "no ramp"; NaN, zero and negative rates are not.
        if value.is_nan() || value <= 0.0 {
            return Err(PolicyError::Invalid {
                path: p(),
                field: field.into(),
                reason: format!("must be a positive number (inf: no ramp), got {value}"),
            });
        }
    }
    // The encoder scales the last command by the observation's speed limits and the actor's
    // actions are scaled by the action's: a file in which they differ would feed the policy its
    // own commands at another scale than it produced them.
    let o = &body.observation;
    for (field, observed, acted) in [
        ("observation.max_linear_mps", o.max_linear_mps, a.max_linear_mps),
        ("observation.max_angular_radps", o.max_angular_radps, a.max_angular_radps),
    ] {
        if observed != acted {
            return Err(PolicyError::Invalid {
                path: p(),
                field: field.into(),
                reason: format!("is {observed}, but the action's limit is {acted}: they must be the same"),
            });
        }
    }
    Ok(body)
}

/// Reads a `.policy` file.
pub fn read_policy(path: &Path) -> Result<PolicyBody, crate::Error> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
    Ok(decode_policy(&bytes, &path.display().to_string())?)
}

/// Writes a `.policy` file (via a temporary file, so a crash never leaves half a policy).
pub fn write_policy(path: &Path, body: &PolicyBody) -> Result<(), crate::Error> {
    let bytes = encode_policy(body)?;
    let tmp = path.with_extension("policy.tmp");
    std::fs::write(&tmp, bytes).map_err(|e| crate::Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| crate::Error::io(path, e))
}

/// Refuses a policy trained for another encoder, naming the first field that differs.
pub fn check_spec(body: &PolicyBody, runtime: &ObservationSpec, path: &str) -> Result<(), PolicyError> {
    let (ph, rh) = (body.observation_hash, runtime.hash());
    let own = body.observation.hash();
    if own != ph {
        return Err(PolicyError::Invalid {
            path: path.into(),
            field: "observation_hash".into(),
            reason: format!("stored {ph:016x} but the stored spec hashes to {own:016x}"),
        });
    }
    if ph == rh {
        return Ok(());
    }
    let fields = |s: &ObservationSpec| serde_json::to_value(s).ok().and_then(|v| v.as_object().cloned());
    let (a, b) = (fields(&body.observation).unwrap_or_default(), fields(runtime).unwrap_or_default());
    let (field, policy, runtime_v) = a
        .iter()
        .find(|(k, v)| b.get(*k) != Some(*v))
        .map(|(k, v)| (k.clone(), v.to_string(), b.get(k).map_or("absent".into(), |x| x.to_string())))
        .unwrap_or_else(|| ("version".into(), format!("{ph:016x}"), format!("{rh:016x}")));
    Err(PolicyError::SpecMismatch {
        path: path.into(),
        field,
        policy,
        runtime: runtime_v,
        policy_hash: ph,
        runtime_hash: rh,
    })
}

/// Loads a policy for this runtime: reads, checks the encoder spec, builds the actor.
pub fn load_actor(path: &Path, runtime_spec: &ObservationSpec) -> Result<(PolicyBody, FrozenActor), crate::Error> {
    let body = read_policy(path)?;
    let name = path.display().to_string();
    check_spec(&body, runtime_spec, &name)?;
    let actor = FrozenActor::new(&body, &name)?;
    Ok((body, actor))
}

/// A policy of the given shape with deterministic pseudo-random weights, for benchmarks and
/// tests of code that loads policies (not for driving).
pub fn synthetic_policy(spec: ObservationSpec, hidden: &[usize], seed: u64) -> PolicyBody {
    let values = |n: usize, seed: u64, scale: f32| -> Vec<f32> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
            })
            .collect()
    };
    let mut sizes = vec![spec.dims()];
    sizes.extend_from_slice(hidden);
    sizes.push(2);
    let last = sizes.len() - 2;
    let layers = sizes
        .windows(2)
        .enumerate()
        .map(|(i, w)| Layer {
            inputs: w[0] as u32,
            outputs: w[1] as u32,
            activation: if i == last { Activation::Tanh } else { Activation::Relu },
            weight: values(w[0] * w[1], seed + i as u64, 1.0 / (w[0] as f32).sqrt()),
            bias: values(w[1], seed + 100 + i as u64, 0.1),
        })
        .collect();
    PolicyBody {
        observation: spec,
        observation_hash: spec.hash(),
        action: ActionSpec {
            max_linear_mps: spec.max_linear_mps,
            max_angular_radps: spec.max_angular_radps,
            control_period_s: 0.1,
            action_repeat: 1,
            // Trained nowhere: no ramp of its own, so the robot's limits are the ramp.
            max_linear_accel_mps2: f64::INFINITY,
            max_angular_accel_radps2: f64::INFINITY,
        },
        layers,
        provenance: Provenance {
            method: "synthetic".into(),
            training_steps: 0,
            training_wall_s: 0.0,
            config_hash: 0,
            source: "synthetic".into(),
            exporter_version: env!("CARGO_PKG_VERSION").into(),
        },
        training_image: None,
    }
}

#[cfg(test)]
mod tests;
