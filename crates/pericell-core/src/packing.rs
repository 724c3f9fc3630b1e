//! A periodic packing of spheres: the cell, centres and radii.

use crate::{neighbors::pairs_within, CoreError, Mat3, PeriodicCell, Vec3};
use serde::{Deserialize, Serialize};

/// Spheres in a periodic cell. Centres always lie inside the cell
/// (fractional coordinates in `[0, 1)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Packing {
    cell: PeriodicCell,
    positions: Vec<Vec3>,
    radii: Vec<f64>,
}

/// Overlaps of touching spheres, relative to the mean radius.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OverlapStats {
    /// Pairs whose spheres overlap.
    pub contacts: usize,
    /// Mean overlap `r_i + r_j − d` over overlapping pairs, divided by the mean radius.
    pub mean: f64,
    /// Largest overlap divided by the mean radius.
    pub max: f64,
}

impl Packing {
    /// A packing from centres and radii; centres are wrapped into the cell.
    /// Refuses mismatched lengths, non-finite values and non-positive radii.
    pub fn new(
        cell: PeriodicCell,
        positions: Vec<Vec3>,
        radii: Vec<f64>,
    ) -> Result<Self, CoreError> {
        if positions.len() != radii.len() {
            return Err(CoreError::InvalidParameter {
                name: "radii",
                value: radii.len() as f64,
                reason: "needs one radius per position",
            });
        }
        if positions.is_empty() {
            return Err(CoreError::InvalidParameter {
                name: "particles",
                value: 0.0,
                reason: "a packing needs at least one sphere",
            });
        }
        if positions.iter().any(|x| x.iter().any(|v| !v.is_finite())) {
            return Err(CoreError::NonFinite("sphere centres".into()));
        }
        if let Some(r) = radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            return Err(CoreError::InvalidParameter {
                name: "radius",
                value: *r,
                reason: "radii must be positive and finite",
            });
        }
        // Centres already inside are kept bit for bit (a round trip through
        // fractional coordinates could move them by an ulp).
        let positions = positions
            .iter()
            .map(|x| {
                let s = cell.to_fractional(x);
                if s.iter().all(|v| (0.0..1.0).contains(v)) {
                    *x
                } else {
                    cell.wrap(x)
                }
            })
            .collect();
        Ok(Self {
            cell,
            positions,
            radii,
        })
    }

    /// The periodic cell.
    pub fn cell(&self) -> &PeriodicCell {
        &self.cell
    }

    /// Sphere centres, inside the cell.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Sphere radii.
    pub fn radii(&self) -> &[f64] {
        &self.radii
    }

    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the packing has no spheres (never true for a valid packing).
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Mean radius.
    pub fn mean_radius(&self) -> f64 {
        self.radii.iter().sum::<f64>() / self.len() as f64
    }

    /// Largest radius.
    pub fn max_radius(&self) -> f64 {
        self.radii.iter().cloned().fold(0.0, f64::max)
    }

    /// Total sphere volume over cell volume (overlaps are not subtracted).
    pub fn packing_fraction(&self) -> f64 {
        let vs: f64 = self
            .radii
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .sum();
        vs / self.cell.volume()
    }

    /// Rotate cell and spheres together by the rotation `r` (a rigid motion:
    /// every bond keeps its length and image shift).
    pub fn rotated(&self, r: &Mat3) -> Result<Self, CoreError> {
        let cell = self.cell.transformed(r)?;
        let positions = self.positions.iter().map(|x| r * x).collect();
        Self::new(cell, positions, self.radii.clone())
    }

    /// The first pair (in `(i, j)` order) whose centres are closer than
    /// `fraction` × (r_i + r_j) through the periodic boundary, with their
    /// distance: spheres that overlap that much are one sphere given twice
    /// or a broken file, not a packing.
    pub fn close_pair(&self, fraction: f64) -> Result<Option<(usize, usize, f64)>, CoreError> {
        let rad = &self.radii;
        let max = 2.0 * fraction * self.max_radius();
        let pairs = pairs_within(&self.cell, &self.positions, max, |i, j| {
            fraction * (rad[i] + rad[j])
        })?;
        Ok(pairs
            .first()
            .map(|(i, j, _, b)| (*i as usize, *j as usize, b.norm())))
    }

    /// Largest over smallest radius.
    pub fn radius_ratio(&self) -> f64 {
        let min = self.radii.iter().cloned().fold(f64::INFINITY, f64::min);
        self.max_radius() / min
    }

    /// Overlaps between touching spheres.
    pub fn overlaps(&self) -> Result<OverlapStats, CoreError> {
        let rmax = self.max_radius();
        let rad = &self.radii;
        let pairs = pairs_within(&self.cell, &self.positions, 2.0 * rmax, |i, j| {
            rad[i] + rad[j]
        })?;
        let rm = self.mean_radius();
        let mut sum = 0.0;
        let mut max = 0.0f64;
        for (i, j, _, b) in &pairs {
            let o = rad[*i as usize] + rad[*j as usize] - b.norm();
            sum += o;
            max = max.max(o);
        }
        let contacts = pairs.len();
        Ok(OverlapStats {
            contacts,
            mean: if contacts > 0 {
                sum / contacts as f64 / rm
            } else {
                0.0
            },
            max: max / rm,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_and_measures() {
        let cell = PeriodicCell::cube(10.0).unwrap();
        let p = Packing::new(
            cell,
            vec![Vec3::new(-1.0, 11.0, 5.0), Vec3::new(0.9, 1.0, 5.0)],
            vec![1.0, 1.0],
        )
        .unwrap();
        assert!((p.positions()[0] - Vec3::new(9.0, 1.0, 5.0)).norm() < 1e-12);
        let o = p.overlaps().unwrap();
        assert_eq!(o.contacts, 1);
        assert!((o.mean - 0.1).abs() < 1e-9);
        let phi = 2.0 * 4.0 / 3.0 * std::f64::consts::PI / 1000.0;
        assert!((p.packing_fraction() - phi).abs() < 1e-12);
    }

    #[test]
    fn close_pairs_and_radius_ratio() {
        let cell = PeriodicCell::cube(10.0).unwrap();
        let x = vec![
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(5.0, 5.0, 5.0),
            Vec3::new(9.5, 1.0, 1.0),
        ];
        let p = Packing::new(cell, x, vec![1.0, 1.0, 0.5]).unwrap();
        // Spheres 0 and 2 are 1.5 apart through the boundary, r_0 + r_2 = 1.5.
        assert_eq!(p.close_pair(0.5).unwrap(), None);
        let (i, j, d) = p.close_pair(1.01).unwrap().unwrap();
        assert_eq!((i, j), (0, 2));
        assert!((d - 1.5).abs() < 1e-12);
        assert_eq!(p.radius_ratio(), 2.0);
    }

    #[test]
    fn refuses_bad_input() {
        let cell = PeriodicCell::cube(10.0).unwrap();
        assert!(Packing::new(cell.clone(), vec![Vec3::zeros()], vec![-1.0]).is_err());
        assert!(Packing::new(cell.clone(), vec![Vec3::zeros()], vec![]).is_err());
        assert!(Packing::new(cell, vec![Vec3::new(f64::NAN, 0.0, 0.0)], vec![1.0]).is_err());
    }
}
