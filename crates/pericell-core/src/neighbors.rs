//! Cell lists for periodic, possibly triclinic cells.
//!
//! Points are binned by their wrapped fractional coordinates into
//! `n_d = ⌊w_d / r_c⌋` bins per direction (`w_d` the face-to-face width), so
//! every bin is at least `r_c` wide and all neighbours within `r_c` of a
//! point lie in the 27 bins around it. Each neighbouring bin is visited with
//! the integer image shift that its wrap implies; when `n_d < 3` the same bin
//! is visited under different shifts, which are different images, so nothing
//! is counted twice as long as the cell is wider than `2 r_c`.

use crate::{cell::shift_vec, CoreError, PeriodicCell, Vec3};

/// Points sorted into bins of a periodic cell.
pub struct CellList {
    n: [usize; 3],
    /// `start[b]..start[b+1]` indexes `sorted` for bin `b`.
    start: Vec<u32>,
    sorted: Vec<u32>,
    bin_of: Vec<[usize; 3]>,
}

impl CellList {
    /// Bin the points `frac` (fractional coordinates in `[0, 1)`) of `cell`
    /// for neighbour searches up to `cutoff`. Refuses cells narrower than
    /// twice the cutoff, where a point could see two images of a neighbour.
    pub fn new(cell: &PeriodicCell, frac: &[Vec3], cutoff: f64) -> Result<Self, CoreError> {
        let w = cell.widths();
        let wmin = cell.min_width();
        if wmin <= 2.0 * cutoff {
            return Err(CoreError::CellTooSmall {
                width: wmin,
                bond: cutoff,
            });
        }
        let n = w.map(|wd| ((wd / cutoff).floor() as usize).clamp(1, 1024));
        let nb = n[0] * n[1] * n[2];
        let bin_of: Vec<[usize; 3]> = frac
            .iter()
            .map(|s| [0, 1, 2].map(|d| ((s[d] * n[d] as f64) as usize).min(n[d] - 1)))
            .collect();
        let flat = |b: &[usize; 3]| (b[2] * n[1] + b[1]) * n[0] + b[0];
        let mut count = vec![0u32; nb + 1];
        for b in &bin_of {
            count[flat(b) + 1] += 1;
        }
        for i in 0..nb {
            count[i + 1] += count[i];
        }
        let start = count.clone();
        let mut fill = count;
        let mut sorted = vec![0u32; frac.len()];
        for (i, b) in bin_of.iter().enumerate() {
            let f = flat(b);
            sorted[fill[f] as usize] = i as u32;
            fill[f] += 1;
        }
        Ok(Self {
            n,
            start,
            sorted,
            bin_of,
        })
    }

    /// Bins per direction.
    pub fn bins(&self) -> [usize; 3] {
        self.n
    }

    /// Calls `f(j, k)` for every candidate neighbour `j` of point `i` with
    /// the image shift `k` (the image `x_j + H k`). Includes `i` itself
    /// under a zero shift; callers skip it.
    pub fn for_each_candidate(&self, i: usize, mut f: impl FnMut(usize, [i32; 3])) {
        let n = self.n;
        let b = self.bin_of[i];
        for oz in -1i64..=1 {
            let (bz, kz) = wrap_bin(b[2] as i64 + oz, n[2]);
            for oy in -1i64..=1 {
                let (by, ky) = wrap_bin(b[1] as i64 + oy, n[1]);
                for ox in -1i64..=1 {
                    let (bx, kx) = wrap_bin(b[0] as i64 + ox, n[0]);
                    let flat = (bz * n[1] + by) * n[0] + bx;
                    let k = [kx, ky, kz];
                    let (s, e) = (self.start[flat] as usize, self.start[flat + 1] as usize);
                    for &j in &self.sorted[s..e] {
                        f(j as usize, k);
                    }
                }
            }
        }
    }

    /// Points in the order of their bins: iterating particles in this order
    /// keeps neighbours close in memory.
    pub fn bin_order(&self) -> &[u32] {
        &self.sorted
    }
}

fn wrap_bin(b: i64, n: usize) -> (usize, i32) {
    let n = n as i64;
    let k = b.div_euclid(n);
    ((b - k * n) as usize, k as i32)
}

/// A pair `(i, j, k, branch)` with `branch = x_j + H k − x_i`.
pub type ImagePair = (u32, u32, [i32; 3], Vec3);

/// Every pair `i < j` whose image distance is below `cutoff(i, j)` (which
/// must not exceed `max_cutoff`), as `(i, j, k, branch)` with
/// `branch = x_j + H k − x_i`. Positions must lie inside the cell.
/// The result is sorted by `(i, j)`.
pub fn pairs_within(
    cell: &PeriodicCell,
    positions: &[Vec3],
    max_cutoff: f64,
    cutoff: impl Fn(usize, usize) -> f64 + Sync,
) -> Result<Vec<ImagePair>, CoreError> {
    pairs_within_map(
        cell,
        positions,
        max_cutoff,
        cutoff,
        (0, 0, [0; 3], Vec3::zeros()),
        |p| p,
    )
}

/// Calls `f(j, k, branch)` for the pairs `(i, j > i)` of particle `i`
/// closer than `cutoff(i, j)`, in candidate order.
#[inline]
fn visit_pairs(
    list: &CellList,
    frac: &[Vec3],
    h: &crate::Mat3,
    cutoff: &impl Fn(usize, usize) -> f64,
    i: usize,
    mut f: impl FnMut(u32, [i32; 3], Vec3),
) {
    let si = frac[i];
    list.for_each_candidate(i, |j, k| {
        if j <= i {
            return;
        }
        let b = h * (frac[j] + shift_vec(k) - si);
        let c = cutoff(i, j);
        if b.norm_squared() < c * c {
            f(j as u32, k, b);
        }
    });
}

/// Particles per parallel task of [`pairs_within_map`].
const PAIR_CHUNK: usize = 256;

/// [`pairs_within`] with each pair mapped by `map`, written straight into
/// an output of the exact size (a counting pass first), so no per-particle
/// buffers or list of pairs exist beside the result. `fill` only
/// initialises the output; every element is overwritten.
pub fn pairs_within_map<T: Clone + Send + Sync>(
    cell: &PeriodicCell,
    positions: &[Vec3],
    max_cutoff: f64,
    cutoff: impl Fn(usize, usize) -> f64 + Sync,
    fill: T,
    map: impl Fn(ImagePair) -> T + Sync,
) -> Result<Vec<T>, CoreError> {
    use rayon::prelude::*;
    let frac: Vec<Vec3> = positions
        .iter()
        .map(|x| PeriodicCell::wrap_fractional(&cell.to_fractional(x)))
        .collect();
    let list = CellList::new(cell, &frac, max_cutoff)?;
    let h = *cell.h();
    let n = positions.len();
    let counts: Vec<usize> = (0..n.div_ceil(PAIR_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut m = 0;
            for i in c * PAIR_CHUNK..((c + 1) * PAIR_CHUNK).min(n) {
                visit_pairs(&list, &frac, &h, &cutoff, i, |_, _, _| m += 1);
            }
            m
        })
        .collect();
    let total = counts.iter().sum();
    let mut out = vec![fill; total];
    let mut slices = Vec::with_capacity(counts.len());
    let mut rest = out.as_mut_slice();
    for &m in &counts {
        let (a, b) = rest.split_at_mut(m);
        slices.push(a);
        rest = b;
    }
    slices.into_par_iter().enumerate().for_each(|(c, dst)| {
        let mut buf: Vec<(u32, [i32; 3], Vec3)> = Vec::new();
        let mut at = 0;
        for i in c * PAIR_CHUNK..((c + 1) * PAIR_CHUNK).min(n) {
            buf.clear();
            visit_pairs(&list, &frac, &h, &cutoff, i, |j, k, b| buf.push((j, k, b)));
            buf.sort_by_key(|p| p.0);
            for &(j, k, b) in &buf {
                dst[at] = map((i as u32, j, k, b));
                at += 1;
            }
        }
        // Both passes visit the same pairs (one visiting function); a
        // placeholder left over would be a silent wrong bond.
        assert_eq!(at, dst.len(), "pair count and fill disagree");
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RandomStream, Stream};
    use crate::Mat3;

    fn brute(cell: &PeriodicCell, x: &[Vec3], rc: f64) -> Vec<(u32, u32)> {
        let mut v = Vec::new();
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let (_, b) = cell.nearest_image(&x[i], &x[j]);
                if b.norm() < rc {
                    v.push((i as u32, j as u32));
                }
            }
        }
        v
    }

    #[test]
    fn matches_brute_force_in_skewed_cells() {
        for (cutoff, skew) in [(1.0, 0.0), (1.3, 0.4), (2.4, 0.2), (0.6, -0.3)] {
            let cell = PeriodicCell::new(Mat3::new(
                5.0,
                skew * 5.0,
                0.0,
                0.0,
                5.5,
                0.5,
                0.0,
                0.0,
                6.0,
            ))
            .unwrap();
            let mut rng = RandomStream::new(3, Stream::Positions);
            let x: Vec<Vec3> = (0..300)
                .map(|_| cell.to_cartesian(&Vec3::new(rng.uniform(), rng.uniform(), rng.uniform())))
                .collect();
            if cell.min_width() <= 2.0 * cutoff {
                assert!(pairs_within(&cell, &x, cutoff, |_, _| cutoff).is_err());
                continue;
            }
            let got: Vec<(u32, u32)> = pairs_within(&cell, &x, cutoff, |_, _| cutoff)
                .unwrap()
                .iter()
                .map(|p| (p.0, p.1))
                .collect();
            assert_eq!(got, brute(&cell, &x, cutoff), "cutoff {cutoff}");
            for p in pairs_within(&cell, &x, cutoff, |_, _| cutoff).unwrap() {
                let b = cell.branch(&x[p.0 as usize], &x[p.1 as usize], p.2);
                assert!((b - p.3).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn refuses_cells_narrower_than_twice_the_cutoff() {
        let cell = PeriodicCell::cube(2.0).unwrap();
        let x = vec![Vec3::new(0.1, 0.1, 0.1), Vec3::new(1.0, 1.0, 1.0)];
        let e = pairs_within(&cell, &x, 1.0, |_, _| 1.0).unwrap_err();
        assert!(matches!(e, CoreError::CellTooSmall { .. }));
    }
}
