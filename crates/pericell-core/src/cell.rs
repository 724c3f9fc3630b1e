//! The periodic cell: a parallelepiped spanned by the columns of `H`.
//!
//! A point `x` has fractional coordinates `s = H⁻¹ x`; the cell is the set
//! `s ∈ [0, 1)³`. The periodic images of `x` are `x + H k` for integer `k`.

use crate::{CoreError, Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// A triclinic periodic cell. `H` holds the edge vectors as columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CellRepr", into = "CellRepr")]
pub struct PeriodicCell {
    h: Mat3,
    h_inv: Mat3,
}

/// Serialized form: the rows of `H`.
#[derive(Serialize, Deserialize)]
struct CellRepr {
    rows: [[f64; 3]; 3],
}

impl TryFrom<CellRepr> for PeriodicCell {
    type Error = CoreError;
    fn try_from(r: CellRepr) -> Result<Self, CoreError> {
        PeriodicCell::new(Mat3::from_fn(|i, j| r.rows[i][j]))
    }
}

impl From<PeriodicCell> for CellRepr {
    fn from(c: PeriodicCell) -> Self {
        CellRepr { rows: c.rows() }
    }
}

impl PeriodicCell {
    /// A cell from its matrix; refuses singular, left-handed or non-finite `H`.
    pub fn new(h: Mat3) -> Result<Self, CoreError> {
        if h.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::NonFinite("cell matrix".into()));
        }
        let det = h.determinant();
        let scale = h.column(0).norm() * h.column(1).norm() * h.column(2).norm();
        if det <= 1e-12 * scale || scale == 0.0 {
            return Err(CoreError::InvalidCell(format!(
                "determinant {det:.3e} must be positive (edge vectors as columns, right-handed)"
            )));
        }
        let h_inv = h
            .try_inverse()
            .ok_or_else(|| CoreError::InvalidCell("matrix is not invertible".into()))?;
        Ok(Self { h, h_inv })
    }

    /// An orthorhombic cell with edges along the axes.
    pub fn orthorhombic(a: f64, b: f64, c: f64) -> Result<Self, CoreError> {
        Self::new(Mat3::from_diagonal(&Vec3::new(a, b, c)))
    }

    /// A cubic cell of edge `c`.
    pub fn cube(c: f64) -> Result<Self, CoreError> {
        Self::orthorhombic(c, c, c)
    }

    /// The cell matrix (columns are the edge vectors).
    pub fn h(&self) -> &Mat3 {
        &self.h
    }

    /// The inverse of the cell matrix.
    pub fn h_inv(&self) -> &Mat3 {
        &self.h_inv
    }

    /// Rows of `H`, for output.
    pub fn rows(&self) -> [[f64; 3]; 3] {
        let h = &self.h;
        [
            [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
            [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
            [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
        ]
    }

    /// Edge vector `d` (0, 1, 2).
    pub fn edge(&self, d: usize) -> Vec3 {
        self.h.column(d).into_owned()
    }

    /// Cell volume `det H`.
    pub fn volume(&self) -> f64 {
        self.h.determinant()
    }

    /// Distances between opposite faces: `w_d = V / |a_e × a_f|`. The
    /// largest sphere that fits and the range of unique nearest images are
    /// set by the smallest of them.
    pub fn widths(&self) -> [f64; 3] {
        let v = self.volume();
        let a = [self.edge(0), self.edge(1), self.edge(2)];
        [
            v / a[1].cross(&a[2]).norm(),
            v / a[2].cross(&a[0]).norm(),
            v / a[0].cross(&a[1]).norm(),
        ]
    }

    /// The narrowest face-to-face width.
    pub fn min_width(&self) -> f64 {
        let w = self.widths();
        w[0].min(w[1]).min(w[2])
    }

    /// `s = H⁻¹ x`.
    pub fn to_fractional(&self, x: &Vec3) -> Vec3 {
        self.h_inv * x
    }

    /// `x = H s`.
    pub fn to_cartesian(&self, s: &Vec3) -> Vec3 {
        self.h * s
    }

    /// Wrap fractional coordinates into `[0, 1)`.
    pub fn wrap_fractional(s: &Vec3) -> Vec3 {
        s.map(wrap_unit)
    }

    /// Wrap a point into the cell.
    pub fn wrap(&self, x: &Vec3) -> Vec3 {
        self.to_cartesian(&Self::wrap_fractional(&self.to_fractional(x)))
    }

    /// The branch vector from `x_i` to the image `k` of `x_j`: `x_j + H k − x_i`.
    pub fn branch(&self, xi: &Vec3, xj: &Vec3, k: [i32; 3]) -> Vec3 {
        xj + self.h * shift_vec(k) - xi
    }

    /// The image shift `k` that makes `x_j + H k − x_i` shortest, and that
    /// branch. Searches the 27 neighbouring images of the rounded fractional
    /// difference, so it is exact for any cell shape whose narrowest width
    /// exceeds twice the returned distance.
    pub fn nearest_image(&self, xi: &Vec3, xj: &Vec3) -> ([i32; 3], Vec3) {
        let ds = self.h_inv * (xj - xi);
        let base = ds.map(|v| -v.round());
        let mut best = ([0i32; 3], Vec3::repeat(f64::INFINITY));
        for a in -1..=1 {
            for b in -1..=1 {
                for c in -1..=1 {
                    let k = [base[0] as i32 + a, base[1] as i32 + b, base[2] as i32 + c];
                    let br = self.branch(xi, xj, k);
                    if br.norm_squared() < best.1.norm_squared() {
                        best = (k, br);
                    }
                }
            }
        }
        best
    }

    /// The cell mapped by a linear map `F`: `H' = F H`.
    pub fn transformed(&self, f: &Mat3) -> Result<Self, CoreError> {
        Self::new(f * self.h)
    }
}

/// `k` as a float vector.
pub fn shift_vec(k: [i32; 3]) -> Vec3 {
    Vec3::new(k[0] as f64, k[1] as f64, k[2] as f64)
}

/// `v − floor(v)`, clamped so the result is in `[0, 1)` even for tiny
/// negative inputs whose wrap rounds up to exactly 1.
pub fn wrap_unit(v: f64) -> f64 {
    let w = v - v.floor();
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}

/// Rotation matrix about a unit axis by `angle` (radians), right-handed.
pub fn rotation(axis: &Vec3, angle: f64) -> Mat3 {
    let ax = nalgebra::Unit::new_normalize(*axis);
    *nalgebra::Rotation3::from_axis_angle(&ax, angle).matrix()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn skewed() -> PeriodicCell {
        PeriodicCell::new(Mat3::new(2.0, 0.3, -0.2, 0.1, 1.8, 0.25, 0.0, -0.15, 2.2)).unwrap()
    }

    #[test]
    fn volume_and_widths_of_cube() {
        let c = PeriodicCell::cube(3.0).unwrap();
        assert!((c.volume() - 27.0).abs() < 1e-12);
        assert_eq!(c.widths(), [3.0, 3.0, 3.0]);
    }

    #[test]
    fn refuses_singular_and_left_handed() {
        assert!(PeriodicCell::new(Mat3::zeros()).is_err());
        assert!(PeriodicCell::orthorhombic(1.0, 1.0, -1.0).is_err());
        assert!(PeriodicCell::new(Mat3::from_element(f64::NAN)).is_err());
    }

    #[test]
    fn nearest_image_through_boundary() {
        let c = PeriodicCell::cube(10.0).unwrap();
        let (k, br) = c.nearest_image(&Vec3::new(0.5, 5.0, 9.8), &Vec3::new(9.7, 5.0, 0.1));
        assert_eq!(k, [-1, 0, 1]);
        assert!((br - Vec3::new(-0.8, 0.0, 0.3)).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn wrap_is_idempotent(x in -50.0..50.0f64, y in -50.0..50.0f64, z in -50.0..50.0f64) {
            let c = skewed();
            let w = c.wrap(&Vec3::new(x, y, z));
            let ww = c.wrap(&w);
            prop_assert!((w - ww).norm() < 1e-9);
            let s = c.to_fractional(&w);
            prop_assert!(s.iter().all(|v| (-1e-12..1.0).contains(v)));
            // The wrapped point is an image of the original.
            let d = c.to_fractional(&(Vec3::new(x, y, z) - w));
            prop_assert!(d.iter().all(|v| (v - v.round()).abs() < 1e-9));
        }

        #[test]
        fn branch_is_invariant_under_rigid_rotation(
            ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in 0.1..1.0f64, angle in -3.0..3.0f64,
            p in proptest::array::uniform6(0.0..1.0f64),
        ) {
            let c = skewed();
            let xi = c.to_cartesian(&Vec3::new(p[0], p[1], p[2]));
            let xj = c.to_cartesian(&Vec3::new(p[3], p[4], p[5]));
            let (k, br) = c.nearest_image(&xi, &xj);
            let r = rotation(&Vec3::new(ax, ay, az), angle);
            let rc = c.transformed(&r).unwrap();
            // Same shift gives the rotated branch.
            let br2 = rc.branch(&(r * xi), &(r * xj), k);
            prop_assert!((br2 - r * br).norm() < 1e-9);
            prop_assert!((rc.volume() - c.volume()).abs() < 1e-9);
        }

        #[test]
        fn branch_follows_a_shear_of_the_cell(
            g in -0.3..0.3f64, e in -0.2..0.2f64,
            p in proptest::array::uniform6(0.0..1.0f64),
        ) {
            let c = skewed();
            let xi = c.to_cartesian(&Vec3::new(p[0], p[1], p[2]));
            let xj = c.to_cartesian(&Vec3::new(p[3], p[4], p[5]));
            let (k, br) = c.nearest_image(&xi, &xj);
            let f = Mat3::new(1.0 + e, g, 0.0, 0.0, 1.0, 0.5 * g, 0.0, 0.0, 1.0 - e);
            let fc = c.transformed(&f).unwrap();
            let br2 = fc.branch(&(f * xi), &(f * xj), k);
            prop_assert!((br2 - f * br).norm() < 1e-9);
        }
    }
}
