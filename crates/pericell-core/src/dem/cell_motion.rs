//! Motion of the periodic cell: `H = T H_ref` with the transformation `T`.
//!
//! Each step, with polar decomposition `T = U S` (rotation `U`, symmetric
//! stretch `S`), the prescribed global strain increment `ΔE` is rotated into
//! the cell frame and added to the stretch:
//! `T ← U (S + Uᵀ ΔE U) = T + ΔE U`. The cell deforms but never spins. The
//! recorded small strain in global axes is `E = U (S − I) Uᵀ = T Uᵀ − I`.

use crate::{CoreError, Mat3};
use serde::{Deserialize, Serialize};

/// Polar decomposition `T = U S` via SVD (`T = W Σ Vᵀ`, `U = W Vᵀ`,
/// `S = V Σ Vᵀ`). `T` must have a positive determinant.
pub fn polar_decomposition(t: &Mat3) -> (Mat3, Mat3) {
    let svd = t.svd(true, true);
    let w = svd.u.expect("requested U");
    let vt = svd.v_t.expect("requested Vᵀ");
    let u = w * vt;
    let s = vt.transpose() * Mat3::from_diagonal(&svd.singular_values) * vt;
    (u, 0.5 * (s + s.transpose()))
}

/// The reference cell and its current transformation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellMotion {
    /// Reference cell matrix `H_ref` (the packing's cell).
    pub h_ref: Mat3,
    /// Transformation `T` (identity at the start).
    pub t: Mat3,
}

impl CellMotion {
    /// Identity transformation of `h_ref`.
    pub fn new(h_ref: Mat3) -> Self {
        Self {
            h_ref,
            t: Mat3::identity(),
        }
    }

    /// Current cell matrix `H = T H_ref`.
    pub fn h(&self) -> Mat3 {
        self.t * self.h_ref
    }

    /// Small strain in global axes, `E = sym(T Uᵀ) − I` (zero for a rigid
    /// rotation).
    pub fn strain(&self) -> Mat3 {
        let (u, _) = polar_decomposition(&self.t);
        let e = self.t * u.transpose();
        0.5 * (e + e.transpose()) - Mat3::identity()
    }

    /// Applies the global strain increment `ΔE` (must be symmetric) and
    /// returns the incremental deformation gradient `ΔF = T_{n+1} T_n⁻¹ − I`.
    pub fn advance(&mut self, delta: &Mat3) -> Result<Mat3, CoreError> {
        check_symmetric(delta)?;
        if *delta == Mat3::zeros() {
            return Ok(Mat3::zeros());
        }
        let (u, _) = polar_decomposition(&self.t);
        let inv = self
            .t
            .try_inverse()
            .ok_or_else(|| CoreError::InvalidCell("transformation became singular".into()))?;
        let du = delta * u;
        self.t += du;
        if self.t.determinant().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(CoreError::InvalidCell(
                "the strain increment inverts the cell; prescribe smaller strain".into(),
            ));
        }
        Ok(du * inv)
    }

    /// Rigid rotation `T ← R T`.
    pub fn rotate(&mut self, r: &Mat3) {
        self.t = r * self.t;
    }
}

/// Refuses non-finite or non-symmetric strain increments.
pub(crate) fn check_symmetric(m: &Mat3) -> Result<(), CoreError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::NonFinite("strain increment".into()));
    }
    let asym = (m - m.transpose()).abs().max();
    if asym > 1e-12 * m.abs().max() {
        return Err(CoreError::InvalidParameter {
            name: "delta_strain",
            value: asym,
            reason: "the strain increment must be a symmetric tensor (no spin); symmetrize it",
        });
    }
    Ok(())
}
