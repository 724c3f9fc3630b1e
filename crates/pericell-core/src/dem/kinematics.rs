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
//! about `n` (both exact rotations, see `carry_shear`). A rigid motion
//! of a pair thus gives no strain.
//!
//! The pass runs [`LANES`] bonds side by side (see `dem::lanes`); the
//! chunk sums are kept in four running sums (bond `m` of a chunk in sum
//! `m mod 4`, in bond order, whatever the lane width) added in order at
//! the end, so they depend on the fixed chunks only, not on threads, the
//! instruction set or the lane width.
//! The bonds' history is stored in groups of [`LANES`] (`HistLanes`), so
//! it is read and written as whole rows of lanes.

#[cfg(test)]
use super::bond::BondData;
use super::simd::simd_levels;
use super::{
    bond::{BondGeom, BondOut},
    lanes::{F, LANES, M3, V},
    state::{HistLanes, LaneGroup},
};
use crate::{law::BondLaw, Mat3, Vec3};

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

/// Lanes of the chunk sums: bond `m` of a chunk adds to lane
/// `m mod SUM_LANES`, in bond order. Fixed whatever [`LANES`] is, so the
/// sums (and every result through them) do not depend on the lane width.
const SUM_LANES: usize = 4;
const _: () = assert!(LANES.is_multiple_of(SUM_LANES));

/// [`SUM_LANES`] running sums.
#[derive(Debug, Clone, Copy, Default)]
struct Acc([f64; SUM_LANES]);

impl Acc {
    /// Adds the lanes of `v` in lane order: lane `k` to sum `k mod
    /// SUM_LANES`, the first [`SUM_LANES`] lanes before the next.
    #[inline(always)]
    fn add(&mut self, v: F) {
        for part in v.0.chunks_exact(SUM_LANES) {
            for (a, x) in self.0.iter_mut().zip(part) {
                *a += x;
            }
        }
    }

    /// The sums added in lane order.
    fn sum(&self) -> f64 {
        self.0[1..].iter().fold(self.0[0], |a, b| a + b)
    }
}

/// The per-lane sums of a chunk.
#[derive(Debug, Clone, Copy, Default)]
struct LaneSums {
    virial: [Acc; 6],
    stored: Acc,
    damage: Acc,
    plastic: Acc,
    force_sum: Acc,
    max_length: F,
}

impl LaneSums {
    /// The chunk's sums: lanes added in lane order. A force that is not
    /// finite makes `Σ |f|` not finite.
    fn finish(&self, bonds: usize, (intact, broken): (u64, u64)) -> BondPartial {
        let force_sum = self.force_sum.sum();
        BondPartial {
            virial: self.virial.map(|a| a.sum()),
            stored: self.stored.sum(),
            damage: self.damage.sum(),
            plastic: self.plastic.sum(),
            force_sum,
            max_length: self.max_length.max_lane(),
            intact,
            damaged: bonds as u64 - intact - broken,
            broken,
            finite: force_sum.is_finite(),
        }
    }
}

/// Intact (`ω ≤ 0`) and broken (`ω ≥ 1`) bonds; the rest are damaged.
fn count_states<L: BondLaw>(law: &L, states: &[L::State]) -> (u64, u64) {
    states.iter().fold((0, 0), |(i, b), st| {
        let om = law.damage(st);
        (i + u64::from(om <= 0.0), b + u64::from(om >= 1.0))
    })
}

/// Twists below this (radians per step) use `sin θ ≈ θ`, `cos θ ≈ 1 − θ²/2`.
const SMALL_TWIST: f64 = 1e-4;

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

/// `sin, cos` of a twist angle as in `carry_shear`.
#[inline]
fn twist_sin_cos(t: f64) -> (f64, f64) {
    if t.abs() < SMALL_TWIST {
        (t, 1.0 - 0.5 * t * t)
    } else {
        t.sin_cos()
    }
}

/// `carry_shear` for [`LANES`] bonds (bitwise the same per lane).
#[inline(always)]
fn carry_lanes(u: V, n_old: &V, n_new: &V, twist: F) -> V {
    let one = F::splat(1.0);
    let d = n_old.dot(n_new);
    let r = u - (*n_old + *n_new).scale(u.dot(n_new) / (one + d));
    let (sn, cs) = if twist.0.iter().all(|t| t.abs() < SMALL_TWIST) {
        (twist, one - F::splat(0.5) * twist * twist)
    } else {
        let sc = twist.0.map(twist_sin_cos);
        (F::from_fn(|k| sc[k].0), F::from_fn(|k| sc[k].1))
    };
    r.scale(cs) + n_new.cross(&r).scale(sn)
}

/// Bonds per batch of the phased bond pass (a multiple of [`LANES`]).
/// Each phase is a short loop over the batch, so the out-of-order core
/// overlaps many bonds' long dependency chains (square roots, divisions)
/// instead of a few.
const BATCH: usize = 32;
const _: () = assert!(BATCH.is_multiple_of(LANES) && super::CHUNK.is_multiple_of(BATCH));

/// [`LANES`] bonds' values handed from one phase of the bond pass to the
/// next.
#[derive(Debug, Clone, Copy, Default)]
struct Group {
    l: V,
    n: V,
    len: F,
    inv_l0: F,
    eps_n: F,
    shear: V,
    normal: F,
    stress_t: V,
    stored: F,
    damage: F,
    plastic: F,
}

/// What every batch of a chunk reads.
struct Pass<'a, L: BondLaw> {
    law: &'a L,
    prep: L::Prepared,
    h: M3,
    s: &'a [Vec3],
    w: &'a [Vec3],
    dt: F,
    quarter_dt: F,
}

simd_levels! {
/// Updates one chunk of bonds at the cell `h`, writing forces into `out`.
/// `dt` is the time over which the stored `ω` rotated the particles into
/// the current configuration.
///
/// The work is split into phases over batches of [`BATCH`] bonds
/// (kinematics, shear carry, law, forces), the arithmetic [`LANES`] bonds
/// at a time; every bond sees exactly the operations of the one-bond form
/// (see the `reference` test). It runs compiled for `level` (see
/// `dem::simd`: no FMA, every product and sum rounded as in the portable
/// code), so results are bitwise equal at every level.
pub(crate) fn bond_chunk[L: BondLaw](
    law: &L,
    h: &Mat3,
    s: &[Vec3],
    w: &[Vec3],
    dt: f64,
    geom: &[BondGeom],
    hist: &mut [HistLanes],
    states: &mut [L::State],
    out: &mut [BondOut],
) -> BondPartial = bond_chunk_lanes
}

/// The portable body of [`bond_chunk`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn bond_chunk_lanes<L: BondLaw>(
    law: &L,
    h: &Mat3,
    s: &[Vec3],
    w: &[Vec3],
    dt: f64,
    geom: &[BondGeom],
    hist: &mut [HistLanes],
    states: &mut [L::State],
    out: &mut [BondOut],
) -> BondPartial {
    let pass = Pass {
        law,
        prep: law.prepare(),
        h: M3::new(h),
        s,
        w,
        dt: F::splat(dt),
        quarter_dt: F::splat(0.25 * dt),
    };
    let mut sums = LaneSums::default();
    let mut store = [Group::default(); BATCH / LANES];
    let nb = geom.len();
    let full = nb - nb % LANES;
    let whole = full / LANES;
    for (((g, hb), sb), ob) in geom[..full]
        .chunks(BATCH)
        .zip(hist[..whole].chunks_mut(BATCH / LANES))
        .zip(states[..full].chunks_mut(BATCH))
        .zip(out[..full].chunks_mut(BATCH))
    {
        batch(&pass, g, hb, sb, ob, &mut store, &mut sums);
    }
    if full < nb {
        // The last bonds, padded with weightless copies of the last one
        // (zero area: no force, energy or sum); only the real ones are kept.
        let (n, last) = (nb - full, nb - 1);
        let mut g = [geom[last]; LANES];
        g[..n].copy_from_slice(&geom[full..]);
        for x in &mut g[n..] {
            x.area = 0.0;
        }
        let hb = &mut hist[whole..whole + 1];
        let copy = hb[0].get(n - 1);
        for m in n..LANES {
            hb[0].set(m, &copy);
        }
        let mut sb = [states[last]; LANES];
        sb[..n].copy_from_slice(&states[full..]);
        let mut ob = [BondOut::default(); LANES];
        batch(&pass, &g, hb, &mut sb, &mut ob, &mut store, &mut sums);
        states[full..].copy_from_slice(&sb[..n]);
        out[full..].copy_from_slice(&ob[..n]);
    }
    sums.finish(nb, count_states(law, states))
}

/// One batch (a multiple of [`LANES`] bonds), phase by phase.
#[inline(always)]
fn batch<L: BondLaw>(
    p: &Pass<'_, L>,
    gb: &[BondGeom],
    hb: &mut [HistLanes],
    sb: &mut [L::State],
    ob: &mut [BondOut],
    store: &mut [Group; BATCH / LANES],
    sums: &mut LaneSums,
) {
    let groups = &mut store[..gb.len() / LANES];
    let (one, half) = (F::splat(1.0), F::splat(0.5));
    // 1. Branch, length, normal, normal strain.
    for (x, g) in groups.iter_mut().zip(gb.chunks_exact(LANES)) {
        let sj = V::from_fn(|m| p.s[g[m].j as usize]);
        let si = V::from_fn(|m| p.s[g[m].i as usize]);
        let shift = V::from_fn(|m| g[m].shift_vec());
        let l = p.h.mul(&(sj - si + shift));
        let len = l.dot(&l).sqrt();
        let inv_len = one / len;
        let l0 = F::from_fn(|m| g[m].l0);
        x.l = l;
        x.len = len;
        x.n = l.scale(inv_len);
        x.inv_l0 = one / l0;
        x.eps_n = (len - l0) * x.inv_l0;
    }
    // 2. Shear: carried with the frame, plus this step's increment.
    for ((x, g), hh) in groups.iter_mut().zip(gb.chunks_exact(LANES)).zip(hb.iter()) {
        let (l, n) = (x.l, x.n);
        let old = V::from_array(hh.branch);
        // `1/|old|` is bitwise what the last update computed.
        let n_old = old.scale(one / old.dot(&old).sqrt());
        let wsum = V::from_fn(|m| p.w[g[m].i as usize]) + V::from_fn(|m| p.w[g[m].j as usize]);
        let twist = half * wsum.dot(&n) * p.dt;
        let shear = carry_lanes(V::from_array(hh.shear), &n_old, &n, twist);
        let du = (l - old) - wsum.cross(&(l + old)).scale(p.quarter_dt);
        x.shear = shear + (du - n.scale(n.dot(&du))).scale(x.inv_l0);
    }
    // 3. The law.
    for (x, st) in groups.iter_mut().zip(sb.chunks_exact_mut(LANES)) {
        let st: &mut [L::State; LANES] = st.try_into().expect("a whole group");
        let mut shear = x.shear.to_array();
        let r = p
            .law
            .update_prepared_lanes(&p.prep, st, x.eps_n.0, &mut shear);
        x.shear = V::from_array(shear);
        x.normal = F(r.normal);
        x.stress_t = V::from_array(r.shear);
        x.stored = F(r.stored);
        x.damage = F(r.damage_dissipation);
        x.plastic = F(r.plastic_dissipation);
    }
    // 4. Forces, torques, new history and the lane sums.
    for ((x, g), (hh, oo)) in groups
        .iter()
        .zip(gb.chunks_exact(LANES))
        .zip(hb.iter_mut().zip(ob.chunks_exact_mut(LANES)))
    {
        let l = x.l;
        let area = F::from_fn(|m| g[m].area);
        let f = (x.n.scale(x.normal) + x.stress_t).scale(area);
        let torque = l.scale(half).cross(&f);
        let virial = [
            f.x * l.x,
            f.y * l.y,
            f.z * l.z,
            half * (f.y * l.z + f.z * l.y),
            half * (f.z * l.x + f.x * l.z),
            half * (f.x * l.y + f.y * l.x),
        ];
        for (acc, v) in sums.virial.iter_mut().zip(virial) {
            acc.add(v);
        }
        let vol = area * F::from_fn(|m| g[m].l0);
        sums.stored.add(x.stored * vol);
        sums.damage.add(x.damage * vol);
        sums.plastic.add(x.plastic * vol);
        sums.force_sum.add(f.dot(&f).sqrt());
        sums.max_length = sums.max_length.max(x.len);
        *hh = HistLanes {
            branch: l.to_array(),
            shear: x.shear.to_array(),
        };
        for (m, o) in oo.iter_mut().enumerate() {
            *o = BondOut {
                force: f.lane(m),
                torque: torque.lane(m),
            };
        }
    }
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
    // Per lane: virial (6), stored, damage, plastic, Σ|f|, longest branch.
    let mut acc = [[0.0f64; 11]; SUM_LANES];
    let prep = law.prepare();
    for (m, ((b, st), o)) in bonds
        .iter_mut()
        .zip(states.iter_mut())
        .zip(out.iter_mut())
        .enumerate()
    {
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
        let a = &mut acc[m % SUM_LANES];
        a[0] += f.x * l.x;
        a[1] += f.y * l.y;
        a[2] += f.z * l.z;
        a[3] += 0.5 * (f.y * l.z + f.z * l.y);
        a[4] += 0.5 * (f.z * l.x + f.x * l.z);
        a[5] += 0.5 * (f.x * l.y + f.y * l.x);
        a[6] += r.stored * vol;
        a[7] += r.damage_dissipation * vol;
        a[8] += r.plastic_dissipation * vol;
        a[9] += f.norm();
        a[10] = a[10].max(len);
    }
    let lanes = |q: usize| acc[1..].iter().fold(acc[0][q], |x, a| x + a[q]);
    let (intact, broken) = count_states(law, states);
    BondPartial {
        virial: std::array::from_fn(lanes),
        stored: lanes(6),
        damage: lanes(7),
        plastic: lanes(8),
        force_sum: lanes(9),
        max_length: acc[1..].iter().fold(acc[0][10], |x, a| x.max(a[10])),
        intact,
        damaged: bonds.len() as u64 - intact - broken,
        broken,
        finite: lanes(9).is_finite(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::simd::SimdLevel;
    use crate::{
        dem::{
            bond::BondData,
            state::{join_bonds, split_bonds},
        },
        law::DamageState,
        rng::{RandomStream, Stream},
    };

    /// Random bonds covering every branch of the lanes: zero and nonzero
    /// carried shear, small, large and zero twists, yield, damage, odd
    /// chunk lengths.
    #[test]
    fn lanes_are_bitwise_the_reference() {
        let mut rng = RandomStream::new(11, Stream::Perturbation);
        let law = crate::law::test_law();
        let n = 64;
        let mut u = |a: f64| rng.uniform_in(-a, a);
        let s: Vec<Vec3> = (0..n).map(|_| Vec3::new(u(1.0), u(1.0), u(1.0))).collect();
        let h = Mat3::new(1e-2, 1e-4, 0.0, 0.0, 1.1e-2, 2e-4, 1e-4, 0.0, 0.9e-2);
        let dt = 1e-6;
        for (case, count) in [(0usize, 77usize), (1, 64), (2, 35), (3, 1), (1, 38), (2, 3)] {
            // Angular velocities: zero, small (|twist| < 1e-3), large.
            let wscale = [0.0, 10.0, 3e3, 1e2][case];
            let w: Vec<Vec3> = (0..n)
                .map(|_| Vec3::new(u(wscale), u(wscale), u(wscale)))
                .collect();
            let bonds: Vec<BondData> = (0..count)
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
            let states: Vec<DamageState> = (0..count)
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
            let out = vec![BondOut::default(); count];
            let (mut b2, mut s2, mut o2) = (bonds.clone(), states.clone(), out.clone());
            let (geom, hist) = split_bonds(&bonds).unwrap();
            // Every level this CPU has (the portable one is SSE2 here),
            // each on its own copy of the state.
            let mut runs: Vec<_> = SimdLevel::available()
                .into_iter()
                .map(|l| (l, hist.clone(), states.clone(), out.clone()))
                .collect();
            for _ in 0..3 {
                let q = bond_chunk_reference(&law, &h, &s, &w, dt, &mut b2, &mut s2, &mut o2);
                for (level, hist, states, out) in &mut runs {
                    let p = bond_chunk(*level, &law, &h, &s, &w, dt, &geom, hist, states, out);
                    let at = format!("case {case}, {level:?}");
                    assert_eq!(format!("{p:?}"), format!("{q:?}"), "{at}");
                    assert_eq!(
                        format!("{:?}", join_bonds(&geom, hist)),
                        format!("{b2:?}"),
                        "{at}"
                    );
                    assert_eq!(format!("{states:?}"), format!("{s2:?}"), "{at}");
                    assert_eq!(format!("{out:?}"), format!("{o2:?}"), "{at}");
                }
            }
        }
    }
}
