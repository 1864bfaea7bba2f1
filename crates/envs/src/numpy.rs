//! NumPy's float arithmetic where Gymnasium's results depend on it: the
//! dtype an action arrives in ([`ActionDtype`]) and the order in which
//! `np.sum` adds ([`pairwise_sum`]).

use std::ops::Add;

/// The floating-point dtype of an action as the caller holds it.
///
/// Gymnasium computes the terms that depend on the action array in its
/// dtype: with NumPy 2's promotion rules (NEP 50) a float32 array or scalar
/// times a Python float stays float32, so `ctrl_cost_weight *
/// np.sum(np.square(action))` is a float32 for a float32 action (what
/// `action_space.sample()` returns). The simulation itself is the same for
/// both: MuJoCo's `ctrl` is float64, and a float32 converts to it exactly.
///
/// [`ActionDtype::F64`] is the numerics of rpsa's own trainer: every term in
/// f64, sums left to right, squares as `x * x`. [`ActionDtype::F32`]
/// reproduces Gymnasium on a float32 action bit for bit: the action's terms
/// in f32, every sum of a reward term (float32 or float64) in NumPy's
/// pairwise order ([`pairwise_sum`]), and `x**2` of a NumPy scalar as the C
/// library's `pow` or `powf` ([`pow2`], [`pow2_f32`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionDtype {
    #[default]
    F64,
    F32,
}

/// `x ** 2` of a NumPy float64 scalar (and `math.pow(x, 2)`): the C
/// library's `pow(x, 2.0)`, which glibc does not always round as it rounds
/// `x * x` (one ulp apart in near-tie cases, e.g. x = -5.098844119199332).
/// The exponent is hidden from the optimiser, which would otherwise turn the
/// call into `x * x`.
pub fn pow2(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// `u ** 2` of a NumPy float32 scalar: the C library's `powf(u, 2.0f)`,
/// which differs from the correctly rounded `u * u` by one ulp for about one
/// float32 in 1200 (glibc 2.36).
pub fn pow2_f32(u: f32) -> f32 {
    u.powf(std::hint::black_box(2.0))
}

/// The float types [`pairwise_sum`] adds.
pub trait Float: Copy + Add<Output = Self> {
    const ZERO: Self;
}

impl Float for f32 {
    const ZERO: Self = 0.0;
}

impl Float for f64 {
    const ZERO: Self = 0.0;
}

/// NumPy's `PW_BLOCKSIZE`: blocks up to this length are summed with eight
/// accumulators, longer ones split in two.
const PW_BLOCKSIZE: usize = 128;

/// `np.sum(x)` of a contiguous 1-D float array, in NumPy's order
/// (`pairwise_sum` of `loops_utils.h.src`): left to right below 8 elements;
/// up to 128, eight accumulators over strides of 8, combined as
/// `((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))`, then the remainder
/// left to right; above 128, the two halves (the first a multiple of 8 long)
/// recursively. Every addition rounds to `T`, as NumPy's accumulators do.
pub fn pairwise_sum<T: Float>(x: &[T]) -> T {
    let n = x.len();
    if n < 8 {
        x.iter().fold(T::ZERO, |s, &v| s + v)
    } else if n <= PW_BLOCKSIZE {
        let mut r = [x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]];
        let full = n - n % 8;
        let mut i = 8;
        while i < full {
            for (j, rj) in r.iter_mut().enumerate() {
                *rj = *rj + x[i + j];
            }
            i += 8;
        }
        let res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        x[i..].iter().fold(res, |s, &v| s + v)
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&x[..n2]) + pairwise_sum(&x[n2..])
    }
}

/// `np.sum(np.square(x))` for a float64 array, in NumPy's order.
pub fn sum_sq_f64(x: impl IntoIterator<Item = f64>) -> f64 {
    let sq: Vec<f64> = x.into_iter().map(|v| v * v).collect();
    pairwise_sum(&sq)
}

/// `np.sum(np.square(a))` for a float32 array `a` (given as the f64 values
/// it converts to exactly): squares and sum in f32, in NumPy's order.
pub fn sum_sq_f32(a: &[f64]) -> f32 {
    let sq: Vec<f32> = a
        .iter()
        .map(|&v| {
            let v = v as f32;
            v * v
        })
        .collect();
    pairwise_sum(&sq)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sequential<T: Float>(x: &[T]) -> T {
        x.iter().fold(T::ZERO, |s, &v| s + v)
    }

    #[test]
    fn short_arrays_sum_left_to_right() {
        // 1e8 + 1 + 1 ... in f32: each 1 is lost against 1e8, left to right.
        let x = [1e8f32, 1.0, 1.0, 1.0, -1e8];
        assert_eq!(pairwise_sum(&x), 0.0);
        assert_eq!(pairwise_sum(&x), sequential(&x));
    }

    #[test]
    fn eight_to_128_use_eight_accumulators() {
        // ulp(1e8) = 8 in f32. Left to right the first three 1s vanish into
        // 1e8 and the last three survive: 3. With eight accumulators,
        // ((1e8 + 1) + (1 + 1)) + ((-1e8 + 1) + (1 + 1)) = 1e8 + -1e8 = 0.
        let x = [1e8f32, 1.0, 1.0, 1.0, -1e8, 1.0, 1.0, 1.0];
        assert_eq!(sequential(&x), 3.0);
        assert_eq!(pairwise_sum(&x), 0.0);
        // The remainder beyond the last full block of 8 is added at the end.
        let mut y = vec![0.0f64; 17];
        y[0] = 1e16;
        y[16] = 1.0;
        y[8] = -1e16;
        assert_eq!(sequential(&y), 1.0);
        assert_eq!(pairwise_sum(&y), 1.0);
        y[16] = 3.0;
        y[1] = 1.0;
        // Pairwise: r0 = 1e16 - 1e16 = 0, r1 = 1, then + 3 = 4; left to right
        // the 1 is lost against 1e16 (ulp 2: 1e16 + 1 rounds to even 1e16).
        assert_eq!(pairwise_sum(&y), 4.0);
        assert_eq!(sequential(&y), 3.0);
    }

    #[test]
    fn matches_an_independent_block_formula() {
        // 20 elements: accumulators j = 0..8 over i = 0 and 8, then 16..20 added.
        let x: Vec<f32> = (0..20).map(|i| 1.0 / (1.0 + i as f32 * 0.37)).collect();
        let mut r = [0f32; 8];
        for (j, rj) in r.iter_mut().enumerate() {
            *rj = x[j] + x[8 + j];
        }
        let mut want = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for v in &x[16..] {
            want += v;
        }
        assert_eq!(pairwise_sum(&x), want);
        // Above 128: split at n/2 rounded down to a multiple of 8.
        let z: Vec<f64> = (0..300).map(|i| (i as f64 * 0.731).sin()).collect();
        assert_eq!(
            pairwise_sum(&z),
            pairwise_sum(&z[..144]) + (pairwise_sum(&z[144..216]) + pairwise_sum(&z[216..]))
        );
    }

    #[test]
    fn f32_squares_round_in_f32() {
        let a = [0.1f32 as f64, 0.7f32 as f64, -0.3f32 as f64];
        let want = ((0.1f32 * 0.1f32) + (0.7f32 * 0.7f32)) + (-0.3f32 * -0.3f32);
        assert_eq!(sum_sq_f32(&a), want);
        let f64_sum: f64 = a.iter().map(|v| v * v).sum();
        assert_ne!(sum_sq_f32(&a) as f64, f64_sum);
    }
}
