//! Tests of the DEM engine.

use super::*;
use crate::{
    cell::rotation,
    generate::CompactionParams,
    lattice::fcc,
    law::{DamagePlasticLaw, ElasticLaw},
    BondNetwork, Mat3, Packing, PackingSpec, Vec3,
};
use std::sync::OnceLock;

fn elastic() -> ElasticLaw {
    ElasticLaw {
        young: 30e9,
        shear: 9e9,
    }
}

use crate::law::test_law as damage_law;

fn fcc_model(m: usize) -> (Packing, BondNetwork) {
    let r = 1e-3;
    let p = fcc(m, 2.0 * 2f64.sqrt() * r, r);
    let net = BondNetwork::build(&p, 1.1).unwrap();
    (p, net)
}

/// A random 300-sphere packing with I_r = 1.5, generated once.
fn random_model() -> &'static (Packing, BondNetwork) {
    static M: OnceLock<(Packing, BondNetwork)> = OnceLock::new();
    M.get_or_init(|| {
        let spec = PackingSpec {
            particles: 300,
            radius: 1e-3,
            polydispersity: 0.0,
            seed: 7,
        };
        let (p, _) =
            crate::generate_packing(&spec, &CompactionParams::default(), &mut |_| {}).unwrap();
        let net = BondNetwork::build(&p, 1.5).unwrap();
        (p, net)
    })
}

fn sym(a: &Mat3) -> Mat3 {
    0.5 * (a + a.transpose())
}

fn rel(a: &Mat3, b: &Mat3) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

#[test]
fn polar_decomposition_recovers_rotation_and_stretch() {
    let r = rotation(&Vec3::new(0.3, -0.5, 0.8), 0.7);
    let s = Mat3::new(1.01, 0.002, 0.0, 0.002, 0.99, -0.003, 0.0, -0.003, 1.02);
    let (u, st) = polar_decomposition(&(r * s));
    assert!((u - r).norm() < 1e-12);
    assert!((st - s).norm() < 1e-12);
}

#[test]
fn cell_deforms_without_spinning_and_records_global_strain() {
    let r = rotation(&Vec3::new(1.0, 2.0, 3.0), 0.4);
    let mut c = CellMotion::new(Mat3::identity());
    c.rotate(&r);
    assert!(c.strain().norm() < 1e-14, "rotation is no strain");
    let de = Mat3::new(1e-4, 2e-5, 0.0, 2e-5, -3e-5, 1e-5, 0.0, 1e-5, 5e-5);
    for _ in 0..100 {
        c.advance(&de).unwrap();
    }
    let (u, _) = polar_decomposition(&c.t);
    assert!((u - r).norm() < 1e-12, "the cell never spins");
    assert!(rel(&c.strain(), &(100.0 * de)) < 1e-10);
    assert!(c
        .advance(&Mat3::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        .is_err());
}

/// Expected affine stress from the bond list: `(1/V) Σ A l0 [E ε_N nn + G sym(ε_T ⊗ n)]`.
fn affine_stress(p: &Packing, net: &BondNetwork, eps: &Mat3, e: f64, g: f64) -> Mat3 {
    let mut s = Mat3::zeros();
    for b in &net.bonds {
        let n = b.normal;
        let en = n.dot(&(eps * n));
        let et = eps * n - n * en;
        s += b.area * b.length * (e * en * n * n.transpose() + g * sym(&(et * n.transpose())));
    }
    s / p.cell().volume()
}

#[test]
fn fcc_affine_strain_gives_affine_stress() {
    let (p, net) = fcc_model(3);
    let law = elastic();
    let mut eng = Engine::new(&p, &net, law, DemParams::default()).unwrap();
    let eps = Mat3::new(1e-6, 3e-7, -2e-7, 3e-7, -4e-7, 5e-7, -2e-7, 5e-7, 2e-7);
    let r0 = eng.step(&eps).unwrap();
    assert_eq!(r0.stress, Mat3::zeros(), "the start is stress-free");
    let r = eng.step(&Mat3::zeros()).unwrap();
    let want = affine_stress(&p, &net, &eps, law.young, law.shear);
    assert!(rel(&r.stress, &want) < 2e-6, "{} vs {}", r.stress, want);
    assert!(rel(&r.strain, &eps) < 1e-9);
    // Every sphere is a centre of symmetry: no fluctuation.
    assert!(r.unbalanced < 1e-8, "unbalanced {}", r.unbalanced);
}

#[test]
fn rigid_rotation_gives_no_strain_or_stress() {
    let (p, net) = random_model();
    let mut eng = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    // Unloaded: rotating gives exactly nothing.
    let r1 = rotation(&Vec3::new(0.2, 1.0, -0.4), 1.1);
    eng.rotate(&r1).unwrap();
    let rep = eng.step(&Mat3::zeros()).unwrap();
    // Round-off of strains (1e-16) times E_b.
    assert!(rep.stress.norm() < 1e-14 * 30e9, "stress {}", rep.stress);
    assert!(rep.strain.norm() < 1e-14);
    // Loaded, then rotated mid-run: stress and strain rotate with it.
    let de = Mat3::new(2e-8, 1e-8, 0.0, 1e-8, -1e-8, 0.0, 0.0, 0.0, 0.5e-8);
    eng.apply_strain(&de, 200).unwrap();
    eng.set_damping(0.0).unwrap();
    let before = eng.step(&Mat3::zeros()).unwrap();
    let mut twin = eng.clone();
    let r2 = rotation(&Vec3::new(-0.7, 0.1, 0.5), 2.3);
    eng.rotate(&r2).unwrap();
    let mut a = eng.step(&Mat3::zeros()).unwrap();
    let mut b = twin.step(&Mat3::zeros()).unwrap();
    for _ in 0..50 {
        a = eng.step(&Mat3::zeros()).unwrap();
        b = twin.step(&Mat3::zeros()).unwrap();
    }
    let scale = before.stress.norm();
    assert!(scale > 1e3);
    assert!((a.stress - r2 * b.stress * r2.transpose()).norm() < 1e-9 * scale);
    assert!((a.strain - r2 * b.strain * r2.transpose()).norm() < 1e-14);
    assert!((a.energies.stored - b.energies.stored).abs() < 1e-9 * b.energies.stored);
}

#[test]
fn spinning_the_assembly_strains_no_bond() {
    // A rigid spin through the velocities: v = Ω × x, ω = Ω. Over a finite
    // rotation the discrete path leaves only O((Ω dt)²) per step.
    // Ω × x is not periodic (the cell does not spin), so spin an isolated
    // cluster: an fcc block in a cell much larger than itself.
    let (block, _) = fcc_model(3);
    let big = crate::PeriodicCell::cube(40e-3).unwrap();
    let x: Vec<Vec3> = block
        .positions()
        .iter()
        .map(|x| x + Vec3::repeat(10e-3))
        .collect();
    let p = Packing::new(big, x, block.radii().to_vec()).unwrap();
    let net = BondNetwork::build(&p, 1.1).unwrap();
    assert!(net.bonds.iter().all(|b| b.shift == [0, 0, 0]));
    let params = DemParams {
        damping: 0.0,
        ..Default::default()
    };
    let mut eng = Engine::new(&p, &net, elastic(), params).unwrap();
    let dt = eng.dt();
    let omega = Vec3::new(0.3, -0.2, 0.9).normalize() * (1e-3 / dt); // 1 mrad per step
    let x = eng.positions_wrapped();
    let v: Vec<Vec3> = x.iter().map(|x| omega.cross(x)).collect();
    eng.set_velocities(&v, &vec![omega; x.len()]).unwrap();
    let mut max_shear = 0.0f64;
    let steps = 10;
    for _ in 0..steps {
        eng.step(&Mat3::zeros()).unwrap();
        for b in eng.bonds() {
            max_shear = max_shear.max(b.shear.norm());
        }
    }
    // θ = 0.01 rad in total; without the rotational terms the shear strain
    // would be ≈ θ. What remains is the O(θ²) stretch of the straight-line
    // (not circular) discrete path.
    let theta = 1e-3 * steps as f64;
    assert!(max_shear < 0.03 * theta, "shear strain {max_shear}");
}

#[test]
fn undamped_energy_is_conserved() {
    let (p, net) = random_model();
    let params = DemParams {
        damping: 0.0,
        ..Default::default()
    };
    let mut eng = Engine::new(p, net, elastic(), params).unwrap();
    let mut rng = crate::rng::RandomStream::new(3, crate::rng::Stream::Radii);
    let n = p.len();
    let vs = 1e-4;
    let v: Vec<Vec3> = (0..n)
        .map(|_| Vec3::from_fn(|_, _| rng.uniform_in(-vs, vs)))
        .collect();
    let w: Vec<Vec3> = (0..n)
        .map(|_| Vec3::from_fn(|_, _| rng.uniform_in(-vs, vs) / 1e-3))
        .collect();
    eng.set_velocities(&v, &w).unwrap();
    let first = eng.step(&Mat3::zeros()).unwrap();
    let e0 = first.energies.kinetic + first.energies.stored;
    let mut worst = 0.0f64;
    let mut max_stored = 0.0f64;
    for _ in 0..2000 {
        let r = eng.step(&Mat3::zeros()).unwrap();
        let e = r.energies.kinetic + r.energies.stored;
        worst = worst.max((e - e0).abs() / e0);
        max_stored = max_stored.max(r.energies.stored);
    }
    assert!(max_stored > 0.1 * e0, "energy must move between forms");
    assert!(worst < 1e-3, "relative energy drift {worst}");
}

fn uniaxial(eng: &mut Engine<DamagePlasticLaw>, de: f64, steps: usize) -> Vec<StepReport> {
    let inc = Mat3::new(de, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    (0..steps).map(|_| eng.step(&inc).unwrap()).collect()
}

#[test]
fn energy_balance_closes_through_damage() {
    let (p, net) = random_model();
    let mut eng = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    let reps = uniaxial(&mut eng, 1e-7, 5000);
    let peak = reps
        .iter()
        .map(|r| r.stress[(0, 0)])
        .fold(f64::MIN, f64::max);
    let last = reps.last().unwrap();
    assert!(
        last.stress[(0, 0)] < 0.7 * peak,
        "past the peak: {} vs {peak}",
        last.stress[(0, 0)]
    );
    assert!(last.counts.damaged + last.counts.broken > 0);
    let e = last.energies;
    assert!(e.damage > 0.1 * e.external_work, "{e:?}");
    let worst = reps
        .iter()
        .skip(100)
        .map(|r| r.energies.balance_error().abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-2, "balance error {worst}, {e:?}");
}

#[test]
fn bitwise_identical_for_any_thread_count() {
    let (p, net) = random_model();
    let run = |threads: usize| {
        crate::with_threads(threads, || {
            let mut eng = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
            uniaxial(&mut eng, 1e-6, 200);
            eng.checkpoint()
        })
    };
    let a = run(1);
    let b = run(2);
    let c = run(3);
    assert!(a.states.iter().any(|s| s.omega > 0.0), "damage happened");
    assert_eq!(a, b);
    assert_eq!(a, c);
}

/// A cell of several chunks of particles and bonds, so every thread count
/// up to 3 splits both passes into non-empty runs; one thread runs the
/// sweep (`dem::sweep`), the others the two passes.
#[test]
fn bitwise_identical_over_runs_of_several_chunks() {
    let spec = PackingSpec {
        particles: 2500,
        radius: 1e-3,
        polydispersity: 0.1,
        seed: 3,
    };
    let (p, _) = crate::generate_packing(&spec, &CompactionParams::default(), &mut |_| {}).unwrap();
    let net = BondNetwork::build(&p, 1.5).unwrap();
    assert!(net.bonds.len() > 10 * crate::dem::CHUNK);
    let run = |threads: usize| {
        crate::with_threads(threads, || {
            let mut eng = Engine::new(&p, &net, damage_law(), DemParams::default()).unwrap();
            uniaxial(&mut eng, 2e-6, 60);
            let plan = eng.scratch.sweep.as_ref().map(|s| s.done_before.len());
            assert_eq!(plan, Some(3), "2500 particles: three chunks");
            (eng.checkpoint(), *eng.energies())
        })
    };
    let a = run(1);
    assert_eq!(a, run(2));
    assert_eq!(a, run(3));
}

#[test]
fn restart_from_json_continues_bitwise() {
    let (p, net) = random_model();
    let mut a = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    uniaxial(&mut a, 1e-6, 300);
    let mut b = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    uniaxial(&mut b, 1e-6, 150);
    let json = serde_json::to_string(&b.checkpoint()).unwrap();
    let c: Checkpoint<DamagePlasticLaw> = serde_json::from_str(&json).unwrap();
    let mut b = Engine::restore(c).unwrap();
    uniaxial(&mut b, 1e-6, 150);
    assert_eq!(a.checkpoint(), b.checkpoint());
    assert_eq!(a.energies(), b.energies());
}

#[test]
fn absurd_time_step_is_reported_not_nan() {
    let (p, net) = random_model();
    let mut eng = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    eng.set_dt(40.0 * eng.dt()).unwrap();
    let inc = Mat3::from_diagonal(&Vec3::new(1e-7, 0.0, 0.0));
    let err = (0..500)
        .map(|_| eng.step(&inc))
        .find_map(|r| r.err())
        .expect("must detect the instability");
    assert!(matches!(err, crate::CoreError::Unstable { .. }), "{err}");
    assert!(err.to_string().contains("timestep_safety"), "{err}");
    let refused = DemParams {
        safety: 20.0,
        ..Default::default()
    };
    assert!(Engine::new(p, net, damage_law(), refused).is_err());
}

#[test]
fn time_step_scales_with_root_density() {
    let (p, net) = fcc_model(3);
    let dt = |rho: f64| {
        let params = DemParams {
            density: rho,
            ..Default::default()
        };
        Engine::new(&p, &net, elastic(), params).unwrap().dt()
    };
    let (a, b) = (dt(2500.0), dt(250_000.0));
    assert!((b / a - 10.0).abs() < 1e-9, "{}", b / a);
    // And the default step is stable: a long undamped run stays bounded
    // (covered by `undamped_energy_is_conserved`).
    assert!(a > 0.0 && a.is_finite());
}

#[test]
fn relaxation_reduces_the_unbalanced_force() {
    let (p, net) = random_model();
    let mut eng = Engine::new(p, net, elastic(), DemParams::default()).unwrap();
    let inc = Mat3::new(1e-8, 5e-9, 0.0, 5e-9, 0.0, 0.0, 0.0, 0.0, -1e-8);
    let loaded = eng.apply_strain(&inc, 100).unwrap();
    assert!(loaded.unbalanced > 1e-3);
    let (r, steps) = eng.relax(1e-4, 50_000).unwrap();
    assert!(r.unbalanced < 1e-4 && steps > 1);
    let err = eng.relax(0.0, 3).unwrap_err();
    assert!(matches!(err, crate::CoreError::NotRelaxed { .. }));
}

#[test]
fn dynamic_stiffness_of_fcc_equals_affine() {
    let (p, net) = fcc_model(3);
    let params = StiffnessParams {
        ramp_steps: 50,
        ..Default::default()
    };
    let d = dynamic_stiffness(&p, &net, 30e9, 9e9, &params).unwrap();
    let a = affine_stiffness(&p, &net, 30e9, 9e9);
    let scale = a[0][0];
    for r in 0..6 {
        for c in 0..6 {
            assert!(
                (d[r][c] - a[r][c]).abs() < 1e-5 * scale,
                "D[{r}][{c}] = {} vs {}",
                d[r][c],
                a[r][c]
            );
        }
    }
}

#[test]
fn from_network_is_new_and_bonds_round_trip() {
    let (p, net) = random_model();
    let mut a = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    let mut b = Engine::from_network(p, net.clone(), damage_law(), DemParams::default()).unwrap();
    assert_eq!(a.checkpoint(), b.checkpoint());
    uniaxial(&mut a, 1e-6, 20);
    uniaxial(&mut b, 1e-6, 20);
    assert_eq!(a.checkpoint(), b.checkpoint());
    // The public bonds carry the network's ends and shifts.
    let bonds = a.bonds();
    assert_eq!(bonds.len(), a.bond_count());
    for (d, n) in bonds.iter().zip(&net.bonds) {
        assert_eq!((d.i, d.j), (n.i, n.j));
        assert_eq!(d.shift, crate::cell::shift_vec(n.shift));
    }
}

#[test]
fn shifts_outside_i8_are_refused() {
    let (p, net) = random_model();
    let mut bad = net.clone();
    bad.bonds[0].shift = [200, 0, 0];
    let e = Engine::new(p, &bad, elastic(), DemParams::default()).unwrap_err();
    assert!(e.to_string().contains("shift"), "{e}");
    let eng = Engine::new(p, net, elastic(), DemParams::default()).unwrap();
    let mut c = eng.checkpoint();
    c.bonds[0].shift.x = 0.5;
    let e = Engine::restore(c).unwrap_err();
    assert!(e.to_string().contains("shift"), "{e}");
}

/// The engine's own numbering is invisible: the same spheres given in
/// another order (and bonds listed the other way round) give the same
/// stresses and energies to round-off, and the accessors report bonds,
/// forces and particles in the numbering they were given in.
#[test]
fn any_packing_order_gives_the_same_run() {
    let (p, net) = random_model();
    let n = p.len() as u32;
    // A scramble of the spheres: packing index q of the new packing holds
    // old sphere perm[q].
    let perm: Vec<u32> = (0..n).map(|q| (q * 97 + 13) % n).collect();
    let pick = |v: &[Vec3]| perm.iter().map(|&o| v[o as usize]).collect::<Vec<_>>();
    let radii = perm.iter().map(|&o| p.radii()[o as usize]).collect();
    let q = Packing::new(p.cell().clone(), pick(p.positions()), radii).unwrap();
    let net_q = BondNetwork::build(&q, 1.5).unwrap();
    assert_eq!(net_q.bonds.len(), net.bonds.len());
    let mut a = Engine::new(p, net, damage_law(), DemParams::default()).unwrap();
    let mut b = Engine::new(&q, &net_q, damage_law(), DemParams::default()).unwrap();
    let (ra, rb) = (uniaxial(&mut a, 2e-6, 150), uniaxial(&mut b, 2e-6, 150));
    let (ra, rb) = (ra.last().unwrap(), rb.last().unwrap());
    assert!(ra.counts.damaged > 0, "the run reached damage");
    assert_eq!(ra.counts, rb.counts);
    assert!(
        rel(&ra.stress, &rb.stress) < 1e-9,
        "{} {}",
        ra.stress,
        rb.stress
    );
    let (ea, eb) = (ra.energies, rb.energies);
    assert!((ea.damage - eb.damage).abs() <= 1e-9 * ea.damage);
    // Bonds and forces in the given numbering: bond (i, j) of `net_q` is
    // the bond (perm[i], perm[j]) of `net`, in either direction.
    let (fa, fb) = (a.bond_forces(), b.bond_forces());
    let (ba, bb) = (a.bonds(), b.bonds());
    let index: std::collections::HashMap<(u32, u32), usize> = ba
        .iter()
        .enumerate()
        .map(|(k, x)| ((x.i, x.j), k))
        .collect();
    for (k, x) in bb.iter().enumerate() {
        let (i, j) = (perm[x.i as usize], perm[x.j as usize]);
        let (m, sign) = match index.get(&(i, j)) {
            Some(&m) => (m, 1.0),
            None => (index[&(j, i)], -1.0),
        };
        let (f, g) = (fb[k].force, fa[m].force * sign);
        // Strains cancel the lengths' leading digits: round-off in the
        // positions shows in the forces ~10⁴ larger.
        assert!((f - g).norm() <= 1e-7 * g.norm().max(1e-12), "bond {k}");
        assert!((bb[k].branch - ba[m].branch * sign).norm() < 1e-15);
        assert_eq!(bb[k].l0, ba[m].l0);
    }
    // Particles: sphere q of `b` is sphere perm[q] of `a`.
    let (xa, xb) = (a.positions_wrapped(), b.positions_wrapped());
    let (pa, pb) = (a.particles(), b.particles());
    for qk in 0..n as usize {
        let o = perm[qk] as usize;
        assert!((xa[o] - xb[qk]).norm() < 1e-12);
        assert_eq!(pa.radius[o], pb.radius[qk]);
        assert!((pa.v[o] - pb.v[qk]).norm() <= 1e-7 * pa.v[o].norm().max(1e-12));
    }
}
