//! Regular lattices against closed forms.
//!
//! In a lattice where every particle is a centre of symmetry with an
//! isotropic local fabric (FCC, simple cubic), the affine field is in
//! equilibrium: opposite bonds cancel each other's forces, and the torques
//! `Σ_b (l/2) × F_b ∝ ε_ijk (E·F)_kj` vanish because `E·F` is symmetric
//! for `F = I/3`. So the static stiffness equals the affine one.
//!
//! **FCC by hand.** Touching spheres of radius `r`, lattice constant
//! `a = 2√2 r`, 12 neighbours at `l = 2r` along the 6 directions
//! `(±1, 1, 0)/√2` and permutations (each bond counted once). Per particle
//! `6` bonds, `V/N = a³/4`, so `c = Σ A l / V = 6 π r² 2r · 4/a³ = 3π/√2`
//! (independent of `r`). Averages over the 6 directions: `⟨n1⁴⟩ = 1/6`,
//! `⟨n1² n2²⟩ = 1/12`, `⟨n1²⟩ = 1/3`. With `D = c ⟨(E_b − G_b) a aᵀ +
//! G_b G(n)ᵀ G(n)⟩` (see `analytical`):
//!
//! - `C11 = c [(E_b − G_b)/6 + G_b/3] = c (E_b + G_b)/6`
//! - `C12 = c (E_b − G_b)/12`
//! - `C44 = c [(E_b − G_b)/12 + G_b (n2² + n3²)/4] = c (E_b + G_b)/12`
//!
//! (Cauchy relation `C12 = C44` for central forces, `G_b = 0`.)

use pericell_core::{lattice, BondNetwork};
use pericell_static::{
    affine_stiffness, constants::relative_difference, SolverKind, SolverOptions, StaticError,
    StaticSolver, Voigt6,
};

const R: f64 = 1e-3;

fn fcc_closed_form(e_b: f64, g_b: f64) -> Voigt6 {
    let c = 3.0 * std::f64::consts::PI / 2f64.sqrt();
    let (c11, c12, c44) = (
        c * (e_b + g_b) / 6.0,
        c * (e_b - g_b) / 12.0,
        c * (e_b + g_b) / 12.0,
    );
    std::array::from_fn(|i| {
        std::array::from_fn(|j| match (i < 3 && j < 3, i == j) {
            (true, true) => c11,
            (true, false) => c12,
            (false, true) => c44,
            (false, false) => 0.0,
        })
    })
}

fn fcc() -> (pericell_core::Packing, BondNetwork) {
    let p = lattice::fcc(3, 2.0 * 2f64.sqrt() * R, R);
    let net = BondNetwork::build(&p, 1.1).unwrap();
    assert_eq!(net.bonds.len(), 6 * p.len());
    (p, net)
}

fn solver(p: &pericell_core::Packing, net: &BondNetwork, kind: SolverKind) -> StaticSolver {
    let options = SolverOptions {
        kind,
        ..Default::default()
    };
    StaticSolver::with_options(p, net, options).unwrap()
}

#[test]
fn fcc_static_equals_affine_equals_closed_form() {
    let (p, net) = fcc();
    let e_b = 30e9;
    for alpha in [0.0, 0.25, 1.0] {
        let g_b = alpha * e_b;
        let exact = fcc_closed_form(e_b, g_b);
        let affine = affine_stiffness(&p, &net, e_b, g_b).unwrap();
        assert!(
            relative_difference(&affine, &exact) < 1e-13,
            "affine α = {alpha}"
        );
        for kind in [SolverKind::Direct, SolverKind::Iterative] {
            let s = solver(&p, &net, kind);
            assert!(s.removed_particles().is_empty());
            let c = s.stiffness(e_b, g_b).unwrap();
            let d = relative_difference(&c.voigt, &exact);
            assert!(d < 1e-10, "static {kind:?} α = {alpha}: {d:e}");
            assert!(c.residual < 1e-9);
        }
    }
}

#[test]
fn fcc_field_is_affine_without_rotation() {
    let (p, net) = fcc();
    let s = solver(&p, &net, SolverKind::Direct);
    let e = [1e-4, -2e-4, 0.5e-4, 3e-4, -1e-4, 2e-4];
    let f = s.response(30e9, 6e9, e).unwrap();
    let em = pericell_core::tensor::voigt_to_strain(&e);
    // The fixed particle does not move; every other one follows E (x − x_f).
    let fixed = f
        .displacements
        .iter()
        .position(|u| u.norm() == 0.0)
        .unwrap();
    let x = p.positions();
    for (k, u) in f.displacements.iter().enumerate() {
        let affine = em * (x[k] - x[fixed]);
        assert!((u - affine).norm() < 1e-12 * R, "particle {k}");
        assert!(f.rotations[k].norm() < 1e-12);
    }
    assert!((f.energy - f.macro_energy).abs() < 1e-10 * f.energy);
    let c = s.stiffness(30e9, 6e9).unwrap();
    for (i, row) in c.voigt.iter().enumerate() {
        let sigma: f64 = row.iter().zip(&e).map(|(a, b)| a * b).sum();
        assert!((f.stress[i] - sigma).abs() < 1e-9 * 30e9 * 1e-4);
    }
}

#[test]
fn simple_cubic_collective_mechanisms() {
    // Nearest-neighbour simple cubic: every particle has 6 well-spread bonds,
    // so no single-particle check objects, yet
    // - with central forces whole rows slide along their own line;
    // - with shear springs but no rolling resistance, an even lattice can
    //   spin like meshing gears (θ alternating in sign on the two
    //   sublattices: every bond joins opposite signs, so Δu_c = 0).
    // The direct solver must report them. The macroscopic stiffness is still
    // defined: the full matrix [[K_uu, K_uE], [K_Eu, K_EE]] is positive
    // semi-definite, so K_uu m = 0 implies K_Eu m = 0 and no macroscopic
    // strain loads a mechanism. Conjugate gradients, which stay in the range
    // of K_uu, compute it: the affine tensor here (the lattice is
    // centro-symmetric).
    let p = lattice::simple_cubic(4, 2.0 * R, R);
    let net = BondNetwork::build(&p, 1.05).unwrap();
    let direct = solver(&p, &net, SolverKind::Direct);
    assert!(direct.removed_particles().is_empty());
    assert!(direct.removed_particles_central().unwrap().is_empty());
    for g_b in [0.0, 9e9] {
        assert!(
            matches!(
                direct.stiffness(30e9, g_b),
                Err(StaticError::CollectiveMechanism { .. })
            ),
            "G_b = {g_b}"
        );
        let c = solver(&p, &net, SolverKind::Iterative)
            .stiffness(30e9, g_b)
            .unwrap();
        let affine = affine_stiffness(&p, &net, 30e9, g_b).unwrap();
        let scale = affine[0][0];
        let worst = c
            .voigt
            .iter()
            .flatten()
            .zip(affine.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-8 * scale, "G_b = {g_b}: {worst:e}");
    }
    // An odd lattice cannot close the gear pattern periodically: it is rigid
    // with shear springs, centro-symmetric with isotropic fabric, so
    // static = affine. C12 = 0 (no diagonal bonds), C11 = c E_b/3,
    // C44 = c G_b/6 with c = 3 π r² 2r / (2r)³.
    let p = lattice::simple_cubic(5, 2.0 * R, R);
    let net = BondNetwork::build(&p, 1.05).unwrap();
    let s = solver(&p, &net, SolverKind::Direct);
    let c = s.stiffness(30e9, 9e9).unwrap();
    let affine = affine_stiffness(&p, &net, 30e9, 9e9).unwrap();
    assert!(relative_difference(&c.voigt, &affine) < 1e-10);
    let cf = 6.0 * std::f64::consts::PI / 8.0;
    assert!((c.voigt[0][0] - cf * 30e9 / 3.0).abs() < 1e-9 * cf * 30e9);
    assert!(c.voigt[0][1].abs() < 1e-9 * cf * 30e9);
    assert!((c.voigt[3][3] - cf * 9e9 / 6.0).abs() < 1e-9 * cf * 30e9);
}
