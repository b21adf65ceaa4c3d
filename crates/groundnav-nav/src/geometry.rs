//! Small grid and angle helpers shared by the session's modules.

use groundnav_plan::control::wrap_angle;
use std::time::Instant;

/// Calls `f` with the flat index of every cell within `radius` cells of `(col, row)`.
pub(crate) fn for_disc(
    col: usize,
    row: usize,
    radius: f64,
    w: usize,
    h: usize,
    mut f: impl FnMut(usize),
) {
    let r = radius.floor() as isize;
    let (c0, r0) = (col as isize, row as isize);
    for dr in -r..=r {
        for dc in -r..=r {
            let (c, rr) = (c0 + dc, r0 + dr);
            if c < 0 || rr < 0 || c >= w as isize || rr >= h as isize {
                continue;
            }
            if ((dc * dc + dr * dr) as f64) <= radius * radius {
                f(rr as usize * w + c as usize);
            }
        }
    }
}

/// The absolute difference of two angles, radians in `[0, π]`.
pub(crate) fn angle_between(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

/// Milliseconds since `t`.
pub(crate) fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
