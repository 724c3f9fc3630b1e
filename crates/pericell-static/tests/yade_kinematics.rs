//! The static solver, the affine estimates and the inverse with YADE's bond
//! kinematics (`BondKinematics::Yade`) against mid-branch.
//!
//! - Lattices whose bonds all have the same `a = (r_i + r_j)/l0`: YADE's
//!   equilibrium equations are mid-branch's with `G_b → a G_b` and every
//!   torque equation multiplied by `a` (its torque lever is `r = a l0/2`
//!   instead of `l0/2`), so the field and the virial stress are mid-branch's
//!   with `G_b → a G_b` exactly. At touch (`a = 1`) the two coincide. HCP
//!   sites are not centres of symmetry, so the static field is not the
//!   affine one and the check is not trivial.
//! - A random packing (N = 300, `I_r = 1.5`): equilibrium of the YADE forces
//!   particle by particle, direct against iterative, YADE softer than
//!   mid-branch, the affine and closed-form estimates, the inverse.

use pericell_core::{
    generate::CompactionParams, generate_packing, lattice, BondNetwork, Packing, PackingSpec,
    PeriodicCell, Vec3,
};
use pericell_static::StaticError;
use pericell_static::{
    affine_stiffness_for, calibrate,
    constants::{nearest_isotropic, relative_difference, stiffness_voigt_to_mandel, to_matrix},
    isotropic_estimate_scaled,
    kinematics::BondGeometry,
    mean_shear_scale, BondKinematics, CalibrationOptions, SolverKind, SolverOptions, StaticSolver,
    Voigt6,
};
use std::sync::OnceLock;

const R: f64 = 1e-3;
const E_B: f64 = 30e9;
const MID: BondKinematics = BondKinematics::MidBranch;
const YADE: BondKinematics = BondKinematics::Yade;

fn solver(p: &Packing, net: &BondNetwork, kind: SolverKind, kin: BondKinematics) -> StaticSolver {
    let options = SolverOptions {
        kind,
        kinematics: kin,
        cg_tolerance: 1e-12,
        ..Default::default()
    };
    StaticSolver::with_options(p, net, options).unwrap()
}

/// Hexagonal close packing of `m³` orthohexagonal cells (4 spheres each)
/// with nearest-neighbour distance `d`, radius `R`.
fn hcp(m: usize, d: f64) -> Packing {
    let (a, b, c) = (d, 3f64.sqrt() * d, (8.0f64 / 3.0).sqrt() * d);
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 1.0 / 6.0, 0.5],
        [0.0, 2.0 / 3.0, 0.5],
    ];
    let mut x = Vec::new();
    for (i, j, k) in (0..m).flat_map(|i| (0..m).flat_map(move |j| (0..m).map(move |k| (i, j, k)))) {
        for s in basis {
            x.push(Vec3::new(
                (i as f64 + s[0] + 0.1) * a,
                (j as f64 + s[1] + 0.1) * b,
                (k as f64 + s[2] + 0.1) * c,
            ));
        }
    }
    let n = x.len();
    let cell = PeriodicCell::orthorhombic(m as f64 * a, m as f64 * b, m as f64 * c).unwrap();
    Packing::new(cell, x, vec![R; n]).unwrap()
}

#[test]
fn yade_is_mid_branch_for_bonds_made_at_touch() {
    let fcc = lattice::fcc(3, 2.0 * 2f64.sqrt() * R, R);
    for (name, p) in [("fcc", fcc), ("hcp", hcp(3, 2.0 * R))] {
        let net = BondNetwork::build(&p, 1.05).unwrap();
        assert_eq!(net.bonds.len(), 6 * p.len(), "{name}");
        for kind in [SolverKind::Direct, SolverKind::Iterative] {
            let mid = solver(&p, &net, kind, MID)
                .stiffness(E_B, 0.3 * E_B)
                .unwrap();
            let yade = solver(&p, &net, kind, YADE)
                .stiffness(E_B, 0.3 * E_B)
                .unwrap();
            let d = relative_difference(&yade.voigt, &mid.voigt);
            assert!(d < 1e-11, "{name} {kind:?}: {d:e}");
            // The affine start is the solution for FCC, not for HCP.
            assert_eq!(yade.iterations > 0, name == "hcp", "{name} {kind:?}");
        }
        let d = relative_difference(
            &affine_stiffness_for(&p, &net, E_B, 0.3 * E_B, YADE).unwrap(),
            &affine_stiffness_for(&p, &net, E_B, 0.3 * E_B, MID).unwrap(),
        );
        assert!(d < 1e-12, "{name} affine: {d:e}");
    }
}

#[test]
fn yade_is_mid_branch_with_scaled_shear_for_equal_bond_lengths() {
    // Spheres 20 % apart: every bond has l0 = 2.4 R, a = 1/1.2.
    let p = hcp(3, 2.4 * R);
    let net = BondNetwork::build(&p, 1.25).unwrap();
    assert_eq!(net.bonds.len(), 6 * p.len());
    let a = 1.0 / 1.2;
    let mean = mean_shear_scale(&p, &net, YADE).unwrap();
    assert!((mean - a).abs() < 1e-12, "{mean} vs {a}");
    let g_b = 0.3 * E_B;
    let kind = SolverKind::Direct;
    let yade = solver(&p, &net, kind, YADE).stiffness(E_B, g_b).unwrap();
    let scaled = solver(&p, &net, kind, MID).stiffness(E_B, a * g_b).unwrap();
    let unscaled = solver(&p, &net, kind, MID).stiffness(E_B, g_b).unwrap();
    let d = relative_difference(&yade.voigt, &scaled.voigt);
    assert!(d < 1e-11, "{d:e}");
    assert!(relative_difference(&yade.voigt, &unscaled.voigt) > 1e-3);
    // The relaxation is not trivial: the static tensor is not the affine one.
    let affine = affine_stiffness_for(&p, &net, E_B, g_b, YADE).unwrap();
    assert!(relative_difference(&affine, &yade.voigt) > 1e-3);
    let affine_scaled = affine_stiffness_for(&p, &net, E_B, a * g_b, MID).unwrap();
    assert!(relative_difference(&affine, &affine_scaled) < 1e-12);
}

struct Fixture {
    packing: Packing,
    network: BondNetwork,
    mid: StaticSolver,
    direct: StaticSolver,
    iterative: StaticSolver,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let spec = PackingSpec {
            particles: 300,
            radius: R,
            polydispersity: 0.0,
            seed: 3,
        };
        let (packing, _) =
            generate_packing(&spec, &CompactionParams::default(), &mut |_| {}).unwrap();
        let network = BondNetwork::build(&packing, 1.5).unwrap();
        let with = |kind, kin| {
            let options = SolverOptions {
                kind,
                kinematics: kin,
                ..Default::default()
            };
            StaticSolver::with_options(&packing, &network, options).unwrap()
        };
        Fixture {
            mid: with(SolverKind::Auto, MID),
            direct: with(SolverKind::Direct, YADE),
            iterative: with(SolverKind::Iterative, YADE),
            packing,
            network,
        }
    })
}

/// Largest resultant force and torque on any particle, relative to the
/// largest bond force and bond force times radius, from the bond forces of
/// `kin` in the YADE solver's field.
fn worst_unbalance(f: &Fixture, kin: BondKinematics, shear: f64, strain: [f64; 6]) -> (f64, f64) {
    let young = E_B;
    let field = f.iterative.response(young, shear, strain).unwrap();
    let geoms = BondGeometry::of_network(&f.packing, &f.network).unwrap();
    let n = f.packing.len();
    let (mut force, mut torque) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
    let mut fmax = 0.0f64;
    for g in &geoms {
        let (i, j) = (g.i as usize, g.j as usize);
        let (u, th) = (&field.displacements, &field.rotations);
        if u[i].x.is_nan() || u[j].x.is_nan() {
            continue;
        }
        let delta = g.kinematic_vector(kin, (&u[i], &th[i]), (&u[j], &th[j]), &strain);
        let b = g.forces(kin, young, shear, &delta);
        force[i] += b.force;
        force[j] -= b.force;
        torque[i] += b.torques[0];
        torque[j] += b.torques[1];
        fmax = fmax.max(b.force.norm());
    }
    let worst = |v: &[Vec3]| v.iter().map(|x| x.norm()).fold(0.0, f64::max);
    (worst(&force) / fmax, worst(&torque) / (fmax * R))
}

#[test]
fn yade_field_is_in_equilibrium_and_its_virial_is_the_stiffness() {
    let f = fixture();
    let strain = [1e-4, -3e-5, 2e-5, 4e-5, -1e-5, 3e-5];
    let (fu, tu) = worst_unbalance(f, YADE, 0.2 * E_B, strain);
    assert!(
        fu < 1e-7 && tu < 1e-7,
        "unbalanced force {fu:e}, torque {tu:e}"
    );
    // The same field with mid-branch bonds is not in equilibrium: the check
    // can fail.
    let (fu, tu) = worst_unbalance(f, MID, 0.2 * E_B, strain);
    assert!(
        fu > 1e-3 && tu > 1e-3,
        "mid-branch: force {fu:e}, torque {tu:e}"
    );
    let field = f.iterative.response(E_B, 0.2 * E_B, strain).unwrap();
    let c = f.iterative.stiffness(E_B, 0.2 * E_B).unwrap().voigt;
    for (k, s) in field.stress.iter().enumerate() {
        let ce: f64 = (0..6).map(|l| c[k][l] * strain[l]).sum();
        assert!((s - ce).abs() < 1e-8 * c[0][0] * 1e-4, "σ_{k}: {s} vs {ce}");
    }
    // YADE's forces are not an energy gradient: the bond energies are not
    // ½ eᵀ C e V.
    assert!((field.energy - field.macro_energy).abs() > 1e-4 * field.macro_energy);
}

#[test]
fn direct_and_iterative_agree_and_are_deterministic() {
    let f = fixture();
    let a = f.direct.stiffness(E_B, 0.2 * E_B).unwrap();
    let b = f.iterative.stiffness(E_B, 0.2 * E_B).unwrap();
    assert_eq!(a.method, SolverKind::Direct);
    assert_eq!(b.method, SolverKind::Iterative);
    assert!(
        a.residual < 1e-9 && b.residual < 1e-8,
        "{} {}",
        a.residual,
        b.residual
    );
    let d = relative_difference(&a.voigt, &b.voigt);
    assert!(d < 1e-8, "{d:e}");
    // Independent of the thread count.
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let c = pool.install(|| f.iterative.stiffness(E_B, 0.2 * E_B).unwrap());
        assert_eq!(c.voigt, b.voigt, "{threads} threads");
        let c = pool.install(|| f.direct.stiffness(E_B, 0.2 * E_B).unwrap());
        assert_eq!(c.voigt, a.voigt, "{threads} threads");
    }
    // Central forces (G_b = 0) are the same for both kinematics.
    let m0 = f.mid.stiffness(E_B, 0.0).unwrap().voigt;
    assert!(relative_difference(&f.direct.stiffness(E_B, 0.0).unwrap().voigt, &m0) < 1e-10);
}

#[test]
fn an_inaccurate_yade_solve_is_an_error() {
    let f = fixture();
    let limited = |options: SolverOptions| {
        let options = SolverOptions {
            kinematics: YADE,
            ..options
        };
        StaticSolver::with_options(&f.packing, &f.network, options)
            .unwrap()
            .stiffness(E_B, 0.2 * E_B)
    };
    let few = limited(SolverOptions {
        kind: SolverKind::Iterative,
        cg_max_iterations: 3,
        ..Default::default()
    });
    assert!(
        matches!(few, Err(StaticError::NotConverged { .. })),
        "{few:?}"
    );
    let strict = limited(SolverOptions {
        kind: SolverKind::Direct,
        residual_tolerance: 1e-30,
        ..Default::default()
    });
    assert!(
        matches!(strict, Err(StaticError::Inaccurate { .. })),
        "{strict:?}"
    );
}

#[test]
fn yade_is_softer_with_a_higher_poisson_ratio() {
    let f = fixture();
    let mid = nearest_isotropic(&f.mid.stiffness(E_B, 0.2 * E_B).unwrap().voigt);
    let yade_c = f.iterative.stiffness(E_B, 0.2 * E_B).unwrap().voigt;
    let yade = nearest_isotropic(&yade_c);
    let softer = 1.0 - yade.young / mid.young;
    let dnu = yade.poisson - mid.poisson;
    // Measured: 1.86 % and +0.0055 here and on the bundled N = 2000 cell;
    // the fact sheet reports about 2 % and 0.005 for YADE itself.
    assert!((0.01..0.03).contains(&softer), "E: {softer}");
    assert!((0.003..0.008).contains(&dnu), "ν: {dnu}");
    // The YADE tensor is nearly, not exactly, symmetric.
    let skew = (0..6)
        .flat_map(|i| (0..6).map(move |j| (i, j)))
        .map(|(i, j)| (yade_c[i][j] - yade_c[j][i]).abs())
        .fold(0.0, f64::max);
    assert!(
        skew > 1e-9 * yade_c[0][0] && skew < 1e-3 * yade_c[0][0],
        "{skew}"
    );
}

fn sym_mandel_eigenvalues(c: &Voigt6) -> Vec<f64> {
    let m = to_matrix(&stiffness_voigt_to_mandel(c));
    (0.5 * (m + m.transpose()))
        .symmetric_eigenvalues()
        .iter()
        .cloned()
        .collect()
}

#[test]
fn yade_affine_estimate_and_its_closed_form() {
    let f = fixture();
    for alpha in [0.05, 0.2, 1.0] {
        let g_b = alpha * E_B;
        let d = affine_stiffness_for(&f.packing, &f.network, E_B, g_b, YADE).unwrap();
        // The closed form with ⟨a⟩ = Σ A (r_i + r_j) / Σ A l is the exact
        // isotropic projection.
        let a = mean_shear_scale(&f.packing, &f.network, YADE).unwrap();
        assert!((0.8..0.95).contains(&a), "{a}");
        let c = f.iterative.bond_volume_fraction();
        let est = isotropic_estimate_scaled(c, a, E_B, g_b).unwrap();
        let iso = nearest_isotropic(&d);
        assert!(
            (iso.young - est.young).abs() < 1e-12 * est.young,
            "α = {alpha}"
        );
        assert!((iso.poisson - est.poisson).abs() < 1e-12, "α = {alpha}");
        // The plain mean of a over the bonds is not the average that enters.
        let plain = isotropic_estimate_scaled(c, mean_a(f), E_B, g_b).unwrap();
        assert!((plain.poisson - est.poisson).abs() > 1e-4, "α = {alpha}");
        // What holds between the affine and static YADE tensors on random
        // packings: the affine one is stiffer in every strain direction
        // (positive definite symmetric part of D − C), as for an energy
        // bound, although no variational principle guarantees it here.
        let s = f.iterative.stiffness(E_B, g_b).unwrap().voigt;
        let diff: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| d[i][j] - s[i][j]));
        let eig = sym_mandel_eigenvalues(&diff);
        assert!(eig.iter().all(|&l| l > 0.0), "α = {alpha}: {eig:?}");
    }
}

/// The plain mean of `a = 2R/l` over the bonds.
fn mean_a(f: &Fixture) -> f64 {
    let g = BondGeometry::of_network(&f.packing, &f.network).unwrap();
    g.iter().map(|g| g.shear_scale(YADE)).sum::<f64>() / g.len() as f64
}

#[test]
fn inverse_recovers_the_yade_bond_moduli() {
    let f = fixture();
    let (e_b, g_b) = (27e9, 0.23 * 27e9);
    let target = nearest_isotropic(&f.iterative.stiffness(e_b, g_b).unwrap().voigt);
    let cal = calibrate(
        &f.iterative,
        target.young,
        target.poisson,
        &CalibrationOptions {
            tolerance: 1e-6,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        (cal.young_bond / e_b - 1.0).abs() < 1e-5,
        "{}",
        cal.young_bond
    );
    assert!(
        (cal.shear_bond / g_b - 1.0).abs() < 1e-4,
        "{}",
        cal.shear_bond
    );
    // The mid-branch inverse of the same targets gives other moduli (G_b
    // about ⟨a⟩ = 0.88 times YADE's; measured 0.90): the kinematics matters
    // for a YADE user.
    let mid = calibrate(
        &f.mid,
        target.young,
        target.poisson,
        &CalibrationOptions::default(),
    )
    .unwrap();
    assert!(
        (mid.shear_bond / g_b - 1.0).abs() > 0.05,
        "{}",
        mid.shear_bond
    );
}

/// Two independent methods: the relaxed DEM cell with YADE's kinematics
/// (`pericell_core::dem::elastic::dynamic_stiffness`, the engine's YADE bond
/// pass) and the static non-symmetric solve give the same stiffness.
#[test]
fn dem_with_yade_kinematics_equals_the_static_solve() {
    let f = fixture();
    let g_b = 0.2 * E_B;
    let mut p = pericell_core::dem::StiffnessParams::default();
    p.dem.kinematics = YADE;
    let dem = pericell_core::dem::dynamic_stiffness(&f.packing, &f.network, E_B, g_b, &p).unwrap();
    let stat = f.iterative.stiffness(E_B, g_b).unwrap().voigt;
    let (a, b) = (nearest_isotropic(&dem), nearest_isotropic(&stat));
    assert!(
        (a.young / b.young - 1.0).abs() < 1e-5,
        "{} vs {}",
        a.young,
        b.young
    );
    assert!(
        (a.poisson - b.poisson).abs() < 1e-5,
        "{} vs {}",
        a.poisson,
        b.poisson
    );
    // And mid-branch differs by far more than that.
    let mid = nearest_isotropic(&f.mid.stiffness(E_B, g_b).unwrap().voigt);
    assert!(mid.young / b.young - 1.0 > 5e-3);
}
