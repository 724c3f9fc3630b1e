//! The one-thread step as one sweep: bond chunks in order, and after each
//! the particle chunks whose bonds are all done, moved while their bonds'
//! forces are still in cache.
//!
//! Bonds are sorted by their first end `i`, and `i < j` (`dem::order`). A
//! particle's bonds are its `i`-side ones and `j`-side ones of particles
//! before it, so particle chunk `q` (particles `[qC, (q+1)C)`) has all its
//! forces once the bonds with `i < (q+1)C` are done; every later bond has
//! both ends past the chunk, so moving it then changes nothing they read.
//! The bond chunks, the particle chunks and the order their sums are added
//! in are those of the two-pass step, so results are bitwise the same; only
//! the forces no longer make a round trip through memory (48 bytes per
//! bond written by one pass and read back by the other, out of cache at
//! N ≥ 10⁴).

use super::{bond::BondGeom, CHUNK};

/// For particle chunk `q`, the number of bonds (a prefix) that must be done
/// before it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPlan {
    pub(crate) done_before: Vec<usize>,
}

impl SweepPlan {
    /// The plan for `particles` particles and `bonds`, or `None` where the
    /// bonds are not sorted by `i` with `i < j` (then the sweep would
    /// move a particle a later bond still reads).
    pub(crate) fn new(bonds: &[BondGeom], particles: usize) -> Option<Self> {
        let ordered = bonds.iter().all(|b| b.i < b.j) && bonds.windows(2).all(|w| w[0].i <= w[1].i);
        ordered.then(|| Self {
            done_before: (0..particles.div_ceil(CHUNK))
                .map(|q| {
                    let end = ((q + 1) * CHUNK).min(particles);
                    bonds.partition_point(|b| (b.i as usize) < end)
                })
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bond(i: u32, j: u32) -> BondGeom {
        BondGeom::new(i, j, 1.0, 1.0, [0; 3])
    }

    #[test]
    fn plan_counts_the_bonds_before_each_chunk_end() {
        let n = 2 * CHUNK + 5;
        let c = CHUNK as u32;
        let bonds = [
            bond(0, 1),
            bond(3, c + 2),
            bond(c - 1, c),
            bond(c, 2 * c + 1),
        ];
        let plan = SweepPlan::new(&bonds, n).unwrap();
        assert_eq!(plan.done_before, vec![3, 4, 4]);
        assert_eq!(SweepPlan::new(&[bond(2, 1)], n), None, "j < i");
        assert_eq!(
            SweepPlan::new(&[bond(2, 3), bond(1, 3)], n),
            None,
            "unsorted"
        );
    }
}
