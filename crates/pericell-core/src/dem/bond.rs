//! The forms of one bond: its public state ([`BondData`]), the engine's
//! constant geometry ([`BondGeom`]) and kinematic history ([`BondHist`]),
//! and the output of the bond pass ([`BondOut`]).
//!
//! They sit apart from `state` so that the numbering (`dem::order`) and the
//! sweep plan (`dem::sweep`), which the state holds, can read bonds without
//! importing the state back: imports among these files go one way.

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// Geometry and kinematic history of one bond (its law state is stored
/// apart, in the engine's `Vec<L::State>`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BondData {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Image shift `k` of `j`, as floats (exact small integers).
    pub shift: Vec3,
    /// Initial length `l0` (m).
    pub l0: f64,
    /// Cross-section `A` (m²).
    pub area: f64,
    /// Branch vector at the last update (gives the old normal and the
    /// relative displacement of this step).
    pub branch: Vec3,
    /// Elastic shear strain vector, carried with the bond frame.
    pub shear: Vec3,
}

/// Constant geometry of a bond, as the engine stores it (32 bytes; see
/// [`BondData`] for the public form). Derived values such as `1/l0` are
/// recomputed each step rather than stored: the bond pass is bound by
/// arithmetic less than by memory traffic, and the recomputed value is
/// bitwise the stored one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BondGeom {
    pub i: u32,
    pub j: u32,
    pub l0: f64,
    pub area: f64,
    /// Image shift `k` of `j`.
    pub shift: [i8; 3],
}

impl BondGeom {
    /// The geometry of a bond.
    pub fn new(i: u32, j: u32, l0: f64, area: f64, shift: [i8; 3]) -> Self {
        Self {
            i,
            j,
            l0,
            area,
            shift,
        }
    }

    /// `1/l0`.
    #[inline(always)]
    pub fn inv_l0(&self) -> f64 {
        1.0 / self.l0
    }

    /// The shift as floats, exactly as [`BondData::shift`].
    #[inline(always)]
    pub fn shift_vec(&self) -> Vec3 {
        let k = self.shift;
        Vec3::new(k[0] as f64, k[1] as f64, k[2] as f64)
    }
}

/// Kinematic history of a bond, rewritten every step; kept apart from the
/// constant [`BondGeom`] so only these 48 bytes are written back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BondHist {
    /// Branch vector at the last update.
    pub branch: Vec3,
    /// Elastic shear strain vector, carried with the bond frame.
    pub shear: Vec3,
}

impl BondHist {
    /// The history of a bond.
    pub fn new(branch: Vec3, shear: Vec3) -> Self {
        Self { branch, shear }
    }
}

/// Per-bond output of the kinematics pass.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BondOut {
    /// Force on `i` (on `j` it is `−force`).
    pub force: Vec3,
    /// Torque on both `i` and `j`, `(l/2) × f`.
    pub torque: Vec3,
}

impl BondOut {
    /// `[force, torque]` as six numbers.
    #[inline(always)]
    pub(crate) fn as_array(&self) -> [f64; 6] {
        let (f, t) = (&self.force, &self.torque);
        [f.x, f.y, f.z, t.x, t.y, t.z]
    }
}
