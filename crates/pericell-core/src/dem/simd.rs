//! The instruction set the engine's bond and particle passes run on.
//!
//! Both passes are written once, as lane arithmetic (`dem::lanes`) with no
//! fused operation, and compiled three times: portable (SSE2 on x86-64),
//! AVX2, and AVX-512 (F, VL, DQ: 32 vector registers, masked moves and
//! 64-bit integer ↔ `f64` conversions; the lanes stay four wide). Each
//! IEEE operation is the same in all three, so results are bitwise equal;
//! the tests run every level the CPU has against the portable one.
//!
//! The engine uses the best level the CPU has (detected at run time, never
//! assumed at compile time), or a lower one chosen with [`set_simd`]
//! (`pericell bench --simd`), so the levels can be timed against each
//! other on one machine.

use crate::CoreError;
use std::sync::atomic::{AtomicU8, Ordering::Relaxed};

/// An instruction set level of the engine's passes, lowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdLevel {
    /// The baseline of the target (SSE2 on x86-64).
    Portable,
    /// AVX2 (x86-64).
    Avx2,
    /// AVX-512 F + VL + DQ (x86-64).
    Avx512,
}

impl SimdLevel {
    /// Every level, lowest first.
    pub const ALL: [SimdLevel; 3] = [Self::Portable, Self::Avx2, Self::Avx512];

    /// The name `pericell bench --simd` takes and reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Portable => "portable",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    /// The level called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == name)
    }

    /// Whether this CPU can run the level (std caches the detection, so
    /// this is a load and a bit test).
    #[inline]
    pub fn supported(self) -> bool {
        match self {
            Self::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The levels this CPU can run, lowest first.
    pub fn available() -> Vec<SimdLevel> {
        Self::ALL.into_iter().filter(|l| l.supported()).collect()
    }

    /// The highest level this CPU can run (no allocation: the engine asks
    /// at every step).
    pub fn best() -> SimdLevel {
        Self::ALL
            .into_iter()
            .rev()
            .find(|l| l.supported())
            .unwrap_or(Self::Portable)
    }
}

/// The level [`set_simd`] chose, as `1 + index in ALL`; 0 for the best.
static CHOSEN: AtomicU8 = AtomicU8::new(0);

/// Makes every engine of this process run on `level` from its next step
/// on (results do not change, only the speed).
pub fn set_simd(level: SimdLevel) -> Result<(), CoreError> {
    if !level.supported() {
        return Err(CoreError::UnsupportedSimd {
            requested: level.name(),
            best: SimdLevel::best().name(),
        });
    }
    let index = SimdLevel::ALL.iter().position(|&l| l == level).unwrap_or(0);
    CHOSEN.store(index as u8 + 1, Relaxed);
    Ok(())
}

/// The level the engine runs on: the one [`set_simd`] chose, else the
/// best this CPU has.
pub fn simd() -> SimdLevel {
    match CHOSEN.load(Relaxed) {
        0 => SimdLevel::best(),
        k => SimdLevel::ALL[usize::from(k - 1)],
    }
}

/// Defines `$name(level, args…)`, which runs the portable function
/// `$body(args…)` compiled for `level`: through `unsafe` copies of it that
/// enable the level's target features (x86-64). A level the CPU lacks runs
/// the portable code, which keeps the call sound whatever `level` says.
macro_rules! simd_levels {
    ($(#[$doc:meta])* $vis:vis fn $name:ident [$($gen:tt)*]
     ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:ident) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name<$($gen)*>(level: $crate::dem::simd::SimdLevel, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn avx2<$($gen)*>($($arg: $ty),*) -> $ret {
                $body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,avx512f,avx512vl,avx512dq")]
            #[allow(clippy::too_many_arguments)]
            unsafe fn avx512<$($gen)*>($($arg: $ty),*) -> $ret {
                $body($($arg),*)
            }
            use $crate::dem::simd::SimdLevel;
            match level {
                // SAFETY: the CPU has the features the copy is compiled for.
                #[cfg(target_arch = "x86_64")]
                l @ SimdLevel::Avx512 if l.supported() => unsafe { avx512($($arg),*) },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                l @ SimdLevel::Avx2 if l.supported() => unsafe { avx2($($arg),*) },
                _ => $body($($arg),*),
            }
        }
    };
}
pub(crate) use simd_levels;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_levels_are_ordered() {
        for l in SimdLevel::ALL {
            assert_eq!(SimdLevel::from_name(l.name()), Some(l));
        }
        assert_eq!(SimdLevel::from_name("avx"), None);
        let available = SimdLevel::available();
        assert_eq!(available[0], SimdLevel::Portable);
        assert!(available.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(SimdLevel::best(), *available.last().unwrap());
        assert!(SimdLevel::ALL
            .iter()
            .all(|l| available.contains(l) == l.supported()));
    }
}
