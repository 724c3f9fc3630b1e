//! The static solver on a dense random packing (generated once per test
//! run, in memory).
//!
//! N = 1000 keeps the whole file at a few seconds in the dev profile. The
//! isotropic closed form is compared exactly with the Mandel projection of
//! the affine tensor (they are equal for any bond list, see `analytical`),
//! so that check does not depend on N; what depends on N is the residual
//! anisotropy of the tensors, which at N = 1000 is tested with an honest
//! tolerance of a few percent (it decreases roughly like N^{-1/2}; the
//! issue's N ≥ 2000 would halve it, at twice the generation time).

use pericell_core::{
    cell::rotation,
    generate::CompactionParams,
    generate_packing,
    rng::{RandomStream, Stream},
    tensor::voigt_to_strain,
    Bond, BondNetwork, Packing, PackingSpec, Vec3,
};
use pericell_static::{
    affine_stiffness,
    analytical::{bond_volume_fraction, isotropic_estimate},
    calibrate,
    constants::{
        anisotropy, axial_young, invert, nearest_isotropic, relative_difference, rotate_stiffness,
        stiffness_voigt_to_mandel, to_matrix,
    },
    CalibrationOptions, InverseError, SolverKind, SolverOptions, StaticSolver, Voigt6,
};
use std::sync::OnceLock;

const E_B: f64 = 30e9;
const R: f64 = 1e-3;

struct Fixture {
    packing: Packing,
    network: BondNetwork,
    auto: StaticSolver,
    direct: StaticSolver,
    iterative: StaticSolver,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let spec = PackingSpec {
            particles: 1000,
            radius: R,
            polydispersity: 0.0,
            seed: 11,
        };
        let (packing, _) =
            generate_packing(&spec, &CompactionParams::default(), &mut |_| {}).unwrap();
        let network = BondNetwork::build(&packing, 1.5).unwrap();
        let with = |kind| {
            StaticSolver::with_options(
                &packing,
                &network,
                SolverOptions {
                    kind,
                    ..Default::default()
                },
            )
            .unwrap()
        };
        Fixture {
            auto: with(SolverKind::Auto),
            direct: with(SolverKind::Direct),
            iterative: with(SolverKind::Iterative),
            packing,
            network,
        }
    })
}

fn mandel_sym_eigenvalues(c: &Voigt6) -> Vec<f64> {
    let m = to_matrix(&stiffness_voigt_to_mandel(c));
    let m = 0.5 * (m + m.transpose());
    m.symmetric_eigenvalues().iter().cloned().collect()
}

fn sub(a: &Voigt6, b: &Voigt6) -> Voigt6 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] - b[i][j]))
}

#[test]
fn static_is_below_affine_in_energy() {
    let f = fixture();
    let mut rng = RandomStream::new(5, Stream::Study);
    for alpha in [0.0, 0.2, 1.0] {
        let d = affine_stiffness(&f.packing, &f.network, E_B, alpha * E_B).unwrap();
        let c = f.auto.stiffness(E_B, alpha * E_B).unwrap().voigt;
        let diff = sub(&d, &c);
        let scale = d[0][0];
        let eig = mandel_sym_eigenvalues(&diff);
        assert!(
            eig.iter().all(|&l| l > -1e-10 * scale),
            "α = {alpha}: {eig:?}"
        );
        // The relaxation is real, not round-off.
        assert!(eig.iter().sum::<f64>() > 1e-3 * scale, "α = {alpha}");
        for _ in 0..20 {
            let e: [f64; 6] = std::array::from_fn(|_| rng.normal());
            let w: f64 = (0..6)
                .map(|i| (0..6).map(|j| e[i] * diff[i][j] * e[j]).sum::<f64>())
                .sum();
            assert!(w >= -1e-10 * scale, "α = {alpha}: eᵀ(D − C)e = {w}");
        }
    }
}

#[test]
fn stiffness_is_linear_in_young_at_fixed_ratio() {
    let f = fixture();
    for s in [&f.direct, &f.iterative] {
        let a = s.stiffness(E_B, 0.3 * E_B).unwrap().voigt;
        let b = s.stiffness(3.0 * E_B, 0.9 * E_B).unwrap().voigt;
        let a3: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| 3.0 * a[i][j]));
        assert!(relative_difference(&b, &a3) < 1e-10);
    }
}

#[test]
fn direct_and_iterative_agree() {
    let f = fixture();
    for alpha in [0.0, 0.05, 0.5] {
        let a = f.direct.stiffness(E_B, alpha * E_B).unwrap();
        let b = f.iterative.stiffness(E_B, alpha * E_B).unwrap();
        assert!(
            relative_difference(&a.voigt, &b.voigt) < 1e-9,
            "α = {alpha}"
        );
        assert!(a.residual < 1e-10 && b.residual <= 1e-9);
        assert_eq!(a.method, SolverKind::Direct);
        assert_eq!(b.method, SolverKind::Iterative);
        assert!(b.iterations > 0);
    }
}

#[test]
fn rotating_the_packing_rotates_the_tensor() {
    let f = fixture();
    let r = rotation(&Vec3::new(0.4, -0.7, 0.6), 0.83);
    let packing = f.packing.rotated(&r).unwrap();
    // Same bonds: a rigid rotation keeps every image shift.
    let network = BondNetwork {
        interaction_ratio: f.network.interaction_ratio,
        bonds: f
            .network
            .bonds
            .iter()
            .map(|b| Bond {
                normal: r * b.normal,
                ..*b
            })
            .collect(),
    };
    let s = StaticSolver::new(&packing, &network).unwrap();
    for alpha in [0.0, 0.3] {
        let c = f.auto.stiffness(E_B, alpha * E_B).unwrap().voigt;
        let cr = s.stiffness(E_B, alpha * E_B).unwrap().voigt;
        let d = relative_difference(&cr, &rotate_stiffness(&c, &r));
        assert!(d < 1e-8, "α = {alpha}: {d:e}");
        let dr = affine_stiffness(&packing, &network, E_B, alpha * E_B).unwrap();
        let d0 = affine_stiffness(&f.packing, &f.network, E_B, alpha * E_B).unwrap();
        assert!(relative_difference(&dr, &rotate_stiffness(&d0, &r)) < 1e-12);
    }
}

#[test]
fn closed_form_is_the_isotropic_part_of_the_affine_tensor() {
    let f = fixture();
    let c = bond_volume_fraction(&f.packing, &f.network);
    assert!((c - f.auto.bond_volume_fraction()).abs() < 1e-12 * c);
    for alpha in [0.0, 0.2, 1.0] {
        let d = affine_stiffness(&f.packing, &f.network, E_B, alpha * E_B).unwrap();
        let est = isotropic_estimate(c, E_B, alpha * E_B).unwrap();
        let iso = nearest_isotropic(&d);
        assert!((iso.young - est.young).abs() < 1e-12 * est.young);
        assert!((iso.poisson - est.poisson).abs() < 1e-12);
        // The affine tensor itself is isotropic to a few percent at N = 1000.
        let a = anisotropy(&d);
        assert!(a < 0.03, "α = {alpha}: anisotropy {a}");
        for e in axial_young(&d).unwrap() {
            assert!(
                (e / est.young - 1.0).abs() < 0.05,
                "α = {alpha}: E_axial {e:e} vs {:e}",
                est.young
            );
        }
        // So is the static tensor.
        let s = f.auto.stiffness(E_B, alpha * E_B).unwrap().voigt;
        assert!(
            anisotropy(&s) < 0.05,
            "static anisotropy {}",
            anisotropy(&s)
        );
    }
}

#[test]
fn energy_stress_and_compliance_are_consistent() {
    let f = fixture();
    let sol = f.auto.solve(E_B, 0.25 * E_B).unwrap();
    let c = sol.stiffness().voigt;
    let s = invert(&c).unwrap();
    let prod = to_matrix(&c) * to_matrix(&s);
    assert!((prod - nalgebra::Matrix6::identity()).norm() < 1e-10);
    assert_eq!(sol.stiffness().compliance().unwrap(), s);
    let mut rng = RandomStream::new(8, Stream::Study);
    for _ in 0..3 {
        let e: [f64; 6] = std::array::from_fn(|_| 1e-4 * rng.normal());
        let field = sol.field(e);
        assert!(
            (field.energy - field.macro_energy).abs() < 1e-9 * field.energy,
            "{} vs {}",
            field.energy,
            field.macro_energy
        );
        let sigma: Vec<f64> = (0..6)
            .map(|i| (0..6).map(|j| c[i][j] * e[j]).sum())
            .collect();
        let scale = sigma.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (i, (a, b)) in field.stress.iter().zip(&sigma).enumerate() {
            assert!((a - b).abs() < 1e-8 * scale, "Love–Weber σ_{i}");
        }
        // The same load as a prescribed stress.
        let back = sol.field_for_stress(field.stress).unwrap();
        for (a, b) in back.strain.iter().zip(&e) {
            assert!((a - b).abs() < 1e-8 * 1e-4);
        }
        // Particles do not follow the affine field in a random packing.
        let em = voigt_to_strain(&e);
        let x = f.packing.positions();
        let fixed = field
            .displacements
            .iter()
            .position(|u| u.norm() == 0.0)
            .unwrap();
        let fluct: f64 = field
            .displacements
            .iter()
            .zip(x)
            .map(|(u, xk)| (u - em * (xk - x[fixed])).norm())
            .sum::<f64>()
            / x.len() as f64;
        assert!(fluct > 1e-3 * 1e-4 * R, "fluctuation {fluct:e}");
        assert!(field.rotations.iter().any(|t| t.norm() > 0.0));
    }
    // Through the solver's one-shot API.
    let field = f
        .auto
        .response(E_B, 0.25 * E_B, [1e-4, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert!((field.stress[0] - c[0][0] * 1e-4).abs() < 1e-8 * c[0][0] * 1e-4);
    let field = f
        .auto
        .response_to_stress(E_B, 0.25 * E_B, [1e6, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert!((field.strain[0] - s[0][0] * 1e6).abs() < 1e-9 * s[0][0] * 1e6);
}

#[test]
fn central_forces_drop_rotations() {
    let f = fixture();
    let field = f
        .auto
        .response(E_B, 0.0, [0.0, 0.0, 0.0, 1e-4, 0.0, 0.0])
        .unwrap();
    assert!(field
        .rotations
        .iter()
        .all(|t| t.norm() == 0.0 || t.x.is_nan()));
    assert!((field.energy - field.macro_energy).abs() < 1e-9 * field.energy);
    let info = f.auto.info_central().unwrap();
    assert!(!info.rotations);
    assert_eq!(info.dofs, 3 * info.particles);
    assert_eq!(f.auto.info().dofs, 6 * f.auto.info().particles);
    let nu0 = nearest_isotropic(&f.auto.stiffness(E_B, 0.0).unwrap().voigt).poisson;
    let nu1 = nearest_isotropic(&f.auto.stiffness(E_B, 0.2 * E_B).unwrap().voigt).poisson;
    assert!(
        nu0 > nu1 && nu0 > 0.24 && nu0 < 0.3,
        "ν(0) = {nu0}, ν(0.2) = {nu1}"
    );
}

#[test]
fn mechanisms_are_reported_and_removed() {
    let f = fixture();
    let base = f.packing.len() as u32;
    assert!(f.direct.removed_particles().is_empty());
    let x = f.packing.positions();
    let cell = f.packing.cell().clone();
    // New particles: a lone one, one with 2 bonds, and a pair where the
    // second has 2 bonds (one to the first) and the first 3: removing the
    // second leaves the first with 2, so it must go in a second pass.
    let lone = x[0] + Vec3::new(0.3, 0.1, 0.2) * R;
    let two = x[10] + Vec3::new(0.2, -0.4, 0.1) * R;
    let q1 = x[20] + Vec3::new(-0.3, 0.2, 0.4) * R;
    let q2 = x[30] + Vec3::new(0.1, 0.3, -0.2) * R;
    let mut positions = x.to_vec();
    positions.extend([lone, two, q1, q2]);
    let mut radii = f.packing.radii().to_vec();
    radii.extend([R; 4]);
    let packing = Packing::new(cell.clone(), positions, radii).unwrap();
    let xs = packing.positions();
    let bond = |i: u32, j: u32| {
        let (shift, branch) = cell.nearest_image(&xs[i as usize], &xs[j as usize]);
        Bond {
            i,
            j,
            shift,
            length: branch.norm(),
            normal: branch.normalize(),
            area: std::f64::consts::PI * R * R,
        }
    };
    let (t, a, b) = (base + 1, base + 2, base + 3);
    let mut network = f.network.clone();
    network.bonds.extend([
        bond(10, t),
        bond(11, t),
        bond(20, a),
        bond(21, a),
        bond(a, b),
        bond(30, b),
    ]);
    let s = StaticSolver::with_options(
        &packing,
        &network,
        SolverOptions {
            kind: SolverKind::Direct,
            ..Default::default()
        },
    )
    .unwrap();
    let expected = vec![base, base + 1, base + 2, base + 3];
    assert_eq!(s.removed_particles(), expected.as_slice());
    assert_eq!(s.removed_particles_central().unwrap(), expected.as_slice());
    for alpha in [0.0, 0.3] {
        let c0 = f.direct.stiffness(E_B, alpha * E_B).unwrap();
        let c1 = s.stiffness(E_B, alpha * E_B).unwrap();
        assert_eq!(c1.removed_particles, 4);
        assert!(
            relative_difference(&c1.voigt, &c0.voigt) < 1e-10,
            "α = {alpha}"
        );
    }
    let field = s
        .response(E_B, 0.3 * E_B, [1e-4, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    for p in &expected {
        assert!(field.displacements[*p as usize].x.is_nan());
    }
}

#[test]
fn same_result_for_any_thread_count() {
    let f = fixture();
    let run = |threads: usize, s: &StaticSolver| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| s.stiffness(E_B, 0.2 * E_B).unwrap().voigt)
    };
    for s in [&f.direct, &f.iterative] {
        assert_eq!(run(1, s), run(2, s), "{:?}", s.info().method);
    }
}

#[test]
fn inverse_reproduces_its_targets() {
    let f = fixture();
    let options = CalibrationOptions::default();
    for (e, nu) in [(30e9, 0.2), (45e9, 0.12), (10e9, 0.245)] {
        let cal = calibrate(&f.auto, e, nu, &options).unwrap();
        // Independent check with the returned moduli.
        let c = f
            .auto
            .stiffness(cal.young_bond, cal.shear_bond)
            .unwrap()
            .voigt;
        let iso = nearest_isotropic(&c);
        assert!(
            (iso.young / e - 1.0).abs() < 1e-3,
            "E {:e} vs {e:e}",
            iso.young
        );
        assert!(
            (iso.poisson / nu - 1.0).abs() < 1e-3,
            "ν {} vs {nu}",
            iso.poisson
        );
        assert!((cal.achieved_e / e - 1.0).abs() < 1e-3);
        assert!((cal.achieved_nu / nu - 1.0).abs() < 1e-3);
        assert!((cal.shear_bond - cal.shear_ratio * cal.young_bond).abs() < 1e-6 * cal.shear_bond);
        assert!(cal.nu_range[0] < nu && nu < cal.nu_range[1]);
        assert!(cal.iterations <= 8, "{} solves", cal.iterations);
        // The static network is softer than the affine estimate, so the
        // calibrated E_b is above the closed form's.
        assert!(cal.young_bond > cal.closed_form.young_bond);
    }
}

#[test]
fn inverse_refuses_unreachable_poisson_ratios() {
    let f = fixture();
    let options = CalibrationOptions::default();
    for nu in [0.35, -0.2] {
        match calibrate(&f.auto, 30e9, nu, &options) {
            Err(e @ InverseError::PoissonOutOfRange { min, max, .. }) => {
                assert!(min < 0.05 && max > 0.24 && max < 0.3, "[{min}, {max}]");
                let msg = e.to_string();
                assert!(
                    msg.contains(&format!("{max:.4}")) && msg.contains("I_r = 1.5"),
                    "{msg}"
                );
            }
            other => panic!("ν = {nu}: expected PoissonOutOfRange, got {other:?}"),
        }
    }
    // Allowing G_b > E_b reaches negative ν.
    let wide = CalibrationOptions {
        max_shear_ratio: 4.0,
        ..Default::default()
    };
    let cal = calibrate(&f.auto, 30e9, -0.1, &wide).unwrap();
    assert!(cal.shear_ratio > 1.0 && (cal.achieved_nu + 0.1).abs() < 1e-4);
    for (e, nu) in [(-1.0, 0.2), (30e9, 0.5), (f64::NAN, 0.1)] {
        assert!(matches!(
            calibrate(&f.auto, e, nu, &options),
            Err(InverseError::InvalidTarget { .. })
        ));
    }
}
