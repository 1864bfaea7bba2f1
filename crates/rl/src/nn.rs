//! The network kernels every learner shares: dense forward and backward
//! passes over preallocated buffers (every matrix product one
//! single-threaded call of the `gemm` crate), the twin critics' buffers and
//! passes, an actor's output heads and backward pass, the buffers of a
//! gradient step, and the side-by-side runner of independent halves. Adam and the
//! Polyak average are in `params.rs`; the ISA dispatch of the batch-1 policy
//! is in `policy.rs`.
//!
//! Conventions: row-major; a layer is `y = x·W + b` with `W` `[n_in, n_out]`;
//! `relu'(z) = [h > 0]` read from the stored activation `h = relu(z)`
//! (PyTorch's rule, gradient 0 at 0). Each kernel's arithmetic does not
//! depend on the thread it runs on, so results are bit-identical for any
//! number of threads.

// The kernels take shapes and strides as plain arguments, and the element-wise
// loops walk several arrays by one index: both read better so than bundled.
#![allow(clippy::too_many_arguments, clippy::needless_range_loop)]

use gemm::Parallelism;

use crate::params::ParamSet;

/// `dst[m, n] (+)= lhs[m, k] · rhs[k, n]`, each operand given by its row and
/// column strides, so transposes are free. `acc`: add to `dst`'s contents.
pub(crate) fn sgemm(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    acc: bool,
    lhs: &[f32],
    (lhs_rs, lhs_cs): (usize, usize),
    rhs: &[f32],
    (rhs_rs, rhs_cs): (usize, usize),
) {
    if m == 0 || n == 0 {
        return;
    }
    // Bounds of the last element each operand is read or written at.
    assert!(dst.len() >= m * n, "gemm dst too small");
    if k > 0 {
        assert!(
            lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs,
            "gemm lhs too small"
        );
        assert!(
            rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs,
            "gemm rhs too small"
        );
    }
    // SAFETY: every index gemm touches is `i·rs + j·cs` with `i`, `j` below
    // the dimensions given; the asserts above bound the largest of them by the
    // slices' lengths. `dst` is exclusively borrowed, the operands shared.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            acc,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            Parallelism::None,
        );
    }
}

/// `dst[m, n] = lhs[m, k] · rhs[k, n]`, all row-major, the way the engine
/// calls `gemm` (re-exported as `bench::matmul` for the benchmarks).
pub fn matmul(m: usize, n: usize, k: usize, dst: &mut [f32], lhs: &[f32], rhs: &[f32]) {
    sgemm(m, n, k, dst, false, lhs, (k, 1), rhs, (n, 1));
}

/// `y[b, n] = x[b, k] · w[k, n] + bias[n]`, then ReLU if `relu`: the
/// product, then one pass adding the bias (a per-row fill before an
/// accumulating product cost 6 % of an update in `memcpy` calls).
pub(crate) fn linear(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    y: &mut [f32],
    b: usize,
    k: usize,
    n: usize,
    relu: bool,
) {
    let y = &mut y[..b * n];
    sgemm(b, n, k, y, false, x, (k, 1), w, (n, 1));
    let bias = &bias[..n];
    for row in y.chunks_exact_mut(n) {
        if relu {
            for (v, &c) in row.iter_mut().zip(bias) {
                *v = (*v + c).max(0.0);
            }
        } else {
            for (v, &c) in row.iter_mut().zip(bias) {
                *v += c;
            }
        }
    }
}

/// `dx[b, k] (+)= dy[b, n] · w[k, n]ᵀ`.
pub(crate) fn back_input(
    dy: &[f32],
    w: &[f32],
    dx: &mut [f32],
    b: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    sgemm(b, k, n, &mut dx[..b * k], acc, dy, (n, 1), w, (1, n));
}

/// `dw[k, n] = x[b, k]ᵀ · dy[b, n]`, `db[n] = Σ_rows dy`.
pub(crate) fn back_weights(
    x: &[f32],
    dy: &[f32],
    dw: &mut [f32],
    db: &mut [f32],
    b: usize,
    k: usize,
    n: usize,
) {
    sgemm(k, n, b, &mut dw[..k * n], false, x, (1, k), dy, (n, 1));
    db[..n].fill(0.0);
    for row in dy[..b * n].chunks_exact(n) {
        for (d, &g) in db.iter_mut().zip(row) {
            *d += g;
        }
    }
}

/// `g ← g · [h > 0]`: the ReLU's backward from its output.
pub(crate) fn relu_mask(g: &mut [f32], h: &[f32]) {
    // A select on every element, not a conditional store: this vectorises.
    for (g, &h) in g.iter_mut().zip(h) {
        *g = if h > 0.0 { *g } else { 0.0 };
    }
}

/// Widths and batch of one update (built once: nothing is allocated per update).
#[derive(Debug, Clone)]
pub(crate) struct Dims {
    pub b: usize,
    pub o: usize,
    pub a: usize,
    pub hidden: Vec<usize>,
    /// Layer widths of a critic: `[o + a, h1, …, hk, 1]`.
    pub critic: Vec<usize>,
    /// Start of each critic layer's weight in one critic's own gradient
    /// (`[W₀, b₀, W₁, b₁, …]`).
    pub critic_offs: Vec<usize>,
    /// Input widths of the actor's trunk layers: `[o, h1, …, h(k−1)]`.
    pub actor_in: Vec<usize>,
}

impl Dims {
    pub(crate) fn new(b: usize, o: usize, a: usize, hidden: &[usize]) -> Self {
        let mut critic = vec![o + a];
        critic.extend(hidden);
        critic.push(1);
        let critic_offs = critic
            .windows(2)
            .scan(0, |at, w| {
                let start = *at;
                *at += w[0] * w[1] + w[1];
                Some(start)
            })
            .collect();
        let mut actor_in = vec![o];
        actor_in.extend(&hidden[..hidden.len() - 1]);
        Self {
            b,
            o,
            a,
            hidden: hidden.to_vec(),
            critic,
            critic_offs,
            actor_in,
        }
    }

    /// Zeroed `[b, h_l]` buffers, one per hidden layer: the activations of
    /// an actor's trunk or of a critic.
    pub(crate) fn hidden_buffers(&self) -> Vec<Vec<f32>> {
        self.hidden.iter().map(|&w| vec![0.0; self.b * w]).collect()
    }
}

/// The buffers of one critic of the pair.
#[derive(Debug, Clone)]
pub(crate) struct Twin {
    pub h: Vec<Vec<f32>>,
    pub q: Vec<f32>,
    /// Gradient ping-pong buffers, `[b, max width]`.
    pub g0: Vec<f32>,
    pub g1: Vec<f32>,
    /// This critic's parameter gradient, tensors in the critic's order.
    pub grad: Vec<f32>,
    /// `∂/∂a` of the actor-step loss through this critic, `[b, a]`.
    pub d_act: Vec<f32>,
}

/// `(weight, bias)` of critic `t`, layer `l` in a twin [`ParamSet`].
pub(crate) fn twin_layer(p: &ParamSet, t: usize, l: usize) -> (&[f32], &[f32]) {
    let (w, bias) = (p.tensor(2 * l), p.tensor(2 * l + 1));
    let (nw, nb) = (w.len() / 2, bias.len() / 2);
    (&w[t * nw..(t + 1) * nw], &bias[t * nb..(t + 1) * nb])
}

impl Twin {
    pub(crate) fn new(d: &Dims) -> Self {
        let sizes = &d.critic[..];
        let wmax = *sizes.iter().max().unwrap_or(&1);
        let n: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        Self {
            h: d.hidden_buffers(),
            q: vec![0.0; d.b],
            g0: vec![0.0; d.b * wmax],
            g1: vec![0.0; d.b * wmax],
            grad: vec![0.0; n],
            d_act: vec![0.0; d.b * d.a],
        }
    }

    /// `q = Q_t(x)` for `x` `[b, o + a]`.
    pub(crate) fn forward(&mut self, d: &Dims, p: &ParamSet, t: usize, x: &[f32]) {
        let s = &d.critic[..];
        let nl = s.len() - 1;
        for l in 0..nl {
            let (w, bias) = twin_layer(p, t, l);
            if l + 1 < nl {
                let (prev, rest) = self.h.split_at_mut(l);
                let xin = if l == 0 { x } else { &prev[l - 1] };
                linear(xin, w, bias, &mut rest[0], d.b, s[l], s[l + 1], true);
            } else {
                linear(&self.h[l - 1], w, bias, &mut self.q, d.b, s[l], 1, false);
            }
        }
    }

    /// Backward from `dq` (held in `g0[..b]`) through the stored forward on `x`.
    /// `weights`: write `∂/∂θ` into `grad`; otherwise only `∂/∂a` (the
    /// last `a` input columns) into `d_act`.
    pub(crate) fn backward(&mut self, d: &Dims, p: &ParamSet, t: usize, x: &[f32], weights: bool) {
        let s = &d.critic[..];
        let nl = s.len() - 1;
        let (mut g, mut gn) = (std::mem::take(&mut self.g0), std::mem::take(&mut self.g1));
        for l in (0..nl).rev() {
            let (k, n) = (s[l], s[l + 1]);
            let xin = if l == 0 { x } else { &self.h[l - 1][..] };
            let (w, _) = twin_layer(p, t, l);
            if weights {
                let (gw, gb) = self.grad[d.critic_offs[l]..].split_at_mut(k * n);
                back_weights(xin, &g, gw, gb, d.b, k, n);
            }
            if l > 0 {
                back_input(&g, w, &mut gn, d.b, k, n, false);
                relu_mask(&mut gn[..d.b * k], &self.h[l - 1]);
                std::mem::swap(&mut g, &mut gn);
            } else if !weights {
                // Only the action columns of the input: rows o.. of W₀.
                back_input(&g, &w[d.o * n..], &mut self.d_act, d.b, d.a, n, false);
            }
        }
        (self.g0, self.g1) = (g, gn);
    }
}

/// Runs `a` and `b`, on two threads when the current rayon pool has more
/// than one. Each closure's arithmetic is the same wherever it runs.
pub(crate) fn par<A, B>(a: A, b: B)
where
    A: FnOnce() + Send,
    B: FnOnce() + Send,
{
    if rayon::current_num_threads() > 1 {
        rayon::join(a, b);
    } else {
        a();
        b();
    }
}

/// `f(0, twins[0])` and `f(1, twins[1])`, through [`par`].
pub(crate) fn both<F>(twins: &mut [Twin; 2], f: F)
where
    F: Fn(usize, &mut Twin) + Sync,
{
    let [t0, t1] = twins;
    par(|| f(0, t0), || f(1, t1));
}

/// `x[r] = [obs[r], act[r]]`, the critics' input `[b, o + a]`.
pub(crate) fn concat(x: &mut [f32], obs: &[f32], act: &[f32], o: usize, a: usize) {
    for (r, row) in x.chunks_exact_mut(o + a).enumerate() {
        row[..o].copy_from_slice(&obs[r * o..(r + 1) * o]);
        row[o..].copy_from_slice(&act[r * a..(r + 1) * a]);
    }
}

/// Forward and backward of both critics on `obs_act` against the targets
/// `y`, with `∂L/∂Q_k = mul · (Q_k − y) / div` per row (SAC's ½-weighted
/// mean: 1 and b; TD3's sum of means: 2 and b); each critic's gradient into
/// its `grad`, then all of them into `g_critic` ([`scatter_twin_grads`]).
/// Returns `(Σ_k Σ_b (Q_k − y)², Σ_k Σ_b Q_k)`.
pub(crate) fn critic_regression(
    twins: &mut [Twin; 2],
    d: &Dims,
    critic: &ParamSet,
    obs_act: &[f32],
    y: &[f32],
    (mul, div): (f32, f32),
    g_critic: &mut [f32],
) -> (f32, f32) {
    let b = d.b;
    both(twins, |t, tw| {
        tw.forward(d, critic, t, obs_act);
        for r in 0..b {
            tw.g0[r] = (tw.q[r] - y[r]) * mul / div;
        }
        tw.backward(d, critic, t, obs_act, true);
    });
    let (mut sq, mut qs) = (0.0f32, 0.0f32);
    for tw in twins.iter() {
        for r in 0..b {
            let e = tw.q[r] - y[r];
            sq += e * e;
            qs += tw.q[r];
        }
    }
    scatter_twin_grads(twins, d, critic, g_critic);
    (sq, qs)
}

/// Each critic's own gradient scattered into the twin layout of `critic`
/// (`[2, ..]` per tensor), written to `g_critic`.
fn scatter_twin_grads(twins: &[Twin; 2], d: &Dims, critic: &ParamSet, g_critic: &mut [f32]) {
    let s = &d.critic[..];
    let mut own = 0;
    for l in 0..s.len() - 1 {
        for (k, n) in [(2 * l, s[l] * s[l + 1]), (2 * l + 1, s[l + 1])] {
            let r = critic.range(k);
            for (t, tw) in twins.iter().enumerate() {
                g_critic[r.start + t * n..r.start + (t + 1) * n]
                    .copy_from_slice(&tw.grad[own..own + n]);
            }
            own += n;
        }
    }
}

/// The trunk `obs → h1 → … → hk` (ReLU after each layer) of an actor whose
/// flat vector starts with the trunk layers' `(W, b)`: activations into `h`.
pub(crate) fn trunk_forward(d: &Dims, p: &ParamSet, obs: &[f32], h: &mut [Vec<f32>]) {
    let ins = &d.actor_in[..];
    for l in 0..d.hidden.len() {
        let (prev, rest) = h.split_at_mut(l);
        let x = if l == 0 { obs } else { &prev[l - 1] };
        linear(
            x,
            p.tensor(2 * l),
            p.tensor(2 * l + 1),
            &mut rest[0],
            d.b,
            ins[l],
            d.hidden[l],
            true,
        );
    }
}

/// Backward through the trunk of [`trunk_forward`] from `g` (`∂L/∂hk`,
/// `[b, hk]`, already masked by hk's ReLU): the trunk's weight gradients
/// into `g_actor` (the flat vector's layout). `gn` is a second buffer of
/// `g`'s size; at each layer `∂/∂W` and `∂/∂x` are independent products,
/// run through [`par`].
pub(crate) fn trunk_backward(
    d: &Dims,
    actor: &ParamSet,
    obs: &[f32],
    h: &[Vec<f32>],
    g: &mut Vec<f32>,
    gn: &mut Vec<f32>,
    g_actor: &mut [f32],
) {
    let b = d.b;
    let ins = &d.actor_in[..];
    for l in (0..d.hidden.len()).rev() {
        let (kin, n) = (ins[l], d.hidden[l]);
        let xin = if l == 0 { obs } else { &h[l - 1][..] };
        let (rw, rb) = (actor.range(2 * l), actor.range(2 * l + 1));
        let (gw, gb) = g_actor[rw.start..rb.end].split_at_mut(rw.len());
        if l == 0 {
            // The input is the observation: no gradient of it.
            back_weights(xin, g, gw, gb, b, kin, n);
            continue;
        }
        let (gr, gn_m) = (&*g, &mut *gn);
        par(
            || back_weights(xin, gr, gw, gb, b, kin, n),
            || {
                back_input(gr, actor.tensor(2 * l), gn_m, b, kin, n, false);
                relu_mask(&mut gn_m[..b * kin], &h[l - 1]);
            },
        );
        std::mem::swap(g, gn);
    }
}

/// The buffers of an actor-critic gradient step besides the actor's own
/// passes, shared by SAC's fused engine and TD3's.
#[derive(Debug, Clone)]
pub(crate) struct StepBuffers {
    pub d: Dims,
    /// The critics' input `[s', ã']`, `[b, o + a]`.
    pub x_next: Vec<f32>,
    /// The critics' input `[s, ã]` of the actor step, `[b, o + a]`.
    pub x_pi: Vec<f32>,
    /// The critics' regression targets, `[b]`.
    pub y: Vec<f32>,
    pub twins: [Twin; 2],
    /// `∂L/∂` the actor's mean head output, `[b, a]`.
    pub d_mean: Vec<f32>,
    /// Gradient ping-pong buffers of the actor's backward pass, `[b, max width]`.
    pub g0: Vec<f32>,
    pub g1: Vec<f32>,
}

impl StepBuffers {
    pub(crate) fn new(batch: usize, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> Self {
        let d = Dims::new(batch, obs_dim, act_dim, hidden);
        let wmax = *hidden.iter().max().unwrap_or(&1);
        Self {
            x_next: vec![0.0; batch * (obs_dim + act_dim)],
            x_pi: vec![0.0; batch * (obs_dim + act_dim)],
            y: vec![0.0; batch],
            twins: [Twin::new(&d), Twin::new(&d)],
            d_mean: vec![0.0; batch * act_dim],
            g0: vec![0.0; batch * wmax],
            g1: vec![0.0; batch * wmax],
            d,
        }
    }

    /// `y[r] = min_k Q_k([s', ã'])[r]` by the twin critics `p` (forward
    /// only), their input `[next_obs, next_act]` written to `x_next`.
    pub(crate) fn min_q_next(&mut self, p: &ParamSet, next_obs: &[f32], next_act: &[f32]) {
        let d = &self.d;
        concat(&mut self.x_next, next_obs, next_act, d.o, d.a);
        let x_next = &self.x_next;
        both(&mut self.twins, |t, tw| tw.forward(d, p, t, x_next));
        for r in 0..d.b {
            self.y[r] = self.twins[0].q[r].min(self.twins[1].q[r]);
        }
    }
}

/// `out = h_k · W + b` of the actor's output head `i` (its `(W, b)` the
/// tensors `2 nh + 2i` and `2 nh + 2i + 1` after the `nh` trunk layers), on
/// the trunk's activations `h`.
pub(crate) fn actor_head(d: &Dims, p: &ParamSet, h: &[Vec<f32>], i: usize, out: &mut [f32]) {
    let nh = d.hidden.len();
    let (w, bias) = (p.tensor(2 * nh + 2 * i), p.tensor(2 * nh + 2 * i + 1));
    linear(&h[nh - 1], w, bias, out, d.b, d.hidden[nh - 1], d.a, false);
}

/// Backward through an actor from its output heads: `dys[i]` is `∂L/∂`
/// head `i`'s output (`[b, a]`), the head's `(W, b)` the tensors
/// `2 nh + 2i` and `2 nh + 2i + 1` after the `nh` trunk layers. The heads'
/// weight gradients and `∂L/∂hk` are independent products, run through
/// [`par`]; then the trunk ([`trunk_backward`], with the ping-pong buffers
/// `g`, `gn`). `h` holds the trunk's activations on `obs`; every gradient
/// goes into `g_actor` (the flat vector's layout).
pub(crate) fn actor_backward(
    d: &Dims,
    actor: &ParamSet,
    obs: &[f32],
    h: &[Vec<f32>],
    dys: &[&[f32]],
    g: &mut Vec<f32>,
    gn: &mut Vec<f32>,
    g_actor: &mut [f32],
) {
    let (b, a) = (d.b, d.a);
    let nh = d.hidden.len();
    let k = d.hidden[nh - 1];
    let hk = &h[nh - 1];
    {
        let (first, last) = (actor.range(2 * nh), actor.range(2 * nh + 2 * dys.len() - 1));
        let heads = &mut g_actor[first.start..last.end];
        let g = &mut *g;
        par(
            || {
                for (head, dy) in heads.chunks_mut(k * a + a).zip(dys) {
                    let (gw, gb) = head.split_at_mut(k * a);
                    back_weights(hk, dy, gw, gb, b, k, a);
                }
            },
            || {
                for (i, dy) in dys.iter().enumerate() {
                    back_input(dy, actor.tensor(2 * nh + 2 * i), g, b, k, a, i > 0);
                }
                relu_mask(&mut g[..b * k], hk);
            },
        );
    }
    trunk_backward(d, actor, obs, h, g, gn, g_actor);
}
