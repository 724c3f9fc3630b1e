//! The paper's central check (§5): static FEM and quasi-static DEM give the
//! same elastic stiffness on the same packing.

use pericell_core::{
    dem::elastic::{dynamic_stiffness, StiffnessParams},
    generate_packing, BondNetwork, PackingSpec,
};
use pericell_static::StaticSolver;

#[test]
fn dem_stiffness_matches_the_static_solver() {
    let spec = PackingSpec {
        particles: 300,
        radius: 1e-3,
        polydispersity: 0.0,
        seed: 11,
    };
    let (packing, _) = generate_packing(&spec, &Default::default(), &mut |_| {}).unwrap();
    let net = BondNetwork::build(&packing, 1.5).unwrap();
    let (e_b, g_b) = (30e9, 6e9);
    let stat = StaticSolver::new(&packing, &net)
        .unwrap()
        .stiffness(e_b, g_b)
        .unwrap()
        .voigt;
    let dynm = dynamic_stiffness(&packing, &net, e_b, g_b, &StiffnessParams::default()).unwrap();
    let big = stat.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..6 {
        for j in 0..6 {
            if stat[i][j].abs() > 0.01 * big {
                let rel = (dynm[i][j] - stat[i][j]).abs() / stat[i][j].abs();
                assert!(
                    rel < 5e-3,
                    "C[{i}][{j}]: dynamic {:.6e} static {:.6e} ({:.3} %)",
                    dynm[i][j],
                    stat[i][j],
                    100.0 * rel
                );
            }
        }
    }
}
