//! Times building and solving the benchmark energies once each and prints the solve counters
//! and the agreement with the synthetic truth (a quick look; `cargo bench` measures).
//!
//! `cargo run --release -p groundnav-tools --bin cut_timing`

#[path = "../../../crates/groundnav-maxflow/benches/energy/mod.rs"]
mod energy;

use std::time::Instant;

use groundnav_maxflow::Algorithm;

/// CPU time of this thread in nanoseconds (from /proc/thread-self/schedstat), so that the
/// figures are not inflated when other processes share the cores; 0 where unavailable.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// Wall and CPU milliseconds of `f`.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    let cpu = thread_cpu_ns();
    let t = Instant::now();
    let out = f();
    let wall = t.elapsed().as_secs_f64() * 1e3;
    let cpu = (thread_cpu_ns() - cpu) as f64 * 1e-6;
    (out, wall, cpu)
}

fn main() {
    let f = energy::frame(energy::WIDTH, energy::HEIGHT, 0.10, 1);
    let cases = [
        (
            "contrast k=50",
            energy::contrast_energy(&f, 50.0, 0.0),
            energy::contrast_energy(&f, 50.0, 0.02),
        ),
        (
            "seed k=50 cap=1000",
            energy::seed_energy(&f, 50.0, 1000.0, 0.0),
            energy::seed_energy(&f, 50.0, 1000.0, 0.02),
        ),
        (
            "seed-normalised k=50 cap=1000",
            energy::seed_energy_normalised(&f, 50.0, 1000.0, 0.0),
            energy::seed_energy_normalised(&f, 50.0, 1000.0, 0.02),
        ),
    ];
    let filter = std::env::args().nth(1).unwrap_or_default();
    for (name, first, second) in cases {
        if !name.contains(&filter) {
            continue;
        }
        let q1 = energy::quantize(&f, &first, 100.0);
        let q2 = energy::quantize(&f, &second, 100.0);
        for algorithm in [
            Algorithm::BoykovKolmogorov,
            Algorithm::Ibfs,
            Algorithm::CapacityScaling,
            Algorithm::PushRelabel,
            Algorithm::Auto,
        ] {
            let (mut g, build_wall, build_cpu) = timed(|| energy::build(&q1));
            let (flow, solve_wall, solve_cpu) = timed(|| g.maxflow_with(algorithm));
            let stats = g.stats();
            let acc = energy::accuracy(&g, &f);
            let (_, _set_wall, set_cpu) =
                timed(|| g.set_all_tweights(&q2.source, &q2.sink).unwrap());
            let (flow2, reuse_wall, reuse_cpu) = timed(|| g.maxflow_reuse_with(algorithm));
            let reuse_stats = g.stats();
            let mut fresh = energy::build(&q2);
            let (flow2_fresh, fresh_wall, fresh_cpu) = timed(|| fresh.maxflow());
            assert_eq!(flow2, flow2_fresh);
            assert_eq!(g.source_mask(), fresh.source_mask());
            let mut par = energy::build(&q1);
            let (flow_par, par_wall, par_cpu) = timed(|| par.maxflow_parallel(2, algorithm));
            assert_eq!(flow_par, flow);
            println!(
                "  parallel 2 bands: {par_wall:.1} wall ({par_cpu:.1} cpu main thread), merge stats {:?}",
                par.stats()
            );
            println!(
                "{name} {algorithm:?}: build {build_cpu:.1} ms cpu ({build_wall:.1} wall), solve {solve_cpu:.1} cpu ({solve_wall:.1} wall) \
                 [flow {flow}, {} aug, {} path arcs, {} orphans, {} growths, acc {acc:.3}]; second cut: set t-links {set_cpu:.1} + reuse \
                 {reuse_cpu:.1} cpu ({reuse_wall:.1} wall, {} aug) vs fresh {fresh_cpu:.1} cpu ({fresh_wall:.1} wall)",
                stats.augmentations,
                stats.path_arcs,
                stats.orphans,
                stats.growths,
                reuse_stats.augmentations,
            );
        }
    }
}
