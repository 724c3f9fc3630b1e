//! Mid-branch against YADE bond kinematics on one packing: static `E`, `ν`,
//! the affine estimates and the solve times.
//!
//! ```text
//! cargo run --release -p pericell-static --example yade_static [-- PACKING.txt] [--ir 1.5] [--alpha 0.2] [--kind auto|direct|iterative]
//! ```
//!
//! Without a packing file, a packing of 300 equal spheres is generated.
//! Also prints the smallest eigenvalue of the symmetric part of `D − C`
//! (affine minus static, Mandel form, relative to `D11`), and calibrates the
//! YADE bond moduli to the mid-branch `E`, `ν` (the moduli a YADE user needs
//! for the same macroscopic constants).

use pericell_core::{generate::CompactionParams, generate_packing, BondNetwork, PackingSpec};
use pericell_static::{
    affine_stiffness_for, calibrate,
    constants::{nearest_isotropic, stiffness_voigt_to_mandel, to_matrix},
    BondKinematics, CalibrationOptions, SolverKind, SolverOptions, StaticSolver, Voigt6,
};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let ir: f64 = get("--ir").map_or(1.5, |v| v.parse().expect("--ir"));
    let alpha: f64 = get("--alpha").map_or(0.2, |v| v.parse().expect("--alpha"));
    let kind = match get("--kind").as_deref() {
        None | Some("auto") => SolverKind::Auto,
        Some("direct") => SolverKind::Direct,
        Some("iterative") => SolverKind::Iterative,
        Some(k) => panic!("unknown --kind {k}"),
    };
    let packing = match args.first().filter(|a| !a.starts_with("--")) {
        Some(path) => pericell_io::spherepack::read_spherepack(path).expect("packing"),
        None => {
            let spec = PackingSpec {
                particles: 300,
                radius: 1e-3,
                polydispersity: 0.0,
                seed: 3,
            };
            generate_packing(&spec, &CompactionParams::default(), &mut |_| {})
                .expect("packing")
                .0
        }
    };
    let network = BondNetwork::build(&packing, ir).expect("bonds");
    println!(
        "N = {}, bonds = {}, I_r = {ir}, α = {alpha}",
        packing.len(),
        network.bonds.len()
    );
    let e_b = 30e9;
    let mut rows = Vec::new();
    let mut solvers = Vec::new();
    for kin in [BondKinematics::MidBranch, BondKinematics::Yade] {
        let options = SolverOptions {
            kind,
            kinematics: kin,
            ..Default::default()
        };
        let clock = Instant::now();
        let solver = StaticSolver::with_options(&packing, &network, options).expect("solver");
        let setup = clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let c = solver.stiffness(e_b, alpha * e_b).expect("stiffness");
        let time = clock.elapsed().as_secs_f64();
        let iso = nearest_isotropic(&c.voigt);
        let d = affine_stiffness_for(&packing, &network, e_b, alpha * e_b, kin).expect("affine");
        let aff = nearest_isotropic(&d);
        let asym = (0..6)
            .flat_map(|i| (0..6).map(move |j| (i, j)))
            .map(|(i, j)| (c.voigt[i][j] - c.voigt[j][i]).abs())
            .fold(0.0, f64::max)
            / c.voigt[0][0];
        println!(
            "{:>10}: E/E_b = {:.6}  ν = {:.5}  (affine E/E_b = {:.6}, ν = {:.5})  ⟨a⟩ = {:.5}  \
             {:?}, {} it, residual {:.1e}, set-up {setup:.2} s, solve {time:.2} s \
             (assemble {:.2}, factor {:.2}, solve {:.2}, check {:.2}), max |C − Cᵀ|/C11 = {asym:.1e}",
            kin.name(),
            iso.young / e_b,
            iso.poisson,
            aff.young / e_b,
            aff.poisson,
            solver.mean_shear_scale(),
            c.method,
            c.iterations,
            c.residual,
            c.timings.assemble,
            c.timings.factor,
            c.timings.solve,
            c.timings.check,
        );
        println!(
            "{:>10}: min eig sym(D − C)/D11 = {:.4}",
            kin.name(),
            min_eig_difference(&d, &c.voigt)
        );
        rows.push(iso);
        solvers.push(solver);
    }
    println!(
        "YADE/mid-branch: E ratio {:.5} ({:+.2} %), ν difference {:+.5}",
        rows[1].young / rows[0].young,
        100.0 * (rows[1].young / rows[0].young - 1.0),
        rows[1].poisson - rows[0].poisson
    );
    let clock = Instant::now();
    let options = CalibrationOptions::default();
    let cal = calibrate(&solvers[1], rows[0].young, rows[0].poisson, &options).expect("inverse");
    println!(
        "YADE moduli for the mid-branch E, ν: E_b = {:.5e} ({:+.2} %), G_b/E_b = {:.5} \
         (mid-branch {alpha}), {} static solves, {:.2} s",
        cal.young_bond,
        100.0 * (cal.young_bond / e_b - 1.0),
        cal.shear_ratio,
        cal.iterations,
        clock.elapsed().as_secs_f64()
    );
}

/// The smallest eigenvalue of the symmetric part of `D − C` in Mandel form,
/// relative to `D11`.
fn min_eig_difference(d: &Voigt6, c: &Voigt6) -> f64 {
    let diff: Voigt6 = std::array::from_fn(|i| std::array::from_fn(|j| d[i][j] - c[i][j]));
    let m = to_matrix(&stiffness_voigt_to_mandel(&diff));
    let eig = (0.5 * (m + m.transpose())).symmetric_eigenvalues();
    eig.iter().cloned().fold(f64::INFINITY, f64::min) / d[0][0]
}
