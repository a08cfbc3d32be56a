//! Run-time CPU feature tests for code compiled a second time for newer CPUs.
//!
//! The simulator's renderer (on one thread) and the detector's quad fit and edge
//! refinement (on any thread count) have a second build for x86-64-v3 (AVX2, FMA, BMI1/2,
//! LZCNT, POPCNT, SSE3-4.2), picked when the CPU has those features: the same code, so the
//! same frames and detections bit for bit (Rust never fuses a multiply and an add by
//! itself, and keeps the order of every sum). A portable binary then runs the faster code
//! where it can, and the baseline code elsewhere (ARM, older x86).

/// Environment variable that, when set (to anything), keeps the baseline code on any CPU
/// (to compare the two, or to rule the faster one out when hunting a problem).
pub const NO_SIMD_ENV: &str = "TAGNAV_NO_SIMD";

/// Whether this CPU has every x86-64-v3 feature the second build uses and
/// [`NO_SIMD_ENV`] is not set; tested once per process.
#[cfg(target_arch = "x86_64")]
pub fn has_x86_64_v3() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| {
        std::env::var_os(NO_SIMD_ENV).is_none()
            && std::arch::is_x86_feature_detected!("avx")
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("lzcnt")
            && std::arch::is_x86_feature_detected!("popcnt")
            && std::arch::is_x86_feature_detected!("sse3")
            && std::arch::is_x86_feature_detected!("ssse3")
            && std::arch::is_x86_feature_detected!("sse4.1")
            && std::arch::is_x86_feature_detected!("sse4.2")
    })
}

/// Whether the x86-64-v3 build runs here (never off x86-64).
pub fn fast_path_active() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        has_x86_64_v3()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines an `unsafe fn` (a free function or a method) compiled for x86-64-v3, on
/// x86-64 only: the one place the feature list of the second builds is written (it must
/// match [`has_x86_64_v3`]'s tests). The function's body is the portable build's, called
/// through an `#[inline(always)]` function so that it is compiled inside each build:
///
/// ```ignore
/// tagnav_core::x86_64_v3! {
///     /// `work` compiled for x86-64-v3.
///     unsafe fn work_v3(x: &mut [f32]) {
///         work(x)
///     }
/// }
/// ```
///
/// The one call of it, `unsafe` (with `#[allow(unsafe_code)]` and a `SAFETY` comment),
/// follows a [`has_x86_64_v3`] test: these dispatch sites are the workspace's only unsafe
/// code.
#[macro_export]
macro_rules! x86_64_v3 {
    ($(#[$attr:meta])* $vis:vis unsafe fn $($rest:tt)*) => {
        $(#[$attr])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx,avx2,bmi1,bmi2,fma,lzcnt,popcnt,sse3,ssse3,sse4.1,sse4.2")]
        // (Declaring an `unsafe fn` is unsafe code: its callers must have tested the CPU.)
        #[allow(unsafe_code)]
        $vis unsafe fn $($rest)*
    };
}
