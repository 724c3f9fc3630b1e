//! Timing and memory of the static solver.
//!
//! ```text
//! cargo run --release -p pericell-static --example static_bench [-- OPTIONS]
//!   --sizes 2000,10000   particle counts (default 2000,10000)
//!   --large              also N = 50000
//!   --kind auto|direct|iterative|all   solver(s) to time (default all)
//!   --ir 1.5             interaction ratio
//!   --cache DIR          keep generated packings as JSON in DIR and reuse them
//! ```
//!
//! For each size: generate a packing (equal spheres, r = 1 mm), bond it at
//! `I_r`, and for each solver kind time the set-up (mechanisms, ordering,
//! symbolic analysis), one full 6×6 stiffness (assembly, factorization,
//! solve, residual check), a sweep over five values of `α = G_b/E_b > 0`
//! (one symbolic analysis reused) and the central-force case `α = 0`. Peak
//! memory is the process's `VmHWM`, reset before each case through
//! `/proc/self/clear_refs`, so it is the peak of that case (plus the packing).

use pericell_core::{
    generate::CompactionParams, generate_packing, BondNetwork, Packing, PackingSpec,
};
use pericell_static::{constants::nearest_isotropic, SolverKind, SolverOptions, StaticSolver};
use std::time::Instant;

fn vm(field: &str) -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(field))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let mut sizes: Vec<usize> = get("--sizes")
        .map(|s| {
            s.split(',')
                .map(|v| v.trim().parse().expect("size"))
                .collect()
        })
        .unwrap_or_else(|| vec![2000, 10000]);
    if args.iter().any(|a| a == "--large") {
        sizes.push(50000);
    }
    let ir: f64 = get("--ir").map(|v| v.parse().expect("ir")).unwrap_or(1.5);
    let kinds: Vec<SolverKind> = match get("--kind").as_deref() {
        Some("auto") => vec![SolverKind::Auto],
        Some("direct") => vec![SolverKind::Direct],
        Some("iterative") => vec![SolverKind::Iterative],
        _ => vec![SolverKind::Auto, SolverKind::Direct, SolverKind::Iterative],
    };
    println!("threads: {}", rayon::current_num_threads());
    let e_b = 30e9;
    for &n in &sizes {
        let t = Instant::now();
        let spec = PackingSpec {
            particles: n,
            radius: 1e-3,
            polydispersity: 0.0,
            seed: 1,
        };
        let cache =
            get("--cache").map(|d| std::path::Path::new(&d).join(format!("packing-{n}.json")));
        let cached: Option<Packing> = cache
            .as_ref()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .and_then(|s| serde_json::from_str(&s).ok());
        let packing = match cached {
            Some(p) => p,
            None => {
                let (p, _) = generate_packing(&spec, &CompactionParams::default(), &mut |_| {})
                    .expect("packing");
                if let Some(f) = &cache {
                    let _ = std::fs::create_dir_all(f.parent().expect("dir"));
                    let _ = std::fs::write(f, serde_json::to_string(&p).expect("json"));
                }
                p
            }
        };
        let net = BondNetwork::build(&packing, ir).expect("network");
        println!(
            "\nN = {n}: packing ready in {:.1} s, {} bonds at I_r = {ir}",
            t.elapsed().as_secs_f64(),
            net.bonds.len()
        );
        for &kind in &kinds {
            reset_peak();
            let base = vm("VmRSS:");
            let options = SolverOptions {
                kind,
                ..Default::default()
            };
            let t = Instant::now();
            let solver = match StaticSolver::with_options(&packing, &net, options) {
                Ok(s) => s,
                Err(e) => {
                    println!("  {kind:?}: set-up failed: {e}");
                    continue;
                }
            };
            let setup = t.elapsed().as_secs_f64();
            let info = solver.info();
            let t = Instant::now();
            let c = match solver.stiffness(e_b, 0.2 * e_b) {
                Ok(c) => c,
                Err(e) => {
                    println!("  {kind:?}: solve failed: {e}");
                    continue;
                }
            };
            let full = t.elapsed().as_secs_f64();
            let iso = nearest_isotropic(&c.voigt);
            println!(
                "  {kind:?} -> {:?}: {} dofs, K {} entries, factor {} ({:.2} GB, {:.2e} flops)",
                info.method,
                info.dofs,
                info.matrix_entries,
                info.factor_entries
                    .map_or("-".into(), |v| format!("{v:.3e}")),
                info.factor_entries.map_or(0.0, |v| v * 8.0 / 1e9),
                info.factor_flops.unwrap_or(0.0),
            );
            println!(
                "    set-up {setup:.2} s; stiffness {full:.2} s (assemble {:.2}, factor {:.2}, \
                 solve {:.2}, check {:.2}; {} CG iterations); residual {:.1e}; E = {:.4e}, ν = {:.4}",
                c.timings.assemble,
                c.timings.factor,
                c.timings.solve,
                c.timings.check,
                c.iterations,
                c.residual,
                iso.young,
                iso.poisson
            );
            let t = Instant::now();
            let mut nus = Vec::new();
            for alpha in [0.05, 0.1, 0.2, 0.5, 1.0] {
                let c = solver.stiffness(e_b, alpha * e_b).expect("sweep");
                nus.push(format!(
                    "{alpha}: {:.4}",
                    nearest_isotropic(&c.voigt).poisson
                ));
            }
            let sweep = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let c0 = solver.stiffness(e_b, 0.0);
            let central = t.elapsed().as_secs_f64();
            let nu0 = c0
                .map(|c| format!("{:.4}", nearest_isotropic(&c.voigt).poisson))
                .unwrap_or_else(|e| e.to_string());
            println!(
                "    α sweep (5 values) {sweep:.2} s; α = 0 (incl. its set-up) {central:.2} s; \
                 ν(α): {}, 0: {nu0}",
                nus.join(", ")
            );
            println!(
                "    peak memory {:.0} MB (VmHWM; {:.0} MB before the case)",
                vm("VmHWM:"),
                base
            );
        }
    }
}
