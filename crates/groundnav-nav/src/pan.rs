//! Where a pan-mounted camera should look: at the plan a little ahead of the car, so that the
//! floor a turn will sweep is seen before the car turns into it.
//!
//! The camera of the report's car looks straight ahead through a 62° lens; a full-lock turn
//! (0.26 m radius) sweeps the car into floor the camera has not seen for several frames. A
//! pan servo (the SunFounder car has one) lets the camera look along the path instead.

use groundnav_plan::control::wrap_angle;

/// The pan (radians from the car's heading, positive to the left, within `±max_pan_rad`) that
/// points the camera at the point `lookahead_m` metres ahead along `path` (room metres, in
/// driving order, starting with the path vertex nearest the car), measured from the car's
/// position `[x, y]` (metres) heading `yaw_rad`.
///
/// The distance is the length of the polyline from the car through the path's vertices; when
/// the whole path is shorter, its last vertex is looked at. A point within a millimetre of the
/// car gives no direction: the camera looks straight ahead (0).
pub fn pan_toward_path(
    path: impl IntoIterator<Item = [f64; 2]>,
    car: [f64; 2],
    yaw_rad: f64,
    lookahead_m: f64,
    max_pan_rad: f64,
) -> f64 {
    let mut from = car;
    let mut left = lookahead_m.max(0.0);
    let mut target = car;
    for p in path {
        let d = (p[0] - from[0]).hypot(p[1] - from[1]);
        if d >= left && d > 0.0 {
            let t = left / d;
            target = [
                from[0] + t * (p[0] - from[0]),
                from[1] + t * (p[1] - from[1]),
            ];
            break;
        }
        left -= d;
        from = p;
        target = p;
    }
    let (dx, dy) = (target[0] - car[0], target[1] - car[1]);
    if dx.hypot(dy) < 1e-3 {
        return 0.0;
    }
    let bearing = wrap_angle(dy.atan2(dx) - yaw_rad);
    let max = max_pan_rad.max(0.0);
    bearing.clamp(-max, max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const MAX: f64 = 1.0;

    #[test]
    fn a_straight_path_ahead_is_looked_at_straight() {
        let path = [[0.5, 0.0], [1.0, 0.0], [2.0, 0.0]];
        assert_eq!(pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX), 0.0);
    }

    #[test]
    fn a_corner_within_the_lookahead_turns_the_camera_towards_the_new_leg() {
        // 0.4 m ahead, then left: the point 0.6 m along is (0.4, 0.2), at atan(0.5) left.
        let path = [[0.2, 0.0], [0.4, 0.0], [0.4, 1.0]];
        let pan = pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX);
        assert!((pan - 0.5f64.atan()).abs() < 1e-12, "pan = {pan}");
        // The same corner to the right, seen by a car heading north (+y): the leg goes to +x.
        let path = [[0.0, 0.4], [1.0, 0.4]];
        let pan = pan_toward_path(path, [0.0, 0.0], FRAC_PI_2, 0.6, MAX);
        assert!((pan + 0.5f64.atan()).abs() < 1e-12, "pan = {pan}");
    }

    #[test]
    fn the_pan_is_limited_to_the_servo_and_wraps_behind_the_car() {
        // A path that doubles back behind the car on its left: bearing near +pi, clamped.
        let path = [[-0.1, 0.01], [-1.0, 0.01]];
        assert_eq!(pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX), MAX);
        let path = [[-0.1, -0.01], [-1.0, -0.01]];
        assert_eq!(pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX), -MAX);
        // Headings beyond pi are the same direction.
        let path = [[1.0, 1.0]];
        let a = pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX);
        let b = pan_toward_path(path, [0.0, 0.0], std::f64::consts::TAU, 0.6, MAX);
        assert!((a - b).abs() < 1e-12 && (a - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    }

    #[test]
    fn a_short_path_looks_at_its_end_and_no_path_looks_ahead() {
        let path = [[0.1, 0.1]];
        let pan = pan_toward_path(path, [0.0, 0.0], 0.0, 0.6, MAX);
        assert!((pan - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert_eq!(
            pan_toward_path(std::iter::empty(), [0.0, 0.0], 0.3, 0.6, MAX),
            0.0
        );
        assert_eq!(
            pan_toward_path([[0.0, 0.0]], [0.0, 0.0], 0.3, 0.6, MAX),
            0.0
        );
        // A fixed camera never pans.
        assert_eq!(
            pan_toward_path([[0.0, 1.0]], [0.0, 0.0], 0.0, 0.6, 0.0),
            0.0
        );
    }
}
