//! What the floor's trusted motions say of the car's own steps: its speed scale and its
//! turn bias, learnt so that a few wrong visual steps cannot poison them.
//!
//! A car dead-reckoning its commands with a speed calibration `s` times too high and a
//! steering bias `b` believes a step of length `d` and turn `θ` where it truly drove
//! `k·d` (`k = 1/s`) and turned `k·θ − k·d·tan'(δ)·b/L`: the speed error scales the turn
//! too (the curvature is the same, the arc is shorter), the steering bias adds a turn per
//! metre. [`Calibration`] learns `k` and the extra turn per metre:
//!
//! 1. A trusted visual step is learnt from only when it is a plausible view of the car's
//!    step: its length within [`CalibrationParams::step_scale_range`] (0.5–1.6) of the
//!    car's, its turn within 30 % of the car's turn plus
//!    [`CalibrationParams::max_turn_per_m`] of its length plus
//!    [`CalibrationParams::step_turn_slack_rad`] (0.02 rad) of it. A wild step is not
//!    averaged in.
//! 2. Trusted visual steps and the car's steps of the same frames are summed into a
//!    **window** until the car has driven [`CalibrationParams::window_m`] (0.4 m, some
//!    seven steps): the window's scale is the floor's distance over the car's, its extra
//!    turn (the floor's turn minus the scaled car's) per metre of the car's, signed by the
//!    direction of travel (reversing turns the other way for the same bias).
//! 3. A window whose scale is outside [`CalibrationParams::scale_range`] (0.7–1.3) or whose
//!    extra turn is beyond [`CalibrationParams::max_turn_per_m`] (0.6 rad/m) is thrown away
//!    (wrong flow, not a calibration): it is not clamped into the estimate.
//! 4. The estimate is the **median** of the last [`CalibrationParams::windows_kept`] (40)
//!    windows' scales and turns, its spread their median absolute deviation (times 1.4826,
//!    a standard deviation for normal errors). It is **confident** from
//!    [`CalibrationParams::min_windows`] (3) windows on, while the scales' spread is at most
//!    [`CalibrationParams::max_scale_sd`] (0.08); until then it is not used.
//!
//! A wrong visual step that passes the step test moves one window by at most its share of
//! it; one wrong window moves the median by at most one rank.

use groundnav_protocol::Pose;
use std::collections::VecDeque;

/// How [`Calibration`] learns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationParams {
    /// The car's distance summed into one window, metres (default 0.4).
    pub window_m: f64,
    /// Windows kept for the median, the newest (default 40).
    pub windows_kept: usize,
    /// Fewest windows of a confident estimate (default 3).
    pub min_windows: usize,
    /// Plausible speed scales; a window outside is thrown away (default 0.7..=1.3).
    pub scale_range: (f64, f64),
    /// Largest plausible extra turn, radians per metre (default 0.6: a 0.1 rad steering
    /// bias on a 0.16 m wheelbase).
    pub max_turn_per_m: f64,
    /// Largest spread (robust standard deviation) of the windows' scales of a confident
    /// estimate (default 0.08).
    pub max_scale_sd: f64,
    /// Car steps shorter than this are not learnt from (standing), metres (default 0.005).
    pub min_step_m: f64,
    /// Plausible ratios of one visual step's length to the car's (default 0.5..=1.6).
    pub step_scale_range: (f64, f64),
    /// Turn difference of one step allowed on top of the scale's and the bias's, radians
    /// (default 0.02).
    pub step_turn_slack_rad: f64,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        Self {
            window_m: 0.4,
            windows_kept: 40,
            min_windows: 3,
            scale_range: (0.7, 1.3),
            max_turn_per_m: 0.6,
            max_scale_sd: 0.08,
            min_step_m: 0.005,
            step_scale_range: (0.5, 1.6),
            step_turn_slack_rad: 0.02,
        }
    }
}

/// A confident calibration: the car's steps are corrected by it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Learnt {
    /// True distance over the car's (median of the windows).
    pub speed_scale: f64,
    /// Extra turn, radians per metre of the car's distance, forwards (median).
    pub turn_per_m: f64,
    /// Standard deviation of [`Learnt::speed_scale`] (the windows' spread over the root of
    /// their count, at least 0.01).
    pub scale_sd: f64,
    /// Standard deviation of [`Learnt::turn_per_m`], radians per metre (likewise, at least
    /// 0.02).
    pub turn_sd: f64,
    /// Windows behind it.
    pub windows: usize,
}

/// One window's sums.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sums {
    /// The floor's distance, metres.
    visual_m: f64,
    /// The car's distance, metres.
    car_m: f64,
    /// The floor's turn, signed by the direction of travel, radians.
    visual_turn_rad: f64,
    /// The car's turn, likewise.
    car_turn_rad: f64,
}

/// The car's speed scale and turn bias as the floor sees them (see the module
/// documentation).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Calibration {
    params: CalibrationParams,
    open: Sums,
    /// Closed windows: (scale, extra turn per metre), oldest first.
    windows: VecDeque<(f64, f64)>,
    /// Windows thrown away as implausible.
    rejected: usize,
}

/// Length and direction of travel (+1 forwards, −1 backwards) of a step.
fn length_and_sign(step: &Pose) -> (f64, f64) {
    let d = step.x_m.hypot(step.y_m);
    (d, if step.x_m < 0.0 { -1.0 } else { 1.0 })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median and robust standard deviation (1.4826 × the median absolute deviation).
fn median_sd(v: Vec<f64>) -> (f64, f64) {
    let m = median(v.clone());
    let mad = median(v.into_iter().map(|x| (x - m).abs()).collect());
    (m, 1.4826 * mad)
}

impl Calibration {
    /// An empty calibration with these settings.
    pub fn new(params: CalibrationParams) -> Self {
        Self {
            params,
            ..Self::default()
        }
    }

    /// A trusted visual step `visual` and the car's step `car` of the same frame (both in
    /// the previous car frame, metres and radians); whether it was learnt from (a moving
    /// car and a plausible step).
    pub fn learn(&mut self, visual: &Pose, car: &Pose) -> bool {
        let p = self.params;
        let (car_m, sign) = length_and_sign(car);
        if car_m < p.min_step_m {
            return false;
        }
        let visual_m = visual.x_m.hypot(visual.y_m);
        let ratio = visual_m / car_m;
        let turn_off = groundnav_protocol::wrap_angle(visual.yaw_rad - car.yaw_rad).abs();
        let turn_allowed =
            0.3 * car.yaw_rad.abs() + p.max_turn_per_m * car_m + p.step_turn_slack_rad;
        if !(p.step_scale_range.0..=p.step_scale_range.1).contains(&ratio)
            || turn_off > turn_allowed
            || visual.x_m * car.x_m < 0.0
        {
            return false;
        }
        let o = &mut self.open;
        o.visual_m += visual_m;
        o.car_m += car_m;
        o.visual_turn_rad += sign * visual.yaw_rad;
        o.car_turn_rad += sign * car.yaw_rad;
        if o.car_m < p.window_m - 1e-9 {
            return true;
        }
        let w = std::mem::take(&mut self.open);
        let scale = w.visual_m / w.car_m;
        let turn = (w.visual_turn_rad - scale * w.car_turn_rad) / w.car_m;
        let (lo, hi) = p.scale_range;
        if !(lo..=hi).contains(&scale) || turn.abs() > p.max_turn_per_m {
            self.rejected += 1;
            return true;
        }
        self.windows.push_back((scale, turn));
        while self.windows.len() > p.windows_kept.max(1) {
            self.windows.pop_front();
        }
        true
    }

    /// Windows closed and kept, and thrown away as implausible.
    pub fn window_counts(&self) -> (usize, usize) {
        (self.windows.len(), self.rejected)
    }

    /// The calibration, when confident (see the module documentation).
    pub fn learnt(&self) -> Option<Learnt> {
        let n = self.windows.len();
        if n < self.params.min_windows.max(1) {
            return None;
        }
        let (scale, scale_spread) = median_sd(self.windows.iter().map(|w| w.0).collect());
        let (turn, turn_spread) = median_sd(self.windows.iter().map(|w| w.1).collect());
        if scale_spread > self.params.max_scale_sd {
            return None;
        }
        let root = (n as f64).sqrt();
        Some(Learnt {
            speed_scale: scale,
            turn_per_m: turn,
            scale_sd: (scale_spread / root).max(0.01),
            turn_sd: (turn_spread / root).max(0.02),
            windows: n,
        })
    }

    /// The car's step corrected when confident (see [`Learnt::correct`]), else unchanged.
    pub fn correct(&self, car: &Pose, turn_too: bool) -> Pose {
        match self.learnt() {
            Some(l) => l.correct(car, turn_too),
            None => *car,
        }
    }
}

impl Learnt {
    /// `car`'s step corrected by this calibration: its length scaled, and with `turn_too`
    /// (false when the heading comes from a gyro) its turn scaled, the extra turn added and
    /// the chord turned by half the difference.
    pub fn correct(&self, car: &Pose, turn_too: bool) -> Pose {
        let (d, sign) = length_and_sign(car);
        let k = self.speed_scale;
        let extra = sign * self.turn_per_m * d;
        let yaw = if turn_too {
            k * car.yaw_rad + extra
        } else {
            car.yaw_rad
        };
        // The chord of the arc turns by half the added heading change.
        let (s, c) = ((yaw - car.yaw_rad) / 2.0).sin_cos();
        Pose {
            x_m: k * (c * car.x_m - s * car.y_m),
            y_m: k * (s * car.x_m + c * car.y_m),
            yaw_rad: groundnav_protocol::wrap_angle(yaw),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x_m: f64, y_m: f64, yaw_rad: f64) -> Pose {
        Pose { x_m, y_m, yaw_rad }
    }

    /// The true step of a car believing `believed` (a straight-ish 6 cm step turning
    /// `yaw`): `k` times as long, turning `k·yaw + turn·d`.
    fn truth_of(believed: &Pose, k: f64, turn: f64) -> Pose {
        Learnt {
            speed_scale: k,
            turn_per_m: turn,
            scale_sd: 0.0,
            turn_sd: 0.0,
            windows: 0,
        }
        .correct(believed, true)
    }

    /// A scripted drive: car steps of 6 cm turning this way and that, the floor seeing
    /// them 13 % shorter (a car 15 % too fast: k = 1/1.15) with a −0.19 rad/m bias, plus
    /// ±3 % noise; one step in six a wrong visual motion (half the length, or a wild turn),
    /// which is not learnt from. The learnt scale is within 2 % of the truth and the turn
    /// within 0.03 rad/m, and is not confident before three windows (1.2 m).
    #[test]
    fn the_learnt_scale_converges_and_wrong_steps_do_not_move_it() {
        let (k, turn) = (1.0 / 1.15, -0.19);
        let mut c = Calibration::default();
        let mut rng = groundnav_core::rng::Xoshiro256::new(7);
        let mut driven = 0.0;
        for i in 0..200 {
            let car = pose(0.06, 0.0, 0.05 * ((i as f64) * 0.3).sin());
            let mut seen = truth_of(&car, k, turn);
            let noise = 1.0 + 0.06 * (rng.next_f64() - 0.5);
            seen.x_m *= noise;
            seen.y_m *= noise;
            seen.yaw_rad += 0.004 * (rng.next_f64() - 0.5);
            let wrong = i % 6 == 5;
            if wrong {
                seen = if i % 12 == 5 {
                    pose(0.02, 0.01, seen.yaw_rad)
                } else {
                    pose(seen.x_m, seen.y_m, 0.2)
                };
            }
            assert_eq!(c.learn(&seen, &car), !wrong, "step {i}");
            if !wrong {
                driven += 0.06;
            }
            if driven < 1.15 {
                assert_eq!(c.learnt(), None, "{driven} m: not yet confident");
            }
        }
        let l = c.learnt().expect("confident");
        assert!((l.speed_scale / k - 1.0).abs() < 0.02, "{l:?}");
        assert!((l.turn_per_m - turn).abs() < 0.03, "{l:?}");
        assert!(l.scale_sd < 0.02, "{l:?}");
    }

    /// Windows made wholly of wrong but plausible steps (the floor seeing 0.6 of the car's
    /// motion, as weak texture does) are thrown away, not clamped into the estimate; a
    /// minority of wrong windows within the range does not move the median.
    #[test]
    fn implausible_windows_are_thrown_away() {
        let mut c = Calibration::default();
        let car = pose(0.05, 0.0, 0.0);
        for _ in 0..40 {
            assert!(c.learn(&pose(0.05 * 0.6, 0.0, 0.0), &car));
        }
        assert_eq!(c.window_counts(), (0, 5));
        assert_eq!(c.learnt(), None);
        assert_eq!(c.correct(&car, true), car, "nothing learnt: unchanged");
        // Five good windows (scale 1.1) and two poisoned ones (scale 0.75): still 1.1.
        for w in 0..7 {
            let seen = if w % 3 == 2 { 0.75 } else { 1.1 };
            for _ in 0..8 {
                c.learn(&pose(0.05 * seen, 0.0, 0.0), &car);
            }
        }
        let l = c.learnt().expect("confident");
        assert!((l.speed_scale - 1.1).abs() < 1e-9, "{l:?}");
    }

    /// Reversing: a steering bias turns a reversing car the other way; the correction
    /// of a backward step subtracts the extra turn, and the length is scaled.
    #[test]
    fn the_correction_follows_the_direction_of_travel() {
        let l = Learnt {
            speed_scale: 1.2,
            turn_per_m: 0.1,
            scale_sd: 0.01,
            turn_sd: 0.02,
            windows: 5,
        };
        let ahead = l.correct(&pose(0.1, 0.0, 0.05), true);
        assert!(
            (ahead.yaw_rad - (1.2 * 0.05 + 0.01)).abs() < 1e-12,
            "{ahead:?}"
        );
        assert!((ahead.x_m.hypot(ahead.y_m) - 0.12).abs() < 1e-12);
        let back = l.correct(&pose(-0.1, 0.0, 0.05), true);
        assert!(
            (back.yaw_rad - (1.2 * 0.05 - 0.01)).abs() < 1e-12,
            "{back:?}"
        );
        assert!(back.x_m < 0.0);
        // A gyro's turn is left as it is; the length is still scaled.
        let gyro = l.correct(&pose(0.1, 0.0, 0.05), false);
        assert_eq!(gyro.yaw_rad, 0.05);
        assert!((gyro.x_m - 0.12).abs() < 1e-12 && gyro.y_m.abs() < 1e-12);
    }
}
