//! The whole depth computation for one frame pair: prior flow, forward and backward Farneback,
//! triangulation, and the per-column floor-boundary distances.

use crate::floor_geometry::{
    ColumnDistance, ColumnParams, FloorMask, PriorScene, column_distances, invert_flow, prior_flow,
    prior_flow_backward, prior_flow_scaled,
};
use crate::flow::{
    FARNEBACK_INCREMENTAL, FarnebackParams, FlowError, FlowField, farneback, farneback_from,
};
use crate::motion::CameraMotion;
use crate::triangulation::{
    DepthError, DepthMap, TriangulationParams, Validity, triangulate_checked,
};
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Options of [`depth_from_pair`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PairParams {
    /// Farneback parameters (the initial-flow flag is set by the pipeline when a prior is used).
    pub farneback: FarnebackParams,
    /// Validity thresholds.
    pub triangulation: TriangulationParams,
    /// Start Farneback from the flat-floor prediction (needs the camera mount).
    pub use_floor_prior: bool,
    /// Depth the prior assumes above the horizon and beyond, metres.
    pub prior_far_m: f64,
    /// Refine the prior incrementally ([`FARNEBACK_INCREMENTAL`]) so that weak texture keeps the
    /// predicted flow instead of collapsing towards zero (with [`PriorUse::InitialFlow`]).
    pub keep_prior_in_weak_texture: bool,
    /// How the prior flow is used.
    pub prior_use: PriorUse,
    /// Column-distance options.
    pub columns: ColumnParams,
    /// Mark invalid the pixels whose flow the prior decides rather than the frames (off when
    /// `None`, as here by default, which `/v1/depth` uses; `groundnav depth` and `eval-depth`
    /// turn it on; only with a floor prior and [`PriorUse::Warp`]).
    pub prior_check: Option<PriorCheck>,
}

/// The prior-dependence test of [`depth_from_pair`]: the forward flow is found a second time
/// from a prior whose off-floor pixels (walls, obstacles) are at `off_floor_scale` times their
/// prior depth. Where the frames decide the match, both flows end at it; where they do not (a
/// wall too plain to match), each stays at its own prior, and the pixel's depth is the prior's
/// guess, not a measurement: such pixels ([`Validity::PriorDependent`]) are invalid, unless
/// they stand near a column whose floor boundary the measured pixels confirm
/// (`confirmed_reach`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PriorCheck {
    /// Depth factor of the second hypothesis's off-floor pixels (e.g. 0.75: a quarter nearer).
    pub off_floor_scale: f64,
    /// A valid pixel's two flows are at most `max_disagreement_px` plus
    /// `max_disagreement_fraction` times the distance between its two prior flows apart,
    /// pixels.
    pub max_disagreement_px: f32,
    /// See `max_disagreement_px` (the part of the priors' difference the frames may leave).
    pub max_disagreement_fraction: f32,
    /// Prior-dependent pixels stay valid in the columns within this fraction of the image
    /// width of a column whose floor boundary the measured pixels confirm (their depth just
    /// above the boundary agrees with its flat-floor distance): there the prior's wall stands
    /// where the frames put it (`None`: every prior-dependent pixel is invalid).
    pub confirmed_reach: Option<f64>,
}

impl Default for PriorCheck {
    /// Walls a fifth nearer; flows within 0.5 px plus half the priors' difference (on
    /// simulator pairs of seeds 11 and 12 the coverage hardly moves between a fraction of 0.3
    /// and 0.7, 0.37 to 0.39: most prior-dependent pixels follow their prior exactly); kept
    /// within 0.175 of the width (112 px at 640) of a confirmed column, the reach that leaves
    /// the most room under every bar of issue #4 on seeds 11 and 12 (README.md).
    fn default() -> Self {
        Self {
            off_floor_scale: 0.8,
            max_disagreement_px: 0.5,
            max_disagreement_fraction: 0.5,
            confirmed_reach: Some(0.175),
        }
    }
}

impl Default for PairParams {
    fn default() -> Self {
        Self {
            farneback: FarnebackParams::default(),
            triangulation: TriangulationParams::default(),
            use_floor_prior: true,
            prior_far_m: 3.0,
            keep_prior_in_weak_texture: true,
            prior_use: PriorUse::Warp,
            columns: ColumnParams::default(),
            prior_check: None,
        }
    }
}

/// How [`depth_from_pair`] uses the prior flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PriorUse {
    /// As Farneback's initial flow (OpenCV's `OPTFLOW_USE_INITIAL_FLOW`).
    InitialFlow,
    /// Warp the second frame by the prior first (`warped(x) = frame1(x + prior(x))`) and find
    /// the residual flow from zero: the warp undoes the floor's strong shear between the frames
    /// (for a low camera the floor's flow changes by about `B / h` pixels per image row, ~1 px
    /// per row for a 10 cm move at 10 cm height), which breaks Farneback's locally constant
    /// model when the prior is only the initial flow. The total flow is
    /// `r(x) + prior(x + r(x))`.
    Warp,
}

/// One frame pair and what is known about it.
#[derive(Debug, Clone, Copy)]
pub struct PairInput<'a> {
    /// First frame, grey levels.
    pub frame0: &'a Plane,
    /// Second frame, grey levels.
    pub frame1: &'a Plane,
    /// The camera.
    pub intrinsics: Intrinsics,
    /// The camera's motion from the first frame to the second.
    pub motion: CameraMotion,
    /// Height and pitch of the camera, for the floor prior and the floor distances.
    pub mount: Option<CameraMount>,
    /// The floor mask of the first frame, for a better prior and the floor distances.
    pub floor: Option<&'a FloorMask>,
}

/// Everything [`depth_from_pair`] computes.
#[derive(Debug, Clone)]
pub struct PairResult {
    /// The initial flow used (zero without a prior), pixels.
    pub prior: FlowField,
    /// Flow from the first frame to the second, pixels.
    pub forward: FlowField,
    /// Flow from the second frame to the first, pixels.
    pub backward: FlowField,
    /// Depth of the first frame.
    pub depth: DepthMap,
    /// Floor-boundary distances per column (with a mount and a floor mask).
    pub columns: Option<Vec<ColumnDistance>>,
}

/// Why a pair cannot be processed.
#[derive(Debug, Error, PartialEq)]
pub enum PairError {
    /// The flow failed.
    #[error(transparent)]
    Flow(#[from] FlowError),
    /// The triangulation failed.
    #[error(transparent)]
    Depth(#[from] DepthError),
    /// The floor mask has another size than the frames.
    #[error("the floor mask is {0}x{1} pixels, the frames {2}x{3}")]
    MaskSize(usize, usize, usize, usize),
}

/// Depth of the first frame of a pair with a known camera motion.
pub fn depth_from_pair(input: &PairInput, opts: &PairParams) -> Result<PairResult, PairError> {
    let k = &input.intrinsics;
    let (w, h) = (input.frame0.width(), input.frame0.height());
    if let Some(m) = input.floor
        && (m.width(), m.height()) != (w, h)
    {
        return Err(PairError::MaskSize(m.width(), m.height(), w, h));
    }
    if (k.width as usize, k.height as usize) != (w, h) {
        return Err(DepthError::Size {
            what: "the intrinsics",
            got_w: k.width as usize,
            got_h: k.height as usize,
            want_w: w,
            want_h: h,
        }
        .into());
    }
    let scene = match (opts.use_floor_prior, input.mount) {
        (true, Some(mount)) => Some((
            mount,
            match input.floor {
                Some(mask) => PriorScene::FloorAndWalls {
                    mask,
                    far_m: opts.prior_far_m,
                },
                None => PriorScene::FlatFloor {
                    far_m: opts.prior_far_m,
                },
            },
        )),
        _ => None,
    };
    let prior = scene.as_ref().map(|(mount, scene)| {
        let f = prior_flow(k, mount, &input.motion, scene);
        let start = prior_flow_backward(k, mount, &input.motion, opts.prior_far_m);
        (f.clone(), invert_flow(&f, &start, 6))
    });
    // The forward and backward flows, and with the prior check the second hypothesis's prior
    // and forward flow.
    let ((forward, backward), second) = match &prior {
        Some((pf, pb)) if opts.prior_use == PriorUse::Warp => rayon::join(
            || {
                rayon::join(
                    || warped_flow(input.frame0, input.frame1, pf, &opts.farneback),
                    || warped_flow(input.frame1, input.frame0, pb, &opts.farneback),
                )
            },
            || {
                let (mount, scene) = scene.as_ref()?;
                let check = opts.prior_check?;
                let alt = prior_flow_scaled(k, mount, &input.motion, scene, check.off_floor_scale);
                let flow = warped_flow(input.frame0, input.frame1, &alt, &opts.farneback);
                Some((alt, flow))
            },
        ),
        Some((pf, pb)) => {
            let p = opts
                .farneback
                .with_flag(FARNEBACK_INCREMENTAL, opts.keep_prior_in_weak_texture);
            let flows = rayon::join(
                || farneback_from(input.frame0, input.frame1, pf, &p),
                || farneback_from(input.frame1, input.frame0, pb, &p),
            );
            (flows, None)
        }
        None => {
            let flows = rayon::join(
                || farneback(input.frame0, input.frame1, &opts.farneback),
                || farneback(input.frame1, input.frame0, &opts.farneback),
            );
            (flows, None)
        }
    };
    let (forward, backward) = (forward?, backward?);
    let mut depth = triangulate_checked(
        k,
        &input.motion,
        (input.frame0, input.frame1),
        &forward,
        Some(&backward),
        &opts.triangulation,
    )?;
    if let (Some((alt, second)), Some(check), Some((pf, _))) = (second, opts.prior_check, &prior) {
        let second = second?;
        let flows = forward.data().iter().zip(second.data());
        let priors = pf.data().iter().zip(alt.data());
        let dependent: Vec<usize> = flows
            .zip(priors)
            .enumerate()
            .filter(|(_, ((a, b), (pa, pb)))| {
                let apart = (a[0] - b[0]).hypot(a[1] - b[1]);
                let priors_apart = (pa[0] - pb[0]).hypot(pa[1] - pb[1]);
                let limit =
                    check.max_disagreement_px + check.max_disagreement_fraction * priors_apart;
                // NaN (a flow that failed) is not within the limit either.
                apart.is_nan() || apart > limit
            })
            .map(|(i, _)| i)
            .collect();
        let kept = match (check.confirmed_reach, input.mount, input.floor) {
            (Some(reach), Some(mount), Some(mask)) => {
                confirmed_columns(k, &mount, mask, &depth, &dependent, reach, opts)
            }
            _ => vec![false; w],
        };
        for &i in dependent.iter().filter(|&&i| !kept[i % w]) {
            depth.invalidate(i % w, i / w, Validity::PriorDependent);
        }
    }
    let columns = match (input.mount, input.floor) {
        (Some(mount), Some(mask)) => Some(column_distances(
            k,
            &mount,
            mask,
            Some(&depth),
            &opts.columns,
        )),
        _ => None,
    };
    let prior = prior.map_or_else(|| FlowField::zeros(w, h), |(f, _)| f);
    Ok(PairResult {
        prior,
        forward,
        backward,
        depth,
        columns,
    })
}

/// The columns whose prior-dependent pixels stay valid: those within `reach` (a fraction of
/// the image width) of a column whose floor boundary the measured pixels confirm, i.e. whose
/// median measured depth just above the boundary agrees with the boundary's flat-floor
/// distance ([`column_distances`]'s `agree`, on `depth` with the `dependent` pixels
/// invalid). There the prior's wall stands on the foot the frames measure, so its guess for
/// the untextured pixels beside the measured ones is the wall the frames see.
fn confirmed_columns(
    k: &Intrinsics,
    mount: &CameraMount,
    mask: &FloorMask,
    depth: &DepthMap,
    dependent: &[usize],
    reach: f64,
    opts: &PairParams,
) -> Vec<bool> {
    let w = mask.width();
    let mut measured = depth.clone();
    for &i in dependent {
        measured.invalidate(i % w, i / w, Validity::PriorDependent);
    }
    let reach_px = (reach.max(0.0) * w as f64).round() as usize;
    let columns = column_distances(k, mount, mask, Some(&measured), &opts.columns);
    // Distance (columns) from each column to the nearest confirmed one, by two sweeps.
    let mut nearest = vec![usize::MAX; w];
    for c in columns.iter().filter(|c| c.agree && c.column < w) {
        nearest[c.column] = 0;
    }
    for x in 1..w {
        nearest[x] = nearest[x].min(nearest[x - 1].saturating_add(1));
    }
    for x in (0..w.saturating_sub(1)).rev() {
        nearest[x] = nearest[x].min(nearest[x + 1].saturating_add(1));
    }
    nearest.iter().map(|&d| d <= reach_px).collect()
}

/// `image` resampled at `x + flow(x)` (bilinear, border clamped).
pub fn warp(image: &Plane, flow: &FlowField) -> Plane {
    let (w, h) = (image.width(), image.height());
    let data = flow
        .data()
        .iter()
        .enumerate()
        .map(|(i, [u, v])| image.sample((i % w) as f32 + u, (i / w) as f32 + v))
        .collect();
    Plane::from_vec(w, h, data).expect("sizes match")
}

/// Flow from `a` to `b` as the prior plus a residual found by Farneback between `a` and `b`
/// warped by the prior ([`PriorUse::Warp`]).
fn warped_flow(
    a: &Plane,
    b: &Plane,
    prior: &FlowField,
    params: &FarnebackParams,
) -> Result<FlowField, FlowError> {
    let warped = warp(b, prior);
    let residual = farneback(a, &warped, params)?;
    let (w, h) = (a.width(), a.height());
    let data = residual
        .data()
        .iter()
        .enumerate()
        .map(|(i, &[ru, rv])| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let [pu, pv] = prior
                .sample(x + ru, y + rv)
                .unwrap_or_else(|| prior.at(i % w, i / w));
            [ru + pu, rv + pv]
        })
        .collect();
    Ok(FlowField::from_vec(w, h, data).expect("sizes match"))
}
