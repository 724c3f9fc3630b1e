//! Two-lane arithmetic for the bond pass: two bonds side by side, so the
//! compiler emits packed SSE2/NEON instructions (one `sqrtpd` for two
//! bonds). Every lane operation is the IEEE operation of the scalar code in
//! the same order (the formulas follow nalgebra's `dot`, `cross`,
//! `norm_squared` and `Matrix3 * Vector3`), so results are bitwise those of
//! the scalar form; `tests` checks this.

use crate::{Mat3, Vec3};
use std::ops::{Add, Div, Mul, Sub};

/// Two `f64` lanes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(align(16))]
pub(crate) struct F2(pub [f64; 2]);

/// Two lane masks.
pub(crate) type M2 = [bool; 2];

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F2 {
            type Output = F2;
            #[inline(always)]
            fn $f(self, o: F2) -> F2 {
                F2([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl F2 {
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> F2 {
        F2([x, x])
    }
    #[inline(always)]
    pub(crate) fn new(a: f64, b: f64) -> F2 {
        F2([a, b])
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F2 {
        F2([self.0[0].sqrt(), self.0[1].sqrt()])
    }
    /// `f64::max` per lane.
    #[inline(always)]
    pub(crate) fn max(self, o: F2) -> F2 {
        F2([self.0[0].max(o.0[0]), self.0[1].max(o.0[1])])
    }
    #[inline(always)]
    pub(crate) fn gt(self, o: F2) -> M2 {
        [self.0[0] > o.0[0], self.0[1] > o.0[1]]
    }
}

/// `m ? a : b` per lane.
#[inline(always)]
pub(crate) fn select(m: M2, a: F2, b: F2) -> F2 {
    F2([
        if m[0] { a.0[0] } else { b.0[0] },
        if m[1] { a.0[1] } else { b.0[1] },
    ])
}

/// Two 3-vectors, one per lane.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct V2 {
    pub x: F2,
    pub y: F2,
    pub z: F2,
}

impl V2 {
    #[inline(always)]
    pub(crate) fn new(a: &Vec3, b: &Vec3) -> V2 {
        V2 {
            x: F2([a.x, b.x]),
            y: F2([a.y, b.y]),
            z: F2([a.z, b.z]),
        }
    }
    #[inline(always)]
    pub(crate) fn lane(&self, k: usize) -> Vec3 {
        Vec3::new(self.x.0[k], self.y.0[k], self.z.0[k])
    }
    #[inline(always)]
    pub(crate) fn set_lane(&mut self, k: usize, v: &Vec3) {
        self.x.0[k] = v.x;
        self.y.0[k] = v.y;
        self.z.0[k] = v.z;
    }
    #[inline(always)]
    pub(crate) fn scale(self, s: F2) -> V2 {
        V2 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    /// nalgebra's `a.dot(&b)`: `(x x' + y y') + z z'`.
    #[inline(always)]
    pub(crate) fn dot(&self, o: &V2) -> F2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// nalgebra's `a.cross(&b)`.
    #[inline(always)]
    pub(crate) fn cross(&self, b: &V2) -> V2 {
        V2 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }
}

impl Add for V2 {
    type Output = V2;
    #[inline(always)]
    fn add(self, o: V2) -> V2 {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V2 {
    type Output = V2;
    #[inline(always)]
    fn sub(self, o: V2) -> V2 {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

/// A 3×3 matrix with every entry in both lanes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct M3x2([[F2; 3]; 3]);

impl M3x2 {
    pub(crate) fn new(h: &Mat3) -> Self {
        M3x2(std::array::from_fn(|r| {
            std::array::from_fn(|c| F2::splat(h[(r, c)]))
        }))
    }
    /// nalgebra's `H * v` (gemv column by column): `(h0 v0 + h1 v1) + h2 v2`.
    #[inline(always)]
    pub(crate) fn mul(&self, v: &V2) -> V2 {
        let row = |r: usize| self.0[r][0] * v.x + self.0[r][1] * v.y + self.0[r][2] * v.z;
        V2 {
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
        for _ in 0..1000 {
            let (a, b, c, d) = (v(), v(), v(), v());
            let h = Mat3::from_columns(&[v(), v(), v()]);
            let (p, q) = (V2::new(&a, &b), V2::new(&c, &d));
            assert_eq!(p.dot(&q).0, [a.dot(&c), b.dot(&d)]);
            assert_eq!(p.dot(&p).0, [a.norm_squared(), b.norm_squared()]);
            assert_eq!(p.dot(&p).sqrt().0, [a.norm(), b.norm()]);
            let x = p.cross(&q);
            assert_eq!((x.lane(0), x.lane(1)), (a.cross(&c), b.cross(&d)));
            let m = M3x2::new(&h).mul(&p);
            assert_eq!((m.lane(0), m.lane(1)), (h * a, h * b));
        }
    }
}
