//! Fast, seeded standard-normal streams for sampling ES populations.
//!
//! A stream is eight interleaved xoshiro256++ generators (Blackman & Vigna,
//! 2019), seeded from the 256-bit key `derive_seed(seed, path)` of
//! `rpsa_core::rng` through the SplitMix64 mixer, turned into normals by the
//! Box-Muller transform on blocks of 8 pairs: `√(−2 ln u₁) (cos φ, sin φ)`.
//! `ln`, `sin` and `cos` are branch-free polynomials (fdlibm's minimax
//! coefficients for `log`, `__kernel_sin` and `__kernel_cos`) over lane arrays,
//! so the compiler vectorises the whole block. Lane l's pair k is element
//! `16k + l` (cos) and `16k + 8 + l` (sin) of the stream.
//!
//! Every operation is an IEEE-754 add, multiply, divide, square root, integer
//! or bit operation (Rust never fuses a multiply and an add on its own, and no
//! platform libm is called), so a stream gives the same bits whatever the
//! vector width: the SSE2 baseline and the AVX2 / AVX-512 versions chosen at
//! run time agree exactly, and so do all machines. The tests check both.
//!
//! (A vectorised ziggurat on the same generators was tried and measured 1.9 ns
//! per normal against 1.7 ns for this transform with AVX-512, 2.8 against 3.7
//! with AVX2: its 1.5% of draws outside the rectangles, finished lane by lane,
//! cost as much as the rest. `cargo bench -p rpsa-es --bench normal`.)

use rpsa_core::rng::{derive_seed, mix64};

/// Interleaved generators per stream (the vector width of the transform).
pub const LANES: usize = 8;
/// Normals per block: one pair per lane.
pub const BLOCK: usize = 2 * LANES;

const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;
const HALF_BITS: u64 = 0x3FE0_0000_0000_0000;
const MANTISSA: u64 = 0x000F_FFFF_FFFF_FFFF;
/// Mantissa bits of √2: mantissas at or above it are halved (exponent + 1).
const SQRT2_MANTISSA: i64 = 0x0006_A09E_667F_3BCD;
const LN2: f64 = std::f64::consts::LN_2;
const FRAC_PI_2: f64 = std::f64::consts::FRAC_PI_2;

// fdlibm e_log.c
const LG1: f64 = 6.666_666_666_666_735e-1;
const LG2: f64 = 3.999_999_999_940_942e-1;
const LG3: f64 = 2.857_142_874_366_239e-1;
const LG4: f64 = 2.222_219_843_214_978_4e-1;
const LG5: f64 = 1.818_357_216_161_805e-1;
const LG6: f64 = 1.531_383_769_920_937_3e-1;
const LG7: f64 = 1.479_819_860_511_658_6e-1;
// fdlibm k_sin.c
const S1: f64 = -1.666_666_666_666_663_2e-1;
const S2: f64 = 8.333_333_333_322_49e-3;
const S3: f64 = -1.984_126_982_985_795e-4;
const S4: f64 = 2.755_731_370_707_006_8e-6;
const S5: f64 = -2.505_076_025_340_686_3e-8;
const S6: f64 = 1.589_690_995_211_55e-10;
// fdlibm k_cos.c
const C1: f64 = 4.166_666_666_666_66e-2;
const C2: f64 = -1.388_888_888_887_411e-3;
const C3: f64 = 2.480_158_728_947_673e-5;
const C4: f64 = -2.755_731_435_139_066_3e-7;
const C5: f64 = 2.087_572_321_298_175e-9;
const C6: f64 = -1.135_964_755_778_819_5e-11;

/// Natural log of `u ∈ (0, 1]`, u a normal double (fdlibm's reduction to
/// `m ∈ [√½, √2)` and its degree-14 polynomial in `s = f/(2+f)`; error below
/// 1 ulp over the inputs the streams produce).
#[inline(always)]
fn ln_unit(u: f64) -> f64 {
    let bits = u.to_bits();
    let mant = (bits & MANTISSA) as i64;
    let big = mant >= SQRT2_MANTISSA;
    let m = f64::from_bits(mant as u64 | if big { HALF_BITS } else { ONE_BITS });
    // The unbiased exponent, as an exact small integer in f64: biased
    // exponent (+1 when halved) through the 2^52 magic constant.
    let e_biased = (bits >> 52) + big as u64;
    let e = f64::from_bits(0x4330_0000_0000_0000 | e_biased) - (4_503_599_627_370_496.0 + 1023.0);
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let r = z * (LG1 + z * (LG2 + z * (LG3 + z * (LG4 + z * (LG5 + z * (LG6 + z * LG7))))));
    e * LN2 + (f - (hfsq - s * (hfsq + r)))
}

/// `(sin x, cos x)` for `|x| ≤ π/4`.
#[inline(always)]
fn sin_cos_small(x: f64) -> (f64, f64) {
    let z = x * x;
    let s = x + x * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let c = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    (s, c)
}

/// Box-Muller on two 64-bit words: `u₁ ∈ (0, 1]` from the top 52 bits of `a`,
/// the angle `φ = (q + f) π/2` with quadrant q from the low 2 bits of `b` and
/// `f ∈ [−½, ½)` from its top 52 bits.
#[inline(always)]
fn box_muller(a: u64, b: u64) -> (f64, f64) {
    let u1 = 2.0 - f64::from_bits((a >> 12) | ONE_BITS);
    let radius = (-2.0 * ln_unit(u1)).sqrt();
    let f = f64::from_bits((b >> 12) | ONE_BITS) - 1.5;
    let (s, c) = sin_cos_small(f * FRAC_PI_2);
    let q = b & 3;
    // Rotate (cos, sin) by q quarter turns.
    let swap = q & 1 == 1;
    let (c0, s0) = if swap { (s, c) } else { (c, s) };
    let neg_c = ((q + 1) >> 1) & 1;
    let neg_s = q >> 1;
    let cos = f64::from_bits(c0.to_bits() ^ (neg_c << 63));
    let sin = f64::from_bits(s0.to_bits() ^ (neg_s << 63));
    (radius * cos, radius * sin)
}

/// The generators' step of every lane: one implementation per instruction set where the
/// compiler's own vectorisation falls short. Each is the same integer
/// arithmetic, so every one gives the same words.
trait Words {
    /// Whether blocks go two at a time through the transform ([`NormalStream::block2`]).
    const PAIRED: bool;
    /// One xoshiro256++ step of every lane of `s` (`s[w][l]`: word w of lane l).
    fn next(s: &mut [[u64; LANES]; 4]) -> [u64; LANES];
}

/// Plain lane loops: SSE2 and AVX-512 (whose `vprolq` the compiler uses)
/// vectorise them.
struct Portable;

impl Words for Portable {
    const PAIRED: bool = false;

    #[inline(always)]
    fn next(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
        let [s0, s1, s2, s3] = s;
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            out[l] = s0[l]
                .wrapping_add(s3[l])
                .rotate_left(23)
                .wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(45);
        }
        out
    }
}

/// AVX2 has no 64-bit rotate, and for the plain loops the compiler steps the
/// eight generators one by one in scalar registers; here they go four to a
/// register, a rotate being two shifts and an or.
/// `cargo bench -p rpsa-es --bench normal`.
#[cfg(target_arch = "x86_64")]
struct Avx2Words;

#[cfg(target_arch = "x86_64")]
impl Words for Avx2Words {
    const PAIRED: bool = true;

    #[inline(always)]
    fn next(s: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
        use std::arch::x86_64::{
            __m256i, _mm256_add_epi64, _mm256_loadu_si256, _mm256_or_si256, _mm256_slli_epi64,
            _mm256_srli_epi64, _mm256_storeu_si256, _mm256_xor_si256,
        };
        let mut out = [0u64; LANES];
        // SAFETY: `Avx2Words` runs only in `run_on_avx2` for `Isa::Avx2`,
        // which `isa_dispatch!` checked the CPU has; every load and store is
        // of 4 u64 inside an array of 8 (offsets 0 and 4).
        unsafe {
            for h in [0, 4] {
                let ld = |w: &[u64; LANES]| _mm256_loadu_si256(w.as_ptr().add(h).cast::<__m256i>());
                let (s0, s1, s2, s3) = (ld(&s[0]), ld(&s[1]), ld(&s[2]), ld(&s[3]));
                let sum = _mm256_add_epi64(s0, s3);
                let rot23 =
                    _mm256_or_si256(_mm256_slli_epi64::<23>(sum), _mm256_srli_epi64::<41>(sum));
                let word = _mm256_add_epi64(rot23, s0);
                let t = _mm256_slli_epi64::<17>(s1);
                let s2 = _mm256_xor_si256(s2, s0);
                let s3 = _mm256_xor_si256(s3, s1);
                let s1 = _mm256_xor_si256(s1, s2);
                let s0 = _mm256_xor_si256(s0, s3);
                let s2 = _mm256_xor_si256(s2, t);
                let s3 = _mm256_or_si256(_mm256_slli_epi64::<45>(s3), _mm256_srli_epi64::<19>(s3));
                for (w, v) in s.iter_mut().zip([s0, s1, s2, s3]) {
                    _mm256_storeu_si256(w.as_mut_ptr().add(h).cast::<__m256i>(), v);
                }
                _mm256_storeu_si256(out.as_mut_ptr().add(h).cast::<__m256i>(), word);
            }
        }
        out
    }
}

/// A stream of standard normals; see the module docs.
#[derive(Debug, Clone)]
pub struct NormalStream {
    s: [[u64; LANES]; 4],
    buf: [f64; BLOCK],
    /// Next unread index into `buf` (BLOCK: empty).
    pos: usize,
}

impl NormalStream {
    /// The stream `(seed, path...)`.
    pub fn new(seed: u64, path: &[u64]) -> Self {
        Self::from_key(derive_seed(seed, path))
    }

    /// A stream from a 256-bit key.
    pub fn from_key(key: [u8; 32]) -> Self {
        let mut k = [0u64; 4];
        for (w, c) in k.iter_mut().zip(key.chunks_exact(8)) {
            *w = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        }
        let mut s = [[0u64; LANES]; 4];
        #[allow(clippy::needless_range_loop)] // s[w][l] for each lane l
        for l in 0..LANES {
            let mut h = mix64(k[0] ^ mix64(l as u64));
            for w in 0..4 {
                h = mix64(h ^ k[w]);
                s[w][l] = h;
            }
            if (0..4).all(|w| s[w][l] == 0) {
                s[0][l] = 1;
            }
        }
        Self {
            s,
            buf: [0.0; BLOCK],
            pos: BLOCK,
        }
    }

    /// The next 16 normals: lane l's pair goes to `out[l]` and `out[8 + l]`.
    #[inline(always)]
    fn block<W: Words>(&mut self, out: &mut [f64]) {
        let a = W::next(&mut self.s);
        let b = W::next(&mut self.s);
        let (lo, hi) = out[..BLOCK].split_at_mut(LANES);
        for l in 0..LANES {
            let (z1, z2) = box_muller(a[l], b[l]);
            lo[l] = z1;
            hi[l] = z2;
        }
    }

    /// The next two blocks (32 normals) in one pass of 16 lanes: the same
    /// values as two [`block`](Self::block) calls (lanes are independent),
    /// with twice the independent work in flight for the polynomials'
    /// dependency chains.
    #[inline(always)]
    fn block2<W: Words>(&mut self, out: &mut [f64]) {
        const K: usize = 2;
        let mut a = [0u64; K * LANES];
        let mut b = [0u64; K * LANES];
        for k in 0..K {
            a[k * LANES..(k + 1) * LANES].copy_from_slice(&W::next(&mut self.s));
            b[k * LANES..(k + 1) * LANES].copy_from_slice(&W::next(&mut self.s));
        }
        let mut c = [0.0; K * LANES];
        let mut s = [0.0; K * LANES];
        for l in 0..K * LANES {
            (c[l], s[l]) = box_muller(a[l], b[l]);
        }
        for k in 0..K {
            let o = &mut out[k * BLOCK..(k + 1) * BLOCK];
            o[..LANES].copy_from_slice(&c[k * LANES..(k + 1) * LANES]);
            o[LANES..].copy_from_slice(&s[k * LANES..(k + 1) * LANES]);
        }
    }

    #[inline(always)]
    fn fill_generic<W: Words>(&mut self, out: &mut [f64]) {
        let mut out = out;
        // Leftovers of the last block first.
        let take = (BLOCK - self.pos).min(out.len());
        out[..take].copy_from_slice(&self.buf[self.pos..self.pos + take]);
        self.pos += take;
        out = &mut out[take..];
        if W::PAIRED {
            let mut pairs = out.chunks_exact_mut(2 * BLOCK);
            for c in &mut pairs {
                self.block2::<W>(c);
            }
            out = pairs.into_remainder();
        }
        let mut chunks = out.chunks_exact_mut(BLOCK);
        for c in &mut chunks {
            self.block::<W>(c);
        }
        let rest = chunks.into_remainder();
        if !rest.is_empty() {
            let mut buf = [0.0; BLOCK];
            self.block::<W>(&mut buf);
            self.buf = buf;
            rest.copy_from_slice(&self.buf[..rest.len()]);
            self.pos = rest.len();
        }
    }

    /// `out[j] = m[j] + a z_j + b p[j]` with z the next `out.len()` normals
    /// (Algorithm 1 line 8 with `a = σ√(1−c_cov)`, `b = σ√c_cov r`).
    #[inline(always)]
    fn affine_generic<W: Words>(&mut self, out: &mut [f64], m: &[f64], p: &[f64], a: f64, b: f64) {
        assert!(m.len() == out.len() && p.len() == out.len());
        // In L1-sized pieces: normals first, then the affine map while hot.
        for ((o, m), p) in out.chunks_mut(512).zip(m.chunks(512)).zip(p.chunks(512)) {
            self.fill_generic::<W>(o);
            for ((o, &m), &p) in o.iter_mut().zip(m).zip(p) {
                *o = m + a * *o + b * p;
            }
        }
    }

    /// Fills `out` with the next `out.len()` normals.
    pub fn fill(&mut self, out: &mut [f64]) {
        dispatch(Kernel::Fill(self, out));
    }

    /// `out = m + a z + b p`, z the next `out.len()` standard normals.
    pub fn fill_affine(&mut self, out: &mut [f64], m: &[f64], p: &[f64], a: f64, b: f64) {
        dispatch(Kernel::Affine(self, out, m, p, a, b));
    }

    /// The next normal.
    pub fn next_normal(&mut self) -> f64 {
        let mut z = [0.0];
        self.fill_generic::<Portable>(&mut z);
        z[0]
    }
}

enum Kernel<'a> {
    Fill(&'a mut NormalStream, &'a mut [f64]),
    Affine(
        &'a mut NormalStream,
        &'a mut [f64],
        &'a [f64],
        &'a [f64],
        f64,
        f64,
    ),
}

#[inline(always)]
fn run_kernel<W: Words>(k: Kernel<'_>) {
    match k {
        Kernel::Fill(st, out) => st.fill_generic::<W>(out),
        Kernel::Affine(st, out, m, p, a, b) => st.affine_generic::<W>(out, m, p, a, b),
    }
}

/// Instruction sets the sampler is compiled for (all give the same bits):
/// the one dispatch of rpsa-core, re-exported.
pub use rpsa_core::Isa;

rpsa_core::isa_dispatch! {
    /// [`run_kernel`] with the portable generator step, compiled for `isa`
    /// (panics if the CPU lacks it).
    fn run_on_portable(k: Kernel<'_>) => run_kernel::<Portable>;
}

#[cfg(target_arch = "x86_64")]
rpsa_core::isa_dispatch! {
    /// [`run_kernel`] with the AVX2 generator step; called for [`Isa::Avx2`]
    /// only (its other copies are never run).
    fn run_on_avx2(k: Kernel<'_>) => run_kernel::<Avx2Words>;
}

fn run_on(isa: Isa, k: Kernel<'_>) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => run_on_avx2(isa, k),
        _ => run_on_portable(isa, k),
    }
}

fn dispatch(k: Kernel<'_>) {
    run_on(Isa::detect(), k)
}

/// [`NormalStream::fill`] compiled for a given instruction set (tests and
/// benchmarks; panics if the CPU lacks it).
pub fn fill_with(isa: Isa, stream: &mut NormalStream, out: &mut [f64]) {
    run_on(isa, Kernel::Fill(stream, out));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_sin_cos_match_std() {
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        let mut x = 1.0f64;
        for i in 0..200_000u64 {
            // u over many binades, and a dense grid on (0, 1].
            let u = if i % 2 == 0 {
                x *= 0.999_83;
                x
            } else {
                (i as f64) / 200_000.0
            };
            if u < 2f64.powi(-52) {
                continue;
            }
            if u != 1.0 {
                let err = (ln_unit(u) - u.ln()).abs() / u.ln().abs();
                worst.0 = worst.0.max(err);
            } else {
                assert_eq!(ln_unit(u), 0.0);
            }
            let t = (i as f64 / 200_000.0 - 0.5) * FRAC_PI_2;
            let (s, c) = sin_cos_small(t);
            worst.1 = worst.1.max((s - t.sin()).abs());
            worst.2 = worst.2.max((c - t.cos()).abs());
        }
        assert!(worst.0 < 4e-16, "ln relative error {}", worst.0);
        assert!(worst.1 < 2e-16 && worst.2 < 2e-16, "{worst:?}");
    }

    #[test]
    fn every_isa_gives_the_same_bits() {
        let mut reference = vec![0.0; 10_007];
        fill_with(
            Isa::Baseline,
            &mut NormalStream::new(3, &[1, 2]),
            &mut reference,
        );
        for isa in [Isa::Avx2, Isa::Avx512] {
            if !isa.is_available() {
                eprintln!("{isa:?} not available, skipped");
                continue;
            }
            let mut v = vec![0.0; 10_007];
            fill_with(isa, &mut NormalStream::new(3, &[1, 2]), &mut v);
            assert!(
                v.iter()
                    .zip(&reference)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{isa:?} differs from the baseline"
            );
        }
    }

    #[test]
    fn chunking_does_not_change_the_stream() {
        let mut whole = vec![0.0; 1000];
        NormalStream::new(9, &[4]).fill(&mut whole);
        let mut st = NormalStream::new(9, &[4]);
        let mut parts = Vec::new();
        for len in [1usize, 3, 16, 17, 5, 100, 0, 858] {
            let mut v = vec![0.0; len];
            st.fill(&mut v);
            parts.extend(v);
        }
        assert_eq!(parts, whole);
        let mut st = NormalStream::new(9, &[4]);
        assert_eq!(st.next_normal(), whole[0]);
        let m: Vec<f64> = (0..999).map(|j| j as f64).collect();
        let p: Vec<f64> = (0..999).map(|j| 0.5 - j as f64).collect();
        let mut x = vec![0.0; 999];
        st.fill_affine(&mut x, &m, &p, 2.0, 0.25);
        for j in 0..999 {
            assert_eq!(x[j], m[j] + 2.0 * whole[j + 1] + 0.25 * p[j]);
        }
    }

    #[test]
    fn moments_and_tails_are_standard_normal() {
        let n = 4_000_000usize;
        let mut v = vec![0.0; n];
        NormalStream::new(1, &[2, 3]).fill(&mut v);
        let nf = n as f64;
        let mean = v.iter().sum::<f64>() / nf;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / nf;
        let skew = v.iter().map(|x| (x - mean).powi(3)).sum::<f64>() / nf / var.powf(1.5);
        let kurt = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / nf / (var * var);
        // Standard errors: 1/√n ≈ 7e-4, √(2/n) ≈ 1e-3, √(6/n) ≈ 1.7e-3, √(24/n) ≈ 3.5e-3.
        assert!(mean.abs() < 4e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 5e-3, "var {var}");
        assert!(skew.abs() < 1e-2, "skew {skew}");
        assert!((kurt - 3.0).abs() < 2e-2, "kurtosis {kurt}");
        // Tail frequencies against Φ: P(|z| > 1, 2, 3, 4).
        for (t, p) in [
            (1.0, 0.317_310_507_862_914),
            (2.0, 0.045_500_263_896_358),
            (3.0, 0.002_699_796_063_260),
            (4.0, 6.334_248_366_623_996e-5),
        ] {
            let freq = v.iter().filter(|x| x.abs() > t).count() as f64 / nf;
            let se = (p * (1.0 - p) / nf).sqrt();
            assert!(
                (freq - p).abs() < 5.0 * se,
                "P(|z| > {t}) = {freq}, expected {p}"
            );
        }
        // Lag-1 correlation (neighbouring lanes and the cos/sin halves).
        for lag in [1usize, 7, 8, 9, 16] {
            let c = v.windows(lag + 1).map(|w| w[0] * w[lag]).sum::<f64>() / nf;
            assert!(c.abs() < 4e-3, "lag-{lag} correlation {c}");
        }
    }

    #[test]
    fn streams_differ() {
        let mut a = [0.0; 32];
        let mut b = [0.0; 32];
        NormalStream::new(1, &[2, 0]).fill(&mut a);
        NormalStream::new(1, &[2, 1]).fill(&mut b);
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
    }
}
