//! The fused CPU engine of [`crate::Sac`]: one SAC gradient step written as
//! its forward and backward passes over preallocated buffers, with every
//! matrix product one single-threaded call of the `gemm` crate (the kernels
//! burn-flex itself calls).
//!
//! Why it exists: at batch 256 and 256-256 networks the burn engine spends
//! about half of an update outside its matmuls (fresh output tensors,
//! memmove/memset, autodiff bookkeeping; `crates/rl/README.md`). Here the
//! only work besides the GEMMs is one pass of element-wise code per layer,
//! nothing is allocated per update, and the two critics' forward and
//! backward passes are independent tasks that `rayon::join` runs on two
//! threads when the current pool has them. Each task's arithmetic does not
//! depend on where it runs, so results are bit-identical for any number of
//! threads.
//!
//! The kernels, the twin critics' passes and the conventions are
//! `crate::nn`'s, shared with TD3 (`crate::td3`). The math is in the doc of each step
//! and checked against central differences in the tests, against PyTorch
//! running Stable-Baselines3's SAC loss code on a fixed batch
//! (`crates/rl/tests/torch_reference.rs`), and, with the cargo feature
//! `burn`, against the burn engine in `crates/rl/tests/sac.rs`
//! (`fused_engine_agrees_with_burn`).
//!
//! The tanh correction is the exact `log(1 − tanh² u)`, in the stable form
//! `2(ln 2 − u + log σ(2u))`; SB3 computes `log(1 − tanh² u + 1e-6)`. The two
//! differ by about `1e-6 / (1 − tanh² u)` per action coordinate: nothing at
//! moderate `|u|`, more where the squashed action saturates.

// The kernels take shapes and strides as plain arguments, and the element-wise
// loops walk several arrays by one index: both read better so than bundled.
#![allow(clippy::too_many_arguments, clippy::needless_range_loop)]

use crate::RlError;
use crate::engine::{CriticHalf, GradEngine, HALF_LN_2PI, LN_2, StepBatch};
use crate::nn::{
    Dims, StepBuffers, actor_backward, actor_head, both, concat, critic_regression, par,
    trunk_forward,
};
use crate::params::ParamSet;

/// `log σ(x) = min(x, 0) − ln(1 + e^{−|x|})`.
fn log_sigmoid(x: f32) -> f32 {
    x.min(0.0) - (-x.abs()).exp().ln_1p()
}

/// One actor pass: trunk activations, heads, the squashed sample.
#[derive(Debug, Clone)]
struct ActorPass {
    h: Vec<Vec<f32>>,
    mean: Vec<f32>,
    ls_raw: Vec<f32>,
    /// `exp(clamp(ls_raw))`
    std: Vec<f32>,
    /// `tanh(mean + std·ε)`
    act: Vec<f32>,
    logp: Vec<f32>,
}

impl ActorPass {
    fn new(d: &Dims) -> Self {
        Self {
            h: d.hidden_buffers(),
            mean: vec![0.0; d.b * d.a],
            ls_raw: vec![0.0; d.b * d.a],
            std: vec![0.0; d.b * d.a],
            act: vec![0.0; d.b * d.a],
            logp: vec![0.0; d.b],
        }
    }

    /// Forward on `obs` `[b, o]` with noise `eps` `[b, a]`:
    /// `u = μ + σε`, `a = tanh u`,
    /// `log π = Σ_j [−ε²/2 − log σ − ½ ln 2π] − Σ_j 2(ln 2 − u + log σ(2u))`.
    fn forward(
        &mut self,
        d: &Dims,
        p: &ParamSet,
        obs: &[f32],
        eps: &[f32],
        ls_min: f32,
        ls_max: f32,
    ) {
        trunk_forward(d, p, obs, &mut self.h);
        actor_head(d, p, &self.h, 0, &mut self.mean);
        actor_head(d, p, &self.h, 1, &mut self.ls_raw);
        for r in 0..d.b {
            let mut lp = 0.0f32;
            for j in r * d.a..(r + 1) * d.a {
                let ls = self.ls_raw[j].clamp(ls_min, ls_max);
                let s = ls.exp();
                let e = eps[j];
                let u = self.mean[j] + s * e;
                self.std[j] = s;
                self.act[j] = u.tanh();
                let gauss = -0.5 * e * e - ls - HALF_LN_2PI;
                let corr = 2.0 * (LN_2 - u + log_sigmoid(2.0 * u));
                lp += gauss - corr;
            }
            self.logp[r] = lp;
        }
    }
}

/// Preallocated state of the fused engine for one batch size and network shape.
#[derive(Debug, Clone)]
pub(crate) struct Fused {
    s: StepBuffers,
    pi: ActorPass,
    next: ActorPass,
    /// `∂L/∂` the log-std head's output, `[b, a]`.
    d_ls: Vec<f32>,
}

impl Fused {
    pub fn new(batch: usize, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> Self {
        let s = StepBuffers::new(batch, obs_dim, act_dim, hidden);
        Self {
            pi: ActorPass::new(&s.d),
            next: ActorPass::new(&s.d),
            d_ls: vec![0.0; batch * act_dim],
            s,
        }
    }

    /// The critic half of an update (eqs. 6-7): the actor's sample on `s`
    /// (kept for [`actor_half`](Self::actor_half)), the target
    /// `y = r + disc·(min_k Q̄_k(s', ã') − α log π(ã'|s'))`, the critic loss
    /// `½ Σ_k mean_b (Q_k(s, a) − y)²` and its gradient, written to `g_critic`
    /// in the critic [`ParamSet`]'s layout. `obs_act` holds `[s, a]` with `a`
    /// in `[-1, 1]`; `noise` is `ε` for `s`, then `ε'` for `s'`.
    pub fn critic_half(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        target: &ParamSet,
        obs: &[f32],
        next_obs: &[f32],
        obs_act: &[f32],
        rewards: &[f32],
        disc: &[f32],
        noise: &[f32],
        alpha: f32,
        (ls_min, ls_max): (f32, f32),
        g_critic: &mut [f32],
    ) -> CriticHalf {
        let d = &self.s.d;
        let (b, a) = (d.b, d.a);
        // The actor on s (kept for the actor half) and on s' (for the target).
        let (pi, next) = (&mut self.pi, &mut self.next);
        par(
            || pi.forward(d, actor, obs, &noise[..b * a], ls_min, ls_max),
            || next.forward(d, actor, next_obs, &noise[b * a..2 * b * a], ls_min, ls_max),
        );
        let logp_mean = self.pi.logp.iter().sum::<f32>() / b as f32;

        // Target (no gradient).
        let s = &mut self.s;
        s.min_q_next(target, next_obs, &self.next.act);
        for r in 0..b {
            s.y[r] = rewards[r] + disc[r] * (s.y[r] - alpha * self.next.logp[r]);
        }

        // Critic loss: mean over both critics and the batch; dQ = (Q − y)/b.
        let scale = (1.0, b as f32);
        let (sq, qs) =
            critic_regression(&mut s.twins, &s.d, critic, obs_act, &s.y, scale, g_critic);
        CriticHalf {
            logp_mean,
            loss: sq / (2 * b) as f32,
            q_mean: qs / (2 * b) as f32,
        }
    }

    /// The actor half (eq. 8) against `critic` (already stepped):
    /// loss `mean_b(α log π(ã|s) − min_k Q_k(s, ã))` on the sample of
    /// [`critic_half`](Self::critic_half), its gradient into `g_actor` (the
    /// flat vector's layout). The critics are constants: only `∂Q/∂a` is formed.
    ///
    /// Backward, per element (`ã = tanh u`, `u = μ + σε`, `σ = exp(clamp(ℓ))`):
    /// `∂L/∂u = ∂L/∂ã·(1 − ã²) + (α/b)·2ã` (the correction's derivative is
    /// `2 tanh u`; the Gaussian term has none in `u` with `ε` fixed),
    /// `∂L/∂μ = ∂L/∂u`, `∂L/∂ℓ = (∂L/∂u·σε − α/b)·[ℓ_min ≤ ℓ ≤ ℓ_max]`.
    pub fn actor_half(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        obs: &[f32],
        noise: &[f32],
        alpha: f32,
        (ls_min, ls_max): (f32, f32),
        g_actor: &mut [f32],
    ) -> f32 {
        let s = &mut self.s;
        let d = &s.d;
        let (b, o, a) = (d.b, d.o, d.a);
        concat(&mut s.x_pi, obs, &self.pi.act, o, a);
        let x_pi = &s.x_pi;
        both(&mut s.twins, |t, tw| tw.forward(d, critic, t, x_pi));
        // The min picks one critic per row; ∂L/∂Q = −1/b there (ties: the first).
        let mut loss = 0.0f32;
        for r in 0..b {
            let (q0, q1) = (s.twins[0].q[r], s.twins[1].q[r]);
            let first = q0 <= q1;
            loss += alpha * self.pi.logp[r] - q0.min(q1);
            let g = -1.0 / b as f32;
            s.twins[0].g0[r] = if first { g } else { 0.0 };
            s.twins[1].g0[r] = if first { 0.0 } else { g };
        }
        both(&mut s.twins, |t, tw| tw.backward(d, critic, t, x_pi, false));

        let dlogp = alpha / b as f32;
        let eps = &noise[..b * a];
        for j in 0..b * a {
            let at = self.pi.act[j];
            let da = s.twins[0].d_act[j] + s.twins[1].d_act[j];
            let du = da * (1.0 - at * at) + dlogp * 2.0 * at;
            s.d_mean[j] = du;
            let inside = self.pi.ls_raw[j] >= ls_min && self.pi.ls_raw[j] <= ls_max;
            self.d_ls[j] = if inside {
                du * self.pi.std[j] * eps[j] - dlogp
            } else {
                0.0
            };
        }

        // Heads, then the trunk.
        let dys: [&[f32]; 2] = [&s.d_mean, &self.d_ls];
        actor_backward(
            d, actor, obs, &self.pi.h, &dys, &mut s.g0, &mut s.g1, g_actor,
        );
        loss / b as f32
    }
}

impl GradEngine for Fused {
    fn critic_grads(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        target: &ParamSet,
        batch: &StepBatch<'_>,
        alpha: f32,
        log_std_bounds: (f32, f32),
        g_critic: &mut Vec<f32>,
    ) -> Result<CriticHalf, RlError> {
        g_critic.resize(critic.numel(), 0.0);
        Ok(self.critic_half(
            actor,
            critic,
            target,
            batch.obs,
            batch.next_obs,
            batch.obs_act,
            batch.rewards,
            batch.disc,
            batch.noise,
            alpha,
            log_std_bounds,
            g_critic,
        ))
    }

    fn actor_grads(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        batch: &StepBatch<'_>,
        alpha: f32,
        log_std_bounds: (f32, f32),
        g_actor: &mut Vec<f32>,
    ) -> Result<f32, RlError> {
        g_actor.resize(actor.numel(), 0.0);
        Ok(self.actor_half(
            actor,
            critic,
            batch.obs,
            batch.noise,
            alpha,
            log_std_bounds,
            g_actor,
        ))
    }

    fn flush_subnormal(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{check_central_differences, vals};

    fn net(sizes: &[usize], twin: bool, seed: u64) -> ParamSet {
        let mut rng = rpsa_core::derive_rng(seed, &[7]);
        let mut p = ParamSet::new();
        let c = if twin { 2 } else { 1 };
        for (l, w) in sizes.windows(2).enumerate() {
            let sh_w = if twin {
                vec![2, w[0], w[1]]
            } else {
                vec![w[0], w[1]]
            };
            let sh_b = if twin { vec![2, 1, w[1]] } else { vec![w[1]] };
            p.push(
                format!("{l}.w"),
                sh_w,
                ParamSet::uniform(&mut rng, c * w[0] * w[1], w[0]),
            );
            p.push(
                format!("{l}.b"),
                sh_b,
                ParamSet::uniform(&mut rng, c * w[1], w[0]),
            );
        }
        p
    }

    fn actor_net(o: usize, hidden: &[usize], a: usize, seed: u64) -> ParamSet {
        let mut sizes = vec![o];
        sizes.extend(hidden);
        let mut p = net(&sizes, false, seed);
        let head = net(&[*hidden.last().unwrap(), a], false, seed + 1);
        let ls = net(&[*hidden.last().unwrap(), a], false, seed + 2);
        for h in [head, ls] {
            for k in 0..h.len() {
                p.push(
                    h.names[k].clone(),
                    h.shapes[k].clone(),
                    h.tensor(k).to_vec(),
                );
            }
        }
        p
    }

    struct Case {
        hidden: Vec<usize>,
        actor: ParamSet,
        critic: ParamSet,
        target: ParamSet,
        obs: Vec<f32>,
        next: Vec<f32>,
        obs_act: Vec<f32>,
        rew: Vec<f32>,
        disc: Vec<f32>,
        noise: Vec<f32>,
    }

    const B: usize = 5;
    const O: usize = 3;
    const A: usize = 2;
    /// The widths of the default case; `other_depths_too` covers 1 and 3 layers.
    const H: [usize; 2] = [6, 4];
    const ALPHA: f32 = 0.3;
    // A clamp the raw log-std crosses at some entries, so the mask is tested.
    const LS: (f32, f32) = (-0.28, 0.292);

    fn case() -> Case {
        case_with(&H)
    }

    fn case_with(hidden: &[usize]) -> Case {
        let mut cs = vec![O + A];
        cs.extend(hidden);
        cs.push(1);
        Case {
            hidden: hidden.to_vec(),
            actor: actor_net(O, hidden, A, 1),
            critic: net(&cs, true, 2),
            target: net(&cs, true, 3),
            obs: vals(B * O, 0.71),
            next: vals(B * O, 1.37),
            obs_act: vals(B * (O + A), 0.53),
            rew: vals(B, 2.1),
            disc: (0..B).map(|r| if r == 2 { 0.0 } else { 0.99 }).collect(),
            noise: vals(2 * B * A, 0.91),
        }
    }

    fn critic_loss(c: &Case, critic: &ParamSet) -> (f32, Vec<f32>) {
        let mut f = Fused::new(B, O, A, &c.hidden);
        let mut g = vec![0.0; critic.numel()];
        let out = f.critic_half(
            &c.actor, critic, &c.target, &c.obs, &c.next, &c.obs_act, &c.rew, &c.disc, &c.noise,
            ALPHA, LS, &mut g,
        );
        (out.loss, g)
    }

    fn actor_loss(c: &Case, actor: &ParamSet) -> (f32, Vec<f32>) {
        let mut f = Fused::new(B, O, A, &c.hidden);
        let mut gc = vec![0.0; c.critic.numel()];
        f.critic_half(
            actor, &c.critic, &c.target, &c.obs, &c.next, &c.obs_act, &c.rew, &c.disc, &c.noise,
            ALPHA, LS, &mut gc,
        );
        let mut g = vec![0.0; actor.numel()];
        let l = f.actor_half(actor, &c.critic, &c.obs, &c.noise, ALPHA, LS, &mut g);
        (l, g)
    }

    /// [`check_central_differences`] of a loss of the whole [`ParamSet`].
    fn check(p: &ParamSet, grad: &[f32], loss: impl Fn(&ParamSet) -> f32) {
        check_central_differences(p, grad, |x| {
            let mut q = p.clone();
            q.data.copy_from_slice(x);
            loss(&q)
        });
    }

    #[test]
    fn critic_gradient_matches_central_differences() {
        let c = case();
        let (_, g) = critic_loss(&c, &c.critic);
        check(&c.critic, &g, |p| critic_loss(&c, p).0);
    }

    #[test]
    fn actor_gradient_matches_central_differences() {
        let c = case();
        let (_, g) = actor_loss(&c, &c.actor);
        // Some raw log-stds must sit outside the clamp for the mask to be tested.
        let mut f = Fused::new(B, O, A, &H);
        let mut gc = vec![0.0; c.critic.numel()];
        f.critic_half(
            &c.actor, &c.critic, &c.target, &c.obs, &c.next, &c.obs_act, &c.rew, &c.disc, &c.noise,
            ALPHA, LS, &mut gc,
        );
        let outside =
            f.pi.ls_raw
                .iter()
                .filter(|&&x| x < LS.0 || x > LS.1)
                .count();
        assert!(
            outside > 0 && outside < B * A,
            "{outside} of {} clamped: {:?}",
            B * A,
            f.pi.ls_raw
        );
        check(&c.actor, &g, |p| actor_loss(&c, p).0);
    }

    #[test]
    fn other_depths_too() {
        for hidden in [vec![7], vec![5, 6, 4]] {
            let c = case_with(&hidden);
            let (_, g) = critic_loss(&c, &c.critic);
            check(&c.critic, &g, |p| critic_loss(&c, p).0);
            let (_, g) = actor_loss(&c, &c.actor);
            check(&c.actor, &g, |p| actor_loss(&c, p).0);
        }
    }

    #[test]
    fn twin_threads_give_the_same_bits() {
        let c = case();
        let run = || actor_loss(&c, &c.actor);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(run);
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(run);
        assert_eq!(one.0.to_bits(), two.0.to_bits());
        assert!(
            one.1
                .iter()
                .zip(&two.1)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }
}
