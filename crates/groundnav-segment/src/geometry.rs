//! The geometry cue Wc: the share of each superpixel inside a floor polygon built from
//! straight lines.
//!
//! The report's construction, with its vague parts made definite (and documented here):
//!
//! 1. Canny (50/150, [`crate::edges`]) on the grey frame.
//! 2. Probabilistic Hough ([`crate::hough::adaptive_hough`]): segments of at least 70 px,
//!    gaps up to 50 px, vote threshold searched until 100–400 segments.
//! 3. Classification by the angle to the image's horizontal axis: **vertical** when within
//!    `vertical_tolerance_deg` = 5 degrees of vertical, **inclined** when between
//!    `inclined_min_deg` = 20 and `inclined_max_deg` = 65 degrees from horizontal (the
//!    perspective images of floor edges running away from the camera); others are ignored.
//! 4. The **threshold line** `y = m x + c`, least squares through the inclined segments'
//!    midpoints. With one midpoint (or all at one x) it is the horizontal line through their
//!    mean; a fit steeper than `max_threshold_slope` (1, i.e. 45 degrees) is replaced by that
//!    horizontal line too (a floor boundary seen by a level camera is never that steep);
//!    with no inclined segment it is the horizontal line through the median lower end of
//!    the long vertical segments (where walls and furniture meet the floor: a low, level
//!    camera sees the wall base as a nearly horizontal line, which is not "inclined"). With
//!    neither (a bare floor before a bare wall, often a carpet, whose lines are all nearly
//!    horizontal) it is the horizontal line through the median midpoint height of the
//!    remaining, near-horizontal segments (less than `inclined_min_deg` from horizontal: the
//!    wall base, skirting boards, the edges of rugs and furniture), when
//!    `horizontal_fallback` is on (the default; the report gives no rule here, and a fixed
//!    line at mid-height cut off the far floor of such frames), and with no segment at all
//!    the line `y = fallback_threshold_y * height` (0.5: the horizon of a level camera).
//! 5. The **floor polygon**: the region below the threshold line and below the lower ends of
//!    the long vertical segments (length at least `long_vertical_px`; their lower ends are
//!    where walls' corners, door frames and furniture legs meet the floor). Its upper
//!    boundary runs from the threshold line at the left border of the image through the lower
//!    ends that lie below the threshold line, in order of x, to the threshold line at the right
//!    border; it is closed along the bottom of the image. Ends above the threshold line are
//!    dropped (they cannot lower the boundary). Between two such ends the boundary is the
//!    straight line joining them, which stays below the threshold line. The polygon is
//!    usually non-convex and is filled properly ([`crate::polygon`]; the original used a
//!    convex fill, and let one vertical line overwrite another).
//! 6. Wc(superpixel) = the fraction of its pixels inside the polygon.

use crate::edges::{CannyParams, EdgeMap, canny};
use crate::error::{Result, SegmentError};
use crate::hough::{AdaptiveHoughParams, HoughWorkspace, Segment, adaptive_hough};
use crate::polygon::fill_polygon;
use crate::superpixels::Superpixels;
use image::{GrayImage, RgbImage};
use rayon::prelude::*;

/// Parameters of the geometry cue.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeometryParams {
    /// Canny thresholds.
    pub canny: CannyParams,
    /// Hough segment extraction and threshold search.
    pub hough: AdaptiveHoughParams,
    /// Largest deviation from vertical of a vertical segment, degrees.
    pub vertical_tolerance_deg: f64,
    /// Smallest angle to the horizontal of an inclined segment, degrees.
    pub inclined_min_deg: f64,
    /// Largest angle to the horizontal of an inclined segment, degrees.
    pub inclined_max_deg: f64,
    /// Vertical segments at least this long (pixels) give polygon vertices.
    pub long_vertical_px: f64,
    /// Steepest accepted threshold line, |dy/dx|.
    pub max_threshold_slope: f64,
    /// With neither inclined nor long vertical segments, take the threshold line through the
    /// median midpoint height of the near-horizontal segments (module doc, step 4).
    #[serde(default = "horizontal_fallback_default")]
    pub horizontal_fallback: bool,
    /// Height of the fallback threshold line, as a fraction of the image height.
    pub fallback_threshold_y: f64,
}

fn horizontal_fallback_default() -> bool {
    true
}

impl Default for GeometryParams {
    fn default() -> Self {
        Self {
            canny: CannyParams::default(),
            hough: AdaptiveHoughParams::default(),
            vertical_tolerance_deg: 5.0,
            inclined_min_deg: 20.0,
            inclined_max_deg: 65.0,
            long_vertical_px: 70.0,
            max_threshold_slope: 1.0,
            horizontal_fallback: true,
            fallback_threshold_y: 0.5,
        }
    }
}

/// The line `y = slope * x + intercept` (pixels).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThresholdLine {
    /// dy/dx.
    pub slope: f64,
    /// y at x = 0, pixels.
    pub intercept: f64,
    /// How the line was obtained.
    pub source: LineSource,
}

/// Where a threshold line came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LineSource {
    /// Least squares through two or more inclined midpoints.
    Fit,
    /// Horizontal line through the mean midpoint (one midpoint, degenerate or too steep fit).
    MeanMidpoint,
    /// No inclined segments: the horizontal line through the median lower end of the long
    /// vertical segments.
    VerticalEnds,
    /// Neither inclined nor long vertical segments: the horizontal line through the median
    /// midpoint height of the near-horizontal segments.
    HorizontalMedian,
    /// No usable segment at all: the fallback horizontal line.
    Fallback,
}

impl ThresholdLine {
    /// y of the line at `x`, pixels.
    pub fn y_at(&self, x: f64) -> f64 {
        self.slope * x + self.intercept
    }
}

/// Everything the geometry cue computed (kept for overlays and diagnostics).
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryCue {
    /// Canny edges.
    pub edges: EdgeMap,
    /// All Hough segments.
    pub segments: Vec<Segment>,
    /// The vote threshold the search settled on.
    pub hough_threshold: u32,
    /// Number of Hough runs of the threshold search.
    pub hough_runs: u32,
    /// Indices into `segments` of the vertical ones.
    pub vertical: Vec<usize>,
    /// Indices into `segments` of the inclined ones.
    pub inclined: Vec<usize>,
    /// The threshold line.
    pub threshold_line: ThresholdLine,
    /// The floor polygon (pixels, vertices in order).
    pub polygon: Vec<[f64; 2]>,
    /// Row-major mask of the pixels inside the polygon.
    pub inside: Vec<bool>,
    /// Wc per superpixel, in `[0, 1]`.
    pub wc: Vec<f32>,
}

/// Least-squares threshold line through `points` with the fallbacks of the module doc.
pub fn threshold_line(points: &[[f64; 2]], height: f64, params: &GeometryParams) -> ThresholdLine {
    if points.is_empty() {
        return ThresholdLine {
            slope: 0.0,
            intercept: params.fallback_threshold_y * height,
            source: LineSource::Fallback,
        };
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p[0] - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p[0] - mx) * (p[1] - my)).sum();
    let flat = ThresholdLine {
        slope: 0.0,
        intercept: my,
        source: LineSource::MeanMidpoint,
    };
    if points.len() < 2 || sxx < 1e-9 {
        return flat;
    }
    let slope = sxy / sxx;
    if slope.abs() > params.max_threshold_slope {
        return flat;
    }
    ThresholdLine {
        slope,
        intercept: my - slope * mx,
        source: LineSource::Fit,
    }
}

/// The floor polygon of the module doc for a `width x height` image (pixels; the left,
/// right and bottom sides lie half a pixel outside the image so border pixels are inside).
pub fn floor_polygon(
    line: &ThresholdLine,
    lower_ends: &[[f64; 2]],
    width: f64,
    height: f64,
) -> Vec<[f64; 2]> {
    let (left, right, bottom) = (-0.5, width - 0.5, height - 0.5);
    let mut ends: Vec<[f64; 2]> = lower_ends
        .iter()
        .copied()
        .filter(|p| p[1] > line.y_at(p[0]) && p[0] > left && p[0] < right)
        .collect();
    ends.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut poly = Vec::with_capacity(ends.len() + 4);
    poly.push([left, line.y_at(left)]);
    poly.extend(ends);
    poly.push([right, line.y_at(right)]);
    poly.push([right, bottom.max(line.y_at(right))]);
    poly.push([left, bottom.max(line.y_at(left))]);
    poly
}

/// Fraction of each superpixel's pixels that are set in `inside`.
pub fn share_inside(superpixels: &Superpixels, inside: &[bool]) -> Vec<f32> {
    let mut hits = vec![0u32; superpixels.count()];
    let mut sizes = vec![0u32; superpixels.count()];
    for (&l, &i) in superpixels.labels().iter().zip(inside) {
        sizes[l as usize] += 1;
        hits[l as usize] += u32::from(i);
    }
    hits.iter()
        .zip(&sizes)
        .map(|(&h, &s)| if s == 0 { 0.0 } else { h as f32 / s as f32 })
        .collect()
}

/// Grey image (BT.601 weights, rounded) of an sRGB frame.
pub fn to_grey(image: &RgbImage) -> GrayImage {
    let (w, h) = image.dimensions();
    let mut data = vec![0u8; w as usize * h as usize];
    if w > 0 {
        // By rows, in parallel: a frame's conversion is as long as its Canny otherwise.
        data.par_chunks_mut(w as usize)
            .zip(image.as_raw().par_chunks(3 * w as usize))
            .for_each(|(out, row)| {
                for (o, p) in out.iter_mut().zip(row.chunks_exact(3)) {
                    let sum = 299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32 + 500;
                    *o = (sum / 1000) as u8;
                }
            });
    }
    GrayImage::from_raw(w, h, data).unwrap_or_else(|| GrayImage::new(w, h))
}

/// Computes the geometry cue of a frame for its superpixels.
pub fn geometry_cue(
    image: &RgbImage,
    superpixels: &Superpixels,
    params: &GeometryParams,
    ws: &mut HoughWorkspace,
) -> Result<GeometryCue> {
    if (superpixels.width(), superpixels.height()) != image.dimensions() {
        return Err(SegmentError::SizeMismatch {
            what: "superpixel label map",
            got_width: superpixels.width(),
            got_height: superpixels.height(),
            want_width: image.width(),
            want_height: image.height(),
        });
    }
    cue_from_edges(frame_edges(image, params)?, superpixels, params, ws)
}

/// Step 1 of the module doc: the Canny edges of a frame's grey image.
pub fn frame_edges(image: &RgbImage, params: &GeometryParams) -> Result<EdgeMap> {
    canny(&to_grey(image), params.canny)
}

/// The median of `values` (the mean of the middle two for an even count); `None` when empty.
fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    Some(if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    })
}

/// The geometry cue from a precomputed edge map (steps 2–6 of the module doc).
pub fn cue_from_edges(
    edges: EdgeMap,
    superpixels: &Superpixels,
    params: &GeometryParams,
    ws: &mut HoughWorkspace,
) -> Result<GeometryCue> {
    let hough = adaptive_hough(&edges, &params.hough, ws)?;
    let (w, h) = (edges.width as f64, edges.height as f64);
    let mut vertical = Vec::new();
    let mut inclined = Vec::new();
    for (i, s) in hough.segments.iter().enumerate() {
        let angle = s.angle_from_horizontal_deg();
        if angle >= 90.0 - params.vertical_tolerance_deg {
            vertical.push(i);
        } else if (params.inclined_min_deg..=params.inclined_max_deg).contains(&angle) {
            inclined.push(i);
        }
    }
    let midpoints: Vec<[f64; 2]> = inclined
        .iter()
        .map(|&i| hough.segments[i].midpoint())
        .collect();
    let ends: Vec<[f64; 2]> = vertical
        .iter()
        .map(|&i| &hough.segments[i])
        .filter(|s| s.length() >= params.long_vertical_px)
        .map(|s| {
            let e = s.lower_end();
            [e[0] as f64, e[1] as f64]
        })
        .collect();
    let mut line = threshold_line(&midpoints, h, params);
    if line.source == LineSource::Fallback
        && let Some(y) = median(ends.iter().map(|e| e[1]).collect())
    {
        line = ThresholdLine {
            slope: 0.0,
            intercept: y,
            source: LineSource::VerticalEnds,
        };
    }
    if line.source == LineSource::Fallback && params.horizontal_fallback {
        let heights: Vec<f64> = hough
            .segments
            .iter()
            .filter(|s| s.angle_from_horizontal_deg() < params.inclined_min_deg)
            .map(|s| s.midpoint()[1])
            .collect();
        if let Some(y) = median(heights) {
            line = ThresholdLine {
                slope: 0.0,
                intercept: y,
                source: LineSource::HorizontalMedian,
            };
        }
    }
    let polygon = floor_polygon(&line, &ends, w, h);
    let inside = fill_polygon(&polygon, edges.width, edges.height);
    let wc = share_inside(superpixels, &inside);
    Ok(GeometryCue {
        edges,
        segments: hough.segments,
        hough_threshold: hough.threshold,
        hough_runs: hough.runs,
        vertical,
        inclined,
        threshold_line: line,
        polygon,
        inside,
        wc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hough::draw_line;

    #[test]
    fn least_squares_line_and_fallbacks() {
        let p = GeometryParams::default();
        // Points exactly on y = 0.25 x + 100.
        let pts: Vec<[f64; 2]> = [0.0, 40.0, 200.0, 520.0]
            .iter()
            .map(|&x| [x, 0.25 * x + 100.0])
            .collect();
        let l = threshold_line(&pts, 480.0, &p);
        assert!((l.slope - 0.25).abs() < 1e-12 && (l.intercept - 100.0).abs() < 1e-9);
        assert_eq!(l.source, LineSource::Fit);
        // Symmetric noise around y = 200: slope 0, intercept 200.
        let pts = [
            [100.0, 190.0],
            [100.0, 210.0],
            [500.0, 190.0],
            [500.0, 210.0],
        ];
        let l = threshold_line(&pts, 480.0, &p);
        assert!(l.slope.abs() < 1e-12 && (l.intercept - 200.0).abs() < 1e-9);
        // One point, and none.
        let l = threshold_line(&[[10.0, 300.0]], 480.0, &p);
        assert_eq!(
            (l.slope, l.intercept, l.source),
            (0.0, 300.0, LineSource::MeanMidpoint)
        );
        let l = threshold_line(&[], 480.0, &p);
        assert_eq!(
            (l.slope, l.intercept, l.source),
            (0.0, 240.0, LineSource::Fallback)
        );
        // Too steep: replaced by the horizontal line through the mean.
        let l = threshold_line(&[[0.0, 0.0], [10.0, 100.0]], 480.0, &p);
        assert_eq!((l.slope, l.intercept), (0.0, 50.0));
    }

    #[test]
    fn polygon_goes_through_lower_ends_below_the_line() {
        let line = ThresholdLine {
            slope: 0.0,
            intercept: 100.0,
            source: LineSource::Fit,
        };
        // Ends at y 150 and 130 are below the line (kept, sorted by x), y 80 is above.
        let poly = floor_polygon(
            &line,
            &[[300.0, 130.0], [100.0, 150.0], [200.0, 80.0]],
            640.0,
            480.0,
        );
        assert_eq!(
            poly,
            vec![
                [-0.5, 100.0],
                [100.0, 150.0],
                [300.0, 130.0],
                [639.5, 100.0],
                [639.5, 479.5],
                [-0.5, 479.5]
            ]
        );
        let inside = fill_polygon(&poly, 640, 480);
        // Column 100 passes through the vertex (100, 150): floor from y = 150 down. Column
        // 500: the boundary joins (300, 130) to (639.5, 100), y = 112.33 there.
        assert!(!inside[149 * 640 + 100] && inside[150 * 640 + 100]);
        assert!(!inside[112 * 640 + 500] && inside[113 * 640 + 500]);
        assert!(inside[479 * 640] && inside[479 * 640 + 639]);
    }

    #[test]
    fn wc_of_known_superpixels() {
        // 4 superpixels = quadrants of a 40x40 frame; polygon = rows y >= 30 (pixel centres
        // 30..=39) everywhere: top quadrants 0, bottom quadrants 10/20 = 0.5.
        let labels = (0..1600u32)
            .map(|i| {
                let (x, y) = (i % 40, i / 40);
                u32::from(x >= 20) + 2 * u32::from(y >= 20)
            })
            .collect();
        let sp = Superpixels::from_labels(40, 40, labels).unwrap();
        let line = ThresholdLine {
            slope: 0.0,
            intercept: 29.5,
            source: LineSource::Fit,
        };
        let poly = floor_polygon(&line, &[], 40.0, 40.0);
        let wc = share_inside(&sp, &fill_polygon(&poly, 40, 40));
        assert_eq!(wc, vec![0.0, 0.0, 0.5, 0.5]);
    }

    /// A 320 x 400 edge map with `lines` drawn (pixels, end to end), one superpixel covering
    /// it, and parameters that accept a single Hough segment.
    fn drawn_lines(lines: &[[[i32; 2]; 2]]) -> (EdgeMap, Superpixels, GeometryParams) {
        let (w, h) = (320usize, 400usize);
        let mut e = EdgeMap {
            width: w,
            height: h,
            edges: vec![false; w * h],
        };
        for &[a, b] in lines {
            draw_line(&mut e, a, b);
        }
        let sp = Superpixels::from_labels(w as u32, h as u32, vec![0; w * h]).unwrap();
        let params = GeometryParams {
            hough: AdaptiveHoughParams {
                min_segments: 1,
                ..AdaptiveHoughParams::default()
            },
            ..GeometryParams::default()
        };
        (e, sp, params)
    }

    #[test]
    fn without_inclined_lines_the_median_vertical_end_sets_the_line() {
        // Three vertical lines ending at y = 200, 210 and 300: the threshold line is y = 210
        // and only the end at 300 lies below it.
        let lines = [
            [[50, 20], [50, 200]],
            [[150, 30], [150, 210]],
            [[250, 100], [250, 300]],
        ];
        let (e, sp, params) = drawn_lines(&lines);
        let cue = cue_from_edges(e, &sp, &params, &mut HoughWorkspace::default()).unwrap();
        assert_eq!(cue.vertical.len(), 3);
        let l = cue.threshold_line;
        assert_eq!(
            (l.slope, l.intercept, l.source),
            (0.0, 210.0, LineSource::VerticalEnds)
        );
        assert_eq!(cue.polygon[1], [250.0, 300.0]);
    }

    #[test]
    fn with_only_near_horizontal_lines_their_median_height_sets_the_line() {
        // A wall base at y = 120, a skirting board's top at y = 100 and a rug edge at y = 300,
        // all level or nearly so (the rug edge rises 20 px over 200 px, under 6 degrees), and
        // nothing inclined or vertical: the line is level through the median midpoint, y = 120,
        // and everything below it is floor. Without the rule it is the mid-height fallback.
        let lines = [
            [[10, 120], [300, 120]],
            [[20, 100], [290, 100]],
            [[60, 310], [260, 290]],
        ];
        let (e, sp, params) = drawn_lines(&lines);
        let (w, h) = (e.width, e.height);
        let cue = cue_from_edges(e.clone(), &sp, &params, &mut HoughWorkspace::default()).unwrap();
        assert!(cue.vertical.is_empty() && cue.inclined.is_empty());
        assert_eq!(cue.segments.len(), 3, "{:?}", cue.segments);
        let l = cue.threshold_line;
        assert_eq!(l.source, LineSource::HorizontalMedian);
        assert_eq!(l.slope, 0.0);
        assert!((l.intercept - 120.0).abs() <= 1.0, "{l:?}");
        let floor_rows = cue
            .inside
            .chunks(w)
            .filter(|r| r.iter().all(|&i| i))
            .count();
        assert!(
            (floor_rows as f64 - (h as f64 - 120.0)).abs() <= 1.0,
            "{floor_rows}"
        );

        let off = GeometryParams {
            horizontal_fallback: false,
            ..params
        };
        let cue = cue_from_edges(e, &sp, &off, &mut HoughWorkspace::default()).unwrap();
        let l = cue.threshold_line;
        assert_eq!(
            (l.slope, l.intercept, l.source),
            (0.0, 200.0, LineSource::Fallback)
        );
    }

    #[test]
    fn synthetic_room_lines_give_the_expected_polygon() {
        // Two inclined floor edges (about 30 degrees) meeting the far wall at y = 200, and
        // two long vertical lines (a door frame) whose lower ends are at y = 260.
        let (w, h) = (640usize, 480usize);
        let mut e = EdgeMap {
            width: w,
            height: h,
            edges: vec![false; w * h],
        };
        draw_line(&mut e, [0, 315], [200, 200]); // 29.9 degrees, midpoint (100, 257.5)
        draw_line(&mut e, [440, 200], [640 - 1, 315]); // midpoint (539.5, 257.5)
        draw_line(&mut e, [300, 100], [300, 260]);
        draw_line(&mut e, [360, 100], [360, 260]);
        let sp = Superpixels::from_labels(w as u32, h as u32, vec![0; w * h]).unwrap();
        let params = GeometryParams {
            hough: AdaptiveHoughParams {
                min_segments: 1,
                ..AdaptiveHoughParams::default()
            },
            ..GeometryParams::default()
        };
        let cue = cue_from_edges(e, &sp, &params, &mut HoughWorkspace::default()).unwrap();
        assert_eq!(cue.vertical.len(), 2, "{:?}", cue.segments);
        assert_eq!(cue.inclined.len(), 2, "{:?}", cue.segments);
        let l = cue.threshold_line;
        assert!(
            l.slope.abs() < 0.01 && (l.intercept - 257.5).abs() < 1.5,
            "{l:?}"
        );
        // Lower ends (300, 260) and (360, 260) are below the line: the floor boundary dips.
        assert_eq!(cue.polygon.len(), 6, "{:?}", cue.polygon);
        let at = |x: usize, y: usize| cue.inside[y * w + x];
        assert!(!at(330, 259) && at(330, 261));
        assert!(!at(50, 256) && at(50, 259));
    }
}
