//! Host-side parameter stores (the master copy of every network), Adam and
//! Polyak averaging as fused loops over them.
//!
//! burn computes forward and backward passes; the parameters, targets and
//! Adam moments live here as plain `f32` vectors, so the actor's flat vector,
//! checkpoints (bit-exact), finiteness checks and target updates are direct.

use rand::Rng as _;
use rpsa_core::Rng;

use rpsa_core::Isa;

/// Named tensors of one network, in a fixed order, stored as one flat vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ParamSet {
    pub names: Vec<String>,
    pub shapes: Vec<Vec<usize>>,
    /// Start of each tensor in `data`.
    pub offsets: Vec<usize>,
    pub data: Vec<f32>,
}

impl ParamSet {
    pub fn new() -> Self {
        Self {
            names: Vec::new(),
            shapes: Vec::new(),
            offsets: Vec::new(),
            data: Vec::new(),
        }
    }

    pub fn push(&mut self, name: String, shape: Vec<usize>, data: Vec<f32>) {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.names.push(name);
        self.shapes.push(shape);
        self.offsets.push(self.data.len());
        self.data.extend(data);
    }

    /// PyTorch's `nn.Linear` initialisation: weight and bias uniform in
    /// `±1/√fan_in` (kaiming-uniform with a = √5).
    pub fn uniform(rng: &mut Rng, n: usize, fan_in: usize) -> Vec<f32> {
        let bound = 1.0 / (fan_in as f32).sqrt();
        (0..n).map(|_| rng.random_range(-bound..bound)).collect()
    }

    pub fn numel(&self) -> usize {
        self.data.len()
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// The range of tensor `k` in `data`.
    pub fn range(&self, k: usize) -> std::ops::Range<usize> {
        let end = self.offsets.get(k + 1).copied().unwrap_or(self.data.len());
        self.offsets[k]..end
    }

    pub fn tensor(&self, k: usize) -> &[f32] {
        &self.data[self.range(k)]
    }

    /// Index of the first tensor of `v` (laid out like `self`) holding a non-finite value.
    pub fn first_non_finite(&self, v: &[f32]) -> Option<usize> {
        (0..self.len()).find(|&k| !all_finite(&v[self.range(k)]))
    }
}

/// True when every value is finite and its square is too (so Adam's second
/// moment cannot overflow).
pub(crate) fn all_finite(v: &[f32]) -> bool {
    // Branch-free reduction: vectorises.
    let mut ok = true;
    for &x in v {
        ok &= x.abs() < 1.0e18;
    }
    ok
}

/// Adam moments and step count of one [`ParamSet`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct AdamState {
    pub m: Vec<f32>,
    pub v: Vec<f32>,
    pub t: u64,
}

/// Adam hyperparameters.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdamHp {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Store first moments below `f32::MIN_POSITIVE` as 0. A weight whose
    /// gradient is exactly 0 (a dead ReLU unit, a clamped log-std) sees its
    /// `m` decay by β₁ per step into the subnormals within ~800 steps, and
    /// every multiply on a subnormal costs a microcode assist (~100 cycles on
    /// x86): measured, 3-5 % subnormal moments after 1000 Hopper updates made
    /// Adam 20 % of an update. The step such an `m` gives is below 1e-30 of
    /// the weight, lost in rounding anyway. (PyTorch keeps them.)
    pub flush_subnormal: bool,
}

impl AdamState {
    pub fn new(p: &ParamSet) -> Self {
        Self {
            m: vec![0.0; p.numel()],
            v: vec![0.0; p.numel()],
            t: 0,
        }
    }

    /// One step of PyTorch's (single-tensor) Adam:
    /// `m ← β₁m + (1−β₁)g`, `v ← β₂v + (1−β₂)g²`,
    /// `p ← p − (lr/(1−β₁ᵗ)) · m / (√v/√(1−β₂ᵗ) + ε)`.
    /// Returns the index of a tensor that became non-finite, if any.
    pub fn step(&mut self, p: &mut ParamSet, grads: &[f32], hp: AdamHp) -> Option<usize> {
        self.t += 1;
        let t = self.t as i32;
        let bc1 = 1.0 - hp.beta1.powi(t);
        let bc2 = 1.0 - hp.beta2.powi(t);
        let step_size = (hp.lr / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let k = AdamK {
            step_size,
            bc2_sqrt,
            b1: hp.beta1 as f32,
            b2: hp.beta2 as f32,
            eps: hp.eps as f32,
            // Below this `m` is stored as 0 (0: never).
            floor: if hp.flush_subnormal {
                f32::MIN_POSITIVE
            } else {
                0.0
            },
        };
        adam_isa(
            Isa::detect(),
            &mut p.data,
            grads,
            &mut self.m,
            &mut self.v,
            k,
        );
        (0..p.len()).find(|&k| !all_finite(p.tensor(k)))
    }
}

/// The per-step constants of [`AdamState::step`].
#[derive(Debug, Clone, Copy)]
struct AdamK {
    step_size: f32,
    bc2_sqrt: f32,
    b1: f32,
    b2: f32,
    eps: f32,
    floor: f32,
}

/// Adam's element-wise update. Every operation is IEEE-rounded per element
/// (no fused multiply-adds: Rust does not contract), so the builds for
/// each instruction set give the same bits; only the vector width differs.
#[inline(always)]
fn adam_body(w: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: AdamK) {
    for (((w, &g), m), v) in w.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m += (g - *m) * (1.0 - k.b1);
        *v = *v * k.b2 + g * g * (1.0 - k.b2);
        let denom = v.sqrt() / k.bc2_sqrt + k.eps;
        *w -= k.step_size * (*m / denom);
        if m.abs() < k.floor {
            *m = 0.0;
        }
    }
}

rpsa_core::isa_dispatch! {
    /// [`adam_body`] compiled for `isa`: 6.6 % of a fused update with the
    /// baseline SSE2 build.
    fn adam_isa(w: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: AdamK) => adam_body;
}

/// `target ← (1 − τ)·target + τ·online` (eq. (9)).
pub(crate) fn polyak(target: &mut ParamSet, online: &ParamSet, tau: f64) {
    let (keep, take) = ((1.0 - tau) as f32, tau as f32);
    for (t, &o) in target.data.iter_mut().zip(&online.data) {
        *t = *t * keep + o * take;
    }
}

/// Scalar Adam (for `log α`), same formula as [`AdamState::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ScalarAdam {
    pub m: f32,
    pub v: f32,
    pub t: u64,
}

impl ScalarAdam {
    pub fn step(&mut self, x: f32, g: f32, hp: AdamHp) -> f32 {
        self.t += 1;
        let t = self.t as i32;
        let bc1 = 1.0 - hp.beta1.powi(t);
        let bc2 = 1.0 - hp.beta2.powi(t);
        let (b1, b2) = (hp.beta1 as f32, hp.beta2 as f32);
        self.m += (g - self.m) * (1.0 - b1);
        self.v = self.v * b2 + g * g * (1.0 - b2);
        let denom = self.v.sqrt() / (bc2.sqrt() as f32) + hp.eps as f32;
        x - (hp.lr / bc1) as f32 * (self.m / denom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_first_step_is_lr_sign() {
        // With t = 1 the bias-corrected step is lr · g/(|g| + ε') ≈ lr · sign(g).
        let mut p = ParamSet::new();
        p.push("w".into(), vec![3], vec![1.0, 1.0, 1.0]);
        let mut st = AdamState::new(&p);
        let hp = AdamHp {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            flush_subnormal: false,
        };
        assert_eq!(st.step(&mut p, &[2.0, -0.5, 0.0], hp), None);
        approx::assert_relative_eq!(p.data[0], 0.9, epsilon = 1e-6);
        approx::assert_relative_eq!(p.data[1], 1.1, epsilon = 1e-6);
        assert_eq!(p.data[2], 1.0);
        assert_eq!(st.step(&mut p, &[f32::NAN, 0.0, 0.0], hp), Some(0));
        let mut s = ScalarAdam::default();
        approx::assert_relative_eq!(s.step(1.0, 2.0, hp), 0.9, epsilon = 1e-6);
    }

    #[test]
    fn flushed_moments_stop_at_zero_instead_of_subnormals() {
        let mut p = ParamSet::new();
        p.push("w".into(), vec![2], vec![1.0, 1.0]);
        for flush in [false, true] {
            let hp = AdamHp {
                lr: 1e-3,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
                flush_subnormal: flush,
            };
            let mut st = AdamState::new(&p);
            let mut q = p.clone();
            st.step(&mut q, &[1e-3, 1e-3], hp);
            // m decays by 0.9 a step: 1e-4 · 0.9^t < 1.2e-38 after ~760 steps.
            for _ in 0..800 {
                st.step(&mut q, &[0.0, 0.0], hp);
            }
            assert_eq!(st.m[0] == 0.0, flush, "m = {:e}", st.m[0]);
            assert_eq!(st.m[0].is_subnormal(), !flush, "m = {:e}", st.m[0]);
        }
    }

    #[test]
    fn adam_gives_the_same_bits_on_every_isa() {
        let mut rng = rpsa_core::derive_rng(3, &[1]);
        let n = 1037; // not a multiple of any vector width
        let mut draw = |s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let (w, g, m) = (draw(1.0), draw(1e-3), draw(1e-3));
        let v: Vec<f32> = draw(1e-3).iter().map(|x| x * x).collect();
        let k = AdamK {
            step_size: 3e-4,
            bc2_sqrt: 0.3,
            b1: 0.9,
            b2: 0.999,
            eps: 1e-8,
            floor: f32::MIN_POSITIVE,
        };
        let run = |isa: Isa| {
            let (mut w, mut m, mut v) = (w.clone(), m.clone(), v.clone());
            adam_isa(isa, &mut w, &g, &mut m, &mut v, k);
            [w, m, v].map(|x| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>())
        };
        let generic = run(Isa::Baseline);
        for isa in Isa::available() {
            assert!(
                run(isa) == generic,
                "{isa:?} differs from the generic build"
            );
        }
    }

    #[test]
    fn finiteness() {
        assert!(all_finite(&[0.0, -3.0, 1e17]));
        assert!(!all_finite(&[0.0, f32::NAN]));
        assert!(!all_finite(&[f32::INFINITY]));
        assert!(!all_finite(&[1e19]));
    }
}
