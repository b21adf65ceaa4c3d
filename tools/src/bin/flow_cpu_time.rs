//! CPU time per Farneback call (user + system, all threads), for a loaded machine where
//! wall-clock benchmarks are unreliable.
//!
//! `cargo run --release -p groundnav-tools --bin flow_cpu_time -- FRAME0 FRAME1 [CALLS]`
//! (RGB or grey PNGs of the same size; OpenCV's default parameters).

use groundnav_core::Plane;
use groundnav_depth::flow::{FarnebackParams, farneback};
use std::error::Error;

/// User + system CPU time of this process so far (all threads), seconds, from
/// `/proc/self/stat` (fields 14 and 15, in clock ticks of 1/100 s on Linux).
fn cpu_seconds() -> Result<f64, Box<dyn Error>> {
    let stat = std::fs::read_to_string("/proc/self/stat")?;
    // The command name (field 2) may contain spaces; fields after its closing ')' are plain.
    let rest = stat.rsplit_once(')').ok_or("malformed /proc/self/stat")?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = fields.get(11).ok_or("no utime")?.parse()?;
    let stime: f64 = fields.get(12).ok_or("no stime")?.parse()?;
    Ok((utime + stime) / 100.0)
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: flow_cpu_time FRAME0 FRAME1 [CALLS]".into());
    }
    let load = |p: &str| -> Result<Plane, Box<dyn Error>> {
        Ok(Plane::from_rgb(&image::open(p)?.to_rgb8()))
    };
    let (a, b) = (load(&args[1])?, load(&args[2])?);
    let calls: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(40);
    let params = FarnebackParams::default();
    // One warm-up call (page faults of the first allocations, rayon's pool start-up).
    let mut flow = farneback(&a, &b, &params)?;
    let (t0, w0) = (cpu_seconds()?, std::time::Instant::now());
    for _ in 0..calls {
        flow = farneback(std::hint::black_box(&a), std::hint::black_box(&b), &params)?;
    }
    let (cpu, wall) = (cpu_seconds()? - t0, w0.elapsed().as_secs_f64());
    let mean_u = flow.data().iter().map(|d| d[0] as f64).sum::<f64>() / flow.data().len() as f64;
    println!(
        "{}x{}: {:.1} ms CPU per call (all threads), {:.1} ms wall per call, {calls} calls; mean du {mean_u:.4} px",
        a.width(),
        a.height(),
        cpu * 1e3 / calls as f64,
        wall * 1e3 / calls as f64,
    );
    Ok(())
}
