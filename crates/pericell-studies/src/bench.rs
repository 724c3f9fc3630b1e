//! `pericell bench`: throughput and memory of the DEM engine on generated
//! cells, with the mixed controller attached (uniaxial tension, the
//! calibration workload) and without it.

use crate::error::RunError;
use pericell_core::{
    control::{ControlParams, LoadPath, MixedControl},
    dem::{elastic::affine_stiffness, on_pool, DemParams, Engine},
    generate::CompactionParams,
    generate_packing,
    law::DamagePlasticLaw,
    tensor::{strain_to_voigt, voigt_to_strain},
    BondNetwork, CoreError, Mat3, PackingSpec, Vec3,
};
use serde::Serialize;
use std::time::Instant;

/// Figures of one benchmark case.
#[derive(Debug, Clone, Serialize)]
pub struct BenchCase {
    /// Spheres.
    pub particles: usize,
    /// Bonds (I_r = 1.5).
    pub bonds: usize,
    /// Steps timed.
    pub steps: usize,
    /// Worker threads.
    pub threads: usize,
    /// Whether the mixed controller drove the cell.
    pub controller: bool,
    /// Wall time of the timed steps (s).
    pub seconds: f64,
    /// Bond updates per second.
    pub bond_updates_per_second: f64,
    /// … per thread.
    pub bond_updates_per_second_per_core: f64,
    /// Peak resident memory of the process so far (bytes).
    pub peak_memory_bytes: u64,
    /// Peak memory over bonds (includes the packing generator's peak).
    pub bytes_per_bond: f64,
    /// Time to generate and bond the packing (s).
    pub generation_seconds: f64,
}

/// Peak resident memory of this process (VmHWM), if the OS tells.
pub fn peak_memory_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?.to_string();
            let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb * 1024)
        })
        .unwrap_or(0)
}

/// Run `steps` steps on an `n`-sphere cell with the default bond law, once
/// with a plain strain rate and once under the mixed controller.
pub fn bench(
    n: usize,
    steps: usize,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<BenchCase>, RunError> {
    let spec = PackingSpec {
        particles: n,
        radius: 1e-3,
        polydispersity: 0.0,
        seed: 1,
    };
    progress(&format!("generating N = {n}"));
    let t0 = Instant::now();
    let (packing, _) = generate_packing(&spec, &CompactionParams::default(), &mut |_| {})?;
    let first = BondNetwork::build(&packing, 1.5)?;
    let generation_seconds = t0.elapsed().as_secs_f64();
    let law = DamagePlasticLaw {
        young: 30e9,
        shear: 6e9,
        eps0: 1e-4,
        epsf: 1e-3,
        cohesion: 5e6,
        friction_angle: 30f64.to_radians(),
    };
    let threads = rayon::current_num_threads();
    let nbonds = first.bonds.len();
    let c0 = affine_stiffness(&packing, &first, law.young, law.shear);
    // The engine consumes the network, so none is held during a run (the
    // peak memory is the engine's); the second case bonds the packing again.
    let mut first = Some(first);
    let mut out = Vec::new();
    for controller in [false, true] {
        progress(&format!("N = {n}, controller {controller}: {steps} steps"));
        let net = match first.take() {
            Some(net) => net,
            None => BondNetwork::build(&packing, 1.5)?,
        };
        let mut eng = Engine::from_network(&packing, net, law, DemParams::default())?;
        let rate = 1.0 / 2e6;
        let t = Instant::now();
        if controller {
            let mut ctrl =
                MixedControl::new(LoadPath::uniaxial(1.0), &c0, ControlParams::default());
            let (mut strain, mut stress) = ([0.0; 6], [0.0; 6]);
            on_pool(|| {
                for k in 0..steps {
                    let tk = k as f64 * rate;
                    let de = ctrl.increment(tk, tk + rate, &strain, &stress);
                    let rep = eng.step(&voigt_to_strain(&de))?;
                    strain = strain_to_voigt(&rep.strain_after);
                    stress = rep.stress_voigt;
                }
                Ok::<_, CoreError>(())
            })?;
        } else {
            eng.apply_strain(&Mat3::from_diagonal(&Vec3::new(rate, 0.0, 0.0)), steps)?;
        }
        let seconds = t.elapsed().as_secs_f64();
        let ups = nbonds as f64 * steps as f64 / seconds;
        let peak = peak_memory_bytes();
        out.push(BenchCase {
            particles: n,
            bonds: nbonds,
            steps,
            threads,
            controller,
            seconds,
            bond_updates_per_second: ups,
            bond_updates_per_second_per_core: ups / threads as f64,
            peak_memory_bytes: peak,
            bytes_per_bond: peak as f64 / nbonds as f64,
            generation_seconds,
        });
    }
    Ok(out)
}
