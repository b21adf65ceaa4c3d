//! Files the evaluation commands write: plain CSV tables and contact sheets of their worst
//! frames (the PNG and a CSV saying which tile is which).

use anyhow::Context;
use groundnav_segment::sheet::contact_sheet;
use image::RgbImage;
use std::path::Path;

/// Tiles a contact sheet puts in a row.
const SHEET_COLUMNS: usize = 4;
/// The size each tile is scaled to fit, pixels.
const SHEET_TILE: (u32, u32) = (320, 240);

/// One frame of a contact sheet: its file, why it ranks where it does, and its picture.
pub struct Ranked {
    /// The frame's file name.
    pub file: String,
    /// The figures it was ranked by, as text.
    pub key: String,
    /// The overlay drawn for it.
    pub picture: RgbImage,
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes `header` and `rows` as CSV to `path`.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<String>]) -> anyhow::Result<()> {
    let mut text = header.join(",");
    text.push('\n');
    for r in rows {
        let fields: Vec<String> = r.iter().map(|f| csv_field(f)).collect();
        text.push_str(&fields.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Writes `DIR/NAME.png`, the contact sheet of `ranked` in order (4 a row, reading order),
/// and `DIR/NAME.csv`, one line per tile: its position from 1, file and ranking figures.
pub fn write_sheet(dir: &Path, name: &str, ranked: &[Ranked]) -> anyhow::Result<()> {
    let tiles: Vec<RgbImage> = ranked.iter().map(|r| r.picture.clone()).collect();
    let png = dir.join(format!("{name}.png"));
    contact_sheet(&tiles, SHEET_COLUMNS, SHEET_TILE)
        .save(&png)
        .with_context(|| format!("writing {}", png.display()))?;
    let rows: Vec<Vec<String>> = ranked
        .iter()
        .enumerate()
        .map(|(i, r)| vec![(i + 1).to_string(), r.file.clone(), r.key.clone()])
        .collect();
    write_csv(
        &dir.join(format!("{name}.csv")),
        &["tile", "file", "figures"],
        &rows,
    )
}
