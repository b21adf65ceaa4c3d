//! Evaluation of depth against ground truth: flow end-point error, AbsRel, RMSE, δ < 1.25,
//! coverage, floor-boundary columns, flat-floor distances.

use crate::floor_geometry::{Boundary, FloorMask, ground_position};
use crate::motion::CameraMotion;
use crate::pair::PairResult;
use groundnav_core::camera::{CameraMount, Intrinsics};
use serde::{Deserialize, Serialize};

/// Truth depth beyond which pixels are not scored, metres.
pub const MAX_EVAL_DEPTH_M: f64 = 4.0;
/// δ threshold of the `delta1` metric.
pub const DELTA1: f64 = 1.25;
/// Relative error within which a flat-floor distance counts as correct.
pub const FLAT_FLOOR_TOLERANCE: f64 = 0.05;
/// The range of truth distances over which flat-floor distances are scored, metres.
pub const FLAT_FLOOR_RANGE_M: (f64, f64) = (1.0, 3.0);

/// Sums from which the metrics are computed; they add up over scenes (pooled metrics).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct DepthSums {
    /// Pixels with a truth depth in `(0, 4 m]`.
    pub truth_pixels: u64,
    /// Of those, pixels with a valid estimate.
    pub scored_pixels: u64,
    /// Sum of `|Z - Z*| / Z*` over scored pixels.
    pub abs_rel_sum: f64,
    /// Sum of `(Z - Z*)^2` over scored pixels, m².
    pub sq_err_sum: f64,
    /// Scored pixels with `max(Z / Z*, Z* / Z) < 1.25`.
    pub delta1_count: u64,
    /// Pixels whose true match lies inside the second frame.
    pub flow_pixels: u64,
    /// Sum of end-point errors over them, pixels.
    pub epe_sum: f64,
    /// Scored pixels' end-point error sum, pixels.
    pub epe_valid_sum: f64,
    /// Columns with a floor boundary in the truth mask.
    pub boundary_columns: u64,
    /// Of those, columns with a valid flow distance.
    pub boundary_valid: u64,
    /// Of those, columns where the flow and flat-floor distances agree.
    pub boundary_agree: u64,
    /// Columns whose true boundary distance lies in 1–3 m.
    pub flat_columns: u64,
    /// Of those, columns whose flat-floor distance is within 5 %.
    pub flat_within: u64,
    /// Sum of relative flat-floor errors over them.
    pub flat_rel_sum: f64,
}

/// The metrics of [`DepthSums`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthMetrics {
    /// Mean `|Z - Z*| / Z*` over valid pixels within 4 m.
    pub abs_rel: f64,
    /// Root mean square depth error over the same pixels, metres.
    pub rmse_m: f64,
    /// Fraction of the same pixels with `max(Z / Z*, Z* / Z) < 1.25`.
    pub delta1: f64,
    /// Fraction of pixels with truth within 4 m that have a valid depth.
    pub coverage: f64,
    /// Mean flow end-point error over pixels whose true match is in view, pixels.
    pub epe_px: f64,
    /// Mean flow end-point error over the valid pixels within 4 m, pixels.
    pub epe_valid_px: f64,
    /// Fraction of floor-boundary columns with a valid flow distance.
    pub boundary_valid_fraction: f64,
    /// Fraction of floor-boundary columns whose flow and flat-floor distances agree.
    pub boundary_agree_fraction: f64,
    /// Fraction of columns with a true boundary at 1–3 m whose flat-floor distance is within 5 %.
    pub flat_floor_within_5pct: f64,
    /// Mean relative flat-floor distance error over those columns.
    pub flat_floor_mean_rel_err: f64,
    /// The sums behind the metrics.
    pub sums: DepthSums,
}

fn ratio(a: f64, b: u64) -> f64 {
    if b == 0 { f64::NAN } else { a / b as f64 }
}

impl DepthSums {
    /// Adds another scene's sums.
    pub fn add(&mut self, o: &DepthSums) {
        self.truth_pixels += o.truth_pixels;
        self.scored_pixels += o.scored_pixels;
        self.abs_rel_sum += o.abs_rel_sum;
        self.sq_err_sum += o.sq_err_sum;
        self.delta1_count += o.delta1_count;
        self.flow_pixels += o.flow_pixels;
        self.epe_sum += o.epe_sum;
        self.epe_valid_sum += o.epe_valid_sum;
        self.boundary_columns += o.boundary_columns;
        self.boundary_valid += o.boundary_valid;
        self.boundary_agree += o.boundary_agree;
        self.flat_columns += o.flat_columns;
        self.flat_within += o.flat_within;
        self.flat_rel_sum += o.flat_rel_sum;
    }

    /// The metrics (NaN where nothing was scored).
    pub fn metrics(&self) -> DepthMetrics {
        DepthMetrics {
            abs_rel: ratio(self.abs_rel_sum, self.scored_pixels),
            rmse_m: ratio(self.sq_err_sum, self.scored_pixels).sqrt(),
            delta1: ratio(self.delta1_count as f64, self.scored_pixels),
            coverage: ratio(self.scored_pixels as f64, self.truth_pixels),
            epe_px: ratio(self.epe_sum, self.flow_pixels),
            epe_valid_px: ratio(self.epe_valid_sum, self.scored_pixels),
            boundary_valid_fraction: ratio(self.boundary_valid as f64, self.boundary_columns),
            boundary_agree_fraction: ratio(self.boundary_agree as f64, self.boundary_columns),
            flat_floor_within_5pct: ratio(self.flat_within as f64, self.flat_columns),
            flat_floor_mean_rel_err: ratio(self.flat_rel_sum, self.flat_columns),
            sums: *self,
        }
    }
}

/// Scores one pair's result against the truth depth of its first frame (metres along the
/// optical axis, 0 or NaN = unknown) and, when given, its truth floor mask.
pub fn score_pair(
    k: &Intrinsics,
    mount: Option<&CameraMount>,
    motion: &CameraMotion,
    result: &PairResult,
    truth_depth_m: &[f32],
    truth_floor: Option<&FloorMask>,
) -> DepthSums {
    let (w, h) = (result.depth.width(), result.depth.height());
    let mut s = DepthSums::default();
    for y in 0..h {
        for x in 0..w {
            let zt = truth_depth_m[y * w + x] as f64;
            if zt.is_nan() || zt <= 0.0 {
                continue;
            }
            let [fu, fv] = result.forward.at(x, y);
            let epe = motion
                .reproject(k, x as f64, y as f64, zt)
                .and_then(|(u1, v1)| {
                    let inside =
                        u1 >= 0.0 && v1 >= 0.0 && u1 <= (w - 1) as f64 && v1 <= (h - 1) as f64;
                    inside.then(|| (x as f64 + fu as f64 - u1).hypot(y as f64 + fv as f64 - v1))
                });
            if let Some(e) = epe {
                s.flow_pixels += 1;
                s.epe_sum += e;
            }
            if zt > MAX_EVAL_DEPTH_M {
                continue;
            }
            s.truth_pixels += 1;
            if let Some(z) = result.depth.depth(x, y) {
                let z = z as f64;
                s.scored_pixels += 1;
                s.abs_rel_sum += (z - zt).abs() / zt;
                s.sq_err_sum += (z - zt).powi(2);
                if (z / zt).max(zt / z) < DELTA1 {
                    s.delta1_count += 1;
                }
                s.epe_valid_sum += epe.unwrap_or(0.0);
            }
        }
    }
    if let (Some(mount), Some(mask), Some(cols)) = (mount, truth_floor, result.columns.as_ref()) {
        for c in cols {
            let Boundary::Row(row) = mask.boundaries()[c.column] else {
                continue;
            };
            s.boundary_columns += 1;
            if c.flow_m.is_some() {
                s.boundary_valid += 1;
            }
            if c.agree {
                s.boundary_agree += 1;
            }
            // True distance of the last floor pixel below the boundary.
            let zt = truth_depth_m[(row + 1) * w + c.column] as f64;
            if let (true, Some(flat)) = (zt > 0.0, c.flat_floor_m) {
                let p = k.ray(c.column as f64, (row + 1) as f64) * zt;
                let truth = ground_position(mount, &p).range_m();
                if truth >= FLAT_FLOOR_RANGE_M.0 && truth <= FLAT_FLOOR_RANGE_M.1 {
                    let rel = (flat - truth).abs() / truth;
                    s.flat_columns += 1;
                    s.flat_rel_sum += rel;
                    if rel <= FLAT_FLOOR_TOLERANCE {
                        s.flat_within += 1;
                    }
                }
            }
        }
    }
    s
}

/// Which prior the evaluation starts Farneback from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PriorMode {
    /// No prior: Farneback from zero flow.
    None,
    /// The flat floor below the horizon, a constant depth above (no mask needed).
    FlatFloor,
    /// Floor and vertical walls from the scene's floor mask.
    FloorMask,
}

/// The evaluation of one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEval {
    /// Scene name.
    pub scene: String,
    /// Its metrics.
    pub metrics: DepthMetrics,
    /// Fraction of valid pixels in the whole frame.
    pub valid_fraction: f64,
}

/// Errors of evaluating a scene.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A file of the scene cannot be read.
    #[error(transparent)]
    Dataset(#[from] groundnav_core::dataset::DatasetError),
    /// The scene's meta.json has no usable camera move.
    #[error("scene {0}: meta.json gives no usable baseline/direction")]
    NoMotion(String),
    /// The depth pipeline failed.
    #[error("scene {scene}: {source}")]
    Pair {
        /// Scene name.
        scene: String,
        /// The cause.
        source: crate::pair::PairError,
    },
}

/// Runs the depth pipeline on a dataset scene and scores it; also returns the pipeline's
/// result and the truth depth (metres) for pictures.
pub fn evaluate_scene(
    scene: &groundnav_core::dataset::Scene,
    opts: &crate::pair::PairParams,
    prior: PriorMode,
) -> Result<(SceneEval, PairResult, Vec<f32>), EvalError> {
    evaluate_scene_with_prior_mask(scene, opts, prior, None)
}

/// As [`evaluate_scene`], but with [`PriorMode::FloorMask`] the prior is built from
/// `prior_mask` (e.g. the segmentation's prediction) instead of the scene's true `floor0.png`;
/// scoring still uses the truth.
pub fn evaluate_scene_with_prior_mask(
    scene: &groundnav_core::dataset::Scene,
    opts: &crate::pair::PairParams,
    prior: PriorMode,
    prior_mask: Option<&FloorMask>,
) -> Result<(SceneEval, PairResult, Vec<f32>), EvalError> {
    let pair = PairScene::read(scene)?;
    let (eval, result) = evaluate_pair_scene(&pair, opts, prior, prior_mask)?;
    Ok((eval, result, pair.truth_m))
}

/// A dataset scene as the depth evaluation reads it: camera, move, both frames, the true
/// floor mask and the true depth.
#[derive(Debug, Clone)]
pub struct PairScene {
    /// Scene name.
    pub name: String,
    /// Camera intrinsics, pixels.
    pub intrinsics: Intrinsics,
    /// Camera height (metres) and pitch (radians).
    pub mount: CameraMount,
    /// The camera's move from frame0 to frame1 (metres).
    pub motion: CameraMotion,
    /// `frame0.png` as grey levels.
    pub frame0: groundnav_core::Plane,
    /// `frame1.png` as grey levels.
    pub frame1: groundnav_core::Plane,
    /// `floor0.png`.
    pub floor: FloorMask,
    /// `depth0.png` in metres, row-major (0 = invalid).
    pub truth_m: Vec<f32>,
}

impl PairScene {
    /// Reads `meta.json`, both frames, `floor0.png` and `depth0.png` of `scene`.
    pub fn read(scene: &groundnav_core::dataset::Scene) -> Result<Self, EvalError> {
        use groundnav_core::Plane;
        let meta = scene.meta()?;
        let t = meta
            .translation_m()
            .ok_or_else(|| EvalError::NoMotion(scene.name().to_string()))?;
        Ok(PairScene {
            name: scene.name().to_string(),
            intrinsics: meta.intrinsics(),
            mount: meta.mount(),
            motion: CameraMotion::translation(t),
            frame0: Plane::from_rgb(&scene.frame0()?),
            frame1: Plane::from_rgb(&scene.frame1()?),
            floor: FloorMask::from_gray(&scene.floor0()?),
            truth_m: scene
                .depth0()?
                .as_raw()
                .iter()
                .map(|&mm| mm as f32 / 1000.0)
                .collect(),
        })
    }
}

/// Runs the depth pipeline on a scene already read and scores it against its truth; with
/// [`PriorMode::FloorMask`] the prior comes from `prior_mask` when given, else from the true
/// floor mask.
pub fn evaluate_pair_scene(
    pair: &PairScene,
    opts: &crate::pair::PairParams,
    prior: PriorMode,
    prior_mask: Option<&FloorMask>,
) -> Result<(SceneEval, PairResult), EvalError> {
    use crate::pair::{PairInput, depth_from_pair};
    let (k, mount, motion, mask) = (pair.intrinsics, pair.mount, pair.motion, &pair.floor);
    let truth = &pair.truth_m;
    let (f0, f1) = (&pair.frame0, &pair.frame1);
    let mut o = *opts;
    o.use_floor_prior = prior != PriorMode::None;
    let input = PairInput {
        frame0: f0,
        frame1: f1,
        intrinsics: k,
        motion,
        mount: Some(mount),
        floor: Some(prior_mask.unwrap_or(mask)),
    };
    // The mask always gives the floor-boundary columns; the prior uses it only when asked.
    let result = if prior == PriorMode::FlatFloor {
        let mut r = depth_from_pair(
            &PairInput {
                floor: None,
                ..input
            },
            &o,
        )
        .map_err(|source| EvalError::Pair {
            scene: pair.name.clone(),
            source,
        })?;
        r.columns = Some(crate::floor_geometry::column_distances(
            &k,
            &mount,
            mask,
            Some(&r.depth),
            &o.columns,
        ));
        r
    } else {
        depth_from_pair(&input, &o).map_err(|source| EvalError::Pair {
            scene: pair.name.clone(),
            source,
        })?
    };
    let sums = score_pair(&k, Some(&mount), &motion, &result, truth, Some(mask));
    let eval = SceneEval {
        scene: pair.name.clone(),
        metrics: sums.metrics(),
        valid_fraction: result.depth.valid_fraction(),
    };
    Ok((eval, result))
}
