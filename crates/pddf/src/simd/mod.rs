//! The one SIMD layer: which instruction sets the hot loops are built for, how a stage
//! picks its kernels, and the kernels written with intrinsics.
//!
//! Two kinds of kernel:
//! - **Portable loops**, written in independent lanes so the compiler vectorises them,
//!   compiled once for each target of the one list in `vectorised!` (AVX-512, AVX2+FMA,
//!   NEON, and the baseline) by `multiversion`, which picks the best at the first call.
//!   The particle filter's likelihood and resampling passes, the dot products of the
//!   channelizers.
//! - **Intrinsics kernels** ([`avx512`], x86-64 only) where the compiler's own code is
//!   poor: the i8 and f32 batch dot products of the decimators (horizontal sums) and the
//!   motion noise's Box–Muller transform (`getmant`/`getexp`). Each computes what a
//!   portable loop computes, to single-precision rounding, and is tested against it on
//!   machines that have AVX-512.
//!
//! A stage picks its kernels once, when it is built, as RustFFT's planner does: it
//! stores the [`Level`] from [`Level::detect`] and branches on it in its hot loop, with
//! no feature check per call. `PDDF_SIMD=portable` in the environment makes
//! [`Level::detect`] give [`Level::Portable`], so a machine with AVX-512 can measure
//! and test the portable path too (`cargo bench` prints both).

#[cfg(target_arch = "x86_64")]
pub mod avx512;

/// Proof that this processor has AVX-512 F, BW and VL; only [`Level::detect`] makes one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Avx512(());

/// The kernels a stage uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// The portable loops only (multiversioned).
    Portable,
    /// The AVX-512 intrinsics kernels where there are some, else the portable loops.
    Avx512(Avx512),
}

impl Level {
    /// The best level this processor runs (detected once per process), or
    /// [`Level::Portable`] when `PDDF_SIMD=portable` is set.
    pub fn detect() -> Level {
        static LEVEL: std::sync::OnceLock<Level> = std::sync::OnceLock::new();
        *LEVEL.get_or_init(|| {
            if std::env::var("PDDF_SIMD").is_ok_and(|v| v.eq_ignore_ascii_case("portable")) {
                return Level::Portable;
            }
            #[cfg(target_arch = "x86_64")]
            if is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512bw")
                && is_x86_feature_detected!("avx512vl")
            {
                return Level::Avx512(Avx512(()));
            }
            Level::Portable
        })
    }

    /// What the level is, for benchmarks and logs.
    pub fn describe(self) -> &'static str {
        match self {
            Level::Portable => "portable loops (multiversioned; no AVX-512 intrinsics)",
            Level::Avx512(_) => "AVX-512 intrinsics kernels where written, portable loops elsewhere",
        }
    }
}

/// Compiles a function once for each of the project's SIMD targets and picks the best at
/// run time: the one list of targets (`multiversion`'s `targets`), used by every portable
/// hot loop. Doc comments and other attributes before `fn` are kept.
macro_rules! vectorised {
    ($(#[$m:meta])* $v:vis fn $($rest:tt)*) => {
        $(#[$m])*
        #[multiversion::multiversion(targets(
            "x86_64+avx512f+avx512bw+avx512vl+avx2+fma",
            "x86_64+avx2+fma",
            "aarch64+neon"
        ))]
        $v fn $($rest)*
    };
}
pub(crate) use vectorised;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detection_is_stable_and_described() {
        let a = Level::detect();
        assert_eq!(a, Level::detect());
        assert!(!a.describe().is_empty());
    }
}
