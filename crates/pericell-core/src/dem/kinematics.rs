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
//! about `n` (both exact rotations, see [`carry_shear`]). A rigid motion
//! of a pair thus gives no strain.

#[cfg(test)]
use super::state::BondData;
use super::{
    pair::{M3x2, F2, V2},
    state::{BondGeom, BondHist, BondOut},
};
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
/// `n_new`, twisted by `twist` radians about `n_new`.
///
/// The minimal rotation taking `a = n_old` to `b = n_new` is
/// `R = I − (a+b)(a+b)ᵀ/(1+a·b) + 2 b aᵀ`; on `u ⊥ a` it is
/// `R u = u − (a+b) (u·b)/(1+a·b)`, exact and norm-preserving. A normal
/// component `ε a` left by round-off maps to `ε (a − b)/2`, so it never
/// grows. The twist is a rotation about `b` with `sin, cos` to second
/// order below [`SMALL_TWIST`] (norm error `θ⁴/8 < 2e-17`).
#[inline]
#[cfg(test)]
pub(crate) fn carry_shear(u: Vec3, n_old: &Vec3, n_new: &Vec3, twist: f64) -> Vec3 {
    let d = n_old.dot(n_new);
    let r = u - (n_old + n_new) * (u.dot(n_new) / (1.0 + d));
    let (sn, cs) = twist_sin_cos(twist);
    r * cs + n_new.cross(&r) * sn
}

/// Twists below this (radians per step) use `sin θ ≈ θ`, `cos θ ≈ 1 − θ²/2`.
const SMALL_TWIST: f64 = 1e-4;

/// Bonds per batch of the phased bond pass (even). Each phase is a short
/// loop over the batch, so the out-of-order core overlaps many bonds' long
/// dependency chains (square roots, divisions) instead of one or two.
const BATCH: usize = 32;

/// Two bonds' values handed from one phase of the bond pass to the next.
#[derive(Debug, Clone, Copy, Default)]
struct Pair {
    l: V2,
    n: V2,
    len: F2,
    inv_len: F2,
    eps_n: F2,
    shear: V2,
    normal: F2,
    stress_t: V2,
}

/// Bonds `2k`, `2k+1` of a batch, the last one doubled for an odd batch
/// (its second lane is computed and dropped).
#[inline(always)]
fn pair_of<T>(b: &[T], k: usize) -> (&T, &T) {
    let a = &b[2 * k];
    (a, b.get(2 * k + 1).unwrap_or(a))
}

/// `sin, cos` of a twist angle as in [`carry_shear`].
#[inline]
fn twist_sin_cos(t: f64) -> (f64, f64) {
    if t.abs() < SMALL_TWIST {
        (t, 1.0 - 0.5 * t * t)
    } else {
        t.sin_cos()
    }
}

/// [`carry_shear`] for two bonds (bitwise the same per lane).
#[inline(always)]
fn carry_shear2(u: V2, n_old: &V2, n_new: &V2, twist: F2) -> V2 {
    let one = F2::splat(1.0);
    let d = n_old.dot(n_new);
    let r = u - (*n_old + *n_new).scale(u.dot(n_new) / (one + d));
    let t = twist.0;
    let (sn, cs) = if t[0].abs() < SMALL_TWIST && t[1].abs() < SMALL_TWIST {
        (twist, one - F2::splat(0.5) * twist * twist)
    } else {
        let (s0, c0) = twist_sin_cos(t[0]);
        let (s1, c1) = twist_sin_cos(t[1]);
        (F2::new(s0, s1), F2::new(c0, c1))
    };
    r.scale(cs) + n_new.cross(&r).scale(sn)
}

/// Updates one chunk of bonds at the cell `h`, writing forces into `out`.
/// `dt` is the time over which the stored `ω` rotated the particles into
/// the current configuration.
///
/// The work is split into phases over batches of [`BATCH`] bonds
/// (kinematics, shear carry, law, forces), the arithmetic two bonds at a
/// time; every bond sees exactly the operations of the one-bond form
/// (see the `reference` test), and the sums run in bond order.
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_chunk<L: BondLaw>(
    law: &L,
    h: &Mat3,
    s: &[Vec3],
    w: &[Vec3],
    dt: f64,
    geom: &[BondGeom],
    hist: &mut [BondHist],
    states: &mut [L::State],
    out: &mut [BondOut],
) -> BondPartial {
    let mut p = BondPartial::empty();
    let prep = law.prepare();
    let h2 = M3x2::new(h);
    let (quarter_dt, dt2, half) = (F2::splat(0.25 * dt), F2::splat(dt), F2::splat(0.5));
    let mut pairs = [Pair::default(); BATCH / 2];
    let mut resp = [BondResponse::default(); BATCH];
    for (((gb, hb), sb), ob) in geom
        .chunks(BATCH)
        .zip(hist.chunks_mut(BATCH))
        .zip(states.chunks_mut(BATCH))
        .zip(out.chunks_mut(BATCH))
    {
        let np = gb.len().div_ceil(2);
        // 1. Branch, length, normal, normal strain.
        for (k, x) in pairs[..np].iter_mut().enumerate() {
            let (a, b) = pair_of(gb, k);
            let sj = V2::new(&s[a.j as usize], &s[b.j as usize]);
            let si = V2::new(&s[a.i as usize], &s[b.i as usize]);
            let l = h2.mul(&(sj - si + V2::new(&a.shift_vec(), &b.shift_vec())));
            let len = l.dot(&l).sqrt();
            let inv_len = F2::splat(1.0) / len;
            x.l = l;
            x.len = len;
            x.inv_len = inv_len;
            x.n = l.scale(inv_len);
            x.eps_n = (len - F2::new(a.l0, b.l0)) * F2::new(a.inv_l0, b.inv_l0);
        }
        // 2. Shear: carried with the frame, plus this step's increment.
        for (k, x) in pairs[..np].iter_mut().enumerate() {
            let (a, b) = pair_of(gb, k);
            let (ha, hb) = pair_of(hb, k);
            let (l, n) = (x.l, x.n);
            let old = V2::new(&ha.branch, &hb.branch);
            // `inv_len` is `1/|old|`, as the last update computed it.
            let n_old = old.scale(F2::new(ha.inv_len, hb.inv_len));
            let wsum = V2::new(&w[a.i as usize], &w[b.i as usize])
                + V2::new(&w[a.j as usize], &w[b.j as usize]);
            let twist = half * wsum.dot(&n) * dt2;
            let mut shear = carry_shear2(V2::new(&ha.shear, &hb.shear), &n_old, &n, twist);
            let dl = l - old;
            let du = dl - wsum.cross(&(l + old)).scale(quarter_dt);
            shear = shear + (du - n.scale(n.dot(&du))).scale(F2::new(a.inv_l0, b.inv_l0));
            x.shear = shear;
        }
        // 3. The law, two bonds at a time (the last one of an odd batch alone).
        let mut count = |st: &L::State| {
            let om = law.damage(st);
            let intact = om <= 0.0;
            let broken = !intact && om >= 1.0;
            p.intact += intact as u64;
            p.broken += broken as u64;
            p.damaged += (!intact && !broken) as u64;
        };
        for (x, (sp, rp)) in pairs
            .iter_mut()
            .zip(sb.chunks_mut(2).zip(resp.chunks_mut(2)))
        {
            if let Ok(sp) = <&mut [L::State; 2]>::try_from(&mut *sp) {
                let mut shear = [x.shear.lane(0), x.shear.lane(1)];
                let r = law.update_prepared_pair(&prep, sp, x.eps_n.0, &mut shear);
                x.shear = V2::new(&shear[0], &shear[1]);
                x.normal = F2::new(r[0].normal, r[1].normal);
                x.stress_t = V2::new(&r[0].shear, &r[1].shear);
                rp.copy_from_slice(&r);
                count(&sp[0]);
                count(&sp[1]);
            } else {
                let st = &mut sp[0];
                let mut shear = x.shear.lane(0);
                let r = law.update_prepared(&prep, st, x.eps_n.0[0], &mut shear);
                x.shear.set_lane(0, &shear);
                x.normal.0[0] = r.normal;
                x.stress_t.set_lane(0, &r.shear);
                rp[0] = r;
                count(st);
            }
        }
        // 4. Forces, torques, new history and the sums, in bond order.
        for (k, x) in pairs[..np].iter().enumerate() {
            let (a, b) = pair_of(gb, k);
            let (l, n) = (x.l, x.n);
            let f = (n.scale(x.normal) + x.stress_t).scale(F2::new(a.area, b.area));
            let torque = l.scale(half).cross(&f);
            let fm = f.dot(&f).sqrt();
            let virial = [
                f.x * l.x,
                f.y * l.y,
                f.z * l.z,
                half * (f.y * l.z + f.z * l.y),
                half * (f.z * l.x + f.x * l.z),
                half * (f.x * l.y + f.y * l.x),
            ];
            let lanes = if 2 * k + 1 < gb.len() { 2 } else { 1 };
            for lane in 0..lanes {
                let m = 2 * k + lane;
                hb[m] = BondHist {
                    branch: l.lane(lane),
                    shear: x.shear.lane(lane),
                    inv_len: x.inv_len.0[lane],
                };
                ob[m] = BondOut {
                    force: f.lane(lane),
                    torque: torque.lane(lane),
                };
                for (acc, v) in p.virial.iter_mut().zip(&virial) {
                    *acc += v.0[lane];
                }
                let r = &resp[m];
                let vol = gb[m].area * gb[m].l0;
                p.stored += r.stored * vol;
                p.damage += r.damage_dissipation * vol;
                p.plastic += r.plastic_dissipation * vol;
                let fm = fm.0[lane];
                p.force_sum += fm;
                p.finite &= fm.is_finite();
                p.max_length = p.max_length.max(x.len.0[lane]);
            }
        }
    }
    p
}

/// The one-bond-at-a-time form of [`bond_chunk`], the reference its
/// lanes must match bitwise.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_chunk_reference<L: BondLaw>(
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
    for ((b, st), o) in bonds.iter_mut().zip(states.iter_mut()).zip(out.iter_mut()) {
        let (i, j) = (b.i as usize, b.j as usize);
        let l = h * (s[j] - s[i] + b.shift);
        let len = l.norm();
        let n = l * (1.0 / len);
        let inv_l0 = 1.0 / b.l0;
        let eps_n = (len - b.l0) * inv_l0;
        let old = b.branch;
        let n_old = old * (1.0 / old.norm());
        let wsum = w[i] + w[j];
        let mut shear = carry_shear(b.shear, &n_old, &n, 0.5 * wsum.dot(&n) * dt);
        let dl = l - old;
        let du = dl - wsum.cross(&(l + old)) * (0.25 * dt);
        shear += (du - n * n.dot(&du)) * inv_l0;
        let r = law.update_prepared(&prep, st, eps_n, &mut shear);
        let f = (n * r.normal + r.shear) * b.area;
        let torque = (0.5 * l).cross(&f);
        b.branch = l;
        b.shear = shear;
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
        p.max_length = p.max_length.max(len);
        let om = law.damage(st);
        let intact = om <= 0.0;
        let broken = !intact && om >= 1.0;
        p.intact += intact as u64;
        p.broken += broken as u64;
        p.damaged += (!intact && !broken) as u64;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        dem::state::{join_bonds, split_bonds, BondData},
        law::{DamagePlasticLaw, DamageState},
        rng::{RandomStream, Stream},
    };

    /// Random bonds covering every branch of the lanes: zero and nonzero
    /// carried shear, small, large and zero twists, yield, damage, odd
    /// chunk lengths.
    #[test]
    fn lanes_are_bitwise_the_reference() {
        let mut rng = RandomStream::new(11, Stream::Perturbation);
        let law = DamagePlasticLaw {
            young: 30e9,
            shear: 9e9,
            eps0: 1e-4,
            epsf: 1e-3,
            cohesion: 3e6,
            friction_angle: 0.5,
        };
        let n = 64;
        let mut u = |a: f64| rng.uniform_in(-a, a);
        let s: Vec<Vec3> = (0..n).map(|_| Vec3::new(u(1.0), u(1.0), u(1.0))).collect();
        let h = Mat3::new(1e-2, 1e-4, 0.0, 0.0, 1.1e-2, 2e-4, 1e-4, 0.0, 0.9e-2);
        let dt = 1e-6;
        for (case, count) in [(0usize, 77usize), (1, 64), (2, 33), (3, 1)] {
            // Angular velocities: zero, small (|twist| < 1e-3), large.
            let wscale = [0.0, 10.0, 3e3, 1e2][case];
            let w: Vec<Vec3> = (0..n)
                .map(|_| Vec3::new(u(wscale), u(wscale), u(wscale)))
                .collect();
            let mut bonds: Vec<BondData> = (0..count)
                .map(|k| {
                    let i = (k * 7) % n;
                    let j = (i + 1 + (k * 13) % (n - 1)) % n;
                    let shift = Vec3::new((k % 3) as f64 - 1.0, 0.0, (k % 2) as f64);
                    let l = h * (s[j] - s[i] + shift);
                    // Old branch near the current one; l0 near |l|.
                    let branch = l + Vec3::new(u(1e-7), u(1e-7), u(1e-7));
                    let shear = if k % 5 == 0 {
                        Vec3::zeros()
                    } else {
                        let t = Vec3::new(u(1.0), u(1.0), u(1.0)).cross(&branch).normalize();
                        t * [1e-6, 1e-4, 2e-3][k % 3]
                    };
                    BondData {
                        i: i as u32,
                        j: j as u32,
                        shift,
                        l0: l.norm() * (1.0 + u(3e-4)),
                        area: 1e-6 * (1.0 + u(0.5)),
                        branch,
                        shear,
                    }
                })
                .collect();
            let mut states: Vec<DamageState> = (0..count)
                .map(|k| match k % 4 {
                    0 => DamageState::default(),
                    1 => DamageState {
                        kappa: 2e-4,
                        omega: law.omega(2e-4),
                        slip: 0.0,
                    },
                    2 => DamageState {
                        kappa: 2e-3,
                        omega: 1.0,
                        slip: 1e-5,
                    },
                    _ => DamageState {
                        kappa: 5e-5,
                        omega: 0.0,
                        slip: 0.0,
                    },
                })
                .collect();
            let mut out = vec![BondOut::default(); count];
            let (mut b2, mut s2, mut o2) = (bonds.clone(), states.clone(), out.clone());
            let (geom, mut hist) = split_bonds(&bonds).unwrap();
            for _ in 0..3 {
                let p = bond_chunk(
                    &law,
                    &h,
                    &s,
                    &w,
                    dt,
                    &geom,
                    &mut hist,
                    &mut states,
                    &mut out,
                );
                bonds = join_bonds(&geom, &hist);
                let q = bond_chunk_reference(&law, &h, &s, &w, dt, &mut b2, &mut s2, &mut o2);
                assert_eq!(format!("{p:?}"), format!("{q:?}"), "case {case}");
                assert_eq!(format!("{bonds:?}"), format!("{b2:?}"), "case {case}");
                assert_eq!(format!("{states:?}"), format!("{s2:?}"), "case {case}");
                assert_eq!(format!("{out:?}"), format!("{o2:?}"), "case {case}");
            }
        }
    }
}
