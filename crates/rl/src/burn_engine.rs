//! The burn engine of [`crate::Sac`] (cargo feature `burn`): burn's Flex CPU
//! backend with autodiff. The twin critics are one batched network, weights
//! `[2, n_in, n_out]`, one batched matmul per layer; the actor step treats
//! the critic weights as constants, so no gradient of theirs is computed
//! there. It agrees with the fused engine to rounding (tested under the
//! feature in `crates/rl/tests/sac.rs`), not in the bits.

use burn::prelude::*;
use burn::tensor::TensorData;
use burn::tensor::activation::{log_sigmoid, relu};

use crate::RlError;
use crate::engine::{CriticHalf, GradEngine, HALF_LN_2PI, LN_2, StepBatch};
use crate::params::ParamSet;

fn upload<const D: usize>(data: &[f32], shape: &[usize], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape.to_vec()), device)
}

fn download<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, RlError> {
    t.into_data()
        .try_into_vec::<f32>()
        .map_err(|e| RlError::Env(format!("burn tensor read-back: {e:?}")))
}

fn scalar<const D: usize>(t: Tensor<D>) -> Result<f32, RlError> {
    let v = download(t)?;
    v.first()
        .copied()
        .ok_or_else(|| RlError::Env("burn returned an empty scalar".into()))
}

/// The gradient of `loss` (when its value `loss_v` is finite: a non-finite
/// one is refused by the caller) with respect to `params`, tensor by tensor
/// into `out`.
fn grads_into<const D: usize>(
    loss: Tensor<1>,
    loss_v: f32,
    params: &[Tensor<D>],
    out: &mut Vec<f32>,
    net: &str,
) -> Result<(), RlError> {
    out.clear();
    if loss_v.is_finite() {
        let grads = loss.backward();
        for t in params {
            let g = t
                .grad(&grads)
                .ok_or_else(|| RlError::Env(format!("{net} gradient missing")))?;
            out.extend(download(g)?);
        }
    }
    Ok(())
}

/// Actor forward: `[batch, obs_dim] -> ([batch, act_dim] mean, [batch, act_dim] clamped log_std)`.
fn actor_forward(
    w: &[Tensor<2>],
    obs: Tensor<2>,
    n_hidden: usize,
    ls_min: f32,
    ls_max: f32,
) -> (Tensor<2>, Tensor<2>) {
    let mut x = obs;
    for l in 0..n_hidden {
        // [batch, n_in] -> [batch, n_out]
        x = relu(x.matmul(w[2 * l].clone()).add(w[2 * l + 1].clone()));
    }
    let k = 2 * n_hidden;
    let mean = x.clone().matmul(w[k].clone()).add(w[k + 1].clone());
    let log_std = x
        .matmul(w[k + 2].clone())
        .add(w[k + 3].clone())
        .clamp(ls_min, ls_max);
    (mean, log_std)
}

/// Reparameterised tanh-Gaussian sample and its log-density:
/// `u = μ + σ ε`, `a = tanh u`,
/// `log π(a|s) = Σ_j [−ε_j²/2 − log σ_j − ½ln 2π] − Σ_j log(1 − tanh² u_j)`,
/// with the correction in its stable form `log(1 − tanh² u) = 2(ln 2 − u + log σ(2u))`.
/// Shapes: `[batch, act_dim]` in, (`[batch, act_dim]`, `[batch, 1]`) out.
fn squash(mean: Tensor<2>, log_std: Tensor<2>, eps: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let u = mean.add(log_std.clone().exp().mul(eps.clone()));
    let a = u.clone().tanh();
    let gauss = eps
        .square()
        .mul_scalar(-0.5)
        .sub(log_std)
        .sub_scalar(HALF_LN_2PI);
    let corr = log_sigmoid(u.clone().mul_scalar(2.0))
        .sub(u)
        .add_scalar(LN_2)
        .mul_scalar(2.0);
    let logp = gauss.sub(corr).sum_dim(1);
    (a, logp)
}

/// Twin critic forward: `[batch, obs_dim + act_dim] -> [2, batch, 1]`.
fn critic_forward(w: &[Tensor<3>], x: Tensor<2>) -> Tensor<3> {
    let [b, n] = x.dims();
    // [batch, n] -> [2, batch, n]
    let mut h: Tensor<3> = x.unsqueeze::<3>().expand([2, b, n]);
    let layers = w.len() / 2;
    for l in 0..layers {
        // [2, batch, n_in] -> [2, batch, n_out]
        h = h.matmul(w[2 * l].clone()).add(w[2 * l + 1].clone());
        if l + 1 < layers {
            h = relu(h);
        }
    }
    h
}

/// `min(Q1, Q2)`: `[2, batch, 1] -> [batch, 1]`.
fn twin_min(q: Tensor<3>) -> Tensor<2> {
    let [_, b, _] = q.dims();
    let q1 = q.clone().narrow(0, 0, 1);
    let q2 = q.narrow(0, 1, 1);
    q1.min_pair(q2).reshape([b, 1])
}

/// What the actor half takes over from the critic half: the tracked actor
/// weights, `s`, and the actor's sample on it with its log-density.
struct Pending {
    actor_ad: Vec<Tensor<2>>,
    obs_t: Tensor<2>,
    a_pi: Tensor<2>,
    logp_pi: Tensor<2>,
}

/// The burn engine for one batch size and network shape.
pub(crate) struct Burn {
    device: Device,
    b: usize,
    o: usize,
    a: usize,
    n_hidden: usize,
    pending: Option<Pending>,
}

impl Burn {
    pub fn new(batch: usize, obs_dim: usize, act_dim: usize, n_hidden: usize) -> Self {
        Self {
            device: Device::flex(),
            b: batch,
            o: obs_dim,
            a: act_dim,
            n_hidden,
            pending: None,
        }
    }
}

impl GradEngine for Burn {
    fn critic_grads(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        target: &ParamSet,
        batch: &StepBatch<'_>,
        alpha: f32,
        (ls_min, ls_max): (f32, f32),
        g_critic: &mut Vec<f32>,
    ) -> Result<CriticHalf, RlError> {
        let (bs, o, a, nh) = (self.b, self.o, self.a, self.n_hidden);
        self.pending = None;
        let dev = self.device.clone();
        let ad = dev.clone().autodiff();

        let actor_ad: Vec<Tensor<2>> = (0..actor.len())
            .map(|k| upload::<2>(actor.tensor(k), &actor.shapes[k], &ad).require_grad())
            .collect();
        // The same buffers without autodiff tracking (no copy).
        let actor_in: Vec<Tensor<2>> = actor_ad.iter().map(|t| t.clone().inner()).collect();
        let target_in: Vec<Tensor<3>> = (0..target.len())
            .map(|k| upload::<3>(target.tensor(k), &target.shapes[k], &dev))
            .collect();

        // 1. Policy on s (tracked): ã ~ π(·|s), log π(ã|s)   [bs, a], [bs, 1]
        let obs_t: Tensor<2> = upload(batch.obs, &[bs, o], &ad);
        let (mean, log_std) = actor_forward(&actor_ad, obs_t.clone(), nh, ls_min, ls_max);
        let eps_pi: Tensor<2> = upload(&batch.noise[..bs * a], &[bs, a], &ad);
        let (a_pi, logp_pi) = squash(mean, log_std, eps_pi);
        let logp_mean = scalar(logp_pi.clone().inner().mean())?;

        // 2. Critic target, eq. (6): y = r + γ(1 − d)(min_k Q_targ,k(s', ã') − α log π(ã'|s')).
        let next_obs_t: Tensor<2> = upload(batch.next_obs, &[bs, o], &dev);
        let (mean2, log_std2) = actor_forward(&actor_in, next_obs_t.clone(), nh, ls_min, ls_max);
        let eps_next: Tensor<2> = upload(&batch.noise[bs * a..2 * bs * a], &[bs, a], &dev);
        let (a_next, logp_next) = squash(mean2, log_std2, eps_next);
        let q_next = twin_min(critic_forward(
            &target_in,
            Tensor::cat(vec![next_obs_t, a_next], 1),
        ));
        let rew: Tensor<2> = upload(batch.rewards, &[bs, 1], &dev);
        let disc_t: Tensor<2> = upload(batch.disc, &[bs, 1], &dev);
        let y = q_next.sub(logp_next.mul_scalar(alpha)).mul(disc_t).add(rew);

        // 3. Critic loss, eq. (7): ½ Σ_k mean (Q_k(s, a) − y)² = mean over both twins.
        let critic_ad: Vec<Tensor<3>> = (0..critic.len())
            .map(|k| upload::<3>(critic.tensor(k), &critic.shapes[k], &ad).require_grad())
            .collect();
        let x: Tensor<2> = upload(batch.obs_act, &[bs, o + a], &ad);
        let q = critic_forward(&critic_ad, x); // [2, bs, 1]
        let q_mean = scalar(q.clone().inner().mean())?;
        let critic_loss = q.sub(y.reshape([1, bs, 1])).square().mean();
        let loss = scalar(critic_loss.clone().inner())?;
        grads_into(critic_loss, loss, &critic_ad, g_critic, "critic")?;
        self.pending = Some(Pending {
            actor_ad,
            obs_t,
            a_pi,
            logp_pi,
        });
        Ok(CriticHalf {
            logp_mean,
            loss,
            q_mean,
        })
    }

    fn actor_grads(
        &mut self,
        _actor: &ParamSet,
        critic: &ParamSet,
        _batch: &StepBatch<'_>,
        alpha: f32,
        _log_std_bounds: (f32, f32),
        g_actor: &mut Vec<f32>,
    ) -> Result<f32, RlError> {
        let p = self.pending.take().ok_or_else(|| {
            RlError::Env("burn engine: the actor half was asked for before the critic half".into())
        })?;
        let dev = &self.device;
        // Eq. (8): mean(α log π(ã|s) − min_k Q_k(s, ã)); critics are constants.
        let critic_in: Vec<Tensor<3>> = (0..critic.len())
            .map(|k| upload::<3>(critic.tensor(k), &critic.shapes[k], dev))
            .collect();
        let q_pi = twin_min(critic_forward(
            &critic_in,
            Tensor::cat(vec![p.obs_t, p.a_pi], 1),
        ));
        let actor_loss = p.logp_pi.mul_scalar(alpha).sub(q_pi).mean();
        let loss = scalar(actor_loss.clone().inner())?;
        grads_into(actor_loss, loss, &p.actor_ad, g_actor, "actor")?;
        Ok(loss)
    }

    fn flush_subnormal(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    /// The stable log-density against the textbook formula
    /// `log N(u; μ, σ) − log(1 − tanh² u)`, in f64.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn squash_log_prob_matches_naive() {
        let dev = Device::flex();
        let mean = [0.3f32, -1.2, 2.5, 0.0];
        let log_std = [-0.5f32, 0.2, -1.0, 0.7];
        let eps = [1.1f32, -0.4, 0.05, -2.0];
        let t = |v: &[f32]| upload::<2>(v, &[2, 2], &dev);
        let (a, logp) = squash(t(&mean), t(&log_std), t(&eps));
        let (a, logp) = (download(a).unwrap(), download(logp).unwrap());
        for r in 0..2 {
            let mut want = 0.0f64;
            for j in 0..2 {
                let k = 2 * r + j;
                let (m, s, e) = (mean[k] as f64, (log_std[k] as f64).exp(), eps[k] as f64);
                let u = m + s * e;
                want +=
                    -0.5 * ((u - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
                want -= (1.0 - u.tanh().powi(2)).ln();
                approx::assert_relative_eq!(a[k] as f64, u.tanh(), epsilon = 1e-6);
            }
            approx::assert_relative_eq!(logp[r] as f64, want, epsilon = 1e-4, max_relative = 1e-5);
        }
    }

    #[test]
    fn twin_critic_halves_are_independent_networks() {
        // Q of the batched twin equals each half evaluated on its own.
        let dev = Device::flex();
        let w0: Vec<f32> = (0..2 * 3 * 4).map(|i| (i as f32 * 0.37).sin()).collect();
        let b0: Vec<f32> = (0..2 * 4).map(|i| (i as f32 * 0.11).cos()).collect();
        let w1: Vec<f32> = (0..2 * 4).map(|i| (i as f32 * 0.73).sin()).collect();
        let b1 = vec![0.5f32, -0.5];
        let x = [0.2f32, -0.7, 1.3, 0.9, 0.1, -0.4];
        let ws = vec![
            upload::<3>(&w0, &[2, 3, 4], &dev),
            upload::<3>(&b0, &[2, 1, 4], &dev),
            upload::<3>(&w1, &[2, 4, 1], &dev),
            upload::<3>(&b1, &[2, 1, 1], &dev),
        ];
        let q = download(critic_forward(&ws, upload::<2>(&x, &[2, 3], &dev))).unwrap();
        for k in 0..2 {
            for r in 0..2 {
                let h: Vec<f32> = (0..4)
                    .map(|j| {
                        (b0[k * 4 + j]
                            + (0..3)
                                .map(|i| x[r * 3 + i] * w0[k * 12 + i * 4 + j])
                                .sum::<f32>())
                        .max(0.0)
                    })
                    .collect();
                let want = b1[k] + (0..4).map(|j| h[j] * w1[k * 4 + j]).sum::<f32>();
                approx::assert_relative_eq!(q[k * 2 + r], want, epsilon = 1e-5);
            }
        }
    }
}
