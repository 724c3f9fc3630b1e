//! Mid-branch against YADE bond kinematics on one packing: static `E`, `ν`,
//! the affine estimates and the solve times.
//!
//! ```text
//! cargo run --release -p pericell-static --example yade_static [-- PACKING.txt] [--ir 1.5] [--alpha 0.2] [--kind auto|direct|iterative]
//! ```
//!
//! Without a packing file, a packing of 300 equal spheres is generated.

use pericell_core::{generate::CompactionParams, generate_packing, BondNetwork, PackingSpec};
use pericell_static::{
    affine_stiffness_for, constants::nearest_isotropic, BondKinematics, SolverKind, SolverOptions,
    StaticSolver,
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
        rows.push(iso);
    }
    println!(
        "YADE/mid-branch: E ratio {:.5} ({:+.2} %), ν difference {:+.5}",
        rows[1].young / rows[0].young,
        100.0 * (rows[1].young / rows[0].young - 1.0),
        rows[1].poisson - rows[0].poisson
    );
}
