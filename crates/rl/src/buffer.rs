//! The replay buffer: preallocated struct-of-arrays storage (f32), a ring
//! that overwrites the oldest transition, sampled uniformly with a
//! caller-provided seeded generator.
//!
//! It accepts transitions from any policy (SAC's own, or ES candidates).
//! Actions are stored **at environment scale** (as passed to `env.step`);
//! SAC maps them to `[-1, 1]` when it samples a batch.
//! `terminated` is the MDP's terminal flag only: a time-limit truncation is
//! not a terminal (bootstrap through truncation, never through termination).

use rand::Rng as _;
use rpsa_core::Rng;

use crate::RlError;
use crate::checks::{length, within_f32};
use crate::codec::{Reader, Writer};

const MAGIC: &[u8; 8] = b"RPSARB01";

/// A ring buffer of `(s, a, r, s', terminated)` transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    /// Next slot to write.
    pos: usize,
    len: usize,
    /// Transitions ever pushed.
    total: u64,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
    /// The newest transitions that sampling leaves out (see
    /// [`ReplayBuffer::hide_newest`]); not part of the buffer's state.
    hidden: usize,
}

/// A sampled batch, row-major, reused between samples.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub size: usize,
    /// `[size, obs_dim]`
    pub obs: Vec<f32>,
    /// `[size, act_dim]`, environment scale.
    pub actions: Vec<f32>,
    /// `[size]`
    pub rewards: Vec<f32>,
    /// `[size, obs_dim]`
    pub next_obs: Vec<f32>,
    /// `[size]`, 1.0 where the transition ended in a terminal state.
    pub terminated: Vec<f32>,
}

fn check(what: &'static str, v: &[f64], dim: usize) -> Result<(), RlError> {
    length(what, v.len(), dim)?;
    within_f32(what, v)
}

impl ReplayBuffer {
    /// Allocates storage for `capacity` transitions up front.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Result<Self, RlError> {
        if capacity == 0 {
            return Err(RlError::Config {
                learner: "replay buffer",
                field: "buffer_size",
                value: "0".into(),
                allowed: ">= 1",
            });
        }
        if obs_dim == 0 || act_dim == 0 {
            return Err(RlError::Dim {
                what: "replay buffer obs_dim/act_dim",
                expected: 1,
                got: 0,
            });
        }
        let bytes = rpsa_core::memory::product(&[capacity, obs_dim, 8])
            .saturating_add(rpsa_core::memory::product(&[capacity, act_dim, 4]))
            .saturating_add(rpsa_core::memory::product(&[capacity, 8]));
        rpsa_core::memory::check("replay buffer capacity", capacity, bytes)?;
        Ok(Self {
            capacity,
            obs_dim,
            act_dim,
            pos: 0,
            len: 0,
            total: 0,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            terminated: vec![0.0; capacity],
            hidden: 0,
        })
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// Transitions held (at most `capacity`).
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Transitions ever pushed.
    pub fn total_pushed(&self) -> u64 {
        self.total
    }

    /// Leaves the newest `n` transitions out of every sample until it is
    /// called again (0: sample all). The hybrid trainer pushes a whole
    /// generation of ES episodes at once and then takes the gradient steps
    /// owed to each of their environment steps in order; a gradient step
    /// owed to step j samples only the transitions of steps up to j, as if
    /// it had been taken right after step j (SB3's order), so that nothing
    /// it computes depends on a later step. `n` is clamped to the length.
    pub fn hide_newest(&mut self, n: usize) {
        self.hidden = n.min(self.len);
    }

    /// Transitions a sample draws from: [`Self::len`] less the hidden ones.
    pub fn visible_len(&self) -> usize {
        self.len - self.hidden
    }

    /// Stores one transition. `action` is at environment scale; `terminated`
    /// excludes truncation. Wrong lengths and non-finite values are errors and
    /// leave the buffer unchanged.
    pub fn push(
        &mut self,
        obs: &[f64],
        action: &[f64],
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
    ) -> Result<(), RlError> {
        check("replay push: obs", obs, self.obs_dim)?;
        check("replay push: action", action, self.act_dim)?;
        check("replay push: next_obs", next_obs, self.obs_dim)?;
        check("replay push: reward", &[reward], 1)?;
        let i = self.pos;
        let (o, a) = (self.obs_dim, self.act_dim);
        for (d, s) in self.obs[i * o..(i + 1) * o].iter_mut().zip(obs) {
            *d = *s as f32;
        }
        for (d, s) in self.next_obs[i * o..(i + 1) * o].iter_mut().zip(next_obs) {
            *d = *s as f32;
        }
        for (d, s) in self.actions[i * a..(i + 1) * a].iter_mut().zip(action) {
            *d = *s as f32;
        }
        self.rewards[i] = reward as f32;
        self.terminated[i] = if terminated { 1.0 } else { 0.0 };
        self.pos = (self.pos + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.total += 1;
        Ok(())
    }

    /// Samples `size` transitions uniformly with replacement into `batch`
    /// (reusing its allocations). Draws exactly `size` integers from `rng`.
    pub fn sample_into(
        &self,
        size: usize,
        rng: &mut Rng,
        batch: &mut Batch,
    ) -> Result<(), RlError> {
        let visible = self.visible_len();
        if visible == 0 || size == 0 {
            return Err(RlError::BufferTooSmall {
                len: visible,
                needed: size.max(1),
            });
        }
        // Slot of the oldest transition (the ring is in push order from there).
        let oldest = if self.len < self.capacity {
            0
        } else {
            self.pos
        };
        let (o, a) = (self.obs_dim, self.act_dim);
        batch.size = size;
        batch.obs.clear();
        batch.next_obs.clear();
        batch.actions.clear();
        batch.rewards.clear();
        batch.terminated.clear();
        for _ in 0..size {
            let i = if self.hidden == 0 {
                rng.random_range(0..self.len)
            } else {
                (oldest + rng.random_range(0..visible)) % self.capacity
            };
            batch.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            batch
                .next_obs
                .extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            batch
                .actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.rewards.push(self.rewards[i]);
            batch.terminated.push(self.terminated[i]);
        }
        Ok(())
    }

    /// Samples a fresh batch (allocates; see [`sample_into`](Self::sample_into)).
    pub fn sample(&self, size: usize, rng: &mut Rng) -> Result<Batch, RlError> {
        let mut b = Batch::default();
        self.sample_into(size, rng, &mut b)?;
        Ok(b)
    }

    /// Compact binary form: a header and the `len` stored rows, in slot order.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new(MAGIC);
        for v in [
            self.capacity,
            self.obs_dim,
            self.act_dim,
            self.pos,
            self.len,
        ] {
            w.u64(v as u64);
        }
        w.u64(self.total);
        let n = self.len;
        w.f32s(&self.obs[..n * self.obs_dim]);
        w.f32s(&self.next_obs[..n * self.obs_dim]);
        w.f32s(&self.actions[..n * self.act_dim]);
        w.f32s(&self.rewards[..n]);
        w.f32s(&self.terminated[..n]);
        w.buf
    }

    /// Inverse of [`to_bytes`](Self::to_bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, RlError> {
        let mut r = Reader::new(bytes, MAGIC, "replay buffer")?;
        let (capacity, obs_dim, act_dim, pos, len) =
            (r.usize()?, r.usize()?, r.usize()?, r.usize()?, r.usize()?);
        let total = r.u64()?;
        if capacity == 0
            || obs_dim == 0
            || act_dim == 0
            || len > capacity
            || pos >= capacity
            || capacity > 1 << 31
        {
            return Err(r.err(format!(
                "bad header: capacity {capacity}, dims {obs_dim}/{act_dim}, pos {pos}, len {len}"
            )));
        }
        let mut b = Self::new(capacity, obs_dim, act_dim)?;
        b.obs[..len * obs_dim].copy_from_slice(&r.f32s_exact(len * obs_dim, "obs")?);
        b.next_obs[..len * obs_dim].copy_from_slice(&r.f32s_exact(len * obs_dim, "next_obs")?);
        b.actions[..len * act_dim].copy_from_slice(&r.f32s_exact(len * act_dim, "actions")?);
        b.rewards[..len].copy_from_slice(&r.f32s_exact(len, "rewards")?);
        b.terminated[..len].copy_from_slice(&r.f32s_exact(len, "terminated")?);
        r.finish()?;
        b.pos = pos;
        b.len = len;
        b.total = total;
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpsa_core::derive_rng;

    #[test]
    fn hidden_newest_transitions_are_never_sampled() {
        for (capacity, pushes) in [(16, 10), (4, 10)] {
            let mut b = ReplayBuffer::new(capacity, 1, 1).unwrap();
            for t in 0..pushes {
                let x = t as f64;
                b.push(&[x], &[x], x, &[x], false).unwrap();
            }
            let mut rng = derive_rng(1, &[2]);
            b.hide_newest(2);
            assert_eq!(b.visible_len(), b.len() - 2);
            let batch = b.sample(500, &mut rng).unwrap();
            let newest_visible = (pushes - 3) as f32;
            let oldest = (pushes - b.len()) as f32;
            assert!(
                batch
                    .rewards
                    .iter()
                    .all(|&r| r <= newest_visible && r >= oldest)
            );
            assert!(batch.rewards.contains(&newest_visible), "{capacity}");
            b.hide_newest(0);
            let batch = b.sample(500, &mut rng).unwrap();
            assert!(batch.rewards.contains(&((pushes - 1) as f32)));
            b.hide_newest(usize::MAX);
            assert!(b.sample(1, &mut rng).is_err(), "everything hidden");
        }
    }

    #[test]
    fn ring_overwrites_oldest_and_roundtrips() {
        let mut b = ReplayBuffer::new(3, 2, 1).unwrap();
        for t in 0..5 {
            let x = t as f64;
            b.push(&[x, x], &[x], x, &[x + 1.0, x + 1.0], t == 4)
                .unwrap();
        }
        assert_eq!(b.len(), 3);
        assert_eq!(b.total_pushed(), 5);
        // Slots: [3, 4, 2]
        assert_eq!(b.rewards, vec![3.0, 4.0, 2.0]);
        assert_eq!(b.terminated, vec![0.0, 1.0, 0.0]);
        let c = ReplayBuffer::from_bytes(&b.to_bytes()).unwrap();
        assert_eq!(b, c);
    }

    #[test]
    fn bad_input_is_an_error_and_changes_nothing() {
        let mut b = ReplayBuffer::new(3, 2, 1).unwrap();
        assert!(b.push(&[0.0], &[0.0], 0.0, &[0.0, 0.0], false).is_err());
        let e = b
            .push(&[0.0, f64::NAN], &[0.0], 0.0, &[0.0, 0.0], false)
            .unwrap_err();
        assert!(
            e.to_string().contains("obs") && e.to_string().contains("index 1"),
            "{e}"
        );
        assert!(
            b.push(&[0.0, 0.0], &[0.0], f64::INFINITY, &[0.0, 0.0], false)
                .is_err()
        );
        assert_eq!(b.len(), 0);
        assert!(b.sample(4, &mut derive_rng(0, &[])).is_err());
    }

    #[test]
    fn sampling_is_seeded() {
        let mut b = ReplayBuffer::new(100, 1, 1).unwrap();
        for t in 0..50 {
            b.push(&[t as f64], &[0.0], t as f64, &[0.0], false)
                .unwrap();
        }
        let x = b.sample(16, &mut derive_rng(3, &[4])).unwrap();
        let y = b.sample(16, &mut derive_rng(3, &[4])).unwrap();
        assert_eq!(x.rewards, y.rewards);
        assert!(x.rewards.iter().all(|&r| (0.0..50.0).contains(&r)));
        assert_eq!(x.obs, x.rewards);
    }

    #[test]
    fn corrupt_bytes_are_errors() {
        let mut b = ReplayBuffer::new(4, 2, 1).unwrap();
        b.push(&[1.0, 2.0], &[0.5], 1.0, &[2.0, 3.0], false)
            .unwrap();
        let bytes = b.to_bytes();
        for cut in [0, 7, 8, 20, bytes.len() - 1] {
            assert!(
                ReplayBuffer::from_bytes(&bytes[..cut]).is_err(),
                "cut {cut}"
            );
        }
    }
}
