//! Number formatting shared by the text writers.

/// The shortest decimal text that parses back to exactly `v` (Rust's
/// formatting is round-trip exact); plain notation for everyday magnitudes,
/// scientific notation for very small or large ones so lines stay short.
/// Non-finite values print as `NaN`, `inf`, `-inf`.
pub(crate) fn fmt_f64(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::fmt_f64;

    #[test]
    fn round_trips_bitwise() {
        let vals = [
            0.1 + 0.2,
            -0.0,
            1.0,
            1e-300,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            123456.789e10,
            -2.5e-5,
            std::f64::consts::PI,
        ];
        for v in vals {
            let s = fmt_f64(v);
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v} -> {s}");
        }
        assert_eq!(fmt_f64(1e-7), "1e-7");
        assert_eq!(fmt_f64(0.25), "0.25");
    }
}
