//! The actor's flat parameter vector and a hand-written, allocation-free
//! deterministic policy over it.
//!
//! # Flat-vector layout
//!
//! The actor is `obs -> h1 -> ... -> hk` (ReLU after every hidden layer),
//! then two linear heads on `hk`: the mean and the log standard deviation of
//! the pre-tanh Gaussian. Its `f32` parameters, concatenated in this order:
//!
//! 1. for each trunk layer `l` (input width `n_in`, output width `n_out`):
//!    the weight `W_l` as `[n_in, n_out]` row-major (`W[i][j]` at
//!    `i * n_out + j`, so `y = x W + b`), then the bias `b_l` (`n_out`);
//! 2. the mean head: `W_mu` `[hk, act_dim]` row-major, then `b_mu` (`act_dim`);
//! 3. the log-std head: `W_ls` `[hk, act_dim]` row-major, then `b_ls` (`act_dim`).
//!
//! The deterministic action is `low + (tanh(mean(s)) + 1) / 2 · (high − low)`;
//! it reads blocks 1 and 2 only. [`ActorLayout::blocks`] lists the blocks with
//! their names, shapes and offsets.

use rpsa_core::Isa;
use serde::{Deserialize, Serialize};

use crate::RlError;

/// Shapes of the actor and the action bounds: everything needed to interpret
/// a flat parameter vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorLayout {
    pub obs_dim: usize,
    pub hidden: Vec<usize>,
    pub act_dim: usize,
    /// Lower action bounds (environment scale).
    pub act_low: Vec<f64>,
    /// Upper action bounds (environment scale).
    pub act_high: Vec<f64>,
}

/// One parameter block of the flat vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub name: String,
    /// `[n_in, n_out]` for weights, `[1, n_out]` for biases.
    pub shape: [usize; 2],
    pub offset: usize,
}

impl Block {
    pub fn len(&self) -> usize {
        self.shape[0] * self.shape[1]
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

pub(crate) fn check_bounds(low: &[f64], high: &[f64]) -> Result<(), RlError> {
    if low.len() != high.len() {
        return Err(RlError::Dim {
            what: "action bounds (high vs low)",
            expected: low.len(),
            got: high.len(),
        });
    }
    if low.is_empty() {
        return Err(RlError::Dim {
            what: "action dimension",
            expected: 1,
            got: 0,
        });
    }
    for (i, (&l, &h)) in low.iter().zip(high).enumerate() {
        if !(l.is_finite() && h.is_finite() && l < h) {
            return Err(RlError::ActionBounds {
                index: i,
                low: l,
                high: h,
            });
        }
    }
    Ok(())
}

impl ActorLayout {
    pub fn new(
        obs_dim: usize,
        hidden: Vec<usize>,
        act_low: Vec<f64>,
        act_high: Vec<f64>,
    ) -> Result<Self, RlError> {
        check_bounds(&act_low, &act_high)?;
        if obs_dim == 0 {
            return Err(RlError::Dim {
                what: "observation dimension",
                expected: 1,
                got: 0,
            });
        }
        if hidden.is_empty() || hidden.contains(&0) {
            return Err(RlError::Config {
                learner: "actor",
                field: "hidden",
                value: format!("{hidden:?}"),
                allowed: "one or more widths >= 1",
            });
        }
        Ok(Self {
            obs_dim,
            hidden,
            act_dim: act_low.len(),
            act_low,
            act_high,
        })
    }

    /// The blocks of the flat vector, in order (see the module docs).
    pub fn blocks(&self) -> Vec<Block> {
        let mut out = Vec::new();
        let mut off = 0;
        let mut push = |name: String, shape: [usize; 2]| {
            out.push(Block {
                name,
                shape,
                offset: off,
            });
            off += shape[0] * shape[1];
        };
        let mut n_in = self.obs_dim;
        for (l, &h) in self.hidden.iter().enumerate() {
            push(format!("trunk.{l}.weight"), [n_in, h]);
            push(format!("trunk.{l}.bias"), [1, h]);
            n_in = h;
        }
        push("mean.weight".into(), [n_in, self.act_dim]);
        push("mean.bias".into(), [1, self.act_dim]);
        push("log_std.weight".into(), [n_in, self.act_dim]);
        push("log_std.bias".into(), [1, self.act_dim]);
        out
    }

    /// Length of the flat vector.
    pub fn dim(&self) -> usize {
        self.blocks().iter().map(Block::len).sum()
    }

    /// Length of the prefix the deterministic action reads (trunk and mean head).
    pub fn deterministic_dim(&self) -> usize {
        self.dim() - self.act_dim * (self.hidden[self.hidden.len() - 1] + 1)
    }

    /// The widest layer (scratch size of a forward pass).
    pub fn max_width(&self) -> usize {
        self.hidden
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .max(self.obs_dim)
            .max(self.act_dim)
    }
}

/// Output columns per register block of [`dense`]: 64 `f32` (four 512-bit or
/// eight 256-bit registers of accumulators).
const BLOCK: usize = 64;
/// Output columns per block of [`dense`] past the last full [`BLOCK`].
const TAIL: usize = 16;

/// `y = x W + b` (optionally ReLU), `W` row-major `[x.len(), y.len()]` at the
/// start of `w` (which may go on past it).
/// Rows of zero inputs (half of them after a ReLU) are skipped. Columns go in
/// blocks of [`BLOCK`] accumulators held in registers over all rows, so `y` is
/// not reloaded per row. Each `y_j` is `b_j + Σ_i x_i W_ij` summed in row
/// order with separate multiply and add, whatever the vector width, so every
/// code path gives the same bits.
#[inline(always)]
fn dense(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32], relu: bool) {
    let n = y.len();
    // Non-zero inputs (at most max_width of them, on the stack for typical widths).
    let mut idx_buf = [0u32; 1024];
    let mut idx_vec = Vec::new();
    let idx: &mut [u32] = if x.len() <= idx_buf.len() {
        &mut idx_buf[..]
    } else {
        idx_vec.resize(x.len(), 0);
        &mut idx_vec[..]
    };
    let mut nz = 0;
    for (i, &xi) in x.iter().enumerate() {
        if xi != 0.0 {
            idx[nz] = i as u32;
            nz += 1;
        }
    }
    let idx = &idx[..nz];
    let mut j0 = 0;
    while j0 + BLOCK <= n {
        let mut acc = [0.0f32; BLOCK];
        acc.copy_from_slice(&b[j0..j0 + BLOCK]);
        for &i in idx {
            let i = i as usize;
            let xi = x[i];
            let row = &w[i * n + j0..i * n + j0 + BLOCK];
            for (a, &wj) in acc.iter_mut().zip(row) {
                *a += xi * wj;
            }
        }
        y[j0..j0 + BLOCK].copy_from_slice(&acc);
        j0 += BLOCK;
    }
    // The remaining columns, 16 at a time. A row's 16 values are read at once
    // where `w` reaches that far (the caller passes the parameters that follow
    // the weight too); lanes past the block's end compute values nobody reads.
    while j0 < n {
        let t = (n - j0).min(TAIL);
        let mut acc = [0.0f32; TAIL];
        acc[..t].copy_from_slice(&b[j0..j0 + t]);
        for &i in idx {
            let base = i as usize * n + j0;
            let xi = x[i as usize];
            if let Some(row) = w.get(base..base + TAIL) {
                for (a, &wj) in acc.iter_mut().zip(row) {
                    *a += xi * wj;
                }
            } else {
                for (a, &wj) in acc[..t].iter_mut().zip(&w[base..base + t]) {
                    *a += xi * wj;
                }
            }
        }
        y[j0..j0 + t].copy_from_slice(&acc[..t]);
        j0 += t;
    }
    if relu {
        for v in y.iter_mut() {
            *v = v.max(0.0);
        }
    }
}

/// Trunk forward: writes the last hidden activation into `h` (returned slice)
/// using `a`/`b` as ping-pong scratch of length `max_width`.
#[inline(always)]
fn trunk<'s>(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    a: &'s mut [f32],
    b: &'s mut [f32],
) -> (&'s [f32], usize) {
    for (d, s) in a.iter_mut().zip(obs) {
        *d = *s as f32;
    }
    let mut n_in = layout.obs_dim;
    let mut off = 0;
    let (mut cur, mut nxt) = (a, b);
    for &h in &layout.hidden {
        let w = &params[off..];
        let bias = &params[off + n_in * h..off + n_in * h + h];
        dense(&cur[..n_in], w, bias, &mut nxt[..h], true);
        off += n_in * h + h;
        n_in = h;
        std::mem::swap(&mut cur, &mut nxt);
    }
    (&cur[..n_in], off)
}

#[inline(always)]
fn scale(layout: &ActorLayout, u: &[f32], out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        let t = (u[j] as f64).tanh();
        let (lo, hi) = (layout.act_low[j], layout.act_high[j]);
        *o = lo + 0.5 * (t + 1.0) * (hi - lo);
    }
}

/// Deterministic action `tanh(mean(s))`, rescaled; scratch `a`, `b` of
/// `max_width`, `m` of `act_dim`.
#[inline(always)]
fn det_generic(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    out: &mut [f64],
    a: &mut [f32],
    b: &mut [f32],
    m: &mut [f32],
) {
    mean_generic(layout, params, obs, a, b, m);
    scale(layout, m, out);
}

/// A linear head of `k` outputs on the trunk's output `h`, from the weights
/// at `off` of `params` (weight `[h.len(), k]`, then bias), into `y`;
/// returns the offset after it.
#[inline(always)]
fn head(h: &[f32], params: &[f32], off: usize, k: usize, y: &mut [f32]) -> usize {
    let n = h.len();
    dense(
        h,
        &params[off..],
        &params[off + n * k..off + n * k + k],
        y,
        false,
    );
    off + n * k + k
}

/// Mean and log-std heads (for SAC's stochastic action).
#[inline(always)]
fn heads_generic(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    a: &mut [f32],
    b: &mut [f32],
    mean: &mut [f32],
    log_std: &mut [f32],
) {
    let (h, off) = trunk(layout, params, obs, a, b);
    let off = head(h, params, off, layout.act_dim, mean);
    head(h, params, off, layout.act_dim, log_std);
}

/// The mean head alone (the pre-tanh action of a deterministic actor).
#[inline(always)]
fn mean_generic(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    a: &mut [f32],
    b: &mut [f32],
    mean: &mut [f32],
) {
    let (h, off) = trunk(layout, params, obs, a, b);
    head(h, params, off, layout.act_dim, mean);
}

/// Scratch memory for one forward pass; reuse it to avoid allocation.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    a: Vec<f32>,
    b: Vec<f32>,
    m: Vec<f32>,
    s: Vec<f32>,
}

impl Scratch {
    pub fn new(layout: &ActorLayout) -> Self {
        let mut s = Self::default();
        s.fit(layout);
        s
    }
    fn fit(&mut self, layout: &ActorLayout) {
        let w = layout.max_width();
        for v in [&mut self.a, &mut self.b] {
            if v.len() < w {
                v.resize(w, 0.0);
            }
        }
        for v in [&mut self.m, &mut self.s] {
            if v.len() < layout.act_dim {
                v.resize(layout.act_dim, 0.0);
            }
        }
    }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Evaluates the mean and log-std heads (no clamping) into `mean`, `log_std`.
pub(crate) fn actor_heads(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    scratch: &mut Scratch,
    mean: &mut [f32],
    log_std: &mut [f32],
) {
    scratch.fit(layout);
    let Scratch { a, b, .. } = scratch;
    heads_isa(Isa::detect(), layout, params, obs, a, b, mean, log_std)
}

/// Evaluates the mean head (pre-tanh, no rescaling) into `mean`; reads only
/// the [`ActorLayout::deterministic_dim`] prefix of `params`.
pub(crate) fn actor_mean(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    scratch: &mut Scratch,
    mean: &mut [f32],
) {
    scratch.fit(layout);
    let Scratch { a, b, .. } = scratch;
    // Once per exploration step, beside a gradient step: the portable
    // path (the same bits as the dispatched ones, see [`dense`]).
    mean_generic(layout, params, obs, a, b, mean)
}

/// Evaluates the deterministic action (environment scale) into `out`.
pub(crate) fn actor_deterministic(
    layout: &ActorLayout,
    params: &[f32],
    obs: &[f64],
    out: &mut [f64],
    scratch: &mut Scratch,
) {
    scratch.fit(layout);
    let Scratch { a, b, m, .. } = scratch;
    det_isa(Isa::detect(), layout, params, obs, out, a, b, m)
}

// The hand-written passes compiled for each instruction set of rpsa-core's
// one dispatch ([`Isa`]); all give the same bits (see [`dense`]).
rpsa_core::isa_dispatch! {
    /// [`heads_generic`] compiled for `isa`.
    #[allow(clippy::too_many_arguments)]
    fn heads_isa(
        layout: &ActorLayout,
        params: &[f32],
        obs: &[f64],
        a: &mut [f32],
        b: &mut [f32],
        mean: &mut [f32],
        log_std: &mut [f32],
    ) => heads_generic;
}

rpsa_core::isa_dispatch! {
    /// [`det_generic`] compiled for `isa`.
    #[allow(clippy::too_many_arguments)]
    fn det_isa(
        layout: &ActorLayout,
        params: &[f32],
        obs: &[f64],
        out: &mut [f64],
        a: &mut [f32],
        b: &mut [f32],
        m: &mut [f32],
    ) => det_generic;
}

/// The deterministic policy `s ↦ low + (tanh(mean(s)) + 1)/2 · (high − low)`
/// of one flat parameter vector, computed by hand in `f32` (AVX-512 or AVX2
/// when the CPU has them; the same bits either way). `Send + Sync`; [`act`](Self::act) allocates nothing after a
/// thread's first call.
#[derive(Debug, Clone)]
pub struct FlatPolicy {
    layout: ActorLayout,
    params: Vec<f32>,
    isa: Isa,
}

impl FlatPolicy {
    /// Copies `params` (the full actor vector, [`ActorLayout::dim`] long, or
    /// just its [`ActorLayout::deterministic_dim`] prefix). Non-finite values are errors.
    pub fn new(layout: ActorLayout, params: &[f32]) -> Result<Self, RlError> {
        let (full, det) = (layout.dim(), layout.deterministic_dim());
        if params.len() != full && params.len() != det {
            return Err(RlError::Dim {
                what: "FlatPolicy parameters",
                expected: full,
                got: params.len(),
            });
        }
        if let Some(i) = params.iter().position(|x| !x.is_finite()) {
            return Err(RlError::NonFiniteInput {
                what: "FlatPolicy parameters",
                index: i,
                value: params[i] as f64,
            });
        }
        Ok(Self {
            params: params[..det].to_vec(),
            layout,
            isa: Isa::detect(),
        })
    }

    /// Like [`new`](Self::new) from `f64` parameters (the ES works in `f64`).
    pub fn from_f64(layout: ActorLayout, params: &[f64]) -> Result<Self, RlError> {
        let p: Vec<f32> = params.iter().map(|&x| x as f32).collect();
        Self::new(layout, &p)
    }

    pub fn layout(&self) -> &ActorLayout {
        &self.layout
    }

    /// The deterministic parameters it acts with ([`ActorLayout::deterministic_dim`]
    /// long): `FlatPolicy::new(layout, policy.params())` is the same policy.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// The action for `obs`, written into `out` (environment scale), with
    /// caller-owned scratch. Wrong lengths are errors.
    pub fn act_with(
        &self,
        obs: &[f64],
        out: &mut [f64],
        scratch: &mut Scratch,
    ) -> Result<(), RlError> {
        let l = &self.layout;
        if obs.len() != l.obs_dim {
            return Err(RlError::Dim {
                what: "FlatPolicy observation",
                expected: l.obs_dim,
                got: obs.len(),
            });
        }
        if out.len() != l.act_dim {
            return Err(RlError::Dim {
                what: "FlatPolicy action output",
                expected: l.act_dim,
                got: out.len(),
            });
        }
        scratch.fit(l);
        let Scratch { a, b, m, .. } = scratch;
        det_isa(self.isa, l, &self.params, obs, out, a, b, m);
        Ok(())
    }

    /// The action for `obs`, written into `out`, using a thread-local scratch.
    pub fn act(&self, obs: &[f64], out: &mut [f64]) -> Result<(), RlError> {
        SCRATCH.with(|s| self.act_with(obs, out, &mut s.borrow_mut()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> ActorLayout {
        ActorLayout::new(3, vec![4, 5], vec![-2.0, 0.0], vec![2.0, 1.0]).unwrap()
    }

    #[test]
    fn layout_offsets() {
        let l = layout();
        let b = l.blocks();
        let names: Vec<&str> = b.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "trunk.0.weight",
                "trunk.0.bias",
                "trunk.1.weight",
                "trunk.1.bias",
                "mean.weight",
                "mean.bias",
                "log_std.weight",
                "log_std.bias"
            ]
        );
        assert_eq!(l.dim(), 3 * 4 + 4 + 4 * 5 + 5 + 2 * (5 * 2 + 2));
        assert_eq!(l.deterministic_dim(), l.dim() - 12);
        assert_eq!(b[2].offset, 16);
    }

    /// The deterministic action of a two-hidden-layer actor in `f64`, from
    /// the documented flat layout, one sum per output: the reference.
    fn naive_action(l: &ActorLayout, p: &[f32], obs: &[f64]) -> Vec<f64> {
        let blocks = l.blocks();
        let mut x: Vec<f64> = obs.to_vec();
        let lin = |x: &[f64], w: &Block, b: &Block| -> Vec<f64> {
            (0..w.shape[1])
                .map(|j| {
                    p[b.offset + j] as f64
                        + (0..w.shape[0])
                            .map(|i| x[i] * p[w.offset + i * w.shape[1] + j] as f64)
                            .sum::<f64>()
                })
                .collect()
        };
        for k in 0..2 {
            x = lin(&x, &blocks[2 * k], &blocks[2 * k + 1])
                .into_iter()
                .map(|v| v.max(0.0))
                .collect();
        }
        let m = lin(&x, &blocks[4], &blocks[5]);
        (0..l.act_dim)
            .map(|j| l.act_low[j] + (m[j].tanh() + 1.0) / 2.0 * (l.act_high[j] - l.act_low[j]))
            .collect()
    }

    /// Widths that leave register blocks and tails: every instruction set
    /// gives the same bits, and agrees with an f64 forward pass.
    #[test]
    fn every_isa_gives_the_same_bits() {
        let l = ActorLayout::new(7, vec![130, 70], vec![-2.0; 3], vec![1.0; 3]).unwrap();
        let p: Vec<f32> = (0..l.dim())
            .map(|i| ((i * 7919 % 101) as f32 - 50.0) / 300.0)
            .collect();
        let obs = [0.3, -1.2, 0.7, 0.0, 2.0, -0.1, 0.9];
        let run = |isa: Isa| {
            let mut s = Scratch::new(&l);
            let Scratch { a, b, m, .. } = &mut s;
            let mut out = [0.0; 3];
            det_isa(isa, &l, &p, &obs, &mut out, a, b, m);
            out
        };
        let generic = run(Isa::Baseline);
        for isa in Isa::available() {
            assert_eq!(run(isa), generic, "{isa:?}");
        }
        let want = naive_action(&l, &p, &obs);
        for j in 0..3 {
            approx::assert_relative_eq!(generic[j], want[j], epsilon = 1e-5);
        }
    }

    /// The hand-written pass against a naive matrix formula.
    #[test]
    fn matches_naive_forward() {
        let l = layout();
        let p: Vec<f32> = (0..l.dim())
            .map(|i| ((i * 37 % 23) as f32 - 11.0) / 17.0)
            .collect();
        let pol = FlatPolicy::new(l.clone(), &p).unwrap();
        let obs = [0.3, -1.2, 0.7];
        let mut out = [0.0; 2];
        pol.act(&obs, &mut out).unwrap();
        let want = naive_action(&l, &p, &obs);
        for j in 0..2 {
            approx::assert_relative_eq!(out[j], want[j], epsilon = 1e-5);
            assert!(out[j] >= l.act_low[j] && out[j] <= l.act_high[j]);
        }
        // The generic path gives the same bits as the AVX2 path.
        let (mut a, mut b, mut mm) = (vec![0.0; 5], vec![0.0; 5], vec![0.0; 2]);
        let mut out2 = [0.0; 2];
        det_generic(&l, &p, &obs, &mut out2, &mut a, &mut b, &mut mm);
        assert_eq!(out, out2);
    }

    #[test]
    fn bad_input_is_an_error() {
        let l = layout();
        assert!(FlatPolicy::new(l.clone(), &[0.0; 3]).is_err());
        let mut p = vec![0.0f32; l.dim()];
        p[7] = f32::NAN;
        let e = FlatPolicy::new(l.clone(), &p).unwrap_err().to_string();
        assert!(e.contains("index 7"), "{e}");
        let pol = FlatPolicy::new(l.clone(), &vec![0.0; l.deterministic_dim()]).unwrap();
        assert!(pol.act(&[0.0; 2], &mut [0.0; 2]).is_err());
        assert!(ActorLayout::new(3, vec![4], vec![1.0], vec![1.0]).is_err());
        assert!(ActorLayout::new(3, vec![4], vec![f64::NEG_INFINITY], vec![1.0]).is_err());
    }

    #[test]
    fn is_send_sync() {
        fn f<T: Send + Sync>() {}
        f::<FlatPolicy>();
    }
}
