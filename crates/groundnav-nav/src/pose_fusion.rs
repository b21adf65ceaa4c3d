//! One frame's step from two sources, each with a standard deviation, combined by
//! inverse variance: the floor's visual step and the car's own (dead-reckoned, corrected by
//! the learnt [`Learnt`] calibration when it is confident; or the session's command when
//! the car sends no pose).
//!
//! Both are steps in the previous car frame (forward, left, turn). The errors of the two are
//! independent, and there is no absolute measurement to correct the pose with, so the
//! filter is a per-step one (a Kalman update of the step, the car's as the prediction and
//! the floor's as the measurement, with diagonal covariances): each of `x`, `y` is the
//! mean weighted by `1/σ²` with the sources' position deviation, the turn likewise with
//! their turn deviations.
//!
//! What the deviations are (defaults of [`NoiseParams`]):
//!
//! - **The floor's**: position `σ = max(floor, rms/√inliers) / fraction` where `floor` is
//!   [`NoiseParams::vo_floor_m`] (4 mm; the fit's own error is far smaller than the flow's
//!   systematic one), `rms` the inliers' residual and `fraction` the inlier fraction (a
//!   floor agreeing less is trusted less); turn likewise from
//!   [`NoiseParams::vo_floor_rad`] (0.005 rad).
//! - **The car's, calibrated**: position `d·σ_k + base`, turn `d·σ_b + |θ|·σ_k + base` for
//!   a step of length `d` and turn `θ`, with the calibration's `σ_k` (scale) and `σ_b`
//!   (turn per metre) and [`NoiseParams::car_base_m`], [`NoiseParams::car_base_rad`].
//! - **The car's, not calibrated**: the same with [`NoiseParams::car_scale_sd`] (0.15, the
//!   speed error a hobby car's calibration may have) and [`NoiseParams::car_turn_sd`]
//!   (0.25 rad/m).
//! - **The session's command** (`none`): the same with [`NoiseParams::command_scale_sd`]
//!   (0.2), [`NoiseParams::command_turn_sd`] (0.3 rad/m) and [`NoiseParams::command_base_m`]
//!   (1 cm: the car may not have driven it).

use crate::pose_calibration::Learnt;
use groundnav_depth::visual_odometry::VoEstimate;
use groundnav_protocol::Pose;

/// The deviations of the fused sources (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseParams {
    /// Smallest position deviation of a visual step, metres (default 0.004).
    pub vo_floor_m: f64,
    /// Smallest turn deviation of a visual step, radians (default 0.005).
    pub vo_floor_rad: f64,
    /// The car's speed scale deviation before a calibration is learnt (default 0.15).
    pub car_scale_sd: f64,
    /// The car's turn deviation per metre before a calibration is learnt, radians per
    /// metre (default 0.25).
    pub car_turn_sd: f64,
    /// Position deviation of any car step, metres (default 0.002).
    pub car_base_m: f64,
    /// Turn deviation of any car step, radians (default 0.003).
    pub car_base_rad: f64,
    /// The session's command's speed scale deviation (`none`, default 0.2).
    pub command_scale_sd: f64,
    /// The session's command's turn deviation per metre (`none`, default 0.3 rad/m).
    pub command_turn_sd: f64,
    /// Position deviation of any commanded step, metres (default 0.01).
    pub command_base_m: f64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self {
            vo_floor_m: 0.004,
            vo_floor_rad: 0.005,
            car_scale_sd: 0.15,
            car_turn_sd: 0.25,
            car_base_m: 0.002,
            car_base_rad: 0.003,
            command_scale_sd: 0.2,
            command_turn_sd: 0.3,
            command_base_m: 0.01,
        }
    }
}

/// A step and its standard deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepBelief {
    /// The step, previous car frame (metres, radians).
    pub step: Pose,
    /// Deviation of each of its `x`, `y`, metres.
    pub pos_sd_m: f64,
    /// Deviation of its turn, radians.
    pub yaw_sd_rad: f64,
}

/// Where the car's own step came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OwnStep {
    /// The car's dead reckoning.
    Car,
    /// The session's last command (the car sends no pose).
    Command,
}

impl NoiseParams {
    /// The belief in a visual `step` found as `e`.
    pub fn visual(&self, step: Pose, e: &VoEstimate) -> StepBelief {
        let fraction = e.inlier_fraction().max(0.05);
        let fit = e.rms_m / (e.inliers.max(1) as f64).sqrt();
        StepBelief {
            step,
            pos_sd_m: self.vo_floor_m.max(fit) / fraction,
            yaw_sd_rad: self.vo_floor_rad / fraction,
        }
    }

    /// The belief in the car's own `step` (already corrected by `learnt`, when given) from
    /// `from`.
    pub fn own(&self, step: Pose, from: OwnStep, learnt: Option<&Learnt>) -> StepBelief {
        let d = step.x_m.hypot(step.y_m);
        let (scale_sd, turn_sd, base_m) = match (from, learnt) {
            (OwnStep::Car, Some(l)) => (l.scale_sd, l.turn_sd, self.car_base_m),
            (OwnStep::Car, None) => (self.car_scale_sd, self.car_turn_sd, self.car_base_m),
            (OwnStep::Command, Some(l)) => (l.scale_sd, l.turn_sd, self.command_base_m),
            (OwnStep::Command, None) => (
                self.command_scale_sd,
                self.command_turn_sd,
                self.command_base_m,
            ),
        };
        StepBelief {
            step,
            pos_sd_m: d * scale_sd + base_m,
            yaw_sd_rad: d * turn_sd + step.yaw_rad.abs() * scale_sd + self.car_base_rad,
        }
    }
}

/// The inverse-variance combination of `a` and `b`, and `a`'s share of the position weight
/// (in `[0, 1]`).
pub fn fuse(a: &StepBelief, b: &StepBelief) -> (Pose, f64) {
    let wa = 1.0 / a.pos_sd_m.max(1e-6).powi(2);
    let wb = 1.0 / b.pos_sd_m.max(1e-6).powi(2);
    let ya = 1.0 / a.yaw_sd_rad.max(1e-6).powi(2);
    let yb = 1.0 / b.yaw_sd_rad.max(1e-6).powi(2);
    let share = wa / (wa + wb);
    let turn_share = ya / (ya + yb);
    // The turns are close (both gated); the difference is wrapped so ±π does not average
    // to 0.
    let dyaw = groundnav_protocol::wrap_angle(a.step.yaw_rad - b.step.yaw_rad);
    let step = Pose {
        x_m: share * a.step.x_m + (1.0 - share) * b.step.x_m,
        y_m: share * a.step.y_m + (1.0 - share) * b.step.y_m,
        yaw_rad: groundnav_protocol::wrap_angle(b.step.yaw_rad + turn_share * dyaw),
    };
    (step, share)
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_core::rng::Xoshiro256;

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose {
        Pose { x_m, y_m, yaw_rad }
    }

    /// Equal deviations give the midpoint and a share of one half; a source ten times
    /// surer gets 100/101 of the weight.
    #[test]
    fn weights_are_inverse_variances() {
        let a = StepBelief {
            step: pose(0.1, 0.0, 0.1),
            pos_sd_m: 0.01,
            yaw_sd_rad: 0.01,
        };
        let b = StepBelief {
            step: pose(0.0, 0.02, -0.1),
            ..a
        };
        let (s, share) = fuse(&a, &b);
        assert!((s.x_m - 0.05).abs() < 1e-12 && (s.y_m - 0.01).abs() < 1e-12);
        assert!(s.yaw_rad.abs() < 1e-12 && (share - 0.5).abs() < 1e-12);
        let sure = StepBelief {
            pos_sd_m: 0.001,
            yaw_sd_rad: 0.001,
            ..a
        };
        let (s, share) = fuse(&sure, &b);
        assert!((share - 100.0 / 101.0).abs() < 1e-12);
        assert!((s.x_m - 0.1 * 100.0 / 101.0).abs() < 1e-12);
        // Turns either side of ±π average across it, not through 0.
        let c = StepBelief {
            step: pose(0.0, 0.0, 3.1),
            ..a
        };
        let d = StepBelief {
            step: pose(0.0, 0.0, -3.1),
            ..a
        };
        assert!(fuse(&c, &d).0.yaw_rad.abs() > 3.1);
    }

    /// A scripted sequence: true steps of 6 cm turning a little; the car's (corrected by a
    /// calibration of scale deviation 0.1 and turn deviation 0.1 rad/m, so modelled as
    /// 8 mm and about 0.009 rad) with noise of those sizes, the floor's at an inlier
    /// fraction of 0.5 (modelled as 8 mm and 0.01 rad) with noise of those sizes. Over 200
    /// steps the fused steps' mean error is lower than either source's, and the fused path
    /// ends nearer the true one than either source's path.
    #[test]
    fn the_fused_estimate_beats_either_source() {
        let noise = NoiseParams::default();
        let mut rng = Xoshiro256::new(11);
        let mut gauss = move || {
            // Sum of twelve uniforms: about normal, deviation 1.
            (0..12).map(|_| rng.next_f64()).sum::<f64>() - 6.0
        };
        let e = VoEstimate {
            motion: Default::default(),
            tracked: 200,
            inliers: 100,
            rms_m: 0.004,
        };
        let learnt = Learnt {
            speed_scale: 1.0,
            turn_per_m: 0.0,
            scale_sd: 0.1,
            turn_sd: 0.1,
            windows: 10,
        };
        let origin = pose(0.0, 0.0, 0.0);
        let (mut truth, mut car, mut vo, mut fused) = (origin, origin, origin, origin);
        let (mut err_car, mut err_vo, mut err_fused) = (0.0, 0.0, 0.0);
        for i in 0..200 {
            let t = pose(0.06, 0.0, 0.02 * ((i as f64) * 0.1).sin());
            let c = pose(
                t.x_m + 0.008 * gauss(),
                0.008 * gauss(),
                t.yaw_rad + 0.009 * gauss(),
            );
            let v = pose(
                t.x_m + 0.008 * gauss(),
                0.008 * gauss(),
                t.yaw_rad + 0.01 * gauss(),
            );
            let (f, share) = fuse(
                &noise.visual(v, &e),
                &noise.own(c, OwnStep::Car, Some(&learnt)),
            );
            assert!((0.3..0.7).contains(&share), "about equal: {share}");
            let off = |s: &Pose| (s.x_m - t.x_m).hypot(s.y_m - t.y_m);
            err_car += off(&c);
            err_vo += off(&v);
            err_fused += off(&f);
            truth = truth.compose(&t);
            car = car.compose(&c);
            vo = vo.compose(&v);
            fused = fused.compose(&f);
        }
        assert!(
            err_fused < 0.85 * err_vo.min(err_car),
            "{err_fused} {err_vo} {err_car}"
        );
        let end = |p: &Pose| (p.x_m - truth.x_m).hypot(p.y_m - truth.y_m);
        assert!(
            end(&fused) < end(&vo).min(end(&car)),
            "{fused:?} {vo:?} {car:?} vs {truth:?}"
        );
    }
}
