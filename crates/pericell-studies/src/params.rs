//! Model parameters shared by several inputs, each declared once — key,
//! unit, default, admissible range and meaning — and used by the run
//! config, the calibration targets, the studies' options and the CLI flags.
//! The bond-law parameters are declared by their law family
//! ([`crate::model`]) and checked by the law itself.

/// One bound of a parameter's range: the value and whether it is allowed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The bound.
    pub value: f64,
    /// Whether the bound itself is admissible.
    pub inclusive: bool,
}

/// A parameter declaration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// Key (without its table), e.g. `interaction_ratio`.
    pub key: &'static str,
    /// SI unit ("" for a ratio).
    pub unit: &'static str,
    /// Default value.
    pub default: f64,
    /// Lower bound, if any.
    pub min: Option<Bound>,
    /// Upper bound, if any.
    pub max: Option<Bound>,
    /// What it means.
    pub doc: &'static str,
}

const fn at_least(value: f64) -> Option<Bound> {
    Some(Bound {
        value,
        inclusive: true,
    })
}

const fn above(value: f64) -> Option<Bound> {
    Some(Bound {
        value,
        inclusive: false,
    })
}

/// Interaction ratio I_r: spheres closer than I_r (r_i + r_j) are bonded.
pub const INTERACTION_RATIO: Param = Param {
    key: "interaction_ratio",
    unit: "",
    default: 1.5,
    min: at_least(1.0),
    max: None,
    doc: "interaction ratio I_r: spheres closer than I_r (r_i + r_j) are bonded",
};

/// Mean particle radius r.
pub const RADIUS: Param = Param {
    key: "radius",
    unit: "m",
    default: 1e-3,
    min: above(0.0),
    max: None,
    doc: "mean particle radius r",
};

/// Relative half-width of the uniform radius distribution.
pub const POLYDISPERSITY: Param = Param {
    key: "polydispersity",
    unit: "",
    default: 0.0,
    min: at_least(0.0),
    max: at_least(0.5),
    doc: "relative half-width p of the radius distribution r (1 ± p)",
};

/// Spheres of a generated packing.
pub const PARTICLES: Param = Param {
    key: "particles",
    unit: "",
    default: 2000.0,
    min: at_least(50.0),
    max: None,
    doc: "spheres of a generated packing",
};

impl Param {
    /// The admissible range in words, e.g. `≥ 1`, `in [0, 0.5]`.
    pub fn range_text(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.unit)
        };
        match (self.min, self.max) {
            (Some(lo), Some(hi)) => format!(
                "in {}{}, {}{}{unit}",
                if lo.inclusive { "[" } else { "(" },
                lo.value,
                hi.value,
                if hi.inclusive { "]" } else { ")" }
            ),
            (Some(lo), None) if lo.value == 0.0 && !lo.inclusive => format!("positive{unit}"),
            (Some(lo), None) => {
                format!(
                    "{} {}{unit}",
                    if lo.inclusive { "≥" } else { ">" },
                    lo.value
                )
            }
            (None, Some(hi)) => {
                format!(
                    "{} {}{unit}",
                    if hi.inclusive { "≤" } else { "<" },
                    hi.value
                )
            }
            (None, None) => "finite".into(),
        }
    }

    /// `Ok(v)` when `v` is finite and in range, else the reason
    /// (`must be …`).
    pub fn check(&self, v: f64) -> Result<f64, String> {
        let lo_ok = self
            .min
            .is_none_or(|b| v > b.value || (b.inclusive && v == b.value));
        let hi_ok = self
            .max
            .is_none_or(|b| v < b.value || (b.inclusive && v == b.value));
        if v.is_finite() && lo_ok && hi_ok {
            Ok(v)
        } else {
            Err(format!("must be {}", self.range_text()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_check_and_read_well() {
        assert_eq!(INTERACTION_RATIO.check(1.0), Ok(1.0));
        assert_eq!(
            INTERACTION_RATIO.check(0.9).unwrap_err(),
            "must be ≥ 1".to_string()
        );
        assert!(INTERACTION_RATIO.check(f64::NAN).is_err());
        assert_eq!(RADIUS.check(0.0).unwrap_err(), "must be positive (m)");
        assert_eq!(POLYDISPERSITY.range_text(), "in [0, 0.5]");
        assert!(POLYDISPERSITY.check(0.5).is_ok() && POLYDISPERSITY.check(0.51).is_err());
    }
}
