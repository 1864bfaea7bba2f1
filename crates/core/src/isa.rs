//! One instruction-set dispatch for the hand-written kernels of every crate.
//!
//! A kernel is written once as an `#[inline(always)]` generic function; the
//! [`isa_dispatch!`](crate::isa_dispatch) macro compiles it again inside safe
//! `#[target_feature]` functions for AVX2 and AVX-512 and picks one at run
//! time. The builds differ only in vector width: Rust never contracts
//! `a * b + c` into a fused multiply-add, so every build gives the same bits
//! (each crate's kernels have a test that says so).

use std::sync::OnceLock;

/// Instruction sets a kernel is compiled for, narrowest first (all give the
/// same bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
    /// AVX2 with FMA (x86-64).
    Avx2,
    /// AVX-512 F/DQ/VL, with AVX2 and FMA (x86-64).
    Avx512,
}

impl Isa {
    /// Every instruction set, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The widest one this CPU runs (detected once per process).
    pub fn detect() -> Self {
        static ISA: OnceLock<Isa> = OnceLock::new();
        *ISA.get_or_init(detect_uncached)
    }

    /// Whether this CPU runs it.
    pub fn is_available(self) -> bool {
        self <= Self::detect()
    }

    /// Every instruction set this CPU runs, the baseline first.
    pub fn available() -> Vec<Self> {
        Self::ALL.into_iter().filter(|i| i.is_available()).collect()
    }

    /// Short lower-case name: `baseline`, `avx2`, `avx512`.
    pub const fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

#[cfg(target_arch = "x86_64")]
fn detect_uncached() -> Isa {
    use std::arch::is_x86_feature_detected as has;
    let avx2 = has!("avx2") && has!("fma");
    if avx2 && has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
        Isa::Avx512
    } else if avx2 {
        Isa::Avx2
    } else {
        Isa::Baseline
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect_uncached() -> Isa {
    Isa::Baseline
}

/// Defines `fn NAME(isa: Isa, args...) -> R` that runs the `#[inline(always)]`
/// function `BODY(args...)` compiled for `isa`: the baseline build, or one
/// inside a safe `#[target_feature]` function for AVX2 (`avx2,fma`) or
/// AVX-512 (`avx512f,avx512dq,avx512vl,avx2,fma`).
///
/// The defined function is safe: it checks [`Isa::is_available`] (one
/// cached load) and panics when the CPU lacks `isa`, so pass
/// [`Isa::detect`] or a member of [`Isa::available`].
///
/// ```
/// #[inline(always)]
/// fn twice(x: &mut [f32]) {
///     x.iter_mut().for_each(|v| *v *= 2.0);
/// }
/// rpsa_core::isa_dispatch! {
///     /// `twice` for an instruction set.
///     fn twice_isa(x: &mut [f32]) => twice;
/// }
/// let mut v = [1.0, 2.0];
/// twice_isa(rpsa_core::Isa::detect(), &mut v);
/// assert_eq!(v, [2.0, 4.0]);
/// ```
#[macro_export]
macro_rules! isa_dispatch {
    ($(#[$attr:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:path;) => {
        $(#[$attr])*
        #[inline(always)]
        $vis fn $name(isa: $crate::isa::Isa, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) $(-> $ret)? {
                $body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
            fn avx512($($arg: $ty),*) $(-> $ret)? {
                $body($($arg),*)
            }
            assert!(isa.is_available(), "{isa} is not available on this CPU");
            match isa {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `is_available` just checked that this CPU has AVX2 and FMA.
                $crate::isa::Isa::Avx2 => unsafe { avx2($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `is_available` just checked that this CPU has AVX-512 F/DQ/VL, AVX2 and FMA.
                $crate::isa::Isa::Avx512 => unsafe { avx512($($arg),*) },
                _ => $body($($arg),*),
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[inline(always)]
    fn sum_sq(x: &[f64], out: &mut f64) -> usize {
        *out = x.iter().map(|v| v * v).sum();
        x.len()
    }

    crate::isa_dispatch! {
        fn sum_sq_isa(x: &[f64], out: &mut f64) -> usize => sum_sq;
    }

    #[test]
    fn available_is_a_prefix_ending_at_detect() {
        let a = Isa::available();
        assert_eq!(a[0], Isa::Baseline);
        assert_eq!(*a.last().unwrap(), Isa::detect());
        assert_eq!(&Isa::ALL[..a.len()], &a[..]);
        assert!(Isa::Baseline.is_available());
        assert_eq!(Isa::Avx512.name(), "avx512");
    }

    #[test]
    fn dispatch_gives_the_same_bits_on_every_available_isa() {
        let x: Vec<f64> = (0..1001).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut want = 0.0;
        assert_eq!(sum_sq_isa(Isa::Baseline, &x, &mut want), 1001);
        for isa in Isa::available() {
            let mut got = 0.0;
            sum_sq_isa(isa, &x, &mut got);
            assert_eq!(got.to_bits(), want.to_bits(), "{isa}");
        }
    }

    #[test]
    fn an_unavailable_isa_panics_instead_of_running() {
        if let Some(&isa) = Isa::ALL.iter().find(|i| !i.is_available()) {
            let r = std::panic::catch_unwind(|| sum_sq_isa(isa, &[1.0], &mut 0.0));
            assert!(r.is_err(), "{isa} ran on a CPU without it");
        } else {
            eprintln!("every ISA is available here; nothing to check");
        }
    }
}

/// The machine a run's numbers were computed on, as far as its bits depend on
/// it: the instruction set (a SAC-using run rounds differently on AVX2 and
/// AVX-512, through gemm's kernels) and the CPU's model name.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Machine {
    /// [`Isa::name`] of [`Isa::detect`].
    pub isa: String,
    /// `model name` of `/proc/cpuinfo` (Linux), else the target architecture.
    pub cpu: String,
}

impl Machine {
    /// This machine (detected once per process).
    pub fn this() -> &'static Machine {
        static M: OnceLock<Machine> = OnceLock::new();
        M.get_or_init(|| Machine {
            isa: Isa::detect().name().to_string(),
            cpu: cpu_model(),
        })
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

#[cfg(test)]
mod machine_tests {
    use super::*;

    #[test]
    fn this_machine_names_the_detected_isa_and_a_cpu() {
        let m = Machine::this();
        assert_eq!(m.isa, Isa::detect().name());
        assert!(!m.cpu.is_empty());
        let json = serde_json::to_string(m).unwrap();
        let back: Machine = serde_json::from_str(&json).unwrap();
        assert_eq!(&back, m);
    }
}
