//! Regular lattices, for tests against closed forms.

use crate::{Packing, PeriodicCell, Vec3};

/// A face-centred cubic lattice of `m³` cubic unit cells with lattice
/// constant `a` and sphere radius `r` (touching when `a = 2√2 r`), in a cubic
/// periodic cell of edge `m a`. Every sphere is a centre of symmetry.
pub fn fcc(m: usize, a: f64, r: f64) -> Packing {
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut x = Vec::with_capacity(4 * m * m * m);
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                for b in basis {
                    x.push(Vec3::new(
                        (i as f64 + b[0] + 0.25) * a,
                        (j as f64 + b[1] + 0.25) * a,
                        (k as f64 + b[2] + 0.25) * a,
                    ));
                }
            }
        }
    }
    let n = x.len();
    let cell = PeriodicCell::cube(m as f64 * a).expect("positive edge");
    Packing::new(cell, x, vec![r; n]).expect("valid lattice")
}

/// A simple cubic lattice of `m³` spheres with spacing `a`.
pub fn simple_cubic(m: usize, a: f64, r: f64) -> Packing {
    let mut x = Vec::with_capacity(m * m * m);
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                x.push(Vec3::new(
                    (i as f64 + 0.5) * a,
                    (j as f64 + 0.5) * a,
                    (k as f64 + 0.5) * a,
                ));
            }
        }
    }
    let n = x.len();
    let cell = PeriodicCell::cube(m as f64 * a).expect("positive edge");
    Packing::new(cell, x, vec![r; n]).expect("valid lattice")
}
