//! Times the packing generator: `cargo run --release -p pericell-core --example pack_bench -- 2000 10000`.
use pericell_core::{generate_packing, BondNetwork, PackingSpec};
use std::time::Instant;

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("particle counts"))
        .collect();
    for n in sizes {
        let t = Instant::now();
        let spec = PackingSpec {
            particles: n,
            radius: 1.0,
            polydispersity: 0.0,
            seed: 1,
        };
        let (p, rep) = generate_packing(&spec, &Default::default(), &mut |g| {
            if std::env::var("TRACE").is_ok() {
                eprintln!(
                    "{:?} {} phi={:.5} p/p*={:.3e} unb={:.2e}",
                    g.phase, g.step, g.packing_fraction, g.pressure_ratio, g.unbalanced
                )
            }
        })
        .unwrap();
        let secs = t.elapsed().as_secs_f64();
        let net = BondNetwork::build(&p, 1.5).unwrap();
        let st = net.stats(&p);
        println!(
            "N={n} phi={:.4} mean_ov={:.2e} max_ov={:.2e} steps={}+{} rebuilds={} unb={:.1e} fabric={:.4} z={:.2} secs={secs:.2}",
            rep.packing_fraction,
            rep.overlaps.mean,
            rep.overlaps.max,
            rep.compaction_steps,
            rep.relaxation_steps,
            rep.neighbor_rebuilds,
            rep.unbalanced,
            st.fabric_anisotropy,
            st.coordination
        );
    }
}
