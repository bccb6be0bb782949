//! Instruction-set dispatch: the vector instruction set of this CPU (or `CRASHMC_ISA`) and
//! [`with_isa!`], which compiles a block once per set.

use std::sync::OnceLock;

/// The instruction sets the lane kernels are compiled for; each gives the same bits.
/// `Isa::ALL` lists them best first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 F/DQ/VL: a lane group is one zmm register.
    Avx512,
    /// AVX2: two ymm registers.
    Avx2,
    /// The x86-64 baseline (SSE2), or any other architecture.
    Baseline,
}

impl Isa {
    pub const ALL: [Isa; 3] = [Isa::Avx512, Isa::Avx2, Isa::Baseline];

    pub const fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }

    /// Whether this CPU runs it.
    pub fn supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq") && is_x86_feature_detected!("avx512vl")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx512 | Isa::Avx2 => false,
            Isa::Baseline => true,
        }
    }
}

/// The instruction set the lane kernels use: the best this CPU has, or the one the
/// `CRASHMC_ISA` environment variable names (`avx512`, `avx2`, `baseline`) if this CPU has it.
/// Read once per process.
pub fn isa() -> Isa {
    static ISA: OnceLock<Isa> = OnceLock::new();
    *ISA.get_or_init(|| {
        let wanted = std::env::var("CRASHMC_ISA").ok();
        Isa::ALL.into_iter().filter(|i| wanted.as_deref().is_none_or(|w| w == i.name())).find(|i| i.supported()).unwrap_or(Isa::Baseline)
    })
}

/// Runs a block compiled for the instruction set `$isa` (one this CPU supports): the block
/// becomes the body of three functions, two with `#[target_feature]` for AVX-512 and AVX2 and
/// one plain, so that its lane loops (inlined into it) vectorize for the set that runs.
/// Closures do not take on target features, hence a macro; its functions cannot use the
/// caller's generics (the generic lane driver below spells its three functions out).
///
/// ```text
/// with_isa!(isa; rng: &mut LaneRng = rng, out: &mut [f64] = out => { fill(rng, out) })
/// with_isa!(isa; x: &[f64] = x; f64 => { x.iter().sum() })  // a block with a value
/// ```
macro_rules! with_isa {
    ($isa:expr; $($arg:ident: $ty:ty = $val:expr),+ => $body:block) => {
        $crate::simd::with_isa!($isa; $($arg: $ty = $val),+; () => $body)
    };
    ($isa:expr; $($arg:ident: $ty:ty = $val:expr),+; $ret:ty => $body:block) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,avx")]
        unsafe fn avx512($($arg: $ty),*) -> $ret $body
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,avx")]
        unsafe fn avx2($($arg: $ty),*) -> $ret $body
        #[inline(always)]
        fn baseline($($arg: $ty),*) -> $ret $body
        match $isa {
            // SAFETY: the caller passes an instruction set this CPU supports.
            #[cfg(target_arch = "x86_64")]
            $crate::simd::isa::Isa::Avx512 => unsafe { avx512($($val),*) },
            #[cfg(target_arch = "x86_64")]
            $crate::simd::isa::Isa::Avx2 => unsafe { avx2($($val),*) },
            _ => baseline($($val),*),
        }
    }};
}
pub(crate) use with_isa;
