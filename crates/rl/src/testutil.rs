//! What the unit tests of the engines share: fixed test values and the
//! central-difference check of a gradient.

use crate::params::ParamSet;

/// `sin((i + 1) f)` for `i < n`: values in `[-1, 1]` without structure.
pub(crate) fn vals(n: usize, f: f32) -> Vec<f32> {
    (0..n).map(|i| ((i as f32 + 1.0) * f).sin()).collect()
}

/// Checks `grad` (laid out like `p`) against central differences of the
/// f32 `loss` at `p.data`, at steps from 1e-2 down to 5e-4 (rounding error
/// ≈ 1e-7·|loss|/h, under the tolerance). A coordinate passes when one of
/// them agrees with the gradient. When none does but they disagree among
/// themselves, a ReLU kink or clamp edge lies within the steps: such
/// coordinates are counted, at most one in ten. Estimates that agree with
/// each other and not with the gradient fail, naming the tensor.
pub(crate) fn check_central_differences(p: &ParamSet, grad: &[f32], loss: impl Fn(&[f32]) -> f32) {
    let fd = |i: usize, h: f32| {
        let mut q = p.data.clone();
        q[i] += h;
        let up = loss(&q) as f64;
        q[i] -= 2.0 * h;
        (up - loss(&q) as f64) / (2.0 * h as f64)
    };
    let max_g = grad.iter().fold(0.0f64, |m, g| m.max(g.abs() as f64));
    assert!(max_g > 1e-2, "gradient is all but zero: {max_g}");
    let tol = 2e-3 * max_g.max(1.0);
    let mut kinks = 0;
    for (i, &g) in grad.iter().enumerate() {
        let est: Vec<f64> = [1e-2, 5e-3, 2e-3, 1e-3, 5e-4].map(|h| fd(i, h)).to_vec();
        if est.iter().any(|f| (f - g as f64).abs() < tol) {
            continue;
        }
        let spread = est.iter().fold(f64::NEG_INFINITY, |m, &f| m.max(f))
            - est.iter().fold(f64::INFINITY, |m, &f| m.min(f));
        assert!(
            spread > tol / 2.0,
            "{} [{i}]: central differences {est:?} against {g}",
            p.names[p.offsets.partition_point(|&o| o <= i) - 1]
        );
        kinks += 1;
    }
    assert!(
        kinks * 10 <= grad.len(),
        "{kinks} of {} coordinates at a kink",
        grad.len()
    );
}
