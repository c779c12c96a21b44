//! The one place that picks an instruction set: every vectorised kernel of the crate (the
//! phase-shift decoder, the fused decoder, FTP's row kernels) runs through [`run`].
//!
//! A kernel is plain `#[inline(always)]` Rust written so that LLVM vectorises it (fixed-size
//! blocks, branch-free selects); [`run`] calls it inside one of three functions that differ
//! only in their `#[target_feature]` set, so the same source is compiled three times:
//!
//! | [`SimdPath`] | instructions | lanes of `f32` ([`Kernel::run`]'s `LANES`) |
//! |---|---|---|
//! | `Avx512` | AVX-512 F/BW/VL/DQ + AVX2 + FMA | 16 |
//! | `Avx2` | AVX2 + FMA | 8 |
//! | `Portable` | the baseline target (SSE2 on x86-64) | 8 |
//!
//! The path is chosen at run time ([`SimdPath::detect`]), never by `-C target-cpu`, so one
//! released binary runs on every x86-64 and uses what the CPU has. The kernels are plain IEEE
//! arithmetic in source order (Rust never contracts `a * b + c` into an FMA by itself), so the
//! three builds give bit-identical results (tested in each kernel's module).
//!
//! The `#[target_feature]` functions are safe functions (target_feature 1.1); calling one from
//! code compiled without those features is the single `unsafe` operation of the crate, made
//! sound by checking the CPU first.
#![allow(unsafe_code)]

/// Which compiled version of a kernel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SimdPath {
    /// The baseline target (SSE2 on x86-64), portable everywhere.
    Portable,
    /// AVX2 + FMA instructions enabled (x86-64 only).
    Avx2,
    /// AVX-512 F/BW/VL/DQ on top of AVX2 + FMA (x86-64 only): 16 lanes and mask registers.
    Avx512,
}

impl SimdPath {
    /// Every path, slowest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Portable, SimdPath::Avx2, SimdPath::Avx512];

    /// The best path this CPU supports.
    pub fn detect() -> Self {
        if SimdPath::Avx512.is_supported() {
            SimdPath::Avx512
        } else if SimdPath::Avx2.is_supported() {
            SimdPath::Avx2
        } else {
            SimdPath::Portable
        }
    }

    /// True when this CPU can run the path.
    pub fn is_supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let avx2 = has!("avx2") && has!("fma");
            match self {
                SimdPath::Portable => true,
                SimdPath::Avx2 => avx2,
                SimdPath::Avx512 => {
                    avx2 && has!("avx512f")
                        && has!("avx512bw")
                        && has!("avx512vl")
                        && has!("avx512dq")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == SimdPath::Portable
        }
    }

    /// `f32` lanes of one vector on this path (the block size kernels use).
    pub fn lanes(self) -> usize {
        match self {
            SimdPath::Avx512 => 16,
            _ => 8,
        }
    }

    /// The name used on the command line and in bench output (`portable`, `avx2`, `avx512`).
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Portable => "portable",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }
}

/// A vectorisable kernel: its body is compiled once per [`SimdPath`].
///
/// Implementations mark [`Kernel::run`] `#[inline(always)]`, so that its body (and everything
/// it inlines) is compiled inside [`run`]'s `#[target_feature]` functions.
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// Runs the kernel with blocks of `LANES` pixels (one vector of `f32` on the path).
    fn run<const LANES: usize>(self) -> Self::Output;
}

/// Runs `kernel` compiled for `path`.
///
/// # Panics
/// If this CPU does not support `path` (check with [`SimdPath::is_supported`]).
#[inline]
pub fn run<K: Kernel>(path: SimdPath, kernel: K) -> K::Output {
    assert!(path.is_supported(), "SIMD path {path:?} not supported by this CPU");
    match path {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU supports AVX-512 F/BW/VL/DQ, AVX2 and FMA (asserted above).
        SimdPath::Avx512 => unsafe { avx512(kernel) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU supports AVX2 and FMA (asserted above).
        SimdPath::Avx2 => unsafe { avx2(kernel) },
        _ => kernel.run::<8>(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,avx2,fma")]
fn avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<16>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<8>()
}

/// A kernel that does not depend on the block size: a closure, run by [`run`] like any other
/// (it is inlined into the `#[target_feature]` function, so its body is compiled there).
pub struct Plain<F>(pub F);

impl<R, F: FnOnce() -> R> Kernel for Plain<F> {
    type Output = R;
    #[inline(always)]
    fn run<const LANES: usize>(self) -> R {
        (self.0)()
    }
}

/// Defines `$name(path, args…)`, which runs the `#[inline(always)]` function `$kernel(args…)`
/// through [`run`] as a [`Plain`] kernel.
macro_rules! simd_fn {
    ($(#[$doc:meta])* fn $name:ident = $kernel:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        fn $name(path: $crate::simd::SimdPath, $($arg: $ty),*) $(-> $ret)? {
            $crate::simd::run(path, $crate::simd::Plain(#[inline(always)] move || $kernel($($arg),*)))
        }
    };
}
pub(crate) use simd_fn;
