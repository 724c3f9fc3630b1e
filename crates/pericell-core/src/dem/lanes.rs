//! Lane arithmetic for the bond pass: [`LANES`] bonds side by side, so the
//! compiler emits packed instructions (two `f64` per SSE2 register, four
//! per AVX register where the CPU has it). Every lane operation is the
//! IEEE operation of the scalar code in the same order (the formulas follow
//! nalgebra's `dot`, `cross` and `Matrix3 * Vector3`), and no operation is
//! fused, so results are bitwise those of the scalar form whichever
//! instruction set runs them; `tests` checks this.

use crate::{Mat3, Vec3};
use std::ops::{Add, Div, Mul, Sub};

pub use crate::law::LANES;

/// [`LANES`] `f64` lanes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(align(32))]
pub(crate) struct F(pub [f64; LANES]);

/// Per-lane masks: all bits set where true.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mask(pub [u64; LANES]);

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(std::array::from_fn(|k| self.0[k] $op o.0[k]))
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl F {
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> F {
        F([x; LANES])
    }
    /// Lane `k` is `f(k)`.
    #[inline(always)]
    pub(crate) fn from_fn(f: impl FnMut(usize) -> f64) -> F {
        F(std::array::from_fn(f))
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F {
        F(self.0.map(f64::sqrt))
    }
    /// `f64::max` per lane.
    #[inline(always)]
    pub(crate) fn max(self, o: F) -> F {
        F(std::array::from_fn(|k| self.0[k].max(o.0[k])))
    }
    #[inline(always)]
    pub(crate) fn gt(self, o: F) -> Mask {
        Mask::from_fn(|k| self.0[k] > o.0[k])
    }
    /// `!=` per lane (true where either is NaN, as the scalar `!=`).
    #[inline(always)]
    pub(crate) fn ne(self, o: F) -> Mask {
        Mask::from_fn(|k| self.0[k] != o.0[k])
    }
    /// Largest lane (`f64::max` in lane order).
    #[inline(always)]
    pub(crate) fn max_lane(self) -> f64 {
        self.0[1..].iter().fold(self.0[0], |a, b| a.max(*b))
    }
}

impl Mask {
    /// Lane `k` is `f(k)`.
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Mask {
        Mask(std::array::from_fn(|k| if f(k) { u64::MAX } else { 0 }))
    }
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        self.0.iter().any(|&m| m != 0)
    }
}

impl std::ops::BitAnd for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitand(self, o: Mask) -> Mask {
        Mask(std::array::from_fn(|k| self.0[k] & o.0[k]))
    }
}

impl std::ops::BitOr for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitor(self, o: Mask) -> Mask {
        Mask(std::array::from_fn(|k| self.0[k] | o.0[k]))
    }
}

/// `m ? a : b` per lane, without branches.
#[inline(always)]
pub(crate) fn select(m: Mask, a: F, b: F) -> F {
    F(std::array::from_fn(|k| {
        f64::from_bits((a.0[k].to_bits() & m.0[k]) | (b.0[k].to_bits() & !m.0[k]))
    }))
}

/// [`LANES`] 3-vectors, one per lane.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct V {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl V {
    /// Lane `k` is `f(k)`.
    #[inline(always)]
    pub(crate) fn from_fn(mut f: impl FnMut(usize) -> Vec3) -> V {
        let v: [Vec3; LANES] = std::array::from_fn(&mut f);
        V {
            x: F::from_fn(|k| v[k].x),
            y: F::from_fn(|k| v[k].y),
            z: F::from_fn(|k| v[k].z),
        }
    }
    /// The components as `[x, y, z]` lanes.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [[f64; LANES]; 3] {
        [self.x.0, self.y.0, self.z.0]
    }
    #[inline(always)]
    pub(crate) fn from_array(a: [[f64; LANES]; 3]) -> V {
        V {
            x: F(a[0]),
            y: F(a[1]),
            z: F(a[2]),
        }
    }
    #[inline(always)]
    pub(crate) fn lane(&self, k: usize) -> Vec3 {
        Vec3::new(self.x.0[k], self.y.0[k], self.z.0[k])
    }
    #[inline(always)]
    pub(crate) fn scale(self, s: F) -> V {
        V {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    /// nalgebra's `a.dot(&b)`: `(x x' + y y') + z z'`.
    #[inline(always)]
    pub(crate) fn dot(&self, o: &V) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// nalgebra's `a.cross(&b)`.
    #[inline(always)]
    pub(crate) fn cross(&self, b: &V) -> V {
        V {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }
}

impl Add for V {
    type Output = V;
    #[inline(always)]
    fn add(self, o: V) -> V {
        V {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V {
    type Output = V;
    #[inline(always)]
    fn sub(self, o: V) -> V {
        V {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

/// A 3×3 matrix with every entry in all lanes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct M3([[F; 3]; 3]);

impl M3 {
    pub(crate) fn new(h: &Mat3) -> Self {
        M3(std::array::from_fn(|r| {
            std::array::from_fn(|c| F::splat(h[(r, c)]))
        }))
    }
    /// nalgebra's `H * v` (gemv column by column): `(h0 v0 + h1 v1) + h2 v2`.
    #[inline(always)]
    pub(crate) fn mul(&self, v: &V) -> V {
        let row = |r: usize| self.0[r][0] * v.x + self.0[r][1] * v.y + self.0[r][2] * v.z;
        V {
            x: row(0),
            y: row(1),
            z: row(2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RandomStream, Stream};

    #[test]
    fn lanes_match_nalgebra_bitwise() {
        let mut rng = RandomStream::new(7, Stream::Perturbation);
        let mut v = || Vec3::new(rng.uniform() - 0.5, rng.uniform() * 3.0, -rng.uniform());
        for _ in 0..300 {
            let a: [Vec3; LANES] = std::array::from_fn(|_| v());
            let b: [Vec3; LANES] = std::array::from_fn(|_| v());
            let h = Mat3::from_columns(&[v(), v(), v()]);
            let (p, q) = (V::from_fn(|k| a[k]), V::from_fn(|k| b[k]));
            let (dot, norm, cross, mul) = (
                p.dot(&q),
                p.dot(&p).sqrt(),
                p.cross(&q),
                M3::new(&h).mul(&p),
            );
            for k in 0..LANES {
                assert_eq!(dot.0[k], a[k].dot(&b[k]));
                assert_eq!(norm.0[k], a[k].norm());
                assert_eq!(cross.lane(k), a[k].cross(&b[k]));
                assert_eq!(mul.lane(k), h * a[k]);
            }
            let m = p.x.gt(q.x);
            let s = select(m, p.x, q.x);
            for k in 0..LANES {
                assert_eq!(s.0[k], if a[k].x > b[k].x { a[k].x } else { b[k].x });
            }
            assert_eq!(m.any(), (0..LANES).any(|k| a[k].x > b[k].x));
            // Masks combine as the scalar conditions, NaN included.
            let r = F::from_fn(|k| [0.0, f64::NAN, a[k].y, 1.0][k]);
            let both = p.y.gt(r) & r.ne(F::splat(0.0)) | q.z.gt(p.z);
            for k in 0..LANES {
                let x = a[k].y > r.0[k] && r.0[k] != 0.0 || b[k].z > a[k].z;
                assert_eq!(both.0[k] != 0, x, "lane {k}");
            }
        }
    }
}
