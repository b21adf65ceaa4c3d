//! Pictures of an evaluation: a frame's mask against its labels, a frame's free space ahead,
//! and a contact sheet of many such tiles.

use crate::free_space::central_columns;
use crate::overlay::{draw_line, tint_mask};
use image::imageops::{FilterType, resize};
use image::{Rgb, RgbImage};

/// Colours of [`comparison_overlay`] and [`ahead_overlay`].
pub mod colours {
    /// Floor in both the mask and the labels.
    pub const AGREED_FLOOR: [u8; 3] = [40, 220, 60];
    /// Floor in the mask only (a false floor: the car would drive into it).
    pub const FALSE_FLOOR: [u8; 3] = [255, 30, 30];
    /// Floor in the labels only (missed floor).
    pub const MISSED_FLOOR: [u8; 3] = [40, 90, 255];
    /// Pixels labelled ignore.
    pub const IGNORED: [u8; 3] = [128, 128, 128];
    /// The mask's free-space row per column.
    pub const MASK_ROWS: [u8; 3] = [255, 255, 0];
    /// The labels' free-space row per column.
    pub const LABEL_ROWS: [u8; 3] = [0, 255, 255];
    /// The central half of the columns and the free-space score's row.
    pub const CENTRAL: [u8; 3] = [255, 0, 255];
}

/// Marks each column's free-space row (`rows[x]`, drawn one pixel above it, at the floor
/// run's top edge) in `colour`; a row equal to the height draws at the bottom row.
pub fn draw_free_space_rows(image: &mut RgbImage, rows: &[u32], colour: [u8; 3]) {
    let h = image.height();
    for (x, &r) in rows.iter().enumerate().take(image.width() as usize) {
        let y = r.saturating_sub(1).min(h.saturating_sub(1));
        image.put_pixel(x as u32, y, Rgb(colour));
    }
}

/// The frame with `mask` against the labels: agreed floor green, false floor red, missed
/// floor blue, ignored pixels grey (see [`colours`]); the mask's and the labels' free-space
/// rows (`mask_rows`, `label_rows`) in yellow and cyan. All slices row-major at the frame's
/// size.
pub fn comparison_overlay(
    frame: &RgbImage,
    mask: &[bool],
    truth: &[bool],
    ignore: &[bool],
    mask_rows: &[u32],
    label_rows: &[u32],
) -> RgbImage {
    let mut o = frame.clone();
    let pick = |f: &dyn Fn(bool, bool, bool) -> bool| -> Vec<bool> {
        (0..mask.len())
            .map(|p| f(mask[p], truth[p], ignore[p]))
            .collect()
    };
    tint_mask(
        &mut o,
        &pick(&|m, t, i| m && t && !i),
        colours::AGREED_FLOOR,
        0.4,
    );
    tint_mask(
        &mut o,
        &pick(&|m, t, i| m && !t && !i),
        colours::FALSE_FLOOR,
        0.55,
    );
    tint_mask(
        &mut o,
        &pick(&|m, t, i| !m && t && !i),
        colours::MISSED_FLOOR,
        0.55,
    );
    tint_mask(&mut o, ignore, colours::IGNORED, 0.6);
    draw_free_space_rows(&mut o, label_rows, colours::LABEL_ROWS);
    draw_free_space_rows(&mut o, mask_rows, colours::MASK_ROWS);
    o
}

/// The frame with its floor `mask` tinted green, its free-space rows in yellow, the central
/// half of the columns between two magenta ticks at the top and bottom, and the row of the
/// free-space `score` (score x height) as a magenta line across the central half.
pub fn ahead_overlay(frame: &RgbImage, mask: &[bool], rows: &[u32], score: f64) -> RgbImage {
    let mut o = frame.clone();
    tint_mask(&mut o, mask, colours::AGREED_FLOOR, 0.4);
    draw_free_space_rows(&mut o, rows, colours::MASK_ROWS);
    let (w, h) = (o.width() as usize, o.height() as f64);
    let cols = central_columns(w);
    if !cols.is_empty() {
        let (a, b) = (cols.start as f64, (cols.end - 1) as f64);
        let tick = (h / 12.0).max(2.0);
        for x in [a, b] {
            draw_line(&mut o, [x, 0.0], [x, tick], colours::CENTRAL);
            draw_line(&mut o, [x, h - 1.0 - tick], [x, h - 1.0], colours::CENTRAL);
        }
        let y = (score * h).min(h - 1.0);
        draw_line(&mut o, [a, y], [b, y], colours::CENTRAL);
    }
    o
}

/// The tiles side by side, `columns` a row, each scaled to fit `tile` (width, height;
/// aspect kept, centred) with a 4-pixel dark grey margin, in reading order. An empty image
/// (`tile` + margins) for no tiles.
pub fn contact_sheet(tiles: &[RgbImage], columns: usize, tile: (u32, u32)) -> RgbImage {
    const MARGIN: u32 = 4;
    let columns = columns.max(1);
    let rows = tiles.len().div_ceil(columns).max(1) as u32;
    let cols = columns.min(tiles.len().max(1)) as u32;
    let (tw, th) = (tile.0.max(1), tile.1.max(1));
    let mut sheet = RgbImage::from_pixel(
        cols * (tw + MARGIN) + MARGIN,
        rows * (th + MARGIN) + MARGIN,
        Rgb([40, 40, 40]),
    );
    for (i, t) in tiles.iter().enumerate() {
        if t.width() == 0 || t.height() == 0 {
            continue;
        }
        let s = (tw as f64 / t.width() as f64).min(th as f64 / t.height() as f64);
        let (w, h) = (
            ((t.width() as f64 * s).round() as u32).clamp(1, tw),
            ((t.height() as f64 * s).round() as u32).clamp(1, th),
        );
        let scaled = resize(t, w, h, FilterType::Triangle);
        let (c, r) = ((i % columns) as u32, (i / columns) as u32);
        let x0 = MARGIN + c * (tw + MARGIN) + (tw - w) / 2;
        let y0 = MARGIN + r * (th + MARGIN) + (th - h) / 2;
        image::imageops::replace(&mut sheet, &scaled, i64::from(x0), i64::from(y0));
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_places_tiles_in_reading_order() {
        let red = RgbImage::from_pixel(10, 5, Rgb([255, 0, 0]));
        let blue = RgbImage::from_pixel(5, 5, Rgb([0, 0, 255]));
        let s = contact_sheet(&[red.clone(), blue, red], 2, (20, 10));
        // 2 columns x 2 rows of 20x10 tiles with 4-pixel margins.
        assert_eq!(s.dimensions(), (4 + 2 * 24, 4 + 2 * 14));
        // Tile 0 (red, scaled 2x to 20x10) fills its cell; tile 1 (blue, 10x10) is centred.
        assert_eq!(s.get_pixel(4, 4).0, [255, 0, 0]);
        assert_eq!(s.get_pixel(23, 13).0, [255, 0, 0]);
        assert_eq!(s.get_pixel(28 + 2, 8).0, [40, 40, 40]);
        assert_eq!(s.get_pixel(28 + 5, 4).0, [0, 0, 255]);
        assert_eq!(s.get_pixel(28 + 14, 13).0, [0, 0, 255]);
        assert_eq!(s.get_pixel(28 + 15, 8).0, [40, 40, 40]);
        // Tile 2 on the second row, first column; the last cell stays empty.
        assert_eq!(s.get_pixel(4, 18).0, [255, 0, 0]);
        assert_eq!(s.get_pixel(28 + 10, 18 + 5).0, [40, 40, 40]);
        assert_eq!(contact_sheet(&[], 3, (8, 8)).dimensions(), (16, 16));
    }

    #[test]
    fn overlays_colour_what_they_say() {
        let frame = RgbImage::new(4, 2);
        // Pixels: agreed floor, false floor, missed floor, ignored; second row not floor.
        let mask = [true, true, false, true, false, false, false, false];
        let truth = [true, false, true, false, false, false, false, false];
        let ignore = [false, false, false, true, false, false, false, false];
        let o = comparison_overlay(&frame, &mask, &truth, &ignore, &[2; 4], &[2; 4]);
        let tinted = |c: [u8; 3], a: f32| c.map(|v| (v as f32 * a).round() as u8);
        assert_eq!(o.get_pixel(0, 0).0, tinted(colours::AGREED_FLOOR, 0.4));
        assert_eq!(o.get_pixel(1, 0).0, tinted(colours::FALSE_FLOOR, 0.55));
        assert_eq!(o.get_pixel(2, 0).0, tinted(colours::MISSED_FLOOR, 0.55));
        assert_eq!(o.get_pixel(3, 0).0, tinted(colours::IGNORED, 0.6));
        // Free-space rows 2 (no floor at the bottom): drawn on the bottom row, mask's last.
        assert_eq!(o.get_pixel(0, 1).0, colours::MASK_ROWS);
        let a = ahead_overlay(&RgbImage::new(8, 10), &[false; 80], &[10; 8], 0.5);
        // Central columns 2..6: the score's row 5 between columns 2 and 5.
        assert_eq!(a.get_pixel(3, 5).0, colours::CENTRAL);
        assert_eq!(a.get_pixel(0, 5).0, [0, 0, 0]);
        assert_eq!(a.get_pixel(2, 0).0, colours::CENTRAL);
    }
}
