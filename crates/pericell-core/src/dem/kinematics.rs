//! Bond kinematics and forces (one pass over bonds, parallel, into scratch).
//!
//! Branch `l = H (s_j + k − s_i)`, `n = l/|l|`, `ε_N = (|l| − l0)/l0`.
//! Shear: the relative displacement of the contact point (mid-branch,
//! lever arm `l/2` from each centre) over the step is
//! `Δu = Δl − (ω_i + ω_j) × (l_mid/2) dt`, where `Δl = l_{n} − l_{n−1}`
//! holds the affine (`L l dt`) and fluctuation (`(v_j − v_i) dt`) parts
//! exactly. Before adding `(I − nn) Δu / l0`, the stored elastic shear
//! strain is carried with the bond frame: the minimal rotation taking the
//! old normal to the new one, then the mean twist `½(ω_i + ω_j)·n dt`
//! about `n`, then re-projection on the tangent plane keeping its
//! magnitude. A rigid motion of a pair thus gives no strain.

use super::state::{BondData, BondOut};
use crate::{
    law::{BondLaw, BondResponse},
    Mat3, Vec3,
};

/// Sums of one chunk of bonds.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BondPartial {
    /// `Σ sym(f ⊗ l)` in Voigt order (not yet divided by V).
    pub virial: [f64; 6],
    /// Stored elastic energy (J).
    pub stored: f64,
    /// Damage dissipation of this update (J).
    pub damage: f64,
    /// Plastic dissipation of this update (J).
    pub plastic: f64,
    /// `Σ |f|`.
    pub force_sum: f64,
    /// Longest branch.
    pub max_length: f64,
    pub intact: u64,
    pub damaged: u64,
    pub broken: u64,
    /// Whether every force is finite.
    pub finite: bool,
}

impl BondPartial {
    pub(crate) fn empty() -> Self {
        Self {
            finite: true,
            ..Default::default()
        }
    }

    /// Adds `o` after `self` (order matters for bitwise determinism).
    pub(crate) fn merge(&mut self, o: &Self) {
        for (a, b) in self.virial.iter_mut().zip(&o.virial) {
            *a += b;
        }
        self.stored += o.stored;
        self.damage += o.damage;
        self.plastic += o.plastic;
        self.force_sum += o.force_sum;
        self.max_length = self.max_length.max(o.max_length);
        self.intact += o.intact;
        self.damaged += o.damaged;
        self.broken += o.broken;
        self.finite &= o.finite;
    }
}

/// Carries the elastic shear strain `u` (⊥ `n_old`) to the frame of
/// `n_new`, twisted by `twist` radians about `n_new`, keeping its magnitude.
#[inline]
pub(crate) fn carry_shear(u: Vec3, n_old: &Vec3, n_new: &Vec3, twist: f64) -> Vec3 {
    let mag2 = u.norm_squared();
    if mag2 == 0.0 {
        return u;
    }
    // Minimal rotation n_old → n_new (Rodrigues with c = n_old × n_new).
    let c = n_old.cross(n_new);
    let d = n_old.dot(n_new);
    let cu = c.cross(&u);
    let mut r = u + cu + c.cross(&cu) * (1.0 / (1.0 + d));
    if twist != 0.0 {
        // Per-step twists are tiny; the magnitude is restored below, so the
        // second-order rotation is exact to O(φ³).
        let (sn, cs) = if twist.abs() < 1e-3 {
            (twist, 1.0 - 0.5 * twist * twist)
        } else {
            twist.sin_cos()
        };
        r = r * cs + n_new.cross(&r) * sn;
    }
    r -= n_new * n_new.dot(&r);
    let m2 = r.norm_squared();
    if m2 > 0.0 {
        r *= (mag2 / m2).sqrt();
    }
    r
}

/// Bonds per batch of the phased bond pass. Each phase is a short loop
/// over the batch, so the out-of-order core overlaps many bonds' long
/// dependency chains (square roots, divisions) instead of one or two.
const BATCH: usize = 32;

/// Per-bond values handed from one phase of the bond pass to the next.
#[derive(Debug, Clone, Copy, Default)]
struct Lane {
    l: Vec3,
    inv_len: f64,
    len: f64,
    n: Vec3,
    eps_n: f64,
    shear: Vec3,
}

/// Updates one chunk of bonds at the cell `h`, writing forces into `out`.
/// `dt` is the time over which the stored `ω` rotated the particles into
/// the current configuration.
///
/// The work is split into phases over batches of [`BATCH`] bonds
/// (kinematics, shear carry, law, forces); every bond sees exactly the
/// operations of the one-loop form, and the sums run in bond order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_chunk<L: BondLaw>(
    law: &L,
    h: &Mat3,
    s: &[Vec3],
    w: &[Vec3],
    dt: f64,
    bonds: &mut [BondData],
    states: &mut [L::State],
    out: &mut [BondOut],
) -> BondPartial {
    let mut p = BondPartial::empty();
    let prep = law.prepare();
    let mut lanes = [Lane::default(); BATCH];
    let mut resp = [BondResponse::default(); BATCH];
    for ((bb, sb), ob) in bonds
        .chunks_mut(BATCH)
        .zip(states.chunks_mut(BATCH))
        .zip(out.chunks_mut(BATCH))
    {
        // 1. Branch, length, normal, normal strain.
        for (b, x) in bb.iter().zip(lanes.iter_mut()) {
            let (i, j) = (b.i as usize, b.j as usize);
            let l = h * (s[j] - s[i] + b.shift);
            // One division per reciprocal, reused (divisions dominate otherwise).
            let len = l.norm();
            let inv_len = 1.0 / len;
            x.l = l;
            x.len = len;
            x.inv_len = inv_len;
            x.n = l * inv_len;
            x.eps_n = (len - b.l0) * b.inv_l0;
        }
        // 2. Shear: carried with the frame, plus this step's increment.
        for (b, x) in bb.iter().zip(lanes.iter_mut()) {
            let (i, j) = (b.i as usize, b.j as usize);
            let (l, n) = (x.l, x.n);
            let old = b.branch;
            // `b.inv_len` is `1/|old|`, stored by the last update.
            let n_old = old * b.inv_len;
            let wsum = w[i] + w[j];
            let mut shear = carry_shear(b.shear, &n_old, &n, 0.5 * wsum.dot(&n) * dt);
            let dl = l - old;
            let du = dl - wsum.cross(&(l + old)) * (0.25 * dt);
            shear += (du - n * n.dot(&du)) * b.inv_l0;
            x.shear = shear;
        }
        // 3. The law.
        for ((x, st), r) in lanes.iter_mut().zip(sb.iter_mut()).zip(resp.iter_mut()) {
            *r = law.update_prepared(&prep, st, x.eps_n, &mut x.shear);
        }
        // 4. Forces, torques, new history and the sums, in bond order.
        for ((((b, st), o), x), r) in bb
            .iter_mut()
            .zip(sb.iter())
            .zip(ob.iter_mut())
            .zip(lanes.iter())
            .zip(resp.iter())
        {
            let (l, n) = (x.l, x.n);
            let f = (n * r.normal + r.shear) * b.area;
            let torque = (0.5 * l).cross(&f);
            b.branch = l;
            b.inv_len = x.inv_len;
            b.shear = x.shear;
            *o = BondOut { force: f, torque };
            let vol = b.area * b.l0;
            p.virial[0] += f.x * l.x;
            p.virial[1] += f.y * l.y;
            p.virial[2] += f.z * l.z;
            p.virial[3] += 0.5 * (f.y * l.z + f.z * l.y);
            p.virial[4] += 0.5 * (f.z * l.x + f.x * l.z);
            p.virial[5] += 0.5 * (f.x * l.y + f.y * l.x);
            p.stored += r.stored * vol;
            p.damage += r.damage_dissipation * vol;
            p.plastic += r.plastic_dissipation * vol;
            let fm = f.norm();
            p.force_sum += fm;
            p.finite &= fm.is_finite();
            p.max_length = p.max_length.max(x.len);
            let om = law.damage(st);
            let intact = om <= 0.0;
            let broken = !intact && om >= 1.0;
            p.intact += intact as u64;
            p.broken += broken as u64;
            p.damaged += (!intact && !broken) as u64;
        }
    }
    p
}
