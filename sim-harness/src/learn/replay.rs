//! A fixed-capacity ring buffer of transitions, stored as flat f32 arrays so that sampling a
//! batch is a few copies and a checkpoint is one raw write.

use crate::SimError;
use slamnav_util::rng::SplitMix64;
use std::io::{Read, Write};
use std::path::Path;

const FILE_MAGIC: &[u8; 8] = b"SNREPLY1";

/// A sampled batch, row-major.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub size: usize,
    pub observations: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_observations: Vec<f32>,
    /// 1 where the episode terminated (no bootstrap), 0 otherwise (also on truncation).
    pub terminals: Vec<f32>,
}

pub struct ReplayBuffer {
    obs_dims: usize,
    act_dims: usize,
    capacity: usize,
    len: usize,
    next: usize,
    observations: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_observations: Vec<f32>,
    terminals: Vec<f32>,
}

impl ReplayBuffer {
    pub fn new(obs_dims: usize, act_dims: usize, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            obs_dims,
            act_dims,
            capacity,
            len: 0,
            next: 0,
            observations: vec![0.0; capacity * obs_dims],
            actions: vec![0.0; capacity * act_dims],
            rewards: vec![0.0; capacity],
            next_observations: vec![0.0; capacity * obs_dims],
            terminals: vec![0.0; capacity],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// The stored observations, row-major (in ring order, not time order).
    pub fn observations(&self) -> &[f32] {
        &self.observations[..self.len * self.obs_dims]
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn push(&mut self, obs: &[f32], action: &[f32], reward: f32, next_obs: &[f32], terminal: bool) {
        let (i, o, a) = (self.next, self.obs_dims, self.act_dims);
        self.observations[i * o..(i + 1) * o].copy_from_slice(obs);
        self.actions[i * a..(i + 1) * a].copy_from_slice(action);
        self.rewards[i] = reward;
        self.next_observations[i * o..(i + 1) * o].copy_from_slice(next_obs);
        self.terminals[i] = if terminal { 1.0 } else { 0.0 };
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Uniform sample with replacement into `batch` (its buffers are reused).
    pub fn sample(&self, size: usize, rng: &mut SplitMix64, batch: &mut Batch) {
        let (o, a) = (self.obs_dims, self.act_dims);
        batch.size = size;
        batch.observations.resize(size * o, 0.0);
        batch.next_observations.resize(size * o, 0.0);
        batch.actions.resize(size * a, 0.0);
        batch.rewards.resize(size, 0.0);
        batch.terminals.resize(size, 0.0);
        for k in 0..size {
            let i = rng.below(self.len.max(1) as u64) as usize;
            batch.observations[k * o..(k + 1) * o].copy_from_slice(&self.observations[i * o..(i + 1) * o]);
            batch.next_observations[k * o..(k + 1) * o].copy_from_slice(&self.next_observations[i * o..(i + 1) * o]);
            batch.actions[k * a..(k + 1) * a].copy_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.rewards[k] = self.rewards[i];
            batch.terminals[k] = self.terminals[i];
        }
    }

    /// Writes the filled part (little-endian f32) so that a resumed run keeps its experience.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let io = |source| SimError::Io { path: path.display().to_string(), source };
        let tmp = path.with_extension("tmp");
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(io)?);
        let header = [self.obs_dims, self.act_dims, self.capacity, self.len, self.next].map(|v| v as u64);
        f.write_all(FILE_MAGIC).map_err(io)?;
        for h in header {
            f.write_all(&h.to_le_bytes()).map_err(io)?;
        }
        let n = self.len;
        for (data, width) in [
            (&self.observations, self.obs_dims),
            (&self.actions, self.act_dims),
            (&self.rewards, 1),
            (&self.next_observations, self.obs_dims),
            (&self.terminals, 1),
        ] {
            for v in &data[..n * width] {
                f.write_all(&v.to_le_bytes()).map_err(io)?;
            }
        }
        f.flush().map_err(io)?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(io)
    }

    pub fn load(path: &Path, obs_dims: usize, act_dims: usize, capacity: usize) -> Result<Self, SimError> {
        let io = |source| SimError::Io { path: path.display().to_string(), source };
        let bad = |what: String| SimError::Invalid(format!("{}: {what}", path.display()));
        let mut f = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
        let mut magic = [0u8; 8];
        f.read_exact(&mut magic).map_err(io)?;
        if &magic != FILE_MAGIC {
            return Err(bad("not a replay buffer file".into()));
        }
        let mut header = [0u64; 5];
        for h in &mut header {
            let mut b = [0u8; 8];
            f.read_exact(&mut b).map_err(io)?;
            *h = u64::from_le_bytes(b);
        }
        let [o, a, _cap, len, next] = header.map(|v| v as usize);
        if o != obs_dims || a != act_dims {
            return Err(bad(format!(
                "holds {o}-dim observations and {a}-dim actions, the run needs {obs_dims} and {act_dims}"
            )));
        }
        let mut buf = Self::new(obs_dims, act_dims, capacity);
        // A smaller capacity keeps the newest part that fits.
        let keep = len.min(buf.capacity);
        let mut read_block = |width: usize| -> Result<Vec<f32>, SimError> {
            let mut bytes = vec![0u8; len * width * 4];
            f.read_exact(&mut bytes).map_err(io)?;
            Ok(bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        };
        let blocks = [read_block(o)?, read_block(a)?, read_block(1)?, read_block(o)?, read_block(1)?];
        // Order stored rows oldest → newest, then keep the newest `keep`.
        let order: Vec<usize> =
            if len < _cap { (0..len).collect() } else { (0..len).map(|k| (next + k) % len).collect() };
        for &i in &order[len - keep..] {
            buf.push(
                &blocks[0][i * o..(i + 1) * o],
                &blocks[1][i * a..(i + 1) * a],
                blocks[2][i],
                &blocks[3][i * o..(i + 1) * o],
                blocks[4][i] > 0.5,
            );
        }
        Ok(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_overwrites_oldest_and_round_trips_through_a_file() {
        let mut b = ReplayBuffer::new(2, 1, 3);
        for k in 0..5 {
            let v = k as f32;
            b.push(&[v, v], &[v], v, &[v + 1.0, v + 1.0], k == 4);
        }
        assert_eq!(b.len(), 3);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("replay.bin");
        b.save(&path).unwrap();
        let c = ReplayBuffer::load(&path, 2, 1, 3).unwrap();
        let mut rewards: Vec<f32> = c.rewards.clone();
        rewards.sort_by(f32::total_cmp);
        assert_eq!(rewards, vec![2.0, 3.0, 4.0], "the three newest survive");
        let mut rng = SplitMix64::new(1);
        let mut batch = Batch::default();
        c.sample(16, &mut rng, &mut batch);
        for k in 0..16 {
            let r = batch.rewards[k];
            assert_eq!(batch.observations[2 * k], r);
            assert_eq!(batch.next_observations[2 * k], r + 1.0);
            assert_eq!(batch.terminals[k], if r == 4.0 { 1.0 } else { 0.0 });
        }
        // Smaller capacity keeps the newest.
        let d = ReplayBuffer::load(&path, 2, 1, 2).unwrap();
        let mut r: Vec<f32> = d.rewards.clone();
        r.sort_by(f32::total_cmp);
        assert_eq!(r, vec![3.0, 4.0]);
        assert!(ReplayBuffer::load(&path, 3, 1, 3).is_err());
    }
}
