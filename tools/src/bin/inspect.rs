//! Runs the stages on one frame, prints wall and CPU time per stage, and writes overlays.
//!
//! `cargo run --release -p groundnav-tools --bin inspect -- FRAME.png OUT_PREFIX [RUNS]`
//! writes `OUT_PREFIX-superpixels.png`, `-edges.png`, `-hough.png` (vertical green,
//! inclined blue, others yellow, threshold line magenta, polygon cyan) and `-wc.png`.

use groundnav_segment::{
    GeometryParams, HoughWorkspace, SlicParams, canny, compute_features, cue_from_edges,
    draw_boundaries, draw_line, draw_polygon, slic, tint_by_superpixel, tint_mask, to_grey,
};
use std::time::Instant;

/// User + system CPU time of this process, seconds (from /proc/self/stat, 10 ms ticks).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn time<T>(name: &str, runs: usize, mut f: impl FnMut() -> T) -> T {
    let mut walls = Vec::new();
    let c0 = cpu_seconds();
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        out = Some(f());
        walls.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let cpu = (cpu_seconds() - c0) * 1e3 / runs as f64;
    walls.sort_by(f64::total_cmp);
    println!(
        "{name:<12} wall median {:7.2} ms  min {:7.2} ms  cpu {:7.2} ms/run",
        walls[walls.len() / 2],
        walls[0],
        cpu
    );
    out.expect("runs >= 1")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .cloned()
        .unwrap_or("/work/shared/datasets/blender-dev/scenes/000/frame0.png".into());
    let prefix = args.get(2).cloned().unwrap_or("/tmp/seg".into());
    let runs: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let img = image::open(&path)?.to_rgb8();
    for it in [1u32, 5, 10] {
        let p = SlicParams {
            iterations: it,
            ..SlicParams::default()
        };
        time(&format!("slic it{it}"), runs, || slic(&img, &p))?;
    }
    let sp = time("slic", runs, || slic(&img, &SlicParams::default()))?;
    println!("superpixels: {}", sp.count());
    let _f = time("features", runs, || compute_features(&img, &sp))?;
    let grey = time("grey", runs, || to_grey(&img));
    let edges = time("canny", runs, || canny(&grey, Default::default()))?;
    println!("edge pixels: {}", edges.count());
    let params = GeometryParams::default();
    let mut ws = HoughWorkspace::default();
    let cue = time("hough+poly", runs, || {
        cue_from_edges(edges.clone(), &sp, &params, &mut ws)
    })?;
    println!(
        "segments {} (threshold {}, {} Hough runs), vertical {}, inclined {}, line {:?}",
        cue.segments.len(),
        cue.hough_threshold,
        cue.hough_runs,
        cue.vertical.len(),
        cue.inclined.len(),
        cue.threshold_line
    );

    if let Ok(models) = std::env::var("GROUNDNAV_MODELS") {
        let models = groundnav_segment::Models::load(std::path::Path::new(&models))?;
        let mut seg = groundnav_segment::Segmenter::new(models, Default::default())?;
        let out = time("whole", runs, || seg.segment(&img))?;
        println!("last run stage timings: {:?}", out.timings);
    }
    let mut a = img.clone();
    draw_boundaries(&mut a, &sp, [255, 0, 0]);
    a.save(format!("{prefix}-superpixels.png"))?;
    let mut e = image::RgbImage::new(img.width(), img.height());
    tint_mask(&mut e, &cue.edges.edges, [255, 255, 255], 1.0);
    e.save(format!("{prefix}-edges.png"))?;
    let mut hgh = img.clone();
    for (i, s) in cue.segments.iter().enumerate() {
        let c = if cue.vertical.contains(&i) {
            [0, 220, 0]
        } else if cue.inclined.contains(&i) {
            [0, 80, 255]
        } else {
            [230, 200, 0]
        };
        draw_line(
            &mut hgh,
            [s.a[0] as f64, s.a[1] as f64],
            [s.b[0] as f64, s.b[1] as f64],
            c,
        );
    }
    let l = cue.threshold_line;
    let wf = img.width() as f64;
    draw_line(
        &mut hgh,
        [0.0, l.y_at(0.0)],
        [wf, l.y_at(wf)],
        [255, 0, 255],
    );
    draw_polygon(&mut hgh, &cue.polygon, [0, 255, 255]);
    hgh.save(format!("{prefix}-hough.png"))?;
    let mut wc = img.clone();
    tint_by_superpixel(&mut wc, &sp, &cue.wc, [0, 255, 0], 0.6);
    draw_boundaries(&mut wc, &sp, [90, 90, 90]);
    wc.save(format!("{prefix}-wc.png"))?;
    Ok(())
}
