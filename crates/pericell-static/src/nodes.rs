//! Vectors of nodes for the iterative solvers: each node holds its `B`
//! DOFs for all [`NRHS`] right-hand sides, which are iterated together.
//!
//! The conjugate gradients (`crate::iterative`) and GMRES (`crate::gmres`)
//! share these and the fixed-order reductions over them, so that neither
//! solver imports the other's file back.

use rayon::prelude::*;

/// Right-hand sides iterated together.
pub(crate) const NRHS: usize = 6;
/// Nodes per parallel chunk (fixed, for determinism).
pub(crate) const CHUNK_NODES: usize = 256;

/// `B` DOFs × `NRHS` columns of one node.
pub(crate) type Node<const B: usize> = [[f64; NRHS]; B];

/// Per-column dot products, summed over fixed chunks in order.
pub(crate) fn dots<const B: usize>(a: &[Node<B>], b: &[Node<B>]) -> [f64; NRHS] {
    let parts: Vec<[f64; NRHS]> = a
        .par_chunks(CHUNK_NODES * 8)
        .zip(b.par_chunks(CHUNK_NODES * 8))
        .map(|(ac, bc)| {
            let mut s = [0.0; NRHS];
            for (ai, bi) in ac.iter().zip(bc) {
                for d in 0..B {
                    for k in 0..NRHS {
                        s[k] += ai[d][k] * bi[d][k];
                    }
                }
            }
            s
        })
        .collect();
    let mut s = [0.0; NRHS];
    for part in parts {
        for k in 0..NRHS {
            s[k] += part[k];
        }
    }
    s
}
